"""The ``scenarios:`` and ``report:`` sections of a plant file, validated into frozen records.

The ``scenarios`` section says what ``verify`` simulates: the reference, a fault (where it
enters, its signal and interval), the attacks (``a_uMC``, ``a_ryu``), periodic on/off
attacks, the comparison with the traditional configuration and the stealthy attacks, and the
reconfiguration (mode and interval) of the fault-tolerant and resilient modes. Every part is
optional; what is missing is derived from the design when ``verify`` runs
(:mod:`cpsdesign.verification.montecarlo.defaults`). Times are seconds on the plant's sample grid
(``t_k = k dt``; an interval ``[start, end)`` covers ``start <= t_k < end``); angular
frequencies of sinusoids are in rad/sample, as in ``eq-attack1`` (``sin(0.2 pi k)``).

A signal is exactly one of::

    {constant: c}                                     c
    {ramp: {slope: s, offset: c}}                     c + s (t - start)      [per second]
    {sinusoid: {amplitude: a, omega: w, phase: p, offset: c}}   c + a sin(w k + p)
    {gaussian: {mean: m, var: v}}                     N(m, v) independently per sample

with scalars broadcast to the channel and vectors of the channel's dimension.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..lti.systems import Array
from ..lti.tolerances import ORTHOGONALITY_ATOL
from . import limits, schema

__all__ = [
    "AttackSuiteSpec", "FaultInputSpec", "FaultSuiteSpec", "Injection", "KalmanSpec",
    "Reconfiguration", "ReportSpec", "SIGNAL_FORMS", "SUITE_NAMES", "ScenarioSpec", "SignalSpec", "StealthySuiteSpec",
    "SwitchSuiteSpec", "constant_signal", "parse_report", "parse_scenarios",
]

SIGNAL_FORMS = ("constant", "ramp", "sinusoid", "gaussian")
SUITE_NAMES = ("fault", "attack", "switch", "traditional", "stealthy")


@dataclass(frozen=True, eq=False)
class SignalSpec:
    """A deterministic or random signal on one channel (module docstring).

    Attributes
    ----------
    form : {"constant", "ramp", "sinusoid", "gaussian"}
    offset, slope, amplitude, mean, var : (dim,) arrays
        The parameters of the form (zeros where the form has none; ``mean`` of a Gaussian is
        its ``offset``).
    omega, phase : float
        Of a sinusoid (rad/sample, rad).
    """

    form: str
    offset: Array
    slope: Array
    amplitude: Array
    var: Array
    omega: float = 0.0
    phase: float = 0.0

    @property
    def dim(self) -> int:
        return self.offset.size

    @property
    def random(self) -> bool:
        return bool(np.any(self.var > 0))

    def mean(self, k: ArrayLike, k0: int, dt: float) -> Array:
        """The deterministic part at samples ``k`` (an interval starting at sample ``k0``), ``(len(k), dim)``."""
        k = np.asarray(k, dtype=float)
        out = np.broadcast_to(self.offset, (k.size, self.dim)).copy()
        if self.form == "ramp":
            out += (k[:, None] - k0) * dt * self.slope
        elif self.form == "sinusoid":
            out += np.sin(self.omega * k + self.phase)[:, None] * self.amplitude
        return out

    def scaled(self, factor: float) -> "SignalSpec":
        """The signal times ``factor`` (variance times ``factor**2``)."""
        return SignalSpec(self.form, self.offset * factor, self.slope * factor, self.amplitude * factor,
                          self.var * factor ** 2, self.omega, self.phase)


def constant_signal(value) -> SignalSpec:
    """``{constant: value}``."""
    v = np.atleast_1d(np.asarray(value, dtype=float))
    z = np.zeros_like(v)
    return SignalSpec("constant", v, z, z, z)


@dataclass(frozen=True, eq=False)
class FaultInputSpec:
    """The fault's distribution matrices (``eq2-b``): ``E_f`` (``n_x x n_f``), ``F_f`` (``n_y x n_f``)."""

    E_f: Array
    F_f: Array
    label: str


@dataclass(frozen=True, eq=False)
class Injection:
    """A fault or an attack: ``signal`` on ``channel`` (``"f"``, ``"a_uMC"``, ``"a_ryu"``) over ``[start, end)``."""

    channel: str
    signal: SignalSpec
    start: float
    end: float


