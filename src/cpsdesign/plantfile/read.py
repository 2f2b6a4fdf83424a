"""The validated plant model: reading a plant YAML file into arrays and ``StateSpace`` objects.

:func:`load_plant` is the one entry point for input. It parses the YAML, checks its structure
(:mod:`cpsdesign.plantfile.schema`), then checks its meaning and collects *every* problem before
raising one :class:`~cpsdesign.errors.InputError`:

- matrix shapes (rectangular, and consistent with ``n_x, n_u, n_y``, naming both sides),
- covariances symmetric with ``Sigma_nu > 0`` and ``Sigma_w >= 0``,
- transfer functions proper with a non-zero leading denominator coefficient,
- every ``Q`` in ``RH_inf`` (poles strictly inside the unit circle) and of the size its place
  in the loop needs (``Q_r1: n_y x n_y``, ``Q_r2: n_y x n_u``, ``Q_uMC: n_u x n_y``),
- ``(A, C)`` detectable, ``(A, B)`` stabilizable when LQ is asked for, a given ``F`` with
  ``A + B F`` Schur,
- the limits of :mod:`cpsdesign.plantfile.limits`: dimensions, transfer-function orders, magnitudes, the
  switch-off stacking's memory, the number of modes.
"""

from __future__ import annotations

from pathlib import Path
from types import MappingProxyType

import control as ct
import numpy as np
import yaml

from ..errors import InputError, Problem
from ..lti.systems import (
    SCHUR_MARGIN, Array, block_diag, siso_tf_to_ss, spectral_radius, ss, static_gain, uncontrollable_modes,
)
from . import limits, schema, yamlio
from .continuous import ContinuousPlant, sample
from .moving_target import parse_moving_target
from .scenarios import ReportSpec, ScenarioSpec, parse_report, parse_scenarios
from .types import (  # noqa: F401 -- the records are part of this module's interface
    DesignSpec,
    ModeSpec,
    Plant,
    PlantFile,
    StealthySpec,
    SwitchOffSpec,
    Synthesize,
)

__all__ = [
    "DesignSpec", "ModeSpec", "Plant", "PlantFile", "SYMMETRY_RTOL", "StealthySpec",
    "SwitchOffSpec", "Synthesize", "load_plant", "parse_plant", "parse_plant_section", "parse_plant_text",
]

#: Relative tolerance for symmetry of covariance and weight matrices.
SYMMETRY_RTOL = 1e-9


# ---------------------------------------------------------------------------------------


class _Collector:
    """Collects problems while converting; conversions return ``None`` on failure."""

    def __init__(self) -> None:
        self.problems: list[Problem] = []

    def add(self, path: str, expected: str, found: str) -> None:
        self.problems.append(Problem(path, expected, found))

    def matrix(self, path: str, rows, shape: tuple[int | None, int | None] = (None, None),
               names: tuple[str, str] = ("", "")) -> Array | None:
        """A rectangular matrix, optionally of a required shape; ``names`` say where it comes from."""
        if rows is None:
            return None
        lengths = {len(r) for r in rows}
        if len(lengths) > 1:
            self.add(path, "rows of equal length", f"row lengths {sorted(lengths)}")
            return None
        M = np.array(rows, dtype=float).reshape(len(rows), lengths.pop() if lengths else 0)
        if M.size and np.abs(M).max() > limits.MAX_MAGNITUDE:
            i, j = np.unravel_index(np.abs(M).argmax(), M.shape)
            self.add(f"{path}[{i}][{j}]", f"a number of magnitude at most {limits.MAX_MAGNITUDE:g}",
                     f"{M[i, j]:g}")
            return None
        tiny = (M != 0) & (np.abs(M) < limits.MIN_MAGNITUDE)
        if tiny.any():
            i, j = np.argwhere(tiny)[0]
            self.add(f"{path}[{i}][{j}]", f"0 or a number of magnitude at least {limits.MIN_MAGNITUDE:g}",
                     f"{M[i, j]:g}")
            return None
        for axis, (want, name) in enumerate(zip(shape, names)):
            if want is not None and M.shape[axis] != want:
                what = "row" if axis == 0 else "column"
                self.add(path, f"{want} {what}(s) ({name})", f"{M.shape[axis]} {what}(s)")
                return None
        return M

    def covariance(self, path: str, M: Array | None, *, definite: bool) -> None:
        if M is None or M.shape[0] != M.shape[1]:
            return
        if not np.allclose(M, M.T, rtol=SYMMETRY_RTOL, atol=SYMMETRY_RTOL * max(1.0, np.abs(M).max())):
            self.add(path, "a symmetric matrix", f"max |M - M^T| = {np.abs(M - M.T).max():.3g}")
            return
        lam = np.linalg.eigvalsh(0.5 * (M + M.T))
        tol = 1e-12 * max(1.0, np.abs(lam).max())
        if definite and lam.min() <= tol:
            self.add(path, "a positive definite matrix", f"smallest eigenvalue {lam.min():.6g}")
        elif not definite and lam.min() < -tol:
            self.add(path, "a positive semidefinite matrix", f"smallest eigenvalue {lam.min():.6g}")


