"""The five scenario suites of a design, fully specified: the plant file's ``scenarios`` section completed by defaults derived from the design.

:func:`resolve` returns a :class:`Cases`. What the plant file gives is kept; everything else is
derived from the design so that every plant gets every suite (the stealthy suite's dedicated
detectors need ``design.stealthy``):

* **Times** come from the loops' settling: ``burn_in`` is the number of samples after which every
  mode of the closed loop and of every filter has decayed by :data:`SETTLE_DECAY` (the
  simulation starts from zero states, so the residuals are stationary only after it). A
  detection window holds :data:`DETECTION_SAMPLES` samples; a deviation is measured over
  :data:`MEASUREMENT_SAMPLES` samples once the switched loop has settled.
* **Magnitudes** are sized so that, in steady state, the detector sees a per-sample detection
  probability of ``scenarios.detection_probability`` (default 0.5): a constant fault (attack)
  with steady-state residual signature ``s`` gives ``J ~ chi2(k, ||s||^2)``, so the magnitude
  solves ``Pr(chi2(k, lambda) > J_th) = p`` for the noncentrality ``lambda`` (``eq15-55a``,
  Algorithm 1; the signature is the DC gain of ``Sigma_ry^{-1/2} M_hat G_f`` for a fault and of
  ``R (Q_r2, I)`` for ``(a_uMC, a_ryu)``, Theorem ``th4a``).
* **Faults** enter through the plant's first fault column, or, without one, the first sensor
  whose constant bias is detectable at steady state.
* **Attacks** are constant biases on every channel of ``a_uMC`` and ``a_ryu``, each carrying
  half the noncentrality.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.optimize as so
import scipy.stats as st

from ...errors import SimulationError
from ...lti.systems import freqresp, spectral_radius, ss_data
from ...plantfile.scenarios import FaultInputSpec, Injection, KalmanSpec, Reconfiguration, ScenarioSpec, constant_signal
from ...synthesis.pipeline import Design

#: Decay of every transient before a statistic or a deviation is measured.
SETTLE_DECAY = 1e-6
#: Samples of a default detection window and of a default deviation measurement.
DETECTION_SAMPLES = 200
MEASUREMENT_SAMPLES = 200
#: Decay of a switching transient that a default measurement window allows for (the deviation
#: claims compare to 1e-4 relative after a switch between modes whose responses may differ by
#: orders of magnitude).
SWITCH_DECAY = 1e-12
#: Fewest burn-in samples, whatever the spectral radii.
MIN_BURN_IN = 50
#: Default Monte Carlo runs per arm.
DEFAULT_RUNS = 100
#: Periodic attacks of the switch suite: cycles of on/off.
SWITCH_CYCLES = 3


@dataclass(frozen=True, eq=False)
class FaultCase:
    """Suite ``fault``: detection of a fault and fault-tolerant control."""

    input: FaultInputSpec
    fault: Injection
    detection: tuple[float, float]
    reconfiguration: Reconfiguration | None
    duration: float
    derived: str = ""


@dataclass(frozen=True, eq=False)
class AttackCase:
    """Suite ``attack``: detection of attacks and resilient control."""

    attacks: tuple[Injection, ...]
    detection: tuple[float, float]
    reconfiguration: Reconfiguration | None
    duration: float
    derived: str = ""


@dataclass(frozen=True, eq=False)
class SwitchCase:
    """Suite ``switch``: periodic attacks switched on and off (``start, end, on, off`` in s)."""

    attacks: tuple[Injection, ...]
    pattern: tuple[float, float, float, float]
    duration: float
    derived: str = ""


@dataclass(frozen=True, eq=False)
class TraditionalCase:
    """Suite ``traditional``: the attack suite's attacks on both configurations (``a_ryu`` sent to ``a_y``)."""

    attacks: tuple[Injection, ...]
    detection: tuple[float, float]
    reconfiguration: tuple[float, float] | None
    duration: float
    derived: str = ""


@dataclass(frozen=True, eq=False)
class StealthyCase:
    """Suite ``stealthy``: eavesdropping, ``Pi_a`` over ``multiplicative``, the additive stealthy attack.

    The multiplicative attack is the static ``Pi`` (``eq-sa-de``), or, with ``kalman`` set (``Pi`` is then
    ``None``), each run's attacker's Kalman design of ``eq-sa-de1`` from its own eavesdropped data (``kalman.U``
    resolved, default ``-I``).
    """

    eavesdrop: tuple[float, float]
    multiplicative: tuple[float, float]
    Pi: np.ndarray | None
    additive: Injection
    duration: float
    derived: str = ""
    kalman: KalmanSpec | None = None