@dataclass(frozen=True)
class Reconfiguration:
    """Mode ``mode`` active over ``[start, end)`` (``end = inf``: to the end of the run).

    With ``at_detection`` the switch comes one sample after the suite's detector first alarms at
    or after ``start`` (the fault detector for the fault suite, the attack detector for the
    attack suite).
    """

    mode: str | None
    start: float | None
    end: float | None
    at_detection: bool = False


@dataclass(frozen=True, eq=False)
class FaultSuiteSpec:
    input: FaultInputSpec | None
    fault: Injection | None
    detection: tuple[float, float] | None
    reconfiguration: Reconfiguration | None
    duration: float | None


@dataclass(frozen=True, eq=False)
class AttackSuiteSpec:
    attacks: tuple[Injection, ...] | None
    reconfiguration: Reconfiguration | None
    duration: float | None


@dataclass(frozen=True, eq=False)
class SwitchSuiteSpec:
    attacks: tuple[Injection, ...] | None
    pattern: tuple[float, float, float, float] | None  # start, end, on, off


@dataclass(frozen=True, eq=False)
class KalmanSpec:
    """The attacker's Kalman design of ``eq-sa-de1`` (:class:`cpsdesign.simulation.attacks.KalmanStealthyAttack`).

    Attributes
    ----------
    U : (n_y, n_y) array or None
        Orthogonal factor of ``Xi`` (``None``: the default ``-I``).
    W_Pi : (n_y, n_y) array or None
        Process-noise covariance of the attacker's model (``None``: the paper's recursion, none).
    """

    U: Array | None
    W_Pi: Array | None


@dataclass(frozen=True, eq=False)
class StealthySuiteSpec:
    eavesdrop: tuple[float, float] | None
    multiplicative: tuple[float, float] | None
    Pi: Array | None
    additive: Injection | None
    duration: float | None
    kalman: KalmanSpec | None = None


@dataclass(frozen=True, eq=False)
class ScenarioSpec:
    """The validated ``scenarios`` section (``None`` parts are derived from the design)."""

    runs: int | None = None
    reference: Array | None = None
    detection_probability: float = 0.5
    fault: FaultSuiteSpec | None = None
    attack: AttackSuiteSpec | None = None
    switch: SwitchSuiteSpec | None = None
    traditional: Reconfiguration | None = None
    stealthy: StealthySuiteSpec | None = None
    given: frozenset[str] = frozenset()


@dataclass(frozen=True)
class ReportSpec:
    """The ``report`` section: the paper-comparison table and the outputs' names and units."""

    paper_comparison: bool = False
    outputs: tuple[tuple[str, str], ...] | None = None


# ---------------------------------------------------------------------------------------
# validation


@dataclass
class _Dims:
    n_x: int
    n_u: int
    n_y: int
    B: Array
    D: Array
    E_f: Array
    F_f: Array
    modes: tuple[str, ...]
    channel: dict[str, int] = field(default_factory=dict)


def _vector(c, path: str, value, dim: int) -> Array | None:
    v = np.atleast_1d(np.asarray(value, dtype=float))
    if v.size == 1:
        return np.full(dim, float(v[0]))
    if v.size != dim:
        c.add(path, f"a number or a list of {dim} numbers (the channel's dimension)", f"a list of {v.size}")
        return None
    return v


