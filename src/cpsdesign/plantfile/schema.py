"""The plant YAML format: a strict structural schema (user reference: ``docs/plant-file.md``).

This module only checks *shape*: which keys exist, that numbers are finite numbers and
which alternatives of an LTI parameter are used. Unknown keys are errors. Semantic checks
(dimensions, definiteness, stability, detectability) live in :mod:`cpsdesign.plantfile.read`, which
also turns a validated document into arrays and ``StateSpace`` objects.

The plant section is discrete-time (``dt``, ``noise.process_cov``) or, with ``continuous: true``,
continuous-time (``noise.process_intensity``; sampled with ``design.sample_time`` by
:mod:`cpsdesign.plantfile.continuous`); the key ``continuous`` selects the form.

Every LTI parameter is one of::

    {gain: [[...]]}                               # static gain
    {ss: {A: ..., B: ..., C: ..., D: ...}}        # discrete state space, the plant's dt
    {diag: [{num: [...], den: [...]}, ...]}       # diagonal of SISO transfer functions,
                                                  # coefficients in descending powers of z

and ``Q_r1`` / ``Q_uMC`` may instead be ``synthesize`` (problems ``eq16-21b`` / ``eq16-21a``);
``Q_uMC`` also as ``{synthesize: {target_gamma: g}}``.
"""

from __future__ import annotations

import types
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import (
    AllowInfNan, BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Strict, StringConstraints, Tag,
    ValidationError,
)

from ..errors import InputError, Problem
from . import limits
from .moving_target_schema import MODES_TAGS, MovingTargetSection

__all__ = [
    "AdditiveStealthySpec", "AnyPlantSection", "AttackSpec", "AttackSuite", "ContinuousNoise",
    "ContinuousPlantSection", "DesignSection", "Diag", "FaultInput",
    "FaultSpec", "FaultSuite", "Faults", "Gain", "Gaussian", "Interval", "KalmanDesignSpec", "LQR", "LTI",
    "LTIOrSynth", "ModeSection", "MultiplicativeSpec", "Noise", "OutputName", "PLANT_TAGS", "Pattern", "PlantDocument",
    "PlantSection", "Ramp", "Reconfiguration", "ReportSection", "SISO", "SS", "SSMatrices",
    "ScenariosSection", "ScheduleSection", "Signal", "Sinusoid", "StateFeedback",
    "StateFeedbackGain", "StateFeedbackLQR", "StealthySection", "StealthySuite", "SwitchOffSection",
    "SwitchSuite", "Synthesize", "SynthesizeOptions", "TraditionalSuite",
    "problems_from_validation", "validate_document", "yaml_path",
]

Num = Annotated[float, Strict(), AllowInfNan(False)]
Vector = list[Num]
Matrix = list[list[Num]]
PosInt = Annotated[int, Strict(), Field(ge=1)]
#: A mode name: it becomes part of claim ids, YAML paths and bundle keys.
MODE_NAME = r"^[A-Za-z_][A-Za-z0-9_-]{0,63}$"
ModeName = Annotated[str, StringConstraints(pattern=MODE_NAME)]
#: A plant name: printable text (no control characters), at most 200 characters.
PLANT_NAME = r"^[^\x00-\x1f\x7f-\x9f]{1,200}$"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Gain(_Strict):
    gain: Matrix


class SSMatrices(_Strict):
    A: Matrix = Field(default_factory=list)
    B: Matrix = Field(default_factory=list)
    C: Matrix = Field(default_factory=list)
    D: Matrix


class SS(_Strict):
    ss: SSMatrices


class SISO(_Strict):
    num: Annotated[Vector, Field(min_length=1)]
    den: Annotated[Vector, Field(min_length=1)]


class Diag(_Strict):
    diag: Annotated[list[SISO], Field(min_length=1)]


class SynthesizeOptions(_Strict):
    target_gamma: Annotated[Num, Field(gt=0)] | None = None


class Synthesize(_Strict):
    synthesize: SynthesizeOptions = Field(default_factory=SynthesizeOptions)


_LTI_TAGS = ("gain", "ss", "diag", "synthesize")


def _lti_tag(value: Any) -> str | None:
    if value == "synthesize":
        return "synthesize_word"
    if isinstance(value, dict):
        present = [k for k in _LTI_TAGS if k in value]
        if len(present) == 1:
            return present[0]
    return None


