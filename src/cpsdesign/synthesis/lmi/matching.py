"""Model matching ``min_Q ||T1 + T2 Q||_inf`` solved as full-information H-infinity control.

``min_{Q in RH_inf} ||T1 + T2 Q||_inf`` (or ``||T1 + Q T2||_inf``) is the form of the
paper's problems ``eq16-21a`` (via a Youla parameter) and ``eq16-21b``. Its generalized
plant measures ``y = w`` (``C2 = 0``, ``D21 = I``, ``D22 = 0``), so the controller can
rebuild the plant state exactly and the problem is *full-information* H-infinity control:
``Q = (A + B2 Kx, B1 + B2 Kw, Kx, Kw)`` on a joint realization ``(A, [B1 B2], C1,
[D11 D12])`` of ``[T1 T2]``. The gains are eliminated (projection lemma): the LMI is in the
dual Lyapunov matrix ``R = P^{-1}`` and ``gamma`` only, and the gains follow from ``R`` in
closed form (:mod:`cpsdesign.synthesis.lmi.full_information`); :func:`model_matching` adds the
re-coordination on singular problems and the centered back-off. Every design is re-checked
by :func:`cpsdesign.lti.norms.hinf_norm` on the caller's realizations.

:func:`model_matching` works on a balanced, minimal joint realization of ``[T1 T2]``
(resp. of ``[T1^T T2^T]`` for the left version, which is the right version of the
transposed problem), by the elimination LMI of :class:`Elimination` in the dual Lyapunov
variable ``R`` alone:

0. *Level first* (:func:`_level_first`, joint realizations of ``LEVEL_FIRST_MIN_STATES`` or
   more states, no ``target_gamma``). The infimum by bisection on the full-information DARE
   (:mod:`cpsdesign.synthesis.lmi.level`). Then, with ``settings.large_route == "riccati"`` (default),
   the central full-information controller of the DARE's stabilizing solution at the
   backed-off level (:func:`~cpsdesign.synthesis.lmi.level.central_gain`, no SDP), checked as in step 3;
   with ``"lmi"``, or when that design fails at the first back-off, step 2 in the coordinates
   of the DARE solution: one centered LMI solve. Either is taken only if its design passes at
   the first back-off; otherwise (and when the DARE test cannot decide, as on singular
   problems) steps 1-3.
1. *Optimal level* (:func:`_optimal_level`). ``min gamma`` with ``R`` bounded by
   ``R_BOUND``. After each solve the state coordinates are changed to ``x = T x~`` with
   ``T T' = R`` (so the next solve has ``R~ ~ I``) until a solve is 'optimal' with the
   bound inactive and ``cond(R~)`` below ``COND_R_OK`` (at most ``MAX_RECOORDINATIONS``
   passes; an 'optimal_inaccurate' intermediate solve only supplies coordinates).
   Balancing alone leaves ``R`` with a spread like ``1/hsv_min^2``; singular problems
   need ``R`` unbounded.
2. *Design level and centering* (:func:`_ladder`). At ``gamma_b = gamma_opt (1 + delta)``
   (or at ``target_gamma``) the centered ``R`` (largest ``lambda_min(R)`` and LMI margin
   under ``R << x_max I``) gives the gains in closed form (:func:`fi_gain`):
   ``Q = (A + B2 Kx, B1 + B2 Kw, Kx, Kw)``. ``delta`` runs through ``settings.backoff``,
   10x, 100x, ... up to ``settings.backoff_max``; it is raised while the design fails
   its checks or its normalized gain exceeds ``GAIN_OK`` (near-singular problems, where
   the infimum needs ``||Kx|| -> infinity``; a level within ``backoff_max`` of the
   infimum has bounded gains).
3. *Checks* (:func:`_attempt`). ``Q`` Schur, and ``||T1 + T2 Q||_inf`` recomputed on the
   *given* realizations by :func:`cpsdesign.lti.norms.hinf_norm` must not exceed ``gamma_b``
   beyond ``VERIFY_RTOL`` relative. The certificate records the passes, the back-off,
   condition numbers and gain norms. Of the verified designs the last one is returned,
   or the least-gain one if all exceed ``GAIN_OK``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Callable

import control as ct
import numpy as np
import scipy.linalg as sla

from ...errors import DesignError, InfeasibleError, SolverError
from ...lti import tolerances
from ...lti.norms import hinf_norm
from ...lti.systems import SCHUR_MARGIN, Array, spectral_radius, ss, static_gain, transpose
from .full_information import Elimination, FIData, fi_gain, joint_realization
from .level import central_gain, fi_riccati, riccati_coordinates, riccati_level
from .normalized import HSV_RTOL, RANK_RTOL, NormalizedProblem, normalize
from .solver import (
    DEFAULT_SETTINGS, OPTIMAL, OPTIMAL_INACCURATE, RICCATI_SOLVER, SOLVER, STABILIZING, Certificate, SolverSettings,
    Timer, backoffs, certificate, condition_number, require_stable, solve, solved,
)

__all__ = [
    "CENTER_R_FACTOR", "COND_R_OK", "GAIN_OK", "HSV_RTOL", "LEVEL_FIRST_FORMULATION", "LEVEL_FIRST_MIN_STATES",
    "LEVEL_RTOL", "MAX_RECOORDINATIONS", "RICCATI_FORMULATION", "MM_FORMULATION", "ModelMatching", "RANK_RTOL",
    "ROOT_EIG_FLOOR", "R_BOUND", "R_BOUND_ACTIVE", "R_BOUND_NEXT", "R_BOUND_SAFE", "TARGET_MET_RTOL", "TARGET_RTOL",
    "VERIFY_RTOL", "joint_realization", "model_matching",
]

#: Upper bound of ``R`` in the optimal-level SDP, in coordinates where the previous ``R`` is
#: about ``I``. On singular problems the infimum is approached only as ``R`` grows without
#: bound along some directions; ``1e6`` lets one pass get within solver accuracy.
R_BOUND = 1e6
#: Two successive 'optimal' levels closer than this (relative) end the re-coordination.
LEVEL_RTOL = 1e-7
#: Bound of ``R~`` in the passes after the first (coordinates with the previous ``R~ = I``).
R_BOUND_NEXT = 1e6
#: Bound of ``R`` for a pass that Clarabel failed at ``R_BOUND`` (numerical error).
R_BOUND_SAFE = 1e3
#: The bound of ``R`` counts as active when ``lambda_max(R)`` exceeds this fraction of it.
R_BOUND_ACTIVE = 0.5
#: Re-coordination passes of the optimal-level SDP at most.
MAX_RECOORDINATIONS = 5
#: The optimal-level solve counts as well conditioned when ``cond(R)`` is below this.
COND_R_OK = 1e4
#: Eigenvalues of ``R`` below this times the largest are raised to it in the square root
#: ``T`` (``T T' = R``) that defines the next coordinates.
ROOT_EIG_FLOOR = 1e-12
#: The centering SDP bounds ``R`` by this times ``lambda_max`` of the optimal-level ``R``.
CENTER_R_FACTOR = 10.0
#: Back-offs ``delta`` of the design level ``gamma_opt (1 + delta)`` are raised while the
#: normalized gain ``||[Kx Kw]||`` (balanced states, orthonormal decision input, ``z``
#: scaled so that ``Q = 0`` has level 1) exceeds this.
GAIN_OK = 1e3
#: A design counts as verified when its recomputed norm is at most the LMI level times
#: ``1 + VERIFY_RTOL`` (:data:`cpsdesign.lti.tolerances.VERIFY_RTOL`).
VERIFY_RTOL = tolerances.VERIFY_RTOL
#: A ``target_gamma`` below ``gamma_opt (1 - TARGET_RTOL)`` is infeasible.
TARGET_RTOL = 1e-6
#: A design meets ``target_gamma`` when its verified level is at most
#: ``target_gamma (1 + TARGET_MET_RTOL)``.
TARGET_MET_RTOL = 1e-9

#: Joint realizations with at least this many states take the level-first route
#: (:func:`_level_first`); below it the SDP route is as fast, and its designs are the golden
#: bundles' (docs/decisions.md, "The H-infinity engine").
LEVEL_FIRST_MIN_STATES = 14

MM_FORMULATION = (
    "full-information H-infinity control on a balanced minimal joint realization of [T1 T2]; "
    "elimination LMI in the dual Lyapunov matrix R (Gahinet-Apkarian), optimal level with "
    "re-coordination x = T x~ (T T' = R), centered R at the backed-off level, gains "
    "u = Kx x + Kw w in closed form (pointwise minimizer of the BRL quadratic form)"
)

LEVEL_FIRST_FORMULATION = (
    "full-information H-infinity control on a balanced minimal joint realization of [T1 T2]; "
    "optimal level by bisection on the full-information H-infinity DARE, then the elimination "
    "LMI in R (Gahinet-Apkarian) centered at the backed-off level in the coordinates of the "
    "DARE solution; gains u = Kx x + Kw w in closed form from the LMI's R"
)

RICCATI_FORMULATION = (
    "full-information H-infinity control on a balanced minimal joint realization of [T1 T2]; "
    "optimal level by bisection on the full-information H-infinity DARE, then the central "
    "full-information controller u = Kx x + Kw w of the DARE's stabilizing solution at the "
    "backed-off level (no SDP); verified by hinf_norm on the given realizations"
)

_HINT = ("the problem may be badly scaled or at the limit of solvability; try "
         "SolverSettings(tol_feas=1e-7, tol_gap_abs=1e-7, tol_gap_rel=1e-7) or a larger "
         "backoff_max, give a target_gamma above the optimum, or check that T1, T2 are "
         "stable with a margin")


@dataclass(frozen=True)
class ModelMatching:
    """Result of :func:`model_matching`.

    Attributes
    ----------
    Q : control.StateSpace
        The stable parameter (``n_x`` states of the joint realization of ``[T1 T2]``).
    gamma : float
        ``||T1 + T2 Q||_inf`` (resp. ``||T1 + Q T2||_inf``) recomputed independently.
    Kx, Kw : arrays
        Full-information gains on the (balanced) joint realization.
    certificate : Certificate
    """

    Q: ct.StateSpace
    gamma: float
    Kx: Array
    Kw: Array
    certificate: Certificate


@dataclass(frozen=True)
class _Task:
    """The caller's problem: ``T1``, ``T2`` as given, the side, its name and the solver state."""

    T1: ct.StateSpace
    T2: ct.StateSpace
    side: str
    problem: str
    settings: SolverSettings
    timer: Timer

    def closed(self, Qr: ct.StateSpace) -> ct.StateSpace:
        """``T1 + T2 Q`` (or ``T1 + Q T2``) on the caller's realizations: the independent check."""
        if self.side == "right":
            return ct.parallel(self.T1, ct.series(Qr, self.T2))
        return ct.parallel(self.T1, ct.series(self.T2, transpose(Qr)))

    def oriented(self, Qr: ct.StateSpace) -> ct.StateSpace:
        """``Q`` of the caller's side from the ``Q`` of the right-side problem."""
        return Qr if self.side == "right" else transpose(Qr)