def _signal(c, path: str, s: schema.Signal, dim: int) -> SignalSpec | None:
    forms = [f for f in SIGNAL_FORMS if getattr(s, f) is not None]
    if len(forms) != 1:
        c.add(path, "exactly one of " + ", ".join(SIGNAL_FORMS), "forms " + (", ".join(forms) or "none"))
        return None
    form = forms[0]
    z = np.zeros(dim)
    if form == "constant":
        v = _vector(c, f"{path}.constant", s.constant, dim)
        return None if v is None else SignalSpec(form, v, z, z, z)
    if form == "ramp" and s.ramp is not None:
        slope, off = _vector(c, f"{path}.ramp.slope", s.ramp.slope, dim), _vector(c, f"{path}.ramp.offset", s.ramp.offset, dim)
        return None if slope is None or off is None else SignalSpec(form, off, slope, z, z)
    if form == "sinusoid" and s.sinusoid is not None:
        q = s.sinusoid
        amp, off = _vector(c, f"{path}.sinusoid.amplitude", q.amplitude, dim), _vector(c, f"{path}.sinusoid.offset", q.offset, dim)
        return None if amp is None or off is None else SignalSpec(form, off, z, amp, z, float(q.omega), float(q.phase))
    g = s.gaussian
    assert g is not None  # the one form left
    mean, var = _vector(c, f"{path}.gaussian.mean", g.mean, dim), _vector(c, f"{path}.gaussian.var", g.var, dim)
    if var is not None and np.any(var < 0):
        c.add(f"{path}.gaussian.var", "nonnegative variances", f"{var.min():g}")
        return None
    return None if mean is None or var is None else SignalSpec(form, mean, z, z, var)


def _interval(c, path: str, start: float | None, end: float | None) -> bool:
    if start is not None and end is not None and not end > start:
        c.add(f"{path}.end", f"a time after start = {start:g}", f"{end:g}")
        return False
    return True


def _mode(c, path: str, name: str | None, dims: _Dims) -> None:
    if name is not None and name not in dims.modes:
        c.add(path, "a mode of design.modes (" + ", ".join(dims.modes) + ")", repr(name))


def _fault_input(c, path: str, spec: schema.FaultInput | None, dims: _Dims) -> FaultInputSpec | None:
    if spec is None:
        return None
    given = [k for k in ("plant", "sensor", "actuator") if getattr(spec, k) is not None]
    explicit = spec.E_f is not None or spec.F_f is not None
    if len(given) + explicit != 1:
        c.add(path, "exactly one of plant, sensor, actuator, or E_f/F_f",
              "keys " + (", ".join(given + (["E_f/F_f"] if explicit else [])) or "none"))
        return None
    if given == ["plant"] and spec.plant is not None:
        j = spec.plant
        if j >= dims.E_f.shape[1]:
            c.add(f"{path}.plant", f"a fault column index < {dims.E_f.shape[1]} (columns of plant.faults)", str(j))
            return None
        return FaultInputSpec(dims.E_f[:, [j]], dims.F_f[:, [j]], f"plant fault input {j}")
    if given == ["sensor"] and spec.sensor is not None:
        i = spec.sensor
        if i >= dims.n_y:
            c.add(f"{path}.sensor", f"an output index < {dims.n_y}", str(i))
            return None
        F_s = np.zeros((dims.n_y, 1))
        F_s[i, 0] = 1.0
        return FaultInputSpec(np.zeros((dims.n_x, 1)), F_s, f"sensor {i} (bias on y[{i}])")
    if given == ["actuator"] and spec.actuator is not None:
        j = spec.actuator
        if j >= dims.n_u:
            c.add(f"{path}.actuator", f"an input index < {dims.n_u}", str(j))
            return None
        return FaultInputSpec(dims.B[:, [j]], dims.D[:, [j]], f"actuator {j} (bias on u[{j}])")
    E_f = c.matrix(f"{path}.E_f", spec.E_f, (dims.n_x, None), ("rows of plant.A", "")) if spec.E_f is not None else None
    F_f = c.matrix(f"{path}.F_f", spec.F_f, (dims.n_y, None), ("rows of plant.C", "")) if spec.F_f is not None else None
    n_f = E_f.shape[1] if E_f is not None else F_f.shape[1] if F_f is not None else 0
    E_f = np.zeros((dims.n_x, n_f)) if E_f is None else E_f
    F_f = np.zeros((dims.n_y, n_f)) if F_f is None else F_f
    if E_f.shape[1] != F_f.shape[1]:
        c.add(f"{path}.F_f", f"{E_f.shape[1]} columns (columns of E_f)", f"{F_f.shape[1]} columns")
        return None
    return FaultInputSpec(E_f, F_f, "given E_f, F_f")