def _coerce_word(value: Any) -> Any:
    return {"synthesize": {}} if value == "synthesize" else value


SynthWord = Annotated[Synthesize, BeforeValidator(_coerce_word)]

LTI = Annotated[
    Union[Annotated[Gain, Tag("gain")], Annotated[SS, Tag("ss")], Annotated[Diag, Tag("diag")]],
    Discriminator(
        _lti_tag,
        custom_error_type="lti_form",
        custom_error_message="an LTI parameter",
    ),
]
LTIOrSynth = Annotated[
    Union[
        Annotated[Gain, Tag("gain")],
        Annotated[SS, Tag("ss")],
        Annotated[Diag, Tag("diag")],
        Annotated[Synthesize, Tag("synthesize")],
        Annotated[SynthWord, Tag("synthesize_word")],
    ],
    Discriminator(
        _lti_tag,
        custom_error_type="lti_or_synth_form",
        custom_error_message="an LTI parameter or 'synthesize'",
    ),
]


class Noise(_Strict):
    process_cov: Matrix
    measurement_cov: Matrix


class Faults(_Strict):
    E_f: Matrix | None = None
    F_f: Matrix | None = None


class PlantSection(_Strict):
    """A discrete-time plant (``eq2-b``) with its sample time ``dt``."""

    dt: Annotated[Num, Field(ge=limits.MIN_DT, le=limits.MAX_DT)]
    A: Matrix
    B: Matrix
    C: Matrix
    D: Matrix | None = None
    noise: Noise
    faults: Faults | None = None


class ContinuousNoise(_Strict):
    """``process_intensity``: of the white ``w_c``; ``measurement_cov``: of one sampled measurement."""

    process_intensity: Matrix
    measurement_cov: Matrix


class ContinuousPlantSection(_Strict):
    """A continuous-time plant, sampled with ``design.sample_time`` (:mod:`cpsdesign.plantfile.continuous`)."""

    continuous: Literal[True]
    A: Matrix
    B: Matrix
    C: Matrix
    D: Matrix | None = None
    noise: ContinuousNoise
    faults: Faults | None = None


#: The tags of the plant section's two forms (:data:`AnyPlantSection`): a plant with the key
#: ``continuous`` is continuous-time.
PLANT_TAGS = ("discrete_time", "continuous_time")


def _plant_tag(value: Any) -> str:
    return PLANT_TAGS[1] if isinstance(value, dict) and "continuous" in value else PLANT_TAGS[0]


AnyPlantSection = Annotated[
    Union[Annotated[PlantSection, Tag("discrete_time")], Annotated[ContinuousPlantSection, Tag("continuous_time")]],
    Discriminator(_plant_tag),
]


class LQR(_Strict):
    Q: Matrix
    R: Matrix


class StateFeedbackGain(_Strict):
    gain: Matrix


class StateFeedbackLQR(_Strict):
    lqr: LQR


def _feedback_tag(value: Any) -> str | None:
    if isinstance(value, dict):
        present = [k for k in ("gain", "lqr") if k in value]
        if len(present) == 1:
            return present[0]
    return None


StateFeedback = Annotated[
    Union[Annotated[StateFeedbackGain, Tag("gain")], Annotated[StateFeedbackLQR, Tag("lqr")]],
    Discriminator(
        _feedback_tag,
        custom_error_type="feedback_form",
        custom_error_message="{gain: <n_u x n_x>} or {lqr: {Q, R}}",
    ),
]


class ModeSection(_Strict):
    Q_r1: LTIOrSynth
    Q_r2: LTI
    Q_uMC: LTIOrSynth


class SwitchOffSection(_Strict):
    s: Annotated[int, Strict(), Field(ge=0, le=limits.MAX_S)] = 30
    horizon: Annotated[int, Strict(), Field(ge=1, le=limits.MAX_HORIZON)] | None = None  # None: chosen per mode
    L0: Annotated[Num, Field(gt=0, le=limits.MAX_MAGNITUDE)] = 1.0e-4
    convention: Literal["stated", "paper"] = "stated"


class ScheduleSection(_Strict):
    """Durations (s) of the detector schedule's phases (regular, then additive, then multiplicative)."""

    regular: Annotated[Num, Field(gt=0)]
    additive: Annotated[Num, Field(gt=0)]
    multiplicative: Annotated[Num, Field(gt=0)]