@dataclass(frozen=True, eq=False)
class Cases:
    """Everything the scenario suites of one design simulate.

    Attributes
    ----------
    runs : int
        Monte Carlo runs per arm.
    reference : (n_y,) array
        Target ``v_bar`` (``v = T v_bar``).
    nominal, reconfigured : str, str or None
        The mode active by default and the fault-tolerant / resilient mode.
    burn_in : int
        Samples before any statistic (module docstring).
    fault, attack, switch, traditional : the suites' cases
    stealthy : StealthyCase
        Run against the regular detector in every design, and against the dedicated detectors
        where the design has them (``design.stealthy``).
    given : frozenset of str
        The suites the plant file specified (the others are derived).
    """

    runs: int
    reference: np.ndarray
    nominal: str
    reconfigured: str | None
    burn_in: int
    fault: FaultCase
    attack: AttackCase
    switch: SwitchCase
    traditional: TraditionalCase
    stealthy: StealthyCase
    given: frozenset


def settle_samples(radius: float, decay: float = SETTLE_DECAY) -> int:
    """Samples after which a mode of modulus ``radius`` has decayed by ``decay``."""
    if radius <= 0.0:
        return 1
    if radius >= 1.0:
        raise SimulationError(f"a mode of modulus {radius:.6g} does not decay (the design is unstable)")
    return max(1, int(math.ceil(math.log(decay) / math.log(radius))))


def loop_radius(d: Design, modes=None) -> float:
    """Largest spectral radius of the plant side, the modes' filters, loops and detectors."""
    p = d.plant
    radii = [spectral_radius(p.A + p.B @ d.F), spectral_radius(p.A - d.kalman.L @ p.C)]
    for name in (d.modes if modes is None else modes):
        m = d.modes[name]
        systems = [m.Q_r1, m.Q_r2, m.Q_uMC, m.attack.post_filter, m.objective_theta_a]
        if m.stealthy_additive is not None:
            systems.append(m.stealthy_additive.post_filter)
        radii += [spectral_radius(ss_data(s)[0]) for s in systems if s is not None]
    return max(radii)


def noncentrality(threshold: float, dof: int, probability: float) -> float:
    """``lambda`` with ``Pr(chi2(dof, lambda) > threshold) = probability`` (0 if the central tail already exceeds it)."""
    if st.chi2.sf(threshold, dof) >= probability:
        return 0.0
    hi = 1.0
    while st.ncx2.sf(threshold, dof, hi) < probability:
        hi *= 2.0
    return float(so.brentq(lambda lam: st.ncx2.sf(threshold, dof, lam) - probability, 0.0, hi, xtol=1e-12))


def _dc(sys) -> np.ndarray:
    return np.real(freqresp(sys, np.array([1.0]))[0])


def _fault_signature(d: Design, E_f: np.ndarray, F_f: np.ndarray) -> np.ndarray:
    """Steady-state whitened ``J_rel`` signature per unit constant fault.

    The fault part of the Kalman residual is the output of the estimation error
    ``e+ = (A - L C) e + (E_f - L F_f) f``, ``r_y^f = C e + F_f f`` (``eq-observer-ka`` minus the
    plant ``eq2-b``), i.e. ``M_hat G_f f``; its DC gain, whitened by ``Sigma_ry^{-1/2}``.
    """
    p, L = d.plant, d.kalman.L
    A_L = p.A - L @ p.C
    dc = F_f + p.C @ np.linalg.solve(np.eye(p.n_x) - A_L, E_f - L @ F_f)
    return _whiten(d) @ dc


def _whiten(d: Design) -> np.ndarray:
    w, V = np.linalg.eigh(d.kalman.Sigma_ry)
    return (V / np.sqrt(w)) @ V.T


def _default_fault_input(d: Design) -> FaultInputSpec:
    p = d.plant
    if p.n_f >= 1:
        assert p.E_f is not None and p.F_f is not None  # Plant.__post_init__ fills them in
        return FaultInputSpec(p.E_f[:, [0]], p.F_f[:, [0]], "plant fault input 0")
    for i in range(p.n_y):
        F_f = np.zeros((p.n_y, 1))
        F_f[i, 0] = 1.0
        if np.linalg.norm(_fault_signature(d, np.zeros((p.n_x, 1)), F_f)) > 1e-9:
            return FaultInputSpec(np.zeros((p.n_x, 1)), F_f, f"sensor {i} (bias on y[{i}])")
    raise SimulationError("no sensor bias is detectable at steady state; give scenarios.fault.fault.input")


