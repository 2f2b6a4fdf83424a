"""The sweep file: a strict schema (user reference: ``docs/sweep.md``).

A sweep file names a base plant file and how its values vary: a ``grid`` (the cartesian product of
axes), a seeded random ``family`` (members drawn independently), both (every grid point for every
member), or a 1-D ``search`` (a bracketing search for the value that puts a result column on a
target). With ``fixed_design: true`` a family's members are plants on which the design synthesized
once at the base plant is evaluated (:mod:`cpsdesign.verification.robust`), not plants each designed for.
Every varied value is addressed by its YAML path in the plant file (``design.far``,
``plant.A``, ``design.modes.nominal.Q_r2.diag[0].num``). Unknown keys are errors, and every
problem is reported with its YAML path in the sweep file (:mod:`.load` reads a file and checks its
paths against the base plant file).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union

from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, Strict, field_validator, model_validator

__all__ = ["Draw", "Family", "GridAxis", "MAX_POINTS", "RobustOptions", "Search", "Sweep", "SweepDocument",
           "robust_options"]

Num = Annotated[float, Strict(), AllowInfNan(False)]
#: An integer the table stores (Parquet int64): larger ones are an error, not an overflow.
Int64 = Annotated[int, Strict(), Field(ge=-2 ** 63, le=2 ** 63 - 1)]
Scalar = Union[Annotated[bool, Strict()], Int64, Num, Annotated[str, Strict()]]
PosInt = Annotated[int, Strict(), Field(ge=1)]
#: Most points of one sweep (grid points x family members).
MAX_POINTS = 1_000_000


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Span(_Strict):
    start: Num
    stop: Num
    num: Annotated[int, Strict(), Field(ge=1, le=MAX_POINTS)]


def _one_of(model: BaseModel, keys: tuple[str, ...]) -> None:
    given = [k for k in keys if getattr(model, k) is not None]
    if len(given) != 1:
        raise ValueError(f"exactly one of {', '.join(keys)}; found {', '.join(given) or 'none'}")


class GridAxis(_Strict):
    """One axis of the grid: the value at ``path`` takes each of ``values`` (replaced), or the
    base value times each of ``scale``, or ``linspace``/``logspace`` values (logspace: ``10^start``
    to ``10^stop``)."""

    path: Annotated[str, Strict(), Field(min_length=1)]
    label: Annotated[str, Strict(), Field(min_length=1)] | None = None
    values: Annotated[list[Scalar], Field(min_length=1)] | None = None
    scale: Annotated[list[Num], Field(min_length=1)] | None = None
    linspace: Span | None = None
    logspace: Span | None = None

    @field_validator("values", mode="before")
    @classmethod
    def _int64(cls, values: Any) -> Any:
        for i, v in enumerate(values if isinstance(values, list) else ()):
            if isinstance(v, int) and not isinstance(v, bool) and not -2 ** 63 <= v < 2 ** 63:
                raise ValueError(f"integers within int64 (a column of the table); found {v:.3g} at index {i}")
        return values

    @model_validator(mode="after")
    def _exactly_one(self):
        _one_of(self, ("values", "scale", "linspace", "logspace"))
        if self.logspace is not None and max(abs(self.logspace.start), abs(self.logspace.stop)) > 300:
            raise ValueError("logspace exponents within [-300, 300] (10^x a finite float); found "
                             f"start {self.logspace.start:g}, stop {self.logspace.stop:g}")
        if self.values is not None:
            kinds = {type(v) for v in self.values}
            if len(kinds) > 1 and not kinds <= {int, float}:
                raise ValueError("values of one type (numbers, strings or booleans); found "
                                 + ", ".join(sorted(k.__name__ for k in kinds)))
        return self


class Perturb(_Strict):
    """Every entry ``x`` becomes ``x (1 + relative u)`` or ``x + absolute u``, ``u ~ U(-1, 1)``."""

    relative: Annotated[Num, Field(gt=0)] | None = None
    absolute: Annotated[Num, Field(gt=0)] | None = None

    @model_validator(mode="after")
    def _exactly_one(self):
        _one_of(self, ("relative", "absolute"))
        return self


Bounds = Annotated[list[Num], Field(min_length=2, max_length=2)]


class Draw(_Strict):
    """One random value of a family member: ``uniform``/``loguniform`` in ``[lo, hi]`` (replaces
    the value at ``path``; its own column), or a bounded ``perturb`` of every entry."""

    path: Annotated[str, Strict(), Field(min_length=1)]
    label: Annotated[str, Strict(), Field(min_length=1)] | None = None
    uniform: Bounds | None = None
    loguniform: Bounds | None = None
    perturb: Perturb | None = None

    @model_validator(mode="after")
    def _exactly_one(self):
        _one_of(self, ("uniform", "loguniform", "perturb"))
        for key in ("uniform", "loguniform"):
            b = getattr(self, key)
            if b is not None and not (b[0] < b[1] and (key == "uniform" or b[0] > 0)):
                raise ValueError(f"{key} bounds [lo, hi] with lo < hi" + (" and lo > 0" if key == "loguniform" else ""))
        return self


class Family(_Strict):
    """``members`` plants drawn independently; member ``i`` depends only on ``seed`` and ``i``."""

    seed: Annotated[int, Strict(), Field(ge=0, le=2 ** 63 - 1)] = 0
    members: Annotated[int, Strict(), Field(ge=1, le=MAX_POINTS)]
    draws: Annotated[list[Draw], Field(min_length=1)]


class Target(_Strict):
    column: Annotated[str, Strict(), Field(min_length=1)]
    value: Num


class Search(_Strict):
    """Bracketing search: each round evaluates ``points_per_round`` equally spaced interior points
    of the bracket at once and keeps the sub-interval where ``column - value`` changes sign,
    until the bracket is at most ``tolerance`` wide."""

    path: Annotated[str, Strict(), Field(min_length=1)]
    label: Annotated[str, Strict(), Field(min_length=1)] | None = None
    scale: Bounds | None = None
    value: Bounds | None = None
    target: Target
    tolerance: Annotated[Num, Field(gt=0)]
    points_per_round: Annotated[int, Strict(), Field(ge=1, le=1024)] = 4
    max_rounds: Annotated[int, Strict(), Field(ge=1, le=200)] = 60

    @property
    def bracket(self) -> list[float]:
        """``[lo, hi]``: ``scale`` or ``value``, whichever is given."""
        b = self.scale if self.scale is not None else self.value
        assert b is not None  # _bracket: exactly one of them
        return b

    @model_validator(mode="after")
    def _bracket(self):
        _one_of(self, ("scale", "value"))
        b = self.bracket
        if not b[0] < b[1]:
            raise ValueError("a bracket [lo, hi] with lo < hi")
        return self


class VerifyOptions(_Strict):
    scenarios: Union[Annotated[str, Strict()], list[Annotated[str, Strict()]]] = "all"
    runs: Annotated[int, Strict(), Field(ge=1, le=100_000)] | None = None
    seed: Annotated[int, Strict(), Field(ge=0, le=2 ** 63 - 1)] = 0


class Objective(_Strict):
    """Minimize or maximize ``column``; ``sense: target`` minimizes its distance to ``target``."""

    column: Annotated[str, Strict(), Field(min_length=1)]
    sense: Literal["min", "max", "target"] = "min"
    target: Num | None = None

    @model_validator(mode="after")
    def _target(self):
        if (self.sense == "target") != (self.target is not None):
            raise ValueError("a target exactly with sense: target")
        return self


class SummarySection(_Strict):
    objectives: Annotated[list[Objective], Field(min_length=1)] | None = None
    best: Annotated[int, Strict(), Field(ge=1, le=1000)] = 10


class KeepSection(_Strict):
    claims: bool = True


class RobustOptions(_Strict):
    """The Monte Carlo of a fixed-design sweep (:func:`cpsdesign.verification.robust.evaluate_on_member`): ``runs``
    per mode and member (0: predictions only) of ``samples`` each after the burn-in; ``seed`` is mixed
    into every member's seed."""

    runs: Annotated[int, Strict(), Field(ge=0, le=100_000)] = 20
    samples: Annotated[int, Strict(), Field(ge=1, le=1_000_000)] = 2000
    seed: Annotated[int, Strict(), Field(ge=0, le=2 ** 63 - 1)] = 0

    @model_validator(mode="after")
    def _runs(self):
        if self.runs == 1:
            raise ValueError("runs 0 (predictions only) or at least 2 (the interval needs two runs); found 1")
        return self