def _attacks(c, path: str, items, dims: _Dims) -> tuple[Injection, ...] | None:
    if items is None:
        return None
    out = []
    for i, a in enumerate(items):
        p = f"{path}[{i}]"
        sig = _signal(c, f"{p}.signal", a.signal, dims.channel[a.channel])
        if _interval(c, p, a.start, a.end) and sig is not None:
            out.append(Injection(a.channel, sig, float(a.start), float(a.end)))
    return tuple(out)


def _reconfiguration(c, path: str, r: schema.Reconfiguration | None, dims: _Dims) -> Reconfiguration | None:
    if r is None:
        return None
    _mode(c, f"{path}.mode", r.mode, dims)
    _interval(c, path, r.start, r.end)
    return Reconfiguration(r.mode, r.start, r.end, bool(r.at_detection))


def _fault_suite(c, s: schema.FaultSuite, dims: _Dims) -> FaultSuiteSpec:
    base = "scenarios.fault"
    inp = _fault_input(c, f"{base}.fault.input", s.fault.input if s.fault else None, dims)
    fault = None
    if s.fault is not None and s.fault.signal is not None:
        n_f = inp.E_f.shape[1] if inp is not None else max(dims.E_f.shape[1], 1)
        sig = _signal(c, f"{base}.fault.signal", s.fault.signal, n_f)
        start = s.fault.start
        if sig is not None and start is not None and _interval(c, f"{base}.fault", start, s.fault.end):
            fault = Injection("f", sig, float(start), float(np.inf if s.fault.end is None else s.fault.end))
        elif sig is not None and start is None:
            c.add(f"{base}.fault", "key 'start' with the signal", "it is missing")
    detection = None
    if s.detection is not None and _interval(c, f"{base}.detection", s.detection.start, s.detection.end):
        detection = (float(s.detection.start), float(s.detection.end))
    return FaultSuiteSpec(inp, fault, detection, _reconfiguration(c, f"{base}.reconfiguration", s.reconfiguration, dims),
                          s.duration)


def _stealthy_suite(c, s: schema.StealthySuite, dims: _Dims) -> StealthySuiteSpec:
    base = "scenarios.stealthy"
    eav = mult = None
    if s.eavesdrop is not None and _interval(c, f"{base}.eavesdrop", s.eavesdrop.start, s.eavesdrop.end):
        eav = (float(s.eavesdrop.start), float(s.eavesdrop.end))
    Pi = kalman = None
    if s.multiplicative is not None:
        m = s.multiplicative
        if _interval(c, f"{base}.multiplicative", m.start, m.end):
            mult = (float(m.start), float(m.end))
        if m.Pi is not None and m.kalman is not None:
            c.add(f"{base}.multiplicative", "at most one of Pi (a static attack) and kalman (the attacker's "
                  "Kalman design, eq-sa-de1)", "both")
        elif m.Pi is not None:
            Pi = c.matrix(f"{base}.multiplicative.Pi", m.Pi, (dims.n_y, dims.n_y), ("n_y", "n_y"))
        elif m.kalman is not None:
            kalman = _kalman(c, f"{base}.multiplicative.kalman", m.kalman, dims.n_y)
    add = None
    if s.additive is not None:
        a = s.additive
        sig = _signal(c, f"{base}.additive.a_uMC", a.a_uMC, dims.n_u)
        if sig is not None and _interval(c, f"{base}.additive", a.start, a.end):
            add = Injection("a_uMC", sig, float(a.start), float(a.end))
    return StealthySuiteSpec(eav, mult, Pi, add, s.duration, kalman)


def _kalman(c, path: str, k: schema.KalmanDesignSpec, n_y: int) -> KalmanSpec | None:
    """``U`` orthogonal, ``W_Pi`` symmetric PSD, both ``n_y x n_y`` (the fitted model has ``C_Pi = I``)."""
    before = len(c.problems)
    U = c.matrix(f"{path}.U", k.U, (n_y, n_y), ("n_y", "n_y")) if k.U is not None else None
    if U is not None and np.abs(U @ U.T - np.eye(n_y)).max() > ORTHOGONALITY_ATOL:
        c.add(f"{path}.U", f"an orthogonal matrix (|U U^T - I| <= {ORTHOGONALITY_ATOL:g})",
              f"max |U U^T - I| = {np.abs(U @ U.T - np.eye(n_y)).max():.3g}")
    dim = "n_y (the attacker's model A_Pi = Sigma_1 Sigma_0^-1 is n_y x n_y)"
    W = c.matrix(f"{path}.W_Pi", k.W_Pi, (n_y, n_y), (dim, dim)) if k.W_Pi is not None else None
    c.covariance(f"{path}.W_Pi", W, definite=False)
    return KalmanSpec(U, W) if len(c.problems) == before else None