def _trivial(nz: NormalizedProblem, task: _Task, g_T1: float) -> ModelMatching:
    """``Q = 0`` is optimal (``T1 = 0``), or ``T2`` has no effect."""
    q, m = nz.B2u.shape[1], nz.B1.shape[1]
    Qr = static_gain(np.zeros((q, m)), nz.dt)
    cert = certificate(task.problem, task.timer, task.settings, backoff=0.0, gamma_lmi=g_T1,
                       gamma_backoff=g_T1, gamma_verified=g_T1, spectral_radius=0.0, cond={},
                       formulation="trivial: Q = 0 is optimal (T1 = 0 or T2 = 0)")
    return ModelMatching(task.oriented(Qr), g_T1, np.zeros((q, nz.n)), np.zeros((q, m)), cert)


def _static(nz: NormalizedProblem, task: _Task) -> ModelMatching:
    """Static ``T1``, ``T2``: ``Q = -D2^+ D1`` attains the Parrott bound.

    The bound is ``sigma_max((I - D2 D2^+) D1)``.
    """
    # D12u^+ of the rank decided by normalize: D12u Tu = U_r (orthonormal, no states), D12u^+ = Tu U_r^T.
    Kw = -nz.Tu @ (nz.D12u @ nz.Tu).T @ nz.D11
    Qr = static_gain(Kw, nz.dt)
    g_ver = hinf_norm(task.closed(Qr)).gamma
    cert = certificate(task.problem, task.timer, task.settings, backoff=0.0, gamma_lmi=g_ver,
                       gamma_backoff=g_ver, gamma_verified=g_ver, spectral_radius=0.0,
                       cond={"|Kw|": float(np.linalg.norm(Kw, 2))},
                       formulation="static T1, T2: closed form Q = -D2^+ D1 (Parrott)")
    return ModelMatching(task.oriented(Qr), g_ver, np.zeros((Kw.shape[0], 0)), Kw, cert)