def _tf_coefficients(c: _Collector, path: str, num: list[float], den: list[float]) -> bool:
    """Orders and magnitudes the conversion supports: degree at most :data:`limits.MAX_TF_ORDER`,
    ``|num[k] / den[0]|``, ``|num[k] / num[0]|`` (``num`` without leading zeros) and
    ``|den[k] / den[0]|`` at most ``MAX_MAGNITUDE`` (a stable
    denominator has ``|den[k] / den[0]| <= C(n, k)``), compared without dividing (no overflow for a
    tiny ``den[0]``)."""
    order = len(den) - 1
    if order > limits.MAX_TF_ORDER:
        c.add(f"{path}.den", f"a denominator of degree at most {limits.MAX_TF_ORDER}", f"degree {order}")
        return False
    lead = abs(den[0])
    for k, a in enumerate(den[1:], start=1):
        # Beyond 1e12 (>= C(20, k)) a pole lies outside the unit circle; smaller unstable
        # denominators reach the RH_inf check with their pole modulus.
        if abs(a) > limits.MAX_MAGNITUDE * lead:
            c.add(f"{path}.den", f"coefficients with |den[k] / den[0]| <= {limits.MAX_MAGNITUDE:g} (larger ones "
                  "put a pole outside the unit circle)", f"den[{k}] = {a:g} with den[0] = {den[0]:g}")
            return False
    for k, b in enumerate(num):
        if abs(b) > limits.MAX_MAGNITUDE * lead:
            c.add(f"{path}.num", f"coefficients with |num[k] / den[0]| <= {limits.MAX_MAGNITUDE:g}",
                  f"num[{k}] = {b:g} with den[0] = {den[0]:g}")
            return False
    top = max((abs(b) for b in num), default=0.0)
    if num and abs(num[0]) * limits.MAX_MAGNITUDE < top:
        # The zeros are the roots of num: a leading coefficient this small puts one beyond 1e12
        # (at infinity in floating point), where the conversion's pole-zero cancellation overflows.
        c.add(f"{path}.num", f"a leading coefficient zero or with |num[k] / num[0]| <= {limits.MAX_MAGNITUDE:g} "
              "(a smaller one puts a zero near infinity; write 0 for a lower degree)",
              f"num[0] = {num[0]:g} with max |num[k]| = {top:g}")
        return False
    return True


def _siso(c: _Collector, path: str, num: list[float], den: list[float], dt: float) -> ct.StateSpace | None:
    if den[0] == 0:
        c.add(f"{path}.den", "a non-zero leading coefficient", f"den[0] = {den[0]}")
        return None
    num_trim = np.trim_zeros(np.asarray(num, float), "f")
    if len(num_trim) > len(den):
        c.add(path, "a proper transfer function (degree of num <= degree of den)",
              f"degree {len(num_trim) - 1} over degree {len(den) - 1}")
        return None
    if not _tf_coefficients(c, path, list(num_trim), den):
        return None
    if not num_trim.size:
        num_trim = np.zeros(1)
    return siso_tf_to_ss(num_trim, den, dt)