class StealthySection(_Strict):
    Psi: LTI
    window: Annotated[int, Strict(), Field(ge=2, le=limits.MAX_GLR_WINDOW)] = 50
    schedule: ScheduleSection | None = None


class DesignSection(_Strict):
    state_feedback: StateFeedback
    far: Annotated[Num, Field(gt=0, lt=1)] = 0.01
    modes: dict[ModeName, ModeSection]
    switch_off: SwitchOffSection = Field(default_factory=SwitchOffSection)
    stealthy: StealthySection | None = None
    #: Only for a continuous-time plant (checked with the meaning, in :mod:`cpsdesign.plantfile.read`).
    sample_time: Annotated[Num, Field(ge=limits.MIN_DT, le=limits.MAX_DT)] | None = None
    discretization: Literal["zoh", "foh", "tustin"] | None = None
    moving_target: MovingTargetSection | None = None


# ---------------------------------------------------------------------------------------
# scenarios: what verify simulates (all times in seconds, angular frequencies in rad/sample)

NumOrVector = Union[Num, Vector]
Index = Annotated[int, Strict(), Field(ge=0)]


class Ramp(_Strict):
    slope: NumOrVector
    offset: NumOrVector = 0.0


class Sinusoid(_Strict):
    amplitude: NumOrVector
    omega: Num
    phase: Num = 0.0
    offset: NumOrVector = 0.0


class Gaussian(_Strict):
    mean: NumOrVector
    var: NumOrVector


class Signal(_Strict):
    """Exactly one of the four forms (checked with the meaning, in :mod:`cpsdesign.plantfile.read`)."""

    constant: NumOrVector | None = None
    ramp: Ramp | None = None
    sinusoid: Sinusoid | None = None
    gaussian: Gaussian | None = None


class FaultInput(_Strict):
    """Where the fault enters: a column of the plant's ``E_f, F_f``, a sensor, an actuator, or given."""

    plant: Index | None = None
    sensor: Index | None = None
    actuator: Index | None = None
    E_f: Matrix | None = None
    F_f: Matrix | None = None


class FaultSpec(_Strict):
    input: FaultInput | None = None
    signal: Signal | None = None
    start: Annotated[Num, Field(ge=0)] | None = None
    end: Num | None = None


class AttackSpec(_Strict):
    channel: Literal["a_uMC", "a_ryu"]
    signal: Signal
    start: Annotated[Num, Field(ge=0)]
    end: Num


class Interval(_Strict):
    start: Annotated[Num, Field(ge=0)]
    end: Num


class Reconfiguration(_Strict):
    mode: str | None = None
    start: Annotated[Num, Field(ge=0)] | None = None
    end: Num | None = None
    at_detection: bool = False


class FaultSuite(_Strict):
    fault: FaultSpec | None = None
    detection: Interval | None = None
    reconfiguration: Reconfiguration | None = None
    duration: Annotated[Num, Field(gt=0)] | None = None


class AttackSuite(_Strict):
    attacks: Annotated[list[AttackSpec], Field(min_length=1)] | None = None
    reconfiguration: Reconfiguration | None = None
    duration: Annotated[Num, Field(gt=0)] | None = None


class Pattern(_Strict):
    # Not 'on'/'off': YAML 1.1 reads those keys as booleans.
    start: Annotated[Num, Field(ge=0)]
    end: Num
    on_duration: Annotated[Num, Field(gt=0)]
    off_duration: Annotated[Num, Field(gt=0)]


class SwitchSuite(_Strict):
    attacks: Annotated[list[AttackSpec], Field(min_length=1)] | None = None
    pattern: Pattern | None = None


class TraditionalSuite(_Strict):
    reconfiguration: Reconfiguration | None = None


class KalmanDesignSpec(_Strict):
    """The attacker's Kalman design of ``eq-sa-de1`` (``scenarios.stealthy.multiplicative.kalman``)."""

    U: Matrix | None = None
    W_Pi: Matrix | None = None


class MultiplicativeSpec(_Strict):
    start: Annotated[Num, Field(ge=0)]
    end: Num
    Pi: Matrix | None = None
    kalman: KalmanDesignSpec | None = None


class AdditiveStealthySpec(_Strict):
    a_uMC: Signal
    start: Annotated[Num, Field(ge=0)]
    end: Num