@dataclass(frozen=True)
class _OptimalLevel:
    """Step 1: the optimal (normalized) level and the problem in its final coordinates.

    ``R`` is the optimal-level ``R`` in the coordinates ``x = T x~`` of ``el`` and ``data``;
    ``last_change`` is the relative change of the level in the last pass (NaN if undefined).
    """

    gamma: float
    R: Array
    T: Array
    Ti: np.ndarray
    el: Elimination
    data: FIData
    passes: int
    last_change: float
    notes: tuple[str, ...]


def _root(R: Array) -> Array:
    """``T`` with ``T T' = R`` (eigenvalues floored at ``ROOT_EIG_FLOOR`` relative)."""
    w, V = np.linalg.eigh(R)
    w = np.clip(w, ROOT_EIG_FLOOR * w.max(), None)
    return V * np.sqrt(w)


def _optimal_level(nz: NormalizedProblem, task: _Task) -> _OptimalLevel:
    """``min gamma`` with ``R`` bounded, in new coordinates ``x = T x~`` (``T T' = R``) each pass.

    Ends when a pass is 'optimal' with the bound inactive and ``cond(R~) < COND_R_OK`` or the
    level changed less than ``LEVEL_RTOL``, or after ``MAX_RECOORDINATIONS`` re-coordinations.
    """
    what = f"{task.problem} (optimal level)"
    notes: list[str] = []
    T = np.eye(nz.n)
    el, data = nz.elimination(T, task.settings.eps, task.timer)
    el.b.value = R_BOUND
    g_opt = R_opt = None
    status = ""
    passes = 0
    g_change = np.nan
    for it in range(MAX_RECOORDINATIONS + 1):
        passes += 1
        try:
            status = solve(el.opt, what, task.settings, task.timer, _HINT,
                           accept=(OPTIMAL, OPTIMAL_INACCURATE))
        except SolverError as exc:
            # Clarabel's NumericalError (cvxpy: 'failed') on a badly scaled first pass: a
            # smaller bound of R is better conditioned; its R still gives coordinates
            if solved(el.b) <= R_BOUND_SAFE or it == MAX_RECOORDINATIONS:
                raise
            notes.append(f"pass {it + 1}: {exc.status}; R bound lowered to {R_BOUND_SAFE:g}")
            el.b.value = R_BOUND_SAFE
            continue
        R = el.R_value()
        wR = np.linalg.eigvalsh(R) if R is not None and np.all(np.isfinite(R)) else None
        if R is None or wR is None or wR[-1] <= 0.0:
            raise SolverError(what, SOLVER, status, _HINT)
        active = wR[-1] > R_BOUND_ACTIVE * float(solved(el.b))
        cond_R = wR[-1] / wR[0] if wR[0] > 0.0 else np.inf
        if status == OPTIMAL and not active:
            g_new = float(solved(el.gamma))
            converged = g_opt is not None and abs(g_new - g_opt) <= LEVEL_RTOL * abs(g_new)
            g_change = (abs(g_new - g_opt) / abs(g_new) if g_opt is not None and abs(g_new) > 0.0
                        else np.nan)
            g_opt, R_opt = g_new, R
            if cond_R < COND_R_OK or converged:
                break
        if it == MAX_RECOORDINATIONS:
            break
        Tn = _root(R)
        T = T @ Tn
        if R_opt is not None:
            # keep the best optimal-level R in the current coordinates (R~ = Tn^-1 R Tn^-T)
            R_opt = np.linalg.solve(Tn, np.linalg.solve(Tn, R_opt).T)
            R_opt = 0.5 * (R_opt + R_opt.T)
        notes.append(f"pass {it + 1}: {status}, gamma {float(solved(el.gamma)) / nz.s:.10g}, "
                     f"eig(R) in [{wR[0]:.3g}, {wR[-1]:.3g}]"
                     f"{' (bound active)' if active else ''}; new coordinates x = T x~, T T' = R")
        el, data = nz.elimination(T, task.settings.eps, task.timer)
        el.b.value = R_BOUND_NEXT
    if g_opt is None or R_opt is None:  # set together
        raise SolverError(what, SOLVER, status, _HINT)
    if it == MAX_RECOORDINATIONS and not (g_change <= LEVEL_RTOL):
        notes.append(f"optimal level after {passes} passes; last relative change "
                     f"{g_change:.3g} (not below {LEVEL_RTOL:g})")
    return _OptimalLevel(g_opt, R_opt, T, np.linalg.inv(T), el, data, passes, g_change,
                         tuple(notes))


