"""Claims that a design is the one its plant file asks for, and that every stored quantity is what it must be.

A bundle carries its plant file. These claims (kind ``specification``) re-derive from it, and
from the stored systems, everything the bundle stores beyond the plant and the parameters
(which :mod:`cpsdesign.verification.pipeline` checks structurally):

* the plant record, the modes, the given parameters (by frequency response) and the origin of
  each parameter (given or synthesized) are the plant file's; ``F`` is the given gain or meets the
  optimality conditions of the LQ problem of the given weights (:func:`cpsdesign.synthesis.kalman.lq_check`,
  not re-derived: a Riccati solver's result depends on its scaling and kernels); a synthesized ``Q_uMC`` with a target meets it;
* the false-alarm rates, the switch-off settings, the stealthy-attack section and the detector
  schedule are the plant file's;
* ``Sigma_r1`` and the innovation filters' ``P`` solve their Riccati equations, ``Q_Psi = Psi [M; N]``
  and ``Gamma`` (``eq-PFD3``) are recomputed, the GLR calibration is re-run from its stored seed;
* every certificate's verified level is the recomputed level and every peak frequency attains it.
"""

from __future__ import annotations

from typing import Iterator

import control as ct
import numpy as np
import scipy.linalg as sla

from .. import detectors as det
from ..errors import CpsDesignError
from ..lti.norms import hinf_norm
from ..detectors.postfilter import DARE_RTOL
from ..lti.systems import freqresp, ss_data, unit_circle
from ..lti.tolerances import LQ_COND_MAX, LQ_DATA_RTOL, ROUNDING_RTOL, VERIFY_RTOL
from ..plantfile.read import Synthesize
from ..synthesis.kalman import lq_check
from ..synthesis.lmi.solver import CERTIFIED_STATUSES
from ..synthesis.pipeline import Design, detector_schedule, switch_off_horizon
from .claims import Claim, claim_failed, claim_le

#: Relative tolerance of quantities recomputed by the same formula (rounding only).
SPEC_RTOL = ROUNDING_RTOL
#: Relative tolerance of a level attained at a stored peak frequency.
PEAK_RTOL = 1e-6
#: Points of the frequency-response comparisons.
N_POINTS = 128
#: Relative accuracy of the stored data a claim re-derives from: the rounding of the upstream computations
#: on another machine (the verdict-stability test perturbs every stored number by this).
DATA_RTOL = 1e-12
#: Safety factor between the first-order sensitivity ``kappa * DATA_RTOL`` of a re-derived quantity and its
#: tolerance.
SENSITIVITY_FACTOR = 1e3