def _lti(c: _Collector, path: str, spec, dt: float) -> ct.StateSpace | None:
    """Convert one LTI parameter (``gain``, ``ss`` or ``diag``) to a ``StateSpace``."""
    if isinstance(spec, schema.Gain):
        K = c.matrix(f"{path}.gain", spec.gain)
        return None if K is None else static_gain(K, dt)
    if isinstance(spec, schema.SS):
        m = spec.ss
        D = c.matrix(f"{path}.ss.D", m.D)
        if D is None:
            return None
        n = len(m.A)
        if n > limits.MAX_STATES:
            c.add(f"{path}.ss.A", f"at most {limits.MAX_STATES} states", f"{n} rows")
            return None
        if not n and (any(m.B) or any(m.C)):
            c.add(f"{path}.ss", "A with B and C (or D alone for a static gain)",
                  "B and C without A" if m.B and m.C else ("B" if m.B else "C") + " without A")
            return None
        A = c.matrix(f"{path}.ss.A", m.A, (n, n), ("A is square", "A is square"))
        B = c.matrix(f"{path}.ss.B", m.B, (n, D.shape[1]), ("rows of ss.A", "columns of ss.D")) if n else np.zeros((0, D.shape[1]))
        C = c.matrix(f"{path}.ss.C", m.C, (D.shape[0], n), ("rows of ss.D", "columns of ss.A")) if n else np.zeros((D.shape[0], 0))
        if A is None or B is None or C is None:
            return None
        return ss(A, B, C, D, dt)
    parts = [_siso(c, f"{path}.diag[{i}]", e.num, e.den, dt) for i, e in enumerate(spec.diag)]
    if any(p is None for p in parts):
        return None
    return block_diag(parts)


def _q(c: _Collector, path: str, spec, dt: float, shape: tuple[int | None, int | None], place: str):
    """Convert a Q parameter; ``shape`` entries that are ``None`` (unknown plant size) are not checked."""
    if isinstance(spec, schema.Synthesize):
        return Synthesize(spec.synthesize.target_gamma)
    sys = _lti(c, path, spec, dt)
    if sys is None:
        return None
    if any(want is not None and got != want for want, got in zip(shape, (sys.noutputs, sys.ninputs))):
        c.add(path, f"a {shape[0]}x{shape[1]} system ({place})",
              f"a {sys.noutputs}x{sys.ninputs} system")
        return None
    rho = spectral_radius(sys.A)
    if rho > 1.0 - SCHUR_MARGIN:
        c.add(path, "a stable system in RH_inf (all poles inside the unit circle)",
              f"a pole of modulus {rho:.6g}")
        return None
    return sys


def _plant(c: _Collector, name: str, p: schema.PlantSection | schema.ContinuousPlantSection,
           d: schema.DesignSection) -> Plant | None:
    A = c.matrix("plant.A", p.A)
    if A is not None and A.shape[0] != A.shape[1]:
        c.add("plant.A", "a square matrix", f"a {A.shape[0]}x{A.shape[1]} matrix")
        A = None
    n_x = None if A is None else A.shape[0]
    B = c.matrix("plant.B", p.B, (n_x, None), ("rows of plant.A", ""))
    C = c.matrix("plant.C", p.C, (None, n_x), ("", "columns of plant.A"))
    n_u = None if B is None else B.shape[1]
    n_y = None if C is None else C.shape[0]
    if not _dimensions(c, n_x, n_u, n_y):
        return None
    if p.D is None:
        D = None if n_u is None or n_y is None else np.zeros((n_y, n_u))
    else:
        D = c.matrix("plant.D", p.D, (n_y, n_u), ("rows of plant.C", "columns of plant.B"))
    continuous = isinstance(p, schema.ContinuousPlantSection)
    key = "process_intensity" if continuous else "process_cov"
    Sw = c.matrix(f"plant.noise.{key}", getattr(p.noise, key), (n_x, n_x), ("rows of plant.A", "columns of plant.A"))
    Sv = c.matrix("plant.noise.measurement_cov", p.noise.measurement_cov, (n_y, n_y),
                  ("rows of plant.C", "rows of plant.C"))
    c.covariance(f"plant.noise.{key}", Sw, definite=False)
    c.covariance("plant.noise.measurement_cov", Sv, definite=True)
    dt = _sample_time(c, p, d)
    faults = p.faults or schema.Faults()
    E_f = c.matrix("plant.faults.E_f", faults.E_f, (n_x, None), ("rows of plant.A", ""))
    F_f = c.matrix("plant.faults.F_f", faults.F_f, (n_y, None), ("rows of plant.C", ""))
    if faults.E_f is not None and faults.F_f is not None and E_f is not None and F_f is not None:
        if E_f.shape[1] != F_f.shape[1]:
            c.add("plant.faults.F_f", f"{E_f.shape[1]} columns (columns of plant.faults.E_f)",
                  f"{F_f.shape[1]} columns")
    if A is None or B is None or C is None or D is None or Sw is None or Sv is None or dt is None:
        return None
    n_f = (E_f.shape[1] if faults.E_f is not None and E_f is not None
           else F_f.shape[1] if faults.F_f is not None and F_f is not None else 0)
    if faults.E_f is None:
        E_f = np.zeros((A.shape[0], n_f))
    if faults.F_f is None:
        F_f = np.zeros((C.shape[0], n_f))
    if E_f is None or F_f is None:
        return None
    if n_f > limits.MAX_CHANNELS:
        c.add("plant.faults", f"at most {limits.MAX_CHANNELS} fault inputs", f"{n_f} columns")
        return None
    if continuous:
        return _sampled(c, name, dt, ContinuousPlant(A, B, C, D, E_f, F_f, Sw, d.discretization or "zoh"), Sv)
    return Plant(name, dt, A, B, C, D, Sw, Sv, E_f, F_f)