@dataclass(frozen=True)
class _Candidate:
    """A verified design: right-side ``Q``, its level, gains and what certifies it."""

    Q: ct.StateSpace
    gamma: float
    Kx: Array
    Kw: Array
    gamma_b: float
    backoff: float
    rho: float
    cond: dict
    gain: float


@dataclass(frozen=True)
class _Outcome:
    """One design attempt: the candidate, or why there is none (and the solver error, if any)."""

    candidate: _Candidate | None = None
    failure: str = ""
    error: SolverError | None = None


def _attempt(nz: NormalizedProblem, lvl: _OptimalLevel, task: _Task, g_b: float,
             delta: float) -> _Outcome:
    """Step 2 and 3 at one level: centered ``R`` at ``g_b``, closed-form gains, checks."""
    el = lvl.el
    el.gamma_b.value = g_b
    try:
        solve(el.center, f"{task.problem} (centered design)", task.settings, task.timer, _HINT)
    except SolverError as exc:
        return _Outcome(failure=f"backoff {delta:.3g}: centering {exc.status}", error=exc)
    tc = float(solved(el.t))
    if not tc > 0.0:
        return _Outcome(failure=f"backoff {delta:.3g}: centered margin {tc:.3g} <= 0")
    Rc = el.R_solved()
    try:
        Kx_t, Kw_n = fi_gain(lvl.data, Rc, g_b)
    except (np.linalg.LinAlgError, sla.LinAlgError):
        return _Outcome(failure=f"backoff {delta:.3g}: centered R not positive definite")
    cond = {"R": condition_number(Rc), "T": condition_number(lvl.T), "margin_t": tc,
            "optimal_level_passes": float(lvl.passes)}
    if np.isfinite(lvl.last_change):
        cond["optimal_level_last_change"] = float(lvl.last_change)
    return _verified(nz, task, Kx_t @ lvl.Ti, Kw_n, g_b, delta, cond)


