"""The plant file's ``design.moving_target`` section (Theorem ``th1``, the section after Remark ``rem``): shape only.

User reference: ``docs/plant-file.md`` (section *Moving target*). Semantic checks (dimensions, stability of
every ``A + B F_i`` and ``A - L_i C``, pole regions) are in :mod:`cpsdesign.plantfile.moving_target`.

Layout::

    moving_target:
      modes: 3                       # kappa generated modes, or a list of mode specs:
      # modes:
      #   - {F: {gain: [[...]]}, L: {gain: [[...]]}}
      #   - {F: {lqr: {Q: [[...]], R: [[...]]}}, L: {kalman: {process_scale: 1.0, measurement_scale: 4.0}}}
      #   - {F: ..., L: ..., max_radius: 0.9}   # optional pole region: every pole of A + B F_i, A - L_i C
      switching: {rule: random, dwell: 20, seed_source: {env: CPSDESIGN_MTD_SEED}}
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import AllowInfNan, BaseModel, ConfigDict, Discriminator, Field, Strict, StringConstraints, Tag

from . import limits

__all__ = ["MODES_TAGS", "FeedbackGainSpec", "KalmanScale", "LQWeights", "MovingTargetModeSection", "MovingTargetSection",
           "ObserverGainSpec", "SeedSource", "SwitchingSection"]

Num = Annotated[float, Strict(), AllowInfNan(False)]
Matrix = list[list[Num]]
#: An environment variable name (POSIX portable: letters, digits, underscore, not starting with a digit).
ENV_NAME = r"^[A-Za-z_][A-Za-z0-9_]{0,127}$"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class GivenGain(_Strict):
    gain: Matrix


class LQWeightsBody(_Strict):
    Q: Matrix
    R: Matrix


class LQWeights(_Strict):
    lqr: LQWeightsBody


class KalmanScaleBody(_Strict):
    """The Kalman predictor of ``(A, C)`` for the covariances ``process_scale Sigma_w`` and ``measurement_scale Sigma_nu``."""

    process_scale: Annotated[Num, Field(gt=0, le=limits.MAX_MAGNITUDE)] = 1.0
    measurement_scale: Annotated[Num, Field(gt=0, le=limits.MAX_MAGNITUDE)] = 1.0


class KalmanScale(_Strict):
    kalman: KalmanScaleBody


def _tag(keys: tuple[str, ...]):
    def tag(value: Any) -> str | None:
        if isinstance(value, dict):
            present = [k for k in keys if k in value]
            if len(present) == 1:
                return present[0]
        return None
    return tag


FeedbackGainSpec = Annotated[
    Union[Annotated[GivenGain, Tag("gain")], Annotated[LQWeights, Tag("lqr")]],
    Discriminator(_tag(("gain", "lqr")), custom_error_type="feedback_form",
                  custom_error_message="{gain: <n_u x n_x>} or {lqr: {Q, R}}"),
]
ObserverGainSpec = Annotated[
    Union[Annotated[GivenGain, Tag("gain")], Annotated[KalmanScale, Tag("kalman")]],
    Discriminator(_tag(("gain", "kalman")), custom_error_type="observer_form",
                  custom_error_message="{gain: <n_x x n_y>} or {kalman: {process_scale, measurement_scale}}"),
]


class MovingTargetModeSection(_Strict):
    """One pair ``(F_i, L_i)``; ``max_radius`` bounds the poles of ``A + B F_i`` and ``A - L_i C``."""

    F: FeedbackGainSpec
    L: ObserverGainSpec
    max_radius: Annotated[Num, Field(gt=0, lt=1)] | None = None


class SeedSource(_Strict):
    """Where a deployment reads the switching seed: an environment variable holding a decimal integer."""

    env: Annotated[str, Strict(), StringConstraints(pattern=ENV_NAME)]


class SwitchingSection(_Strict):
    rule: Literal["random", "periodic"]
    dwell: Annotated[int, Strict(), Field(ge=1, le=limits.MAX_HORIZON)]
    seed_source: SeedSource | None = None


#: The tags of ``modes``' two forms (dropped from YAML paths by :func:`cpsdesign.plantfile.schema.yaml_path`'s cleaning).
MODES_TAGS = ("kappa", "list")


def _modes_tag(value: Any) -> str | None:
    if isinstance(value, int) and not isinstance(value, bool):
        return "kappa"
    return "list" if isinstance(value, list) else None


class MovingTargetSection(_Strict):
    modes: Annotated[
        Union[Annotated[Annotated[int, Strict(), Field(ge=2, le=limits.MAX_MODES)], Tag("kappa")],
              Annotated[Annotated[list[MovingTargetModeSection], Field(min_length=2, max_length=limits.MAX_MODES)],
                        Tag("list")]],
        Discriminator(_modes_tag, custom_error_type="kappa_or_list",
                      custom_error_message="a number of modes or a list of mode specs")]
    switching: SwitchingSection