def _sample_time(c: _Collector, p, d: schema.DesignSection) -> float | None:
    """``plant.dt`` of a discrete plant, ``design.sample_time`` of a continuous one (each only there)."""
    if isinstance(p, schema.ContinuousPlantSection):
        if d.sample_time is None:
            c.add("design", "key 'sample_time' (plant.continuous is true: the design's sample time in s)",
                  "it is missing")
        return d.sample_time
    for key in ("sample_time", "discretization"):
        if getattr(d, key) is not None:
            c.add(f"design.{key}", "no such key for a discrete-time plant (only with plant.continuous: true; "
                  "the sample time is plant.dt)", f"{key} = {getattr(d, key)}")
    return p.dt


def _sampled(c: _Collector, name: str, dt: float, cp: ContinuousPlant, Sigma_nu: Array) -> Plant | None:
    """The discrete plant sampled from ``cp`` (:func:`cpsdesign.plantfile.continuous.sample`), its entries bounded."""
    with np.errstate(all="ignore"):
        try:
            s = sample(cp, dt)
        except (ValueError, np.linalg.LinAlgError, OverflowError) as exc:
            c.add("design.sample_time", "a sample time the plant can be discretized with", str(exc))
            return None
    worst = max(float(np.abs(M).max(initial=0.0)) if np.isfinite(M).all() else np.inf
                for M in (s.A, s.B, s.C, s.D, s.E_f, s.F_f, s.Sigma_w))
    if worst > limits.MAX_MAGNITUDE:
        c.add("design.sample_time", f"a sample time whose discrete plant has entries of magnitude at most "
              f"{limits.MAX_MAGNITUDE:g}", f"sample_time = {dt:g}: an entry of magnitude {worst:.3g}")
        return None
    return Plant(name, dt, s.A, s.B, s.C, s.D, s.Sigma_w, Sigma_nu, s.E_f, s.F_f, continuous=cp)


def _dimensions(c: _Collector, n_x: int | None, n_u: int | None, n_y: int | None) -> bool:
    """``n_x <= MAX_STATES`` and ``n_u, n_y <= MAX_CHANNELS`` (:mod:`cpsdesign.plantfile.limits`)."""
    ok = True
    for path, n, most, what in (("plant.A", n_x, limits.MAX_STATES, "states (rows)"),
                                ("plant.B", n_u, limits.MAX_CHANNELS, "inputs (columns)"),
                                ("plant.C", n_y, limits.MAX_CHANNELS, "outputs (rows)")):
        if n is not None and n > most:
            c.add(path, f"at most {most} {what}", f"{n}")
            ok = False
    return ok


def _switch_off(c: _Collector, so: schema.SwitchOffSection, n_y: int | None) -> None:
    """The switch-off stacking ``H`` of a given horizon fits :data:`limits.MAX_SWITCH_OFF_BYTES`."""
    if n_y is None:
        return
    horizon = 1 if so.horizon is None else so.horizon
    need = limits.switch_off_bytes(so.s, horizon, n_y)
    if need > limits.MAX_SWITCH_OFF_BYTES:
        c.add("design.switch_off", f"s and horizon whose switch-off stacking H ((s+1) n_y x (horizon+s+1) n_y) "
              f"needs at most {limits.MAX_SWITCH_OFF_BYTES / 2 ** 30:g} GiB",
              f"s = {so.s}, horizon = {so.horizon}, n_y = {n_y}: {need / 2 ** 30:.3g} GiB")