def _verified(nz: NormalizedProblem, task: _Task, Kx_n: Array, Kw_n: Array, g_b: float,
              delta: float, cond: dict) -> _Outcome:
    """Step 3: ``Q`` from gains on the balanced states and normalized ``u~``, checked.

    ``Q`` must be Schur and ``||T1 + T2 Q||_inf`` on the caller's realizations at most the
    design level ``g_b`` (normalized) times ``1 + VERIFY_RTOL``. ``cond`` holds the route's
    condition numbers; the gain norms and the Hankel ratio are added.
    """
    gain = float(np.linalg.norm(np.hstack([Kx_n, Kw_n]), 2))
    Kx, Kw = nz.Tu @ Kx_n, nz.Tu @ Kw_n            # caller's u
    Qr = ss(nz.A + nz.B2u @ Kx, nz.B1 + nz.B2u @ Kw, Kx, Kw, nz.dt)
    rho_Q = spectral_radius(Qr.A)
    if rho_Q > 1.0 - SCHUR_MARGIN:
        return _Outcome(failure=f"backoff {delta:.3g}: Q has spectral radius {rho_Q:.12g}")
    g_ver = hinf_norm(task.closed(Qr)).gamma
    if g_ver > (g_b / nz.s) * (1.0 + VERIFY_RTOL):
        return _Outcome(failure=f"backoff {delta:.3g}: verified gamma {g_ver:.9g} > design level "
                                f"{g_b / nz.s:.9g}")
    n = nz.n
    full = {**cond, "|K|_normalized": gain,
            "|Kx|": float(np.linalg.norm(Kx, 2)) if Kx.size else 0.0,
            "|Kw|": float(np.linalg.norm(Kw, 2)) if Kw.size else 0.0,
            "hsv_ratio": float(nz.hsv[n - 1] / nz.hsv[0]) if n else 1.0}
    return _Outcome(_Candidate(Qr, g_ver, Kx, Kw, g_b, delta, rho_Q, full, gain))