class SweepDocument(_Strict):
    """The whole sweep file."""

    base: Annotated[str, Strict(), Field(min_length=1)]
    unset: list[Annotated[str, Strict(), Field(min_length=1)]] | None = None
    set: dict[str, Any] | None = None
    grid: Annotated[list[GridAxis], Field(min_length=1)] | None = None
    family: Family | None = None
    search: Search | None = None
    fixed_design: Annotated[bool, Strict()] = False
    robust: RobustOptions | None = None
    verify: Union[Literal[False], VerifyOptions] = Field(default_factory=VerifyOptions)
    keep: KeepSection = Field(default_factory=KeepSection)
    summary: SummarySection = Field(default_factory=SummarySection)

    @model_validator(mode="after")
    def _what_varies(self):
        if self.search is not None and (self.grid is not None or self.family is not None):
            raise ValueError("either search, or grid and/or family; found search with "
                             + " and ".join(k for k in ("grid", "family") if getattr(self, k) is not None))
        if self.search is None and self.grid is None and self.family is None:
            raise ValueError("at least one of grid, family, search")
        return self

    @model_validator(mode="after")
    def _fixed_design(self):
        if self.fixed_design:
            extra = [k for k in ("grid", "search") if getattr(self, k) is not None]
            extra += ["verify"] if "verify" in self.model_fields_set else []
            if self.family is None or extra:
                raise ValueError("fixed_design with a family and without grid, search or verify (its Monte Carlo "
                                 "options are robust: runs, samples, seed); found "
                                 + (", ".join(extra) if extra else "no family"))
        elif self.robust is not None:
            raise ValueError("robust options only with fixed_design: true; found robust without it")
        return self


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the document, the base plant document (``unset`` and ``set`` applied) and
    its sources.

    Attributes
    ----------
    doc : SweepDocument
    base : dict
        The base plant file's document with ``set`` applied (never modified: points copy it).
    source : str
        The sweep file's path.
    base_source : str
        The base plant file's path.
    fingerprint : str
        sha256 of what every point's result depends on besides its parameters: the base document
        (after ``unset`` and ``set``), the verify options and what is kept. ``--resume`` requires it unchanged.
    """

    doc: SweepDocument
    base: dict
    source: str
    base_source: str
    fingerprint: str

    @property
    def mode_names(self) -> tuple[str, ...]:
        return tuple(self.base["design"]["modes"])

    @property
    def fixed_design(self) -> bool:
        """Whether the design is synthesized once at the base plant and evaluated on every member."""
        return bool(self.doc.fixed_design)


def robust_options(doc: SweepDocument) -> RobustOptions:
    """The Monte Carlo options of a fixed-design sweep (the defaults when ``robust`` is not given)."""
    return doc.robust if doc.robust is not None else RobustOptions()