class StealthySuite(_Strict):
    eavesdrop: Interval | None = None
    multiplicative: MultiplicativeSpec | None = None
    additive: AdditiveStealthySpec | None = None
    duration: Annotated[Num, Field(gt=0)] | None = None


class ScenariosSection(_Strict):
    """What ``verify`` simulates; every part optional (missing parts are derived from the design)."""

    runs: Annotated[int, Strict(), Field(ge=1, le=limits.MAX_RUNS)] | None = None
    reference: NumOrVector | None = None
    detection_probability: Annotated[Num, Field(gt=0, lt=1)] = 0.5
    fault: FaultSuite | None = None
    attack: AttackSuite | None = None
    switch: SwitchSuite | None = None
    traditional: TraditionalSuite | None = None
    stealthy: StealthySuite | None = None


class OutputName(_Strict):
    name: Annotated[str, Strict(), Field(min_length=1)]
    unit: str = ""


class ReportSection(_Strict):
    paper_comparison: bool = False
    outputs: list[OutputName] | None = None


class PlantDocument(_Strict):
    """The whole plant YAML document."""

    name: Annotated[str, Strict(), StringConstraints(pattern=PLANT_NAME)]
    plant: AnyPlantSection
    design: DesignSection
    scenarios: ScenariosSection | None = None
    report: ReportSection | None = None


# ---------------------------------------------------------------------------------------
# pydantic errors -> Problems with YAML paths