@dataclass(frozen=True)
class _Ladder:
    """The back-off ladder: verified candidates in order, failures, the last solver error."""

    found: tuple[_Candidate, ...]
    failures: tuple[str, ...]
    last_error: SolverError | None


def _ladder(nz: NormalizedProblem, g_opt: float, task: _Task, target: float | None,
            attempt: Callable[[float, float], _Outcome]) -> _Ladder:
    """``attempt(gamma_b, delta)`` at ``gamma_opt (1 + delta)`` for the back-offs of :func:`~cpsdesign.synthesis.lmi.solver.backoffs`.

    ``g_opt`` is the (normalized) optimal level. A ``target`` above the backed-off level replaces it (and ends the ladder: more back-off
    would give the same level). The ladder stops at the first candidate with normalized
    gain at most ``GAIN_OK``.
    """
    found, failures, last_exc = [], [], None
    s = nz.s
    for delta in backoffs(task.settings):
        g_design = g_opt * (1.0 + delta)
        at_target = target is not None and not g_design > target * s
        g_b = target * s if at_target and target is not None else g_design
        eff = g_b / g_opt - 1.0 if at_target and g_opt > 0 else delta
        out = attempt(g_b, eff)
        last_exc = out.error if out.error is not None else last_exc
        cand = out.candidate
        if cand is None:
            failures.append(out.failure)
        elif target is not None and cand.gamma > target * (1.0 + TARGET_MET_RTOL):
            failures.append(f"backoff {delta:.3g}: gamma {cand.gamma:.9g} above target")
        else:
            found.append(cand)
            if cand.gain <= GAIN_OK:
                break
            failures.append(f"backoff {delta:.3g}: normalized gain {cand.gain:.3g} > "
                            f"{GAIN_OK:g}, backing off further")
        if at_target:
            break
    return _Ladder(tuple(found), tuple(failures), last_exc)


def _no_design(lad: _Ladder, task: _Task, g_opt: float) -> SolverError | DesignError:
    """The error when no candidate was found: a SolverError if every centering failed."""
    failures = lad.failures
    if lad.last_error is not None and len(failures) == sum("centering" in f for f in failures):
        return SolverError(f"{task.problem} (centered design)", SOLVER, lad.last_error.status,
                           _HINT + f"; attempts: {'; '.join(failures)}")
    return DesignError(
        f"{task.problem}: no reconstructed Q passed its checks ({'; '.join(failures)}); "
        "the problem is probably singular at its optimum -- try a target_gamma above "
        f"the optimal level {g_opt:.9g} or a larger backoff_max"
    )