def _rel(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return float("inf")
    return float(np.abs(a - b).max(initial=0.0) / max(float(np.abs(b).max(initial=0.0)), 1e-300)) if b.size else 0.0


def _peak_theta(b: ct.StateSpace) -> float | None:
    """Peak frequency (rad/sample) of a stable ``b`` with states, else ``None``."""
    if b.nstates == 0:
        return None
    try:
        return float(hinf_norm(b).theta)
    except CpsDesignError:
        return None


def _sys_error(a: ct.StateSpace, b: ct.StateSpace) -> float:
    """``max |a(z) - b(z)| / max |b(z)|`` on :data:`N_POINTS` of the upper unit circle and ``b``'s peak
    frequency: a comparison of transfer functions, independent of the realizations."""
    if (a.noutputs, a.ninputs) != (b.noutputs, b.ninputs):
        return float("inf")
    _, z = unit_circle(float(a.dt), N_POINTS)
    th = _peak_theta(b)
    if th is not None:
        z = np.append(z, np.exp(1j * th))
    return _rel(freqresp(a, z), freqresp(b, z))


def _filter_kappa(A_L: np.ndarray) -> float:
    """``||X||_2`` of ``X = A_L X A_L^T + I``: the amplification of the closed-loop Lyapunov operator of a
    filter DARE (a relative change of its data changes ``P``, ``Sigma`` and ``R`` by about ``kappa`` times
    as much, to first order)."""
    if A_L.size == 0:
        return 1.0
    return float(np.linalg.norm(sla.solve_discrete_lyapunov(A_L, np.eye(A_L.shape[0])), 2))


def _innovation_claims(id_: str, what: str, stored: det.InnovationFilter, G: ct.StateSpace,
                       Sigma_in: np.ndarray) -> Iterator[Claim]:
    """The stored innovation filter of ``G`` by what does not depend on a realization.

    ``<id_>``: ``R`` by frequency response and ``Sigma`` against the recomputed filter, at
    ``max(SPEC_RTOL, SENSITIVITY_FACTOR * DATA_RTOL * kappa)``; ``<id_>.dare``: the stored ``P`` (a
    matrix of the stored realization, zero up to rounding when ``G`` is minimum phase, so not compared
    entry by entry) through the residual of its DARE with the stored gain and ``C P C^T + D S D^T``
    against the stored ``Sigma``, at the design's ``DARE_RTOL``.
    """
    try:
        ref = det.innovation_filter(G, Sigma_in, what=what)
    except CpsDesignError as exc:
        yield claim_failed(id_, "specification", f"Theorem th6's filter of {what}: {exc}")
        return
    kappa = _filter_kappa(ss_data(ref.R)[0])
    tol = max(SPEC_RTOL, SENSITIVITY_FACTOR * DATA_RTOL * kappa)
    yield _le(id_, f"stored R and Sigma of Theorem th6 ({what}) vs recomputed: max relative difference of R's "
              f"frequency responses ({N_POINTS} points and the peak) and of Sigma; tolerance max({SPEC_RTOL:g}, "
              f"{SENSITIVITY_FACTOR:g} * {DATA_RTOL:g} * kappa), kappa = ||dlyap(A - L C, I)||_2 = {kappa:.3g}",
              max(_sys_error(stored.R, ref.R), _rel(stored.Sigma, ref.Sigma)), tol)
    A, _, C, D = ss_data(G)
    S, P = np.atleast_2d(np.asarray(Sigma_in, float)), np.asarray(stored.P, float)
    if P.shape != A.shape:
        yield claim_failed(f"{id_}.dare", "specification", f"stored P ({what}) is {P.shape[0]}x{P.shape[1]}, "
                           f"the stored system has {A.shape[0]} states")
        return
    res = det.innovation_dare_residual(G, S, P, stored.L)
    Sig = C @ P @ C.T + D @ S @ D.T
    cons = float(np.linalg.norm(Sig - stored.Sigma) / max(float(np.linalg.norm(stored.Sigma)), 1e-300))
    yield _le(f"{id_}.dare", f"stored P ({what}) solves its DARE with the stored gain L = -B_R: "
              "||DARE(P)||_F / (||P||_F + ||B S B^T||_F), and C P C^T + D S D^T vs the stored Sigma (relative); "
              f"tolerance the design's DARE_RTOL {DARE_RTOL:g}", max(res, cons), DARE_RTOL)


def _le(id_: str, description: str, value: float, bound: float = SPEC_RTOL) -> Claim:
    return claim_le(id_, "specification", description, value, bound)


def _equal(id_: str, description: str, same: bool) -> Claim:
    return _le(id_, description + (" (0: equal)" if same else " (1: differs)"), 0.0 if same else 1.0, 0.0)


def _continuous_error(a, b) -> float:
    """Relative difference of two continuous-time sources (``inf`` if only one has one or the methods differ)."""
    if a is None or b is None:
        return 0.0 if a is b else float("inf")
    if a.method != b.method:
        return float("inf")
    return max(_rel(getattr(a, k), getattr(b, k)) for k in ("A", "B", "C", "D", "E_f", "F_f", "W"))


def _plant(d: Design) -> Iterator[Claim]:
    a, b = d.plant, d.plant_file.plant
    worst = max(_rel(getattr(a, k), getattr(b, k)) for k in ("A", "B", "C", "D", "Sigma_w", "Sigma_nu", "E_f", "F_f"))
    worst = max(worst, abs(a.dt - b.dt) / b.dt, _continuous_error(a.continuous, b.continuous))
    yield _le("spec.plant", "stored plant vs the plant file's (max relative difference of A, B, C, D, dt, "
              "covariances, E_f, F_f, and of the continuous-time source if any)", worst)
    yield _state_feedback(d)


def _state_feedback(d: Design) -> Claim:
    """``spec.state_feedback``: the stored ``F`` (``eq-observera0``) is the given gain, or the LQ gain of the given
    weights by its optimality conditions for the stored plant: ``A + B F`` Schur and the Newton-step distance at
    most ``max(1, cond) * LQ_DATA_RTOL`` (:func:`cpsdesign.synthesis.kalman.lq_check`), ``cond <= LQ_COND_MAX``."""
    spec, id_ = d.plant_file.design, "spec.state_feedback"
    if spec.F is not None:
        return _le(id_, "stored F vs the given gain (relative)", _rel(d.F, spec.F))
    assert spec.lqr_Q is not None and spec.lqr_R is not None  # a DesignSpec holds F or the LQ weights
    try:
        c = lq_check(d.plant.A, d.plant.B, spec.lqr_Q, spec.lqr_R, d.F)
    except (CpsDesignError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        return claim_failed(id_, "specification", f"stored F vs the LQ weights: {exc}")
    if not c.cond <= LQ_COND_MAX:
        return claim_failed(id_, "specification", f"the LQ problem of the plant file's weights is ill-conditioned "
                            f"or A + B F is not Schur (condition number {c.cond:.3g}, at most {LQ_COND_MAX:g}; "
                            f"A + B F spectral radius {c.radius:.6g})")
    return _le(id_, "stored F vs the LQ gain of the given weights: relative distance from the optimum by one Newton "
               f"step (A + B F Schur, radius {c.radius:.6g}), at most max(1, cond) * {LQ_DATA_RTOL:g}, cond = "
               f"{c.cond:.3g} the gain's relative condition number", c.error, c.bound)


def _modes(d: Design) -> Iterator[Claim]:
    spec = d.plant_file.design
    asked, stored = list(spec.modes), list(d.modes)
    yield _equal("spec.modes", f"modes of the bundle ({', '.join(stored)}) vs the plant file's ({', '.join(asked)})",
                 asked == stored)
    for name, ms in spec.modes.items():
        if name not in d.modes:
            continue
        m = d.modes[name]
        for q in ("Q_r1", "Q_r2", "Q_uMC"):
            want = getattr(ms, q)
            synth = isinstance(want, Synthesize)
            yield _equal(f"spec.{name}.{q}.origin", f"origin of {q} ({name}): stored '{m.origin[q]}', the plant "
                         f"file asks for '{'synthesized' if synth else 'given'}'",
                         m.origin[q] == ("synthesized" if synth else "given"))
            if not synth:
                yield _le(f"spec.{name}.{q}", f"stored {q} ({name}) vs the plant file's, max relative difference of "
                          f"the frequency responses on {N_POINTS} points", _sys_error(getattr(m, q), want))
            elif q == "Q_uMC" and want.target_gamma is not None:
                yield _le(f"spec.{name}.Q_uMC.target", f"gamma_theta_a ({name}) vs the plant file's target_gamma "
                          f"{want.target_gamma:g} (relative excess)", (m.gamma_theta_a - want.target_gamma)
                          / want.target_gamma, SPEC_RTOL)


def _detector_settings(d: Design) -> Iterator[Claim]:
    spec = d.plant_file.design
    fars = [d.fault_detector.far] + [m.attack.far for m in d.modes.values()] + \
        [m.switch_off.threshold.far for m in d.modes.values()] + \
        [m.stealthy_additive.far for m in d.modes.values() if m.stealthy_additive is not None] + \
        [m.stealthy_multiplicative.calibration.far for m in d.modes.values() if m.stealthy_multiplicative is not None]
    yield _le("spec.far", f"every detector's false-alarm rate vs the plant file's far = {spec.far:g} (max relative "
              "difference)", max(abs(f - spec.far) / spec.far for f in fars))
    so = spec.switch_off
    for name, m in d.modes.items():
        b, t = m.switch_off.bounds, m.switch_off.threshold
        try:
            horizon = switch_off_horizon(so.horizon, m.attack.R)
        except CpsDesignError:
            horizon = -1
        same = (b.s, b.horizon, t.convention) == (so.s, horizon, so.convention) and \
            abs(b.L0 - so.L0) <= SPEC_RTOL * so.L0 and abs(b.tau - (horizon + so.s + 1)) <= \
            SPEC_RTOL * (horizon + so.s + 1) and \
            t.dof == (so.s + 1) * d.plant.n_y and m.attack.dof == d.plant.n_y
        chosen = "" if so.horizon is not None else f" (chosen: the smallest with ||A_R^h|| <= {det.HORIZON_TOL:g})"
        yield _equal(f"spec.switch_off.{name}", f"switch-off settings ({name}): s, horizon{chosen}, L0, convention, "
                     f"tau = horizon + s + 1 (a stored number: relative {SPEC_RTOL:g}, as L0), dof = (s + 1) n_y "
                     "vs the plant file", same)
    st = spec.stealthy
    has = [m.stealthy_additive is not None and m.stealthy_multiplicative is not None for m in d.modes.values()]
    declared = st is not None
    yield _equal("spec.stealthy", "stealthy-attack section and every mode's stealthy detectors present exactly when "
                 f"the plant file declares design.stealthy ({'declared' if declared else 'not declared'})",
                 (d.stealthy is not None) == declared and all(h == declared for h in has))
    if st is not None and d.stealthy is not None:
        yield _le("spec.stealthy.Psi", "stored Psi vs the plant file's (frequency responses)",
                  _sys_error(d.stealthy.Psi, st.Psi))
        yield _equal("spec.stealthy.window", f"GLR window {d.stealthy.window} vs the plant file's {st.window}",
                     d.stealthy.window == st.window and all(m.stealthy_multiplicative.window == st.window
                                                            for m in d.modes.values()
                                                            if m.stealthy_multiplicative is not None))
    want = detector_schedule(d.plant_file, d.modes, d.plant.dt)
    yield _le("spec.schedule", f"detector schedule {d.schedule.phases} vs {want.phases} (the plant file's, or "
              "derived from the window and the post-filters' settling)",
              max([abs(a[1] - b[1]) for a, b in zip(d.schedule.phases, want.phases)]
                  + [0.0 if [p[0] for p in d.schedule.phases] == [p[0] for p in want.phases] else 1.0]))


def _stored_filters(d: Design) -> Iterator[Claim]:
    Sigma_ry = d.kalman.Sigma_ry
    for name, m in d.modes.items():
        yield from _innovation_claims(f"spec.innovation.{name}", f"Q_r1 ({name})", m.attack.innovation, m.Q_r1,
                                      Sigma_ry)
        if m.stealthy_additive is None or d.stealthy is None:
            continue
        pdd = m.stealthy_additive.pdd
        Q_Psi = det.q_psi(d.stealthy.Psi, d.factors)
        Gamma = det.pdd_model(d.factors, m.Q_r1, m.Q_r2, m.Q_uMC, d.stealthy.Psi)
        yield _le(f"spec.Q_Psi.{name}", f"stored Q_Psi = Psi [M; N] ({name}, eq16-32b) vs recomputed (frequency "
                  "responses)", _sys_error(pdd.Q_Psi, Q_Psi))
        yield _le(f"spec.Gamma.{name}", f"stored Gamma of r_PDD = Gamma r_y ({name}, eq-PFD3) vs recomputed",
                  _sys_error(pdd.Gamma, Gamma))
        yield from _innovation_claims(f"spec.innovation_pdd.{name}", f"the stored Gamma ({name})", pdd.innovation,
                                      pdd.Gamma, Sigma_ry)
        # A bundle may store stealthy_additive without stealthy_multiplicative: an AttributeError here (kept).
        c = m.stealthy_multiplicative.calibration  # type: ignore[union-attr]
        yield _equal(f"spec.stealthy_dof.{name}", f"dof of the r_PDD test and dimension of the GLR calibration "
                     f"({name}) vs n_y = {d.plant.n_y}", m.stealthy_additive.dof == d.plant.n_y == c.k)
        again = det.calibrate_glr(c.k, c.window, c.far, n_samples=c.n_samples, seed=c.seed)
        yield _le(f"spec.glr_calibration.{name}", f"GLR calibration re-run from its seed {c.seed} ({c.n_samples} "
                  "draws): threshold, standard error, interval, Wilks and Bartlett thresholds (max relative difference)",
                  max(_rel(x, y) for x, y in ((c.threshold, again.threshold), (c.standard_error, again.standard_error),
                                              (c.ci95, again.ci95), (c.wilks_threshold, again.wilks_threshold),
                                              (c.bartlett_threshold, again.bartlett_threshold))))


def _levels(d: Design) -> Iterator[Claim]:
    """Certificates and peak frequencies against the recomputed levels."""
    items = []
    for name, m in d.modes.items():
        items.append((f"{name}.theta_a", m.objective_theta_a, m.gamma_theta_a, m.omega_theta_a,
                      m.certificates.get("Q_uMC")))
        items.append((f"{name}.r_y", m.objective_r_y, m.gamma_r_y, m.omega_r_y, m.certificates.get("Q_r1")))
    t = d.traditional
    items.append(("traditional", t.objective, t.gamma, t.omega, t.certificate))
    for key, sys, gamma, omega, cert in items:
        if sys is None:
            yield claim_failed(f"spec.peak.{key}", "specification", f"objective {key} is not a stable proper system")
            continue
        peak = float(np.linalg.norm(freqresp(sys, np.array([np.exp(1j * omega * float(sys.dt))]))[0], 2))
        yield _le(f"spec.peak.{key}", f"sigma_max at the stored peak frequency {omega:.6g} rad/s vs the stored level "
                  f"{gamma:.9g} (relative shortfall)", (gamma - peak) / gamma, PEAK_RTOL)
        if cert is not None:
            g = hinf_norm(sys).gamma
            yield _le(f"spec.certificate.{key}", f"certificate ({cert.solver}, status '{cert.status}'): verified level "
                      f"{cert.gamma_verified:.9g}, LMI optimum {cert.gamma_lmi:.9g} and certified level "
                      f"{cert.gamma_backoff:.9g} vs the recomputed {g:.9g}: the verified level must equal it and the "
                      "certified level bound both it and the LMI optimum (relative; timings and iteration counts "
                      "are provenance, not claims)",
                      max(abs(cert.gamma_verified - g) / g, (g - cert.gamma_backoff) / g,
                          (cert.gamma_lmi - cert.gamma_backoff) / g,
                          0.0 if cert.status in CERTIFIED_STATUSES else float("inf")), VERIFY_RTOL)
    g0 = hinf_norm(d.factors.T1).gamma
    yield _le("spec.traditional.gamma_zero", "traditional gamma_zero vs ||[-Y_hat; X_hat]||_inf (relative)",
              abs(t.gamma_zero - g0) / g0, SPEC_RTOL)


def specification_claims(d: Design) -> list[Claim]:
    """Every specification claim of ``d`` (module docstring)."""
    claims: list[Claim] = []
    for part in (_plant, _modes, _detector_settings, _stored_filters, _levels):
        try:
            claims.extend(part(d))
        except (CpsDesignError, ValueError, np.linalg.LinAlgError) as exc:
            claims.append(claim_failed(f"spec.{part.__name__.strip('_')}", "specification",
                                       f"could not be checked: {exc}"))
    return claims