def _scale_to(signature: np.ndarray, lam: float) -> float:
    g = float(np.linalg.norm(signature))
    if g <= 1e-300:
        raise SimulationError("the default fault/attack is not detectable at steady state (zero DC signature)")
    return math.sqrt(lam) / g


def _attack_signatures(d: Design, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """DC gains ``R(1) Q_r2(1)`` and ``R(1)`` of a mode's attack residual (``th4a``: ``R (Q_r2 a_uMC + a_ryu)``)."""
    m = d.modes[mode]
    R = _dc(m.attack.R)
    return R @ _dc(m.Q_r2), R


def _modes(d: Design, spec: ScenarioSpec) -> tuple[str, str | None]:
    nominal = "nominal" if "nominal" in d.modes else next(iter(d.modes))
    named = [r.mode for r in (spec.fault.reconfiguration if spec.fault else None,
                              spec.attack.reconfiguration if spec.attack else None) if r is not None and r.mode]
    if named:
        if named[0] not in d.modes:
            raise SimulationError(f"the plant file's scenarios reconfigure to mode '{named[0]}', which the design "
                                  f"does not have (modes: {', '.join(d.modes)})")
        return nominal, named[0]
    if "reconfigured" in d.modes:
        return nominal, "reconfigured"
    others = [n for n in d.modes if n != nominal]
    return nominal, others[0] if others else None


@dataclass(frozen=True)
class _Clock:
    """Sample time, burn-in and the settling of the loop after a switch to the reconfigured mode."""

    dt: float
    burn_in: int
    settle: int

    def t(self, k: int) -> float:
        return round(k * self.dt, 12)


def _fault_case(d: Design, spec: ScenarioSpec, clock: _Clock, reconf: str | None, p_det: float) -> FaultCase:
    given = spec.fault
    notes = []
    inp = given.input if given is not None and given.input is not None else None
    if inp is None:
        inp = _default_fault_input(d)
        notes.append(f"input: {inp.label}")
    fault = given.fault if given is not None else None
    start = clock.t(clock.burn_in)
    if fault is None:
        sig = _fault_signature(d, inp.E_f, inp.F_f) @ np.ones(inp.E_f.shape[1])
        lam = noncentrality(d.fault_detector.threshold, d.plant.n_y, p_det)
        b = _scale_to(sig, lam)
        fault = Injection("f", constant_signal(np.full(inp.E_f.shape[1], b)), start, math.inf)
        notes.append(f"constant bias {b:.4g} (steady-state detection probability {p_det:g} of J_rel)")
    detection = given.detection if given is not None and given.detection is not None else None
    if detection is None:
        detection = (fault.start, round(fault.start + DETECTION_SAMPLES * clock.dt, 12))
        notes.append(f"detection over [{detection[0]:g}, {detection[1]:g}) s")
    r = given.reconfiguration if given is not None else None
    if reconf is not None and (r is None or r.start is None):
        r = Reconfiguration(reconf, detection[1], math.inf)
        notes.append(f"mode '{reconf}' from {detection[1]:g} s")
    elif r is not None:
        r = Reconfiguration(r.mode or reconf, r.start, math.inf if r.end is None else r.end, r.at_detection)
    duration = given.duration if given is not None and given.duration is not None else None
    if duration is None:
        t_r = r.start if r is not None else detection[1]
        # t_r is None only for a reconfiguration without start and no mode to switch to (a TypeError, kept).
        k_end = int(round(t_r / clock.dt)) + clock.settle + MEASUREMENT_SAMPLES  # type: ignore[operator]
        duration = clock.t(k_end)
    return FaultCase(inp, fault, detection, r, float(duration), "; ".join(notes))


def _attack_case(d: Design, spec: ScenarioSpec, clock: _Clock, nominal: str, reconf: str | None,
                 p_det: float) -> AttackCase:
    given = spec.attack
    notes = []
    start = clock.t(clock.burn_in)
    attacks = given.attacks if given is not None and given.attacks else None
    r = given.reconfiguration if given is not None else None
    detection_end = round(start + DETECTION_SAMPLES * clock.dt, 12)
    if attacks is not None:
        start = min(a.start for a in attacks)
        if r is not None and r.start is not None and not r.at_detection:
            detection_end = r.start
        else:
            detection_end = max(a.end for a in attacks)
    if reconf is not None and (r is None or r.start is None):
        k0 = int(round(detection_end / clock.dt))
        r = Reconfiguration(reconf, detection_end, clock.t(k0 + clock.settle + MEASUREMENT_SAMPLES))
        notes.append(f"mode '{reconf}' over [{r.start:g}, {r.end:g}) s")
    elif r is not None:
        r = Reconfiguration(r.mode or reconf, r.start, math.inf if r.end is None else r.end, r.at_detection)
    end = r.end if r is not None and r.end is not None and math.isfinite(r.end) else detection_end
    if attacks is None:
        su, sr = _attack_signatures(d, nominal)
        n_u, n_y = d.plant.n_u, d.plant.n_y
        a_u, a_r = su @ np.ones(n_u), sr @ np.ones(n_y)
        lam = noncentrality(d.modes[nominal].attack.threshold, n_y, p_det)
        cu = _scale_to(a_u, lam / 2) if np.linalg.norm(a_u) > 1e-12 * np.linalg.norm(a_r) else 0.0
        cr = _scale_to(a_r, lam / 2) if np.linalg.norm(a_r) > 1e-12 * max(float(np.linalg.norm(a_u)), 1e-300) else 0.0
        # Signatures pointing against each other would cancel (a_ryu = -Q_r2 a_uMC is the stealthy
        # attack itself): a_ryu's sign makes the two add, so |residual| >= max of the two parts.
        cr = -cr if float(a_u @ a_r) < 0.0 else cr
        total = float(np.linalg.norm(cu * a_u + cr * a_r))
        if not total > 0.0:
            raise SimulationError("no constant attack is detectable at steady state (R(1) = 0); give "
                                  "scenarios.attack.attacks")
        k = math.sqrt(lam) / total
        attacks = tuple(Injection(ch, constant_signal(np.full(n, c * k)), start, end)
                        for ch, n, c in (("a_uMC", n_u, cu), ("a_ryu", n_y, cr)) if c != 0)
        notes.append("constant a_uMC = {:.4g}, a_ryu = {:.4g} on every channel (steady-state detection "
                     "probability {:g} of the '{}' attack detector)".format(cu * k, cr * k, p_det, nominal))
    duration = given.duration if given is not None and given.duration is not None else None
    duration = float(duration if duration is not None else max(a.end for a in attacks))
    return AttackCase(tuple(attacks), (start, detection_end), r, duration, "; ".join(notes))


def _switch_case(d: Design, spec: ScenarioSpec, clock: _Clock, attack: AttackCase, nominal: str) -> SwitchCase:
    given = spec.switch
    notes = []
    attacks = given.attacks if given is not None and given.attacks else attack.attacks
    pattern = given.pattern if given is not None else None
    if pattern is None:
        m = d.modes[nominal]
        w = m.switch_off.bounds.s + 1
        k_R = settle_samples(spectral_radius(ss_data(m.attack.R)[0]), 1e-3)
        on = max(DETECTION_SAMPLES // 2, w + k_R)
        off = 3 * w + k_R
        start = clock.burn_in
        pattern = (clock.t(start), clock.t(start + SWITCH_CYCLES * (on + off)), clock.t(on), clock.t(off))
        notes.append(f"{SWITCH_CYCLES} cycles of {pattern[2]:g} s on / {pattern[3]:g} s off from {pattern[0]:g} s")
    return SwitchCase(tuple(attacks), pattern, pattern[1], "; ".join(notes))


def _traditional_case(spec: ScenarioSpec, attack: AttackCase) -> TraditionalCase:
    r = spec.traditional
    if r is not None and r.start is not None:
        window = (r.start, r.end if r.end is not None else attack.duration)
    elif attack.reconfiguration is not None:
        rc = attack.reconfiguration
        assert rc.end is not None  # _attack_case resolves a missing end to inf
        # rc.start is None only for a reconfiguration without start and no mode to switch to (kept as it is).
        window = (rc.start, min(rc.end, attack.duration))  # type: ignore[assignment]
    else:
        window = None
    return TraditionalCase(attack.attacks, attack.detection, window, attack.duration,
                           "" if r is not None else "the attack suite's attacks and intervals")


def _stealthy_case(d: Design, spec: ScenarioSpec, clock: _Clock, nominal: str, p_det: float) -> StealthyCase:
    m = d.modes[nominal]
    given = spec.stealthy
    notes = []
    period = d.schedule.period
    k_p = int(math.ceil(clock.t(clock.burn_in) / period - 1e-9))
    t0 = k_p * period
    regular = d.schedule.phases[0][1]
    eav = given.eavesdrop if given is not None and given.eavesdrop is not None else (t0, t0 + regular)
    mult = given.multiplicative if given is not None and given.multiplicative is not None else (t0 + period, t0 + 2 * period)
    Pi: np.ndarray | None = given.Pi if given is not None and given.Pi is not None else -np.eye(d.plant.n_y)
    kalman = given.kalman if given is not None else None
    if kalman is not None:
        Pi, kalman = None, replace(kalman, U=-np.eye(d.plant.n_y) if kalman.U is None else kalman.U)
    add = given.additive if given is not None and given.additive is not None else None
    if add is None:
        # Sized on the r_PDD test where it exists, else as the attack suite's a_uMC (on the regular detector
        # it is invisible anyway).
        sa = m.stealthy_additive
        if sa is not None:
            sig = _dc(sa.post_filter) @ _dc(sa.pdd.Q_Psi) @ np.ones(d.plant.n_u)
            lam = noncentrality(sa.threshold, d.plant.n_y, p_det)
        else:
            sig = _attack_signatures(d, nominal)[0] @ np.ones(d.plant.n_u)
            lam = noncentrality(m.attack.threshold, d.plant.n_y, p_det)
        # Without r_PDD the size is a choice (no detector sees the attack); a unit attack where even
        # the plain a_uMC has no DC signature (Q_r2(1) ones = 0).
        c = _scale_to(sig, lam) if sa is not None or np.linalg.norm(sig) > 1e-300 else 1.0
        add = Injection("a_uMC", constant_signal(np.full(d.plant.n_u, c)), t0 + 2 * period, t0 + 3 * period)
        notes.append(f"additive stealthy a_uMC = {c:.4g} on every input (steady-state detection probability "
                     f"{p_det:g} of the {'r_PDD test' if sa is not None else 'attack detector without eq-stealthy'})")
    if given is None or given.eavesdrop is None or given.multiplicative is None:
        notes.append(f"eavesdrop [{eav[0]:g}, {eav[1]:g}) s, Pi_a over [{mult[0]:g}, {mult[1]:g}) s")
    duration = given.duration if given is not None and given.duration is not None else max(add.end, mult[1])
    return StealthyCase(eav, mult, None if Pi is None else np.asarray(Pi, float), add, float(duration),
                        "; ".join(notes), kalman)


def resolve(d: Design, spec: ScenarioSpec | None = None) -> Cases:
    """The scenario suites of ``d``: the plant file's ``scenarios`` completed by defaults (module docstring).

    Raises
    ------
    SimulationError
        If the design is unstable, or a default fault/attack would be undetectable at steady state.
    """
    spec = d.plant_file.scenarios if spec is None else spec
    nominal, reconf = _modes(d, spec)
    radius = loop_radius(d)
    burn_in = max(MIN_BURN_IN, settle_samples(radius))
    settle = settle_samples(loop_radius(d, [reconf] if reconf else [nominal]), SWITCH_DECAY)
    clock = _Clock(d.plant.dt, burn_in, settle)
    p_det = spec.detection_probability
    reference = np.zeros(d.plant.n_y) if spec.reference is None else spec.reference
    attack = _attack_case(d, spec, clock, nominal, reconf, p_det)
    return Cases(
        runs=spec.runs or DEFAULT_RUNS, reference=reference, nominal=nominal, reconfigured=reconf,
        burn_in=burn_in, fault=_fault_case(d, spec, clock, reconf, p_det), attack=attack,
        switch=_switch_case(d, spec, clock, attack, nominal), traditional=_traditional_case(spec, attack),
        stealthy=_stealthy_case(d, spec, clock, nominal, p_det), given=spec.given)


__all__ = ["AttackCase", "Cases", "FaultCase", "StealthyCase", "SwitchCase", "TraditionalCase",
           "loop_radius", "noncentrality", "resolve", "settle_samples"]