#: The keys of the ``scenarios`` section that hold a time (seconds).
TIME_KEYS = frozenset({"start", "end", "duration", "on_duration", "off_duration"})


def _check_times(c, value: Any, path: str, limit: float) -> None:
    """Every time under ``value`` at most ``limit`` seconds (:data:`cpsdesign.plantfile.limits.MAX_SCENARIO_SAMPLES`
    samples), so that no suite asks for a simulation that does not end."""
    if isinstance(value, dict):
        for key, v in value.items():
            where = f"{path}.{key}"
            if key in TIME_KEYS and isinstance(v, (int, float)) and v > limit:
                c.add(where, f"a time of at most {limit:g} s ({limits.MAX_SCENARIO_SAMPLES} samples of dt)",
                      f"{v:g}")
            else:
                _check_times(c, v, where, limit)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_times(c, v, f"{path}[{i}]", limit)


def parse_scenarios(c, section: schema.ScenariosSection | None, *, n_x: int, n_u: int, n_y: int,
                    B: Array, D: Array, E_f: Array, F_f: Array, modes: tuple[str, ...],
                    dt: float) -> ScenarioSpec:
    """Validate the ``scenarios`` section against the plant's dimensions, modes and sample time.

    ``c`` collects problems (``c.add(path, expected, found)``, ``c.matrix(...)``, as
    :mod:`cpsdesign.plantfile.read` does); a part with a problem is left out of the result.
    """
    if section is None:
        return ScenarioSpec()
    _check_times(c, section.model_dump(exclude_none=True), "scenarios", limits.MAX_SCENARIO_SAMPLES * dt)
    dims = _Dims(n_x, n_u, n_y, B, D, E_f, F_f, modes, {"a_uMC": n_u, "a_ryu": n_y})
    reference = None
    if section.reference is not None:
        reference = _vector(c, "scenarios.reference", section.reference, n_y)
    given = frozenset(k for k in SUITE_NAMES if getattr(section, k) is not None)
    fault = _fault_suite(c, section.fault, dims) if section.fault is not None else None
    attack = switch = traditional = stealthy = None
    if section.attack is not None:
        a = section.attack
        attack = AttackSuiteSpec(_attacks(c, "scenarios.attack.attacks", a.attacks, dims),
                                 _reconfiguration(c, "scenarios.attack.reconfiguration", a.reconfiguration, dims),
                                 a.duration)
    if section.switch is not None:
        w = section.switch
        pattern = None
        if w.pattern is not None and _interval(c, "scenarios.switch.pattern", w.pattern.start, w.pattern.end):
            pattern = (float(w.pattern.start), float(w.pattern.end), float(w.pattern.on_duration),
                       float(w.pattern.off_duration))
        switch = SwitchSuiteSpec(_attacks(c, "scenarios.switch.attacks", w.attacks, dims), pattern)
    if section.traditional is not None:
        traditional = _reconfiguration(c, "scenarios.traditional.reconfiguration",
                                       section.traditional.reconfiguration, dims)
    if section.stealthy is not None:
        stealthy = _stealthy_suite(c, section.stealthy, dims)
    return ScenarioSpec(section.runs, reference, float(section.detection_probability), fault, attack,
                        switch, traditional, stealthy, given)


def parse_report(section: schema.ReportSection | None, n_y: int, c: Any) -> ReportSpec:
    """Validate the ``report`` section (``outputs`` must name every output)."""
    if section is None:
        return ReportSpec()
    outputs = None
    if section.outputs is not None:
        if len(section.outputs) != n_y:
            c.add("report.outputs", f"{n_y} entries (one per output)", f"{len(section.outputs)}")
        else:
            outputs = tuple((o.name, o.unit) for o in section.outputs)
    return ReportSpec(bool(section.paper_comparison), outputs)