def model_matching(
    T1: ct.StateSpace,
    T2: ct.StateSpace,
    *,
    side: str = "right",
    target_gamma: float | None = None,
    joint: ct.StateSpace | None = None,
    settings: SolverSettings = DEFAULT_SETTINGS,
    problem: str = "H-infinity model matching",
    source: str = "T2",
) -> ModelMatching:
    """``min_{Q in RH_inf} ||T1 + T2 Q||_inf`` (``side="right"``) or ``||T1 + Q T2||_inf`` (``"left"``).

    Solved as full-information H-infinity control in three named steps (optimal level,
    centered back-off ladder, checks on the given realizations; module docstring).

    Parameters
    ----------
    T1 : (p, m) control.StateSpace
        Stable.
    T2 : (p, q) control.StateSpace (right) or (q, m) (left)
        Stable.
    side : {"right", "left"}
    target_gamma : float, optional
        Meet this level instead of minimizing; the design is centered at ``target_gamma``.
    joint : control.StateSpace, optional
        A realization of ``[T1 T2]`` (right) / ``[T1^T T2^T]`` (left) sharing states, used
        instead of the block one (e.g. ``[-Y_hat; X_hat]`` and ``[M; N]`` share ``A + B F``).
    settings : SolverSettings
    problem : str
        Name used in error messages and the certificate.
    source : str
        The YAML choice ``T2`` comes from (e.g. ``design.modes.nominal.Q_r2``), named by the error of
        an undecided rank of the decision input.

    Returns
    -------
    ModelMatching

    Raises
    ------
    DesignError
        If ``T1`` or ``T2`` is unstable, or no backed-off design passes its checks.
    InfeasibleError
        If ``target_gamma`` is below the optimal level; ``best`` is the verified level of the
        backed-off optimal design.
    SolverError
        If Clarabel does not return 'optimal' for the optimal level, or for every centered
        design (the message names the solver, the status and what to try).
    """
    timer = Timer()
    if side not in ("right", "left"):
        raise ValueError("side must be 'right' or 'left'")
    require_stable(T1, f"{problem}: T1")
    require_stable(T2, f"{problem}: T2")
    task = _Task(T1, T2, side, problem, settings, timer)
    T1r, T2r = (transpose(T1), transpose(T2)) if side == "left" else (T1, T2)
    g_T1 = hinf_norm(T1).gamma
    nz = normalize(T1r, T2r, joint, g_T1, source=f"{source} ({problem})")
    if g_T1 <= 0.0 or nz.rank == 0:
        return _rank_noted(_trivial(nz, task, g_T1), nz)
    if nz.n == 0:
        return _rank_noted(_static(nz, task), nz)
    first = (_level_first(nz, task) if target_gamma is None and nz.n >= LEVEL_FIRST_MIN_STATES
             else None)
    if isinstance(first, ModelMatching):
        return _rank_noted(first, nz)
    lvl = _optimal_level(nz, task)
    if first is not None:
        lvl = dataclasses.replace(lvl, notes=(first, *lvl.notes))
    lvl.el.x_max.value = CENTER_R_FACTOR * float(np.linalg.eigvalsh(lvl.R)[-1])
    s, g_opt = nz.s, lvl.gamma
    target_infeasible = (target_gamma is not None
                         and target_gamma * s < g_opt * (1.0 - TARGET_RTOL))
    lad = _ladder(nz, g_opt, task, None if target_infeasible else target_gamma,
                  lambda g_b, d: _attempt(nz, lvl, task, g_b, d))
    if target_infeasible and target_gamma is not None:
        best = min(c.gamma for c in lad.found) if lad.found else g_opt / s
        raise InfeasibleError(problem, float(target_gamma), best)
    if not lad.found:
        raise _no_design(lad, task, g_opt / s)
    return _rank_noted(_chosen(g_opt, lvl.notes, lad, task, s), nz)


def _rank_noted(mm: ModelMatching, nz: NormalizedProblem) -> ModelMatching:
    """``mm`` with the decision input's rank decision (and its margin) among its certificate's notes."""
    d = nz.rank_decision
    if d is None or d.size == 0:
        return mm
    note = f"decision input [B2; D12]: {d.describe()}"
    return dataclasses.replace(mm, certificate=dataclasses.replace(mm.certificate,
                                                                   notes=(*mm.certificate.notes, note)))


