"""What ``design.moving_target`` asks for (:mod:`cpsdesign.plantfile.moving_target_schema`), checked against the plant.

The pairs ``(F_i, L_i)`` are given, or LQ / Kalman designs of the plant (made in
:func:`cpsdesign.synthesis.moving_target.mode_gains`), or generated for ``modes: kappa`` by the rule of
:data:`GENERATED_RULE`. The switching seed is a deployment secret: the spec holds only where to read it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..lti.systems import Array
from . import moving_target_schema as sm

__all__ = ["GENERATED_RULE", "GainSpec", "MovingTargetSpec", "SwitchingRule", "generated_modes", "parse_moving_target"]

#: ``modes: kappa`` generates mode ``i = 1 .. kappa``: ``F_i`` the LQ gain for ``Q = 10^(2 i) I``,
#: ``R = I``, and ``L_i`` the Kalman predictor for ``Sigma_w`` and ``2^i Sigma_nu``.
GENERATED_RULE = "F_i = LQ(Q = 10^(2i) I, R = I); L_i = Kalman(Sigma_w, 2^i Sigma_nu); i = 1..kappa"


@dataclass(frozen=True)
class GainSpec:
    """One mode: ``F`` a given gain or LQ weights ``(Q, R)``; ``L`` a given gain or Kalman scales."""

    F: Array | None
    lqr: tuple[Array, Array] | None
    L: Array | None
    kalman_scales: tuple[float, float] | None
    max_radius: float | None = None


@dataclass(frozen=True)
class SwitchingRule:
    """``rule`` (``random``: every ``dwell`` samples a uniformly drawn other mode; ``periodic``: modes
    ``0, 1, ..., kappa - 1`` in turn, ``dwell`` samples each) and the seed's source (``seed_env``: the
    environment variable a deployment reads the seed from; ``None`` for ``periodic``)."""

    rule: str
    dwell: int
    seed_env: str | None

    def sequence(self, kappa: int, n_steps: int, seed: int | None = None) -> Array:
        """The active mode index of every sample (``(n_steps,)`` ints in ``0 .. kappa - 1``)."""
        n_dwell = -(-n_steps // self.dwell)
        if self.rule == "periodic":
            blocks = np.arange(n_dwell) % kappa
        else:
            rng = np.random.default_rng(seed)
            blocks = np.empty(n_dwell, dtype=int)
            blocks[0] = rng.integers(kappa)
            steps = rng.integers(1, kappa, size=n_dwell)  # never stay: an offset 1 .. kappa-1
            for j in range(1, n_dwell):
                blocks[j] = (blocks[j - 1] + steps[j]) % kappa
        return np.repeat(blocks, self.dwell)[:n_steps].astype(int)


@dataclass(frozen=True)
class MovingTargetSpec:
    """``modes`` (one :class:`GainSpec` per mode) and the switching rule; ``generated``: from ``modes: kappa``."""

    modes: tuple[GainSpec, ...]
    switching: SwitchingRule
    generated: bool = False


def generated_modes(kappa: int, n_x: int, n_u: int) -> tuple[GainSpec, ...]:
    """The mode specs of :data:`GENERATED_RULE`."""
    return tuple(GainSpec(None, (10.0 ** (2 * i) * np.eye(n_x), np.eye(n_u)), None, (1.0, 2.0 ** i))
                 for i in range(1, kappa + 1))


def _mode(c: Any, path: str, m: sm.MovingTargetModeSection, n_x: int, n_u: int, n_y: int) -> GainSpec | None:
    F = lqr = L = scales = None
    ok = True
    if isinstance(m.F, sm.GivenGain):
        F = c.matrix(f"{path}.F.gain", m.F.gain, (n_u, n_x), ("columns of plant.B", "rows of plant.A"))
        ok &= F is not None
    else:
        Q = c.matrix(f"{path}.F.lqr.Q", m.F.lqr.Q, (n_x, n_x), ("rows of plant.A", "rows of plant.A"))
        R = c.matrix(f"{path}.F.lqr.R", m.F.lqr.R, (n_u, n_u), ("columns of plant.B", "columns of plant.B"))
        c.covariance(f"{path}.F.lqr.Q", Q, definite=False)
        c.covariance(f"{path}.F.lqr.R", R, definite=True)
        ok &= Q is not None and R is not None
        lqr = (Q, R)
    if isinstance(m.L, sm.GivenGain):
        L = c.matrix(f"{path}.L.gain", m.L.gain, (n_x, n_y), ("rows of plant.A", "rows of plant.C"))
        ok &= L is not None
    else:
        scales = (float(m.L.kalman.process_scale), float(m.L.kalman.measurement_scale))
    if not ok:
        return None
    return GainSpec(F, lqr, L, scales, None if m.max_radius is None else float(m.max_radius))


def parse_moving_target(c: Any, section: sm.MovingTargetSection, dims: tuple[int, int, int] | None) -> MovingTargetSpec | None:
    """The spec of a validated ``design.moving_target`` section; problems go to ``c`` (a collector with
    ``add``, ``matrix``, ``covariance`` as in :mod:`cpsdesign.plantfile.read`). ``dims``: ``(n_x, n_u, n_y)``."""
    base = "design.moving_target"
    sw = section.switching
    if sw.rule == "random" and sw.seed_source is None:
        c.add(f"{base}.switching.seed_source", "where the deployment reads the secret seed, e.g. {env: NAME} "
              "(rule random)", "nothing")
    if sw.rule == "periodic" and sw.seed_source is not None:
        c.add(f"{base}.switching.seed_source", "no seed for rule periodic", f"{{env: {sw.seed_source.env}}}")
    rule = SwitchingRule(sw.rule, int(sw.dwell), None if sw.seed_source is None else sw.seed_source.env)
    if dims is None:
        return None
    n_x, n_u, n_y = dims
    if isinstance(section.modes, int):
        return MovingTargetSpec(generated_modes(section.modes, n_x, n_u), rule, generated=True)
    parsed = [_mode(c, f"{base}.modes[{i}]", m, n_x, n_u, n_y) for i, m in enumerate(section.modes)]
    modes = [m for m in parsed if m is not None]
    if len(modes) < len(parsed):
        return None
    return MovingTargetSpec(tuple(modes), rule)