def _design(c: _Collector, d: schema.DesignSection, plant: Plant | None, dt: float) -> DesignSpec | None:
    n_x, n_u, n_y = (None, None, None) if plant is None else (plant.n_x, plant.n_u, plant.n_y)
    F = lqr_Q = lqr_R = None
    sf = d.state_feedback
    if isinstance(sf, schema.StateFeedbackGain):
        F = c.matrix("design.state_feedback.gain", sf.gain, (n_u, n_x),
                     ("columns of plant.B", "rows of plant.A"))
        if F is not None and plant is not None:
            rho = spectral_radius(plant.A + plant.B @ F)
            if rho > 1.0 - SCHUR_MARGIN:
                c.add("design.state_feedback.gain", "F with A + B F Schur",
                      f"spectral radius of A + B F = {rho:.6g}")
    else:
        lqr_Q = c.matrix("design.state_feedback.lqr.Q", sf.lqr.Q, (n_x, n_x),
                         ("rows of plant.A", "rows of plant.A"))
        lqr_R = c.matrix("design.state_feedback.lqr.R", sf.lqr.R, (n_u, n_u),
                         ("columns of plant.B", "columns of plant.B"))
        c.covariance("design.state_feedback.lqr.Q", lqr_Q, definite=False)
        c.covariance("design.state_feedback.lqr.R", lqr_R, definite=True)
        if plant is not None:
            bad = uncontrollable_modes(plant.A, plant.B)
            if bad:
                c.add("plant", "(A, B) stabilizable (needed by design.state_feedback.lqr)",
                      "uncontrollable modes " + ", ".join(f"{lam:.6g}" for lam in bad))
    if "nominal" not in d.modes:
        c.add("design.modes", "key 'nominal'", f"modes {', '.join(d.modes) or 'none'}")
    if len(d.modes) > limits.MAX_MODES:
        c.add("design.modes", f"at most {limits.MAX_MODES} modes", f"{len(d.modes)} modes")
        return None
    modes = {}
    for name, m in d.modes.items():
        base = f"design.modes.{name}"
        Q_r1 = _q(c, f"{base}.Q_r1", m.Q_r1, dt, (n_y, n_y), "Q_r1 maps r_y to r_yu: n_y x n_y")
        Q_r2 = _q(c, f"{base}.Q_r2", m.Q_r2, dt, (n_y, n_u), "Q_r2 maps r_u to r_yu: n_y x n_u")
        Q_uMC = _q(c, f"{base}.Q_uMC", m.Q_uMC, dt, (n_u, n_y), "Q_uMC maps r_yu to u_MC: n_u x n_y")
        if isinstance(Q_r1, Synthesize) and Q_r1.target_gamma is not None:
            c.add(f"{base}.Q_r1.synthesize", "no options (Q_r1 minimizes gamma_r_y)",
                  f"target_gamma = {Q_r1.target_gamma}")
        if None not in (Q_r1, Q_r2, Q_uMC):
            modes[name] = ModeSpec(Q_r1, Q_r2, Q_uMC)
    so = d.switch_off
    _switch_off(c, so, n_y)
    stealthy = None
    if d.stealthy is not None:
        Psi = _q(c, "design.stealthy.Psi", d.stealthy.Psi, dt,
                 (n_y, None if plant is None else plant.n_u + plant.n_y),
                 "Psi acts on [u; y]: n_y x (n_u + n_y)")
        sched = d.stealthy.schedule
        phases = None if sched is None else (("regular", float(sched.regular)), ("additive", float(sched.additive)),
                                             ("multiplicative", float(sched.multiplicative)))
        if sched is not None and min(sched.additive, sched.multiplicative) < d.stealthy.window * dt * (1 - 1e-9):
            c.add("design.stealthy.schedule", f"additive and multiplicative phases of at least one GLR window "
                  f"({d.stealthy.window} samples = {d.stealthy.window * dt:g} s)",
                  f"{sched.additive:g} s and {sched.multiplicative:g} s")
        if Psi is not None:
            stealthy = StealthySpec(Psi, d.stealthy.window, phases)
    moving = None
    if d.moving_target is not None:
        moving = parse_moving_target(c, d.moving_target, None if plant is None else (plant.n_x, plant.n_u, plant.n_y))
    if plant is None:
        return None
    return DesignSpec(F, lqr_Q, lqr_R, float(d.far), MappingProxyType(modes),
                      SwitchOffSpec(so.s, so.horizon, float(so.L0), so.convention), stealthy, moving)


def _validated_plant(data, source: str):
    """The schema-checked document, the problem collector and the ``plant`` section's :class:`Plant` (or ``None``)."""
    try:
        doc = schema.validate_document(data)
    except InputError as exc:
        raise InputError(exc.problems, source) from None
    c = _Collector()
    return doc, c, _plant(c, doc.name, doc.plant, doc.design)