def yaml_path(loc: tuple[Any, ...]) -> str:
    """Spell a location tuple as a YAML path: ``design.modes.nominal.Q_r2.diag[1].den``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


_UNION_FIELDS = ("Q_r1", "Q_r2", "Q_uMC", "Psi", "state_feedback", "plant", "F", "L")


def _clean_loc(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    """Drop the tags pydantic inserts after a tagged-union field (``Q_r2.diag.diag[1]`` -> ``Q_r2.diag[1]``)."""
    cleaned: list[Any] = []
    for i, part in enumerate(loc):
        is_tag = part in _LTI_TAGS + PLANT_TAGS + ("lqr", "kalman", "synthesize_word") or str(part).startswith("function-")
        if i > 0 and loc[i - 1] in _UNION_FIELDS and is_tag:
            continue
        if i > 1 and loc[i - 2:i] == ("moving_target", "modes") and part in MODES_TAGS:
            continue
        if str(part).startswith("function-") or part == "[key]":  # "[key]": the key itself is invalid
            continue
        cleaned.append(part)
    return tuple(cleaned)


def _describe(value: Any) -> str:
    if isinstance(value, dict):
        keys = ", ".join(map(str, value)) or "no keys"
        return f"a mapping with keys {keys}"
    if isinstance(value, list):
        return f"a list of {len(value)} items"
    if isinstance(value, bool):
        return f"the boolean {value}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if value is None:
        return "nothing (null)"
    return repr(value)


def _unwrap(t: Any) -> Any:
    while get_origin(t) is Annotated:
        t = get_args(t)[0]
    return t


def _step(t: Any, part: Any) -> Any:
    """The annotation reached from annotation ``t`` by one element of a raw pydantic location."""
    t = _unwrap(t)
    if get_origin(t) in (Union, types.UnionType):
        for arg in get_args(t):
            if any(isinstance(m, Tag) and m.tag == part for m in getattr(arg, "__metadata__", ())):
                return arg  # the tag element names the alternative, it consumes no key
        options = [a for a in get_args(t) if a is not type(None)]
        return _step(options[0], part) if len(options) == 1 else None
    if isinstance(t, type) and issubclass(t, BaseModel):
        field = t.model_fields.get(part)
        return None if field is None else field.annotation
    if get_origin(t) is dict:
        return get_args(t)[1]
    if get_origin(t) is list:
        return get_args(t)[0]
    return None


def _allowed_keys(raw_loc: tuple[Any, ...]) -> list[str] | None:
    """Keys allowed in the mapping that holds the last element of ``raw_loc``."""
    t: Any = PlantDocument
    for part in raw_loc[:-1]:
        t = _step(t, part)
        if t is None:
            return None
    t = _unwrap(t)
    if get_origin(t) in (Union, types.UnionType):
        options = [a for a in get_args(t) if a is not type(None)]
        t = _unwrap(options[0]) if len(options) == 1 else None
    if isinstance(t, type) and issubclass(t, BaseModel):
        return list(t.model_fields)
    return None


def problems_from_validation(exc: ValidationError, root: type[BaseModel] | None = None) -> list[Problem]:
    """Translate a pydantic ``ValidationError`` into :class:`Problem` records, one per error."""
    problems: list[Problem] = []
    for err in exc.errors(include_url=False):
        loc = _clean_loc(tuple(err["loc"]))
        kind = err["type"]
        value = err.get("input")
        ctx = err.get("ctx") or {}
        if kind == "extra_forbidden":
            parent, key = loc[:-1], loc[-1]
            allowed = _allowed_keys(tuple(err["loc"])) if root is PlantDocument else None
            expected = "only the keys " + ", ".join(allowed) if allowed else "only known keys"
            problems.append(Problem(yaml_path(parent), expected, f"unknown key '{key}'"))
            continue
        if kind == "missing":
            parent, key = loc[:-1], loc[-1]
            problems.append(Problem(yaml_path(parent), f"key '{key}'", "it is missing"))
            continue
        path = yaml_path(loc)
        if kind in ("lti_form", "lti_or_synth_form", "feedback_form", "observer_form", "kappa_or_list"):
            expected = {
                "lti_form": "exactly one of {gain: ...}, {ss: {A, B, C, D}}, {diag: [{num, den}, ...]}",
                "lti_or_synth_form": "exactly one of {gain: ...}, {ss: {A, B, C, D}}, "
                "{diag: [{num, den}, ...]}, or 'synthesize'",
                "feedback_form": "exactly one of {gain: <n_u x n_x>} or {lqr: {Q, R}}",
                "observer_form": "exactly one of {gain: <n_x x n_y>} or {kalman: {process_scale, measurement_scale}}",
                "kappa_or_list": "a number of modes kappa or a list of {F, L} mode specs",
            }[kind]
            problems.append(Problem(path, expected, _describe(value)))
        elif kind in ("float_type", "float_parsing", "int_type", "int_parsing"):
            what = "an integer" if kind.startswith("int") else "a number"
            problems.append(Problem(path, what, _describe(value)))
        elif kind == "finite_number":
            problems.append(Problem(path, "a finite number", _describe(value)))
        elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
            op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<",
                  "less_than_equal": "<="}[kind]
            bound = next(iter(ctx.values())) if ctx else "?"
            bound = f"{bound:g}" if isinstance(bound, float) else bound
            problems.append(Problem(path, f"a value {op} {bound}", _describe(value)))
        elif kind == "too_long" or (kind == "too_short" and ctx.get("min_length", 1) != 1):
            n = ctx.get("min_length") if kind == "too_short" else ctx.get("max_length")
            expected = f"{'at least' if kind == 'too_short' else 'at most'} {n} items"
            problems.append(Problem(path, expected, _describe(value)))
        elif kind in ("list_type", "too_short"):
            min_len = ctx.get("min_length")
            expected = "a non-empty list" if min_len else "a list"
            problems.append(Problem(path, expected, _describe(value)))
        elif kind in ("model_type", "model_attributes_type", "dict_type"):
            problems.append(Problem(path, "a mapping", _describe(value)))
        elif kind in ("string_type", "string_too_short"):
            problems.append(Problem(path, "a non-empty string", _describe(value)))
        elif kind == "string_pattern_mismatch":
            expected = {MODE_NAME: "a mode name (a letter or '_', then at most 63 letters, digits, '_' or '-')",
                        PLANT_NAME: "a name of 1 to 200 printable characters"}.get(str(ctx.get("pattern")), "a name")
            problems.append(Problem(path, expected, _describe(value)))
        elif kind == "literal_error":
            problems.append(Problem(path, f"one of {ctx.get('expected')}", _describe(value)))
        else:
            problems.append(Problem(path, err["msg"], _describe(value)))
    return problems


def validate_document(data: Any) -> PlantDocument:
    """Validate a parsed YAML document against the schema.

    Raises
    ------
    InputError
        With one :class:`Problem` per structural error.
    """
    if not isinstance(data, dict):
        raise InputError([Problem("", "a mapping with keys name, plant, design", _describe(data))])
    try:
        return PlantDocument.model_validate(data)
    except ValidationError as exc:
        raise InputError(problems_from_validation(exc, PlantDocument)) from None