def _level_first(nz: NormalizedProblem, task: _Task) -> ModelMatching | str:
    """Step 0: the level by Riccati bisection, then the central design or one centered LMI solve.

    With ``settings.large_route == "riccati"`` the design is the central full-information
    controller of the DARE at each backed-off level (:func:`_central`); otherwise, or when that
    design fails its checks at the first back-off, the elimination LMI is solved once at the
    backed-off level in the coordinates of :func:`riccati_coordinates` (``R~ << CENTER_R_FACTOR
    I``). Returns why neither was taken (a note for the SDP route's certificate).
    """
    data = nz.fi_data(np.eye(nz.n), np.eye(nz.n))
    t0 = time.perf_counter()
    g_ric = riccati_level(data, 1.0 + VERIFY_RTOL)
    task.timer.setup += time.perf_counter() - t0
    if g_ric is None:
        return ("level-first route not applicable (no stabilizing full-information DARE "
                "solution at the level of Q = 0)")
    level_note = f"level {g_ric / nz.s:.10g} by full-information Riccati bisection"
    notes: tuple[str, ...] = ()
    if task.settings.large_route == "riccati":
        lad = _ladder(nz, g_ric, task, None, lambda g_b, d: _central(nz, data, task, g_b, d))
        if lad.found and lad.found[0].backoff <= task.settings.backoff:
            task.timer.status = STABILIZING
            return _chosen(g_ric, (f"{level_note}; central controller of the DARE at the "
                                   "backed-off level",), lad, task, nz.s, RICCATI_FORMULATION,
                           RICCATI_SOLVER)
        notes = (f"central Riccati design not taken ({'; '.join(lad.failures) or 'no design'})",)
    g_b = g_ric * (1.0 + task.settings.backoff)
    t0 = time.perf_counter()
    coords = riccati_coordinates(data, g_b, g_b - g_ric)
    task.timer.setup += time.perf_counter() - t0
    if coords is None:
        return "; ".join((*notes, "level-first route not applicable (no stabilizing "
                                      "full-information DARE solution for the coordinates)"))
    T, Ti = coords
    el, d = nz.elimination(T, task.settings.eps, task.timer)
    el.x_max.value = CENTER_R_FACTOR
    notes += (f"{level_note}; elimination LMI centered at the backed-off level in the "
              "DARE's coordinates",)
    lvl = _OptimalLevel(g_ric, np.eye(nz.n), T, Ti, el, d, 0, np.nan, notes)
    lad = _ladder(nz, g_ric, task, None, lambda g_b, d: _attempt(nz, lvl, task, g_b, d))
    if not lad.found or lad.found[0].backoff > task.settings.backoff:
        # the first level must be certified by the LMI: a Riccati level below the infimum
        # would otherwise move the design up the ladder, further from the optimum
        return "; ".join((*notes[:-1], "level-first route not taken "
                                       f"({'; '.join(lad.failures) or 'no design'})"))
    return _chosen(g_ric, lvl.notes, lad, task, nz.s, LEVEL_FIRST_FORMULATION)


def _central(nz: NormalizedProblem, data: FIData, task: _Task, g_b: float,
             delta: float) -> _Outcome:
    """The central full-information controller of the DARE at ``g_b`` (:func:`central_gain`), checked."""
    t0 = time.perf_counter()
    X = fi_riccati(data, g_b)
    task.timer.setup += time.perf_counter() - t0
    if X is None:
        return _Outcome(failure=f"backoff {delta:.3g}: no stabilizing full-information DARE "
                                "solution")
    Kx_n, Kw_n = central_gain(data, X)
    return _verified(nz, task, Kx_n, Kw_n, g_b, delta, {"|X|": float(np.linalg.norm(X, 2))})


def _chosen(g_opt: float, notes: tuple[str, ...], lad: _Ladder, task: _Task, s: float,
            formulation: str = MM_FORMULATION, solver: str = SOLVER) -> ModelMatching:
    """The design returned of the verified ones: the last, or the least-gain one if all exceed ``GAIN_OK``."""
    c = (min(lad.found, key=lambda c: c.gain) if all(c.gain > GAIN_OK for c in lad.found)
         else lad.found[-1])
    all_notes = [*notes, *lad.failures,
                 f"design at backoff {c.backoff:.3g} (normalized gain {c.gain:.3g})"]
    cert = certificate(task.problem, task.timer, task.settings, backoff=c.backoff, gamma_lmi=g_opt / s,
                       gamma_backoff=c.gamma_b / s, gamma_verified=c.gamma, spectral_radius=c.rho,
                       cond=c.cond, formulation=formulation, notes=all_notes, solver=solver)
    return ModelMatching(task.oriented(c.Q), c.gamma, c.Kx, c.Kw, cert)