def parse_plant(data, source: str = "", text: str | None = None) -> PlantFile:
    """Validate an already parsed YAML document; see :func:`load_plant`.

    ``text`` is the document's text if it came from one (else the YAML dump of ``data``).
    """
    doc, c, plant = _validated_plant(data, source)
    if plant is not None:
        bad = uncontrollable_modes(plant.A.T, plant.C.T)
        if bad:
            c.add("plant", "(A, C) detectable (the Kalman residual generator needs it)",
                  "undetectable modes " + ", ".join(f"{lam:.6g}" for lam in bad))
    dt = plant.dt if plant is not None else getattr(doc.plant, "dt", None) or doc.design.sample_time or 1.0
    design = _design(c, doc.design, plant, float(dt))
    scenarios, report = ScenarioSpec(), ReportSpec()
    if plant is not None and design is not None:
        scenarios = parse_scenarios(c, doc.scenarios, n_x=plant.n_x, n_u=plant.n_u, n_y=plant.n_y,
                                    B=plant.B, D=plant.D, E_f=plant.E_f, F_f=plant.F_f,
                                    modes=tuple(design.modes), dt=plant.dt)
        report = parse_report(doc.report, plant.n_y, c)
        inp = doc.scenarios and doc.scenarios.fault and doc.scenarios.fault.fault and doc.scenarios.fault.fault.input
        if plant.continuous is not None and inp and (inp.E_f is not None or inp.F_f is not None):
            c.add("scenarios.fault.fault.input", "plant, sensor or actuator for a continuous-time plant (a fault "
                  "direction is given in plant.faults, sampled with the plant)", "E_f/F_f")
    if c.problems:
        raise InputError(c.problems, source)
    assert plant is not None and design is not None
    if text is None:
        text = yamlio.dump(data)
    return PlantFile(plant, design, source, MappingProxyType(data), text, scenarios, report)


def parse_plant_section(data, source: str = "") -> Plant:
    """The plant of a parsed plant-file document: the schema and the ``plant`` section's own checks, but
    nothing checked *against* the plant (the design section, detectability): a plant on which a design
    made for another is evaluated (:mod:`cpsdesign.verification.robust`), where failing is a result, not bad input.

    Raises ``InputError`` by YAML path, as :func:`parse_plant`.
    """
    _, c, plant = _validated_plant(data, source)
    if c.problems or plant is None:
        raise InputError(c.problems, source)
    return plant


def load_plant(path: str | Path) -> PlantFile:
    """Read and validate a plant YAML file.

    Raises
    ------
    InputError
        With every problem found, each with its YAML path; YAML syntax errors carry the
        line and column; a missing or unreadable file is one problem on the document.

    Examples
    --------
    >>> import cpsdesign as cd
    >>> pf = cd.load_plant("designs/robotino.yaml")
    >>> pf.plant.n_x, pf.plant.n_u, pf.plant.n_y, pf.plant.dt
    (3, 3, 3, 0.1)
    >>> sorted(pf.design.modes)
    ['nominal', 'reconfigured']
    """
    path = Path(path)
    source = str(path)
    try:
        data = yamlio.read_regular(path, limits.MAX_PLANT_BYTES)
    except FileNotFoundError:
        raise InputError([Problem("", "an existing plant YAML file", "no such file")], source) from None
    except yamlio.NotARegularFile as exc:
        raise InputError([Problem("", "a regular file", exc.kind)], source) from None
    except OSError as exc:
        raise InputError([Problem("", "a readable file", exc.strerror or str(exc))], source) from None
    if len(data) > limits.MAX_PLANT_BYTES:
        raise InputError([Problem("", f"a plant file of at most {limits.MAX_PLANT_BYTES // 2 ** 20} MiB",
                                  "a larger file")], source)
    try:
        text = yamlio.decode(data)
    except yamlio.EncodingError as exc:
        raise InputError([Problem("", "UTF-8 text", str(exc))], source) from None
    return parse_plant_text(text, source)


def parse_plant_text(text: str, source: str = "") -> PlantFile:
    """Parse and validate the text of a plant YAML document (see :func:`load_plant`)."""
    try:
        data = yamlio.load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "unknown position"
        raise InputError([Problem("", "valid YAML", f"{exc.problem} at {where}")], source) from None
    except yaml.YAMLError as exc:
        raise InputError([Problem("", "valid YAML", str(exc))], source) from None
    return parse_plant(data, source, text)
