"""Discrete-time H-infinity analysis and synthesis by LMIs (cvxpy + Clarabel).

Three problems, all built once as cvxpy problems with named variables and solved by
Clarabel; every result is re-checked by :func:`cpsdesign.norms.hinf_norm` (level-set
method, no LMI) and a Schur test, and the gamma returned is that recomputed one.

* :func:`hinf_norm_lmi` -- ``||G||_inf`` by the discrete bounded-real lemma (BRL).
* :func:`model_matching` -- ``min_{Q in RH_inf} ||T1 + T2 Q||_inf`` (or ``||T1 + Q T2||_inf``),
  the form of the paper's problems ``eq16-21a`` (via a Youla parameter) and ``eq16-21b``.
  Its generalized plant measures ``y = w`` (``C2 = 0``, ``D21 = I``, ``D22 = 0``), so the
  controller can rebuild the plant state exactly and the problem is *full-information*
  H-infinity control: ``Q = (A + B2 Kx, B1 + B2 Kw, Kx, Kw)`` on a joint realization
  ``(A, [B1 B2], C1, [D11 D12])`` of ``[T1 T2]``. The gains are eliminated (projection
  lemma): the LMI is in the dual Lyapunov matrix ``R = P^{-1}`` and ``gamma`` only, and the
  gains follow from ``R`` in closed form; see :class:`_Elimination` and
  :func:`model_matching` (re-coordination on singular problems, centered back-off).
* :func:`hinf_syn` -- full-order output-feedback synthesis for a general discrete plant by
  the elimination LMIs of Gahinet & Apkarian (1994, Thm. 5.1, discrete case) in ``(R, S)``,
  a closed-loop Lyapunov matrix rebuilt from ``(R, S)`` and the controller from one more LMI;
  ``D22 != 0`` by loop shifting.

The bounded-real lemma used throughout (Schur-complement form, linear in ``P`` and ``gamma``)::

    ||(A, B, C, D)||_inf < gamma  and A Schur   <=>   exists P > 0:
    [ -P    P A    P B     0   ]
    [ A'P   -P     0       C'  ]  < 0 .
    [ B'P   0    -gamma I  D'  ]
    [ 0     C      D    -gamma I]

Strict inequalities are imposed with a margin ``eps = margin_factor * tol_feas`` (relative to
the solver tolerance, on data normalized to ``gamma <= 1``), written ``<< -eps * I``.

:func:`riccati_hinf_bisection` (slycot ``SB10DD`` with gamma bisection) is a cross-check for
tests and benchmarks only; no design step depends on it.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass, field

import control as ct
import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from .errors import DesignError, InfeasibleError, SolverError
from .lti import (
    SCHUR_MARGIN, Array, balanced_minimal, is_schur, spectral_radius, ss, ss_data, static_gain,
    transpose,
)
from .norms import hinf_norm

SOLVER = "CLARABEL"

#: States of a joint realization whose Hankel singular value is below ``HSV_RTOL`` times the
#: largest are dropped before synthesis: such values are at the rounding level of the Gramian
#: square roots (about ``sqrt(machine eps)``), i.e. the states are hidden, and keeping them
#: only makes the Lyapunov variable ill-conditioned. The error of the removal is at most
#: ``2 * sum(dropped hsv)``, and every design is verified on the caller's realization anyway.
HSV_RTOL = 1e-8


@dataclass(frozen=True)
class SolverSettings:
    """Clarabel tolerances and the strictness margin.

    Attributes
    ----------
    tol_gap_abs, tol_gap_rel, tol_feas : float
        Clarabel's duality-gap and feasibility tolerances.
    max_iter : int
        Clarabel's iteration limit.
    margin_factor : float
        Strict LMIs are imposed as ``<< -eps * I`` with ``eps = margin_factor * tol_feas``.
    backoff : float
        Relative back-off from the optimal level before reconstruction,
        ``gamma_b = gamma_opt * (1 + backoff)``; multiplied by 10 (at most ``backoff_tries``
        times) while the reconstructed design fails its checks.
    backoff_tries : int
        How many back-off levels to try.
    backoff_max : float
        Largest back-off of model matching (its design level is within this of the optimum).
    """

    tol_gap_abs: float = 1e-8
    tol_gap_rel: float = 1e-8
    tol_feas: float = 1e-8
    max_iter: int = 200
    margin_factor: float = 1.0
    backoff: float = 1e-6
    backoff_tries: int = 4
    backoff_max: float = 5e-4

    @property
    def eps(self) -> float:
        """Strictness margin ``margin_factor * tol_feas``."""
        return self.margin_factor * self.tol_feas

    def clarabel_options(self) -> dict:
        return dict(tol_gap_abs=self.tol_gap_abs, tol_gap_rel=self.tol_gap_rel,
                    tol_feas=self.tol_feas, max_iter=self.max_iter)


DEFAULT_SETTINGS = SolverSettings()

#: Analysis (one well-posed SDP): tighter tolerances, since the margin biases gamma by about
#: ``kappa * eps`` (kappa ~ 1e2..1e3 on random systems).
ANALYSIS_SETTINGS = SolverSettings(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9)

#: Output-feedback synthesis has three chained SDPs whose later ones are nearly degenerate;
#: Clarabel reaches 1e-9 on them unreliably, so they run at its default 1e-8.
OUTPUT_FEEDBACK_SETTINGS = SolverSettings(tol_gap_abs=1e-8, tol_gap_rel=1e-8, tol_feas=1e-8,
                                          margin_factor=10.0)


@dataclass(frozen=True)
class Certificate:
    """How an H-infinity result was obtained and checked.

    Attributes
    ----------
    problem : str
        What was solved.
    solver, status : str
        Solver name and the status of the last solve.
    iterations : int
        Solver iterations, summed over all solves.
    solves : int
        Number of SDPs solved.
    tol_gap_abs, tol_gap_rel, tol_feas : float
        Solver tolerances.
    margin : float
        Strictness margin ``eps`` of the LMIs (on normalized data).
    backoff : float
        Relative back-off used for the reconstruction (0 for analysis).
    gamma_lmi : float
        Optimal LMI level (infimum estimate, in the original scaling).
    gamma_backoff : float
        The LMI level the returned design certifies (``gamma_lmi * (1 + backoff)``).
    gamma_verified : float
        Independently recomputed H-infinity norm (:func:`cpsdesign.norms.hinf_norm`).
    spectral_radius : float
        Spectral radius of the checked system (the closed loop, or the realization of ``Q``).
    cond : dict
        Condition numbers of the reconstruction (e.g. ``{"X": ..., "I-RS": ...}``) and gain norms.
    setup_time, solve_time, total_time : float
        Seconds: problem construction and cvxpy compilation; solver; the whole call.
    formulation : str
        The LMI formulation and reconstruction used.
    notes : tuple of str
        What was done on the way (re-coordination passes, back-offs and why).
    """

    problem: str
    solver: str
    status: str
    iterations: int
    solves: int
    tol_gap_abs: float
    tol_gap_rel: float
    tol_feas: float
    margin: float
    backoff: float
    gamma_lmi: float
    gamma_backoff: float
    gamma_verified: float
    spectral_radius: float
    cond: dict = field(default_factory=dict)
    setup_time: float = 0.0
    solve_time: float = 0.0
    total_time: float = 0.0
    formulation: str = ""
    notes: tuple = ()

    def to_dict(self) -> dict:
        """Plain-JSON form (for the bundle)."""
        d = asdict(self)
        d["cond"] = {k: float(v) for k, v in self.cond.items()}
        d["notes"] = list(self.notes)
        return d


@dataclass(frozen=True)
class NormLMI:
    """Result of :func:`hinf_norm_lmi`: ``gamma`` is the LMI value, ``certificate`` the check."""

    gamma: float
    certificate: Certificate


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
class HinfSynthesis:
    """Result of :func:`hinf_syn` (controller ``u = K y``, negative sign absorbed in ``K``)."""

    K: ct.StateSpace
    gamma: float
    closed_loop: ct.StateSpace
    certificate: Certificate


# --------------------------------------------------------------------------------------
# cvxpy plumbing
# --------------------------------------------------------------------------------------

class _Timer:
    """Accumulates setup/solve time and iterations over several solves of one task."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.setup = 0.0
        self.solve = 0.0
        self.iterations = 0
        self.solves = 0
        self.status = ""


def _sym(E: cp.Expression) -> cp.Expression:
    """Symmetric part, so that cvxpy accepts the expression in a semidefinite constraint."""
    return 0.5 * (E + E.T)


def _solve(prob: cp.Problem, what: str, settings: SolverSettings, timer: _Timer, hint: str,
           accept: tuple[str, ...] = (cp.OPTIMAL,)) -> str:
    """Solve with Clarabel and return the status; a status not in ``accept`` (default: only
    'optimal') is a :class:`SolverError` naming the solver, the status and ``hint``."""
    t = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # cvxpy warns on inaccurate solutions; the status is turned into an error below
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.CLARABEL, **settings.clarabel_options())
    except cp.error.SolverError as exc:
        raise SolverError(what, SOLVER, f"failed ({exc})", hint) from exc
    wall = time.perf_counter() - t
    stats = prob.solver_stats
    solve_t = float(stats.solve_time or 0.0) if stats is not None else 0.0
    timer.solve += solve_t
    timer.setup += max(0.0, wall - solve_t)
    timer.iterations += int(stats.num_iters or 0) if stats is not None else 0
    timer.solves += 1
    timer.status = str(prob.status)
    if prob.status not in accept:
        raise SolverError(what, SOLVER, str(prob.status), hint)
    return str(prob.status)


def _certificate(problem, timer, settings, backoff, g_lmi, g_b, g_ver, rho, cond, *,
                 formulation: str = "", notes=()) -> Certificate:
    return Certificate(
        problem=problem, solver=SOLVER, status=timer.status, iterations=timer.iterations,
        solves=timer.solves, tol_gap_abs=settings.tol_gap_abs, tol_gap_rel=settings.tol_gap_rel,
        tol_feas=settings.tol_feas, margin=settings.eps, backoff=backoff, gamma_lmi=g_lmi,
        gamma_backoff=g_b, gamma_verified=g_ver, spectral_radius=rho, cond=dict(cond),
        setup_time=timer.setup, solve_time=timer.solve,
        total_time=time.perf_counter() - timer.t0, formulation=formulation, notes=tuple(notes),
    )


def _require_stable(sys: ct.StateSpace, what: str) -> None:
    A = ss_data(sys)[0]
    if not is_schur(A):
        raise DesignError(f"{what} is not stable (spectral radius {spectral_radius(A):.12g})")


def _cond(M: Array) -> float:
    return float(np.linalg.cond(M)) if M.size else 1.0


# --------------------------------------------------------------------------------------
# (a) analysis
# --------------------------------------------------------------------------------------

def hinf_norm_lmi(sys: ct.StateSpace, settings: SolverSettings = ANALYSIS_SETTINGS) -> NormLMI:
    """``||G||_inf`` of a stable discrete system by the bounded-real lemma.

    Solves ``min gamma`` subject to the BRL (module docstring) with ``P >> eps * I`` on a
    balanced realization of ``G`` scaled so that ``||G||_inf <= 1``; the result is compared
    with :func:`cpsdesign.norms.hinf_norm` in the certificate.

    Raises
    ------
    DesignError
        If ``G`` is unstable.
    SolverError
        If Clarabel does not return 'optimal'.
    """
    timer = _Timer()
    _require_stable(sys, "the system whose norm is requested")
    ref = hinf_norm(sys)
    Gb, _ = balanced_minimal(sys)
    A, B, C, D = ss_data(Gb)
    n, m = B.shape
    p = C.shape[0]
    if n == 0 or ref.gamma == 0.0:
        g = float(np.linalg.norm(D, 2)) if D.size else 0.0
        cert = _certificate("H-infinity norm (BRL)", timer, settings, 0.0, g, g, ref.gamma,
                            ref.spectral_radius, {})
        return NormLMI(g, cert)
    # Normalize the output so that gamma is O(1): the margin eps is then relative.
    s = 1.0 / ref.gamma
    C, D = s * C, s * D
    eps = settings.eps

    # variables
    P = cp.Variable((n, n), symmetric=True, name="P")
    gamma = cp.Variable(name="gamma")
    # constraints: BRL in Schur form
    t = time.perf_counter()
    Z = np.zeros
    brl = cp.bmat([
        [-P, P @ A, P @ B, Z((n, p))],
        [A.T @ P, -P, Z((n, m)), C.T],
        [B.T @ P, Z((m, n)), -gamma * np.eye(m), D.T],
        [Z((p, n)), C, D, -gamma * np.eye(p)],
    ])
    k = brl.shape[0]
    cons = [_sym(brl) << -eps * np.eye(k), P >> eps * np.eye(n)]
    prob = cp.Problem(cp.Minimize(gamma), cons)
    timer.setup += time.perf_counter() - t
    _solve(prob, "H-infinity norm by the bounded-real lemma", settings, timer,
           "check that the system is stable and well scaled, or relax tol_feas")
    g = float(gamma.value) / s
    cert = _certificate("H-infinity norm (BRL)", timer, settings, 0.0, g, g, ref.gamma,
                        ref.spectral_radius, {"P": _cond(P.value)})
    return NormLMI(g, cert)


# --------------------------------------------------------------------------------------
# (b) model matching = full-information H-infinity control
# --------------------------------------------------------------------------------------

def joint_realization(T1: ct.StateSpace, T2: ct.StateSpace) -> ct.StateSpace:
    """Block realization of ``[T1 T2]`` (states of ``T1`` then ``T2``)."""
    A1, B1, C1, D1 = ss_data(T1)
    A2, B2, C2, D2 = ss_data(T2)
    if D1.shape[0] != D2.shape[0]:
        raise ValueError(f"T1 has {D1.shape[0]} outputs, T2 has {D2.shape[0]}")
    return ss(sla.block_diag(A1, A2), sla.block_diag(B1, B2), np.hstack([C1, C2]),
              np.hstack([D1, D2]), T1.dt)


def _duplication(n: int) -> Array:
    """``Dm`` with ``vec(R) = Dm @ x`` (column-major ``vec``) for ``x`` the lower-triangular entries of a symmetric ``R``."""
    i, j = np.tril_indices(n)
    Dm = np.zeros((n * n, i.size))
    k = np.arange(i.size)
    Dm[i + n * j, k] = 1.0
    Dm[j + n * i, k] = 1.0
    return Dm


class _Elimination:
    """The full-information H-infinity condition with the gains eliminated, on fixed data.

    Data: ``x+ = A x + B1 w + B2 u``, ``z = C1 x + D11 w + D12 u`` with ``[B2; D12]``
    orthonormal columns (normalized decision input) and ``z`` scaled so that ``u = 0`` gives
    a level ``<= 1``. With ``W`` an orthonormal basis of ``ker [B2' D12']`` the projection
    lemma removes ``(Kx, Kw)`` from the dual bounded-real lemma of the closed loop
    (Gahinet & Apkarian 1994, state-feedback case): the level ``gamma`` is achievable iff
    some symmetric ``R >> 0`` (``R = P^{-1}``) satisfies::

        L(R, gamma) = [ W' ([A; C1] R [A; C1]' - [I; 0] R [I; 0]' - gamma [0; I][0; I]') W   W' [B1; D11] ]
                      [ [B1; D11]' W                                                       -gamma I     ] << 0 .

    ``L`` is assembled in numpy as one dense affine map of the ``n (n + 1) / 2`` free entries
    of ``R`` (and ``gamma``), so cvxpy compiles a single matrix product instead of many
    block expressions. The LMI has size ``n + p - q + m`` instead of the ``2 n + p + m`` of
    the BRL with the gains kept, and no gain variables.

    Two problems on the same data, each compiled on first use:

    * ``opt``: ``min gamma`` s.t. ``L(R, gamma) << -eps I``, ``eps I << R << b I``
      (``b`` a Parameter: on singular problems ``R`` grows without bound towards the
      infimum, and the bound keeps the SDP bounded);
    * ``center``: at the level ``gamma_b`` (Parameter) ``max t`` s.t.
      ``L(R, gamma_b) << -t I``, ``t I << R << x_max I``: an interior ``R`` with the
      smallest spread the level allows. Small eigenvalues of ``R`` (large ``P``) are what
      make the gains large, so this is the conditioning objective of the back-off.
    """

    def __init__(self, A, B1, B2, C1, D11, D12, eps: float):
        n, m, q, p = A.shape[0], B1.shape[1], B2.shape[1], C1.shape[0]
        self.n, self.eps = n, eps
        W = sla.null_space(np.hstack([B2.T, D12.T]))
        k1 = W.shape[1]
        k = k1 + m
        self.k = k
        U = W.T @ np.vstack([A, C1])                    # k1 x n
        V = W[:n].T                                      # k1 x n
        Ez = W[n:].T                                     # k1 x p
        Bw = W.T @ np.vstack([B1, D11])                  # k1 x m
        Dm = _duplication(n)
        F = np.zeros((k * k, Dm.shape[1]))
        tl = (np.arange(k1)[:, None] + k * np.arange(k1)[None, :]).ravel(order="F")
        F[tl] = (np.kron(U, U) - np.kron(V, V)) @ Dm
        Gg = np.zeros((k, k))
        Gg[:k1, :k1] = -Ez @ Ez.T
        Gg[k1:, k1:] = -np.eye(m)
        G0 = np.zeros((k, k))
        G0[:k1, k1:] = Bw
        G0[k1:, :k1] = Bw.T
        self._F, self._Fg, self._F0, self._Dm = F, Gg.ravel(order="F"), G0.ravel(order="F"), Dm
        # variables and parameters
        self.x = cp.Variable(Dm.shape[1], name="R_entries")
        self.gamma = cp.Variable(name="gamma")
        self.t = cp.Variable(name="t")
        self.b = cp.Parameter(nonneg=True, name="b_opt")
        self.gamma_b = cp.Parameter(nonneg=True, name="gamma_b")
        self.x_max = cp.Parameter(nonneg=True, name="x_max")
        self._opt = self._center = None

    def _L(self, g):
        return cp.reshape(self._F @ self.x + self._Fg * g + self._F0, (self.k, self.k), order="F")

    def _R(self):
        return cp.reshape(self._Dm @ self.x, (self.n, self.n), order="F")

    @property
    def opt(self) -> cp.Problem:
        if self._opt is None:
            I_k, I_n, R = np.eye(self.k), np.eye(self.n), self._R()
            self._opt = cp.Problem(cp.Minimize(self.gamma), [
                -self._L(self.gamma) >> self.eps * I_k,
                R >> self.eps * I_n,
                R << self.b * I_n,
            ])
        return self._opt

    @property
    def center(self) -> cp.Problem:
        if self._center is None:
            I_k, I_n, R = np.eye(self.k), np.eye(self.n), self._R()
            self._center = cp.Problem(cp.Maximize(self.t), [
                -self._L(self.gamma_b) >> self.t * I_k,
                R >> self.t * I_n,
                R << self.x_max * I_n,
            ])
        return self._center

    def R_value(self) -> Array | None:
        if self.x.value is None:
            return None
        R = (self._Dm @ self.x.value).reshape(self.n, self.n, order="F")
        return 0.5 * (R + R.T)


def _fi_gain(A, B1, B2, C1, D11, D12, R, g):
    """Gains of ``u = Kx x + Kw w`` minimizing ``|x+|_P^2 + |z|^2 / g`` pointwise, ``P = R^{-1}``.

    The BRL of the closed loop at level ``g`` is ``|x+|_P^2 - |x|_P^2 + |z|^2/g - g |w|^2 < 0``
    for all ``(x, w) != 0``; it holds for some gains iff it holds for the pointwise minimizer
    over ``u`` (a convex quadratic, ``[B2; D12]`` of full column rank), and the elimination
    LMI at ``R`` is exactly that condition. So this is a certified controller for every
    ``R`` feasible in :class:`_Elimination`, with no further SDP.
    """
    c = sla.cho_factor(R)
    n = A.shape[0]
    PB2 = sla.cho_solve(c, B2)                       # P B2
    Muu = B2.T @ PB2 + D12.T @ D12 / g
    Mux = PB2.T @ np.hstack([A, B1]) + D12.T @ np.hstack([C1, D11]) / g
    K = -np.linalg.solve(0.5 * (Muu + Muu.T), Mux)
    return K[:, :n], K[:, n:]


MM_FORMULATION = (
    "full-information H-infinity control on a balanced minimal joint realization of [T1 T2]; "
    "elimination LMI in the dual Lyapunov matrix R (Gahinet-Apkarian), optimal level with "
    "re-coordination x = T x~ (T T' = R), centered R at the backed-off level, gains "
    "u = Kx x + Kw w in closed form (pointwise minimizer of the BRL quadratic form)"
)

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
#: Re-coordination passes of the optimal-level SDP at most.
MAX_RECOORDINATIONS = 5
#: The optimal-level solve counts as well conditioned when ``cond(R)`` is below this.
COND_R_OK = 1e4
#: Back-offs ``delta`` of the design level ``gamma_opt (1 + delta)`` are raised while the
#: normalized gain ``||[Kx Kw]||`` (balanced states, orthonormal decision input, ``z``
#: scaled so that ``Q = 0`` has level 1) exceeds this.
GAIN_OK = 1e3


def model_matching(
    T1: ct.StateSpace,
    T2: ct.StateSpace,
    *,
    side: str = "right",
    target_gamma: float | None = None,
    joint: ct.StateSpace | None = None,
    settings: SolverSettings = DEFAULT_SETTINGS,
    problem: str = "H-infinity model matching",
) -> ModelMatching:
    """``min_{Q in RH_inf} ||T1 + T2 Q||_inf`` (``side="right"``) or ``||T1 + Q T2||_inf`` (``"left"``).

    Solved as full-information H-infinity control (module docstring) on a balanced,
    minimal joint realization of ``[T1 T2]`` (resp. of ``[T1^T T2^T]`` for the left version,
    which is the right version of the transposed problem), by the elimination LMI of
    :class:`_Elimination` in the dual Lyapunov variable ``R`` alone:

    1. *Optimal level.* ``min gamma`` with ``R`` bounded by ``R_BOUND``. After each solve the
       state coordinates are changed to ``x = T x~`` with ``T T' = R`` (so the next solve has
       ``R~ ~ I``) until a solve is 'optimal' with the bound inactive and ``cond(R~)`` below
       ``COND_R_OK`` (at most ``MAX_RECOORDINATIONS`` passes; an 'optimal_inaccurate'
       intermediate solve only supplies coordinates). Balancing alone leaves ``R`` with a
       spread like ``1/hsv_min^2``; singular problems need ``R`` unbounded.
    2. *Design level and centering.* At ``gamma_b = gamma_opt (1 + delta)`` (or at
       ``target_gamma``) the centered ``R`` (largest ``lambda_min(R)`` and LMI margin under
       ``R << x_max I``) gives the gains in closed form (:func:`_fi_gain`):
       ``Q = (A + B2 Kx, B1 + B2 Kw, Kx, Kw)``. ``delta`` runs through ``settings.backoff``,
       10x, 100x, ... up to ``settings.backoff_max``; it is raised while the design fails
       its checks or its normalized gain exceeds ``GAIN_OK`` (near-singular problems, where
       the infimum needs ``||Kx|| -> infinity``; a level within ``backoff_max`` of the
       infimum has bounded gains).
    3. *Checks.* ``Q`` Schur, and ``||T1 + T2 Q||_inf`` recomputed on the *given*
       realizations by :func:`cpsdesign.norms.hinf_norm` must not exceed ``gamma_b`` beyond
       ``1e-6`` relative. The certificate records the passes, the back-off, condition
       numbers and gain norms.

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
    timer = _Timer()
    if side not in ("right", "left"):
        raise ValueError("side must be 'right' or 'left'")
    _require_stable(T1, f"{problem}: T1")
    _require_stable(T2, f"{problem}: T2")
    dt = T1.dt
    if side == "left":
        T1r, T2r = transpose(T1), transpose(T2)
    else:
        T1r, T2r = T1, T2
    p, m = ss_data(T1r)[3].shape
    q = ss_data(T2r)[3].shape[1]

    def closed(Qr: ct.StateSpace) -> ct.StateSpace:
        # T1 + T2 Q (or T1 + Q T2) on the caller's realizations: the independent check.
        if side == "right":
            return ct.parallel(T1, ct.series(Qr, T2))
        Ql = transpose(Qr)
        return ct.parallel(T1, ct.series(T2, Ql))

    g_T1 = hinf_norm(T1).gamma
    J = joint if joint is not None else joint_realization(T1r, T2r)
    Jb, hsv = balanced_minimal(J, rtol=HSV_RTOL)
    A, B, C, D = ss_data(Jb)
    n = A.shape[0]
    B1, B2u = B[:, :m], B[:, m:]
    # Normalized decision input: [B2; D12] = U S V', u = V S^{-1} u~ (orthonormal columns);
    # directions of u with no effect are dropped.
    s = 1.0 / g_T1 if g_T1 > 0.0 else 1.0
    C1, D11, D12u = s * C, s * D[:, :m], s * D[:, m:]
    sv, Vt = (np.linalg.svd(np.vstack([B2u, D12u]), full_matrices=False)[1:]
              if q else (np.zeros(0), np.zeros((0, 0))))
    r = int(np.count_nonzero(sv > 1e-10 * sv[0])) if sv.size and sv[0] > 0 else 0
    if g_T1 == 0.0 or r == 0:
        # Q = 0 is optimal (T1 = 0), or T2 = 0.
        Qr = static_gain(np.zeros((q, m)), dt)
        cert = _certificate(problem, timer, settings, 0.0, g_T1, g_T1, g_T1, 0.0, {},
                            formulation="trivial: Q = 0 is optimal (T1 = 0 or T2 = 0)")
        return ModelMatching(Qr if side == "right" else transpose(Qr), g_T1,
                             np.zeros((q, n)), np.zeros((q, m)), cert)
    Tu = Vt[:r].T / sv[:r]                                    # u = Tu u~
    if n == 0:
        # Static T1, T2: Q = -D2^+ D1 attains the Parrott bound sigma_max((I - D2 D2^+) D1).
        Kw = -np.linalg.pinv(D12u, rcond=1e-10) @ D11
        Qr = static_gain(Kw, dt)
        g_ver = hinf_norm(closed(Qr)).gamma
        cert = _certificate(problem, timer, settings, 0.0, g_ver, g_ver, g_ver, 0.0,
                            {"|Kw|": float(np.linalg.norm(Kw, 2))},
                            formulation="static T1, T2: closed form Q = -D2^+ D1 (Parrott)")
        return ModelMatching(Qr if side == "right" else transpose(Qr), g_ver,
                             np.zeros((q, 0)), Kw, cert)
    B2, D12 = B2u @ Tu, D12u @ Tu
    eps = settings.eps
    notes: list[str] = []
    hint = ("the problem may be badly scaled or at the limit of solvability; try "
            "SolverSettings(tol_feas=1e-7, tol_gap_abs=1e-7, tol_gap_rel=1e-7) or a larger "
            "backoff_max, give a target_gamma above the optimum, or check that T1, T2 are "
            "stable with a margin")

    def build(T: Array) -> tuple[_Elimination, tuple]:
        Ti = np.linalg.inv(T)
        data = (Ti @ A @ T, Ti @ B1, Ti @ B2, C1 @ T, D11, D12)
        t0 = time.perf_counter()
        el = _Elimination(*data, eps)
        timer.setup += time.perf_counter() - t0
        return el, data

    def root(R: Array) -> Array:
        w, V = np.linalg.eigh(R)
        w = np.clip(w, 1e-12 * w.max(), None)
        return V * np.sqrt(w)

    # (1) optimal level, re-coordinating on R
    T = np.eye(n)
    el, data = build(T)
    el.b.value = R_BOUND
    g_opt = R_opt = None
    status = ""
    passes = 0
    g_change = np.nan
    for it in range(MAX_RECOORDINATIONS + 1):
        passes += 1
        try:
            status = _solve(el.opt, f"{problem} (optimal level)", settings, timer, hint,
                            accept=(cp.OPTIMAL, cp.OPTIMAL_INACCURATE))
        except SolverError as exc:
            # Clarabel's NumericalError (cvxpy: 'failed') on a badly scaled first pass: a
            # smaller bound of R is better conditioned; its R still gives coordinates
            if el.b.value <= R_BOUND_SAFE or it == MAX_RECOORDINATIONS:
                raise
            notes.append(f"pass {it + 1}: {exc.status}; R bound lowered to {R_BOUND_SAFE:g}")
            el.b.value = R_BOUND_SAFE
            continue
        R = el.R_value()
        wR = np.linalg.eigvalsh(R) if R is not None and np.all(np.isfinite(R)) else None
        if wR is None or wR[-1] <= 0.0:
            raise SolverError(f"{problem} (optimal level)", SOLVER, status, hint)
        active = wR[-1] > 0.5 * float(el.b.value)
        cond_R = wR[-1] / wR[0] if wR[0] > 0.0 else np.inf
        if status == cp.OPTIMAL and not active:
            g_new = float(el.gamma.value)
            converged = g_opt is not None and abs(g_new - g_opt) <= LEVEL_RTOL * abs(g_new)
            g_change = abs(g_new - g_opt) / abs(g_new) if g_opt is not None and g_new else np.nan
            g_opt, R_opt = g_new, R
            if cond_R < COND_R_OK or converged:
                break
        if it == MAX_RECOORDINATIONS:
            break
        Tn = root(R)
        T = T @ Tn
        if R_opt is not None:
            # keep the best optimal-level R in the current coordinates (R~ = Tn^-1 R Tn^-T)
            R_opt = np.linalg.solve(Tn, np.linalg.solve(Tn, R_opt).T)
            R_opt = 0.5 * (R_opt + R_opt.T)
        notes.append(f"pass {it + 1}: {status}, gamma {float(el.gamma.value) / s:.10g}, "
                     f"eig(R) in [{wR[0]:.3g}, {wR[-1]:.3g}]"
                     f"{' (bound active)' if active else ''}; new coordinates x = T x~, T T' = R")
        el, data = build(T)
        el.b.value = R_BOUND_NEXT
    if g_opt is None:
        raise SolverError(f"{problem} (optimal level)", SOLVER, status, hint)
    if it == MAX_RECOORDINATIONS and not (g_change <= LEVEL_RTOL):
        notes.append(f"optimal level after {passes} passes; last relative change "
                     f"{g_change:.3g} (not below {LEVEL_RTOL:g})")
    Ti = np.linalg.inv(T)

    # (2) design level, centered R, closed-form gains; (3) checks
    el.x_max.value = 10.0 * float(np.linalg.eigvalsh(R_opt)[-1])

    def attempt(g_b: float, delta: float):
        el.gamma_b.value = g_b
        try:
            _solve(el.center, f"{problem} (centered design)", settings, timer, hint)
        except SolverError as exc:
            return None, f"backoff {delta:.3g}: centering {exc.status}", exc
        tc = float(el.t.value)
        if not tc > 0.0:
            return None, f"backoff {delta:.3g}: centered margin {tc:.3g} <= 0", None
        Rc = el.R_value()
        try:
            Kx_t, Kw_n = _fi_gain(*data, Rc, g_b)
        except (np.linalg.LinAlgError, sla.LinAlgError):
            return None, f"backoff {delta:.3g}: centered R not positive definite", None
        Kx_n = Kx_t @ Ti                               # balanced coordinates, normalized u~
        gain = float(np.linalg.norm(np.hstack([Kx_n, Kw_n]), 2))
        Kx, Kw = Tu @ Kx_n, Tu @ Kw_n                  # caller's u
        Qr = ss(A + B2u @ Kx, B1 + B2u @ Kw, Kx, Kw, dt)
        rho_Q = spectral_radius(Qr.A)
        if rho_Q > 1.0 - SCHUR_MARGIN:
            return None, f"backoff {delta:.3g}: Q has spectral radius {rho_Q:.12g}", None
        g_ver = hinf_norm(closed(Qr)).gamma
        if g_ver > (g_b / s) * (1.0 + 1e-6):
            return None, (f"backoff {delta:.3g}: verified gamma {g_ver:.9g} > LMI level "
                          f"{g_b / s:.9g}"), None
        cond = {"R": _cond(Rc), "T": _cond(T), "|K|_normalized": gain,
                "|Kx|": float(np.linalg.norm(Kx, 2)) if Kx.size else 0.0,
                "|Kw|": float(np.linalg.norm(Kw, 2)) if Kw.size else 0.0,
                "margin_t": tc, "hsv_ratio": float(hsv[n - 1] / hsv[0]) if n else 1.0,
                "optimal_level_passes": float(passes)}
        if np.isfinite(g_change):
            cond["optimal_level_last_change"] = float(g_change)
        return (Qr, g_ver, Kx, Kw, g_b, delta, rho_Q, cond, gain), "", None

    def ladder(target):
        deltas, d = [], settings.backoff
        for _ in range(settings.backoff_tries):
            deltas.append(min(d, settings.backoff_max))
            if d >= settings.backoff_max:
                break
            d *= 10.0
        found, failures, last_exc = [], [], None
        for delta in deltas:
            g_b = g_opt * (1.0 + delta)
            if target is not None:
                g_b = max(target * s, g_b)
            eff = delta if g_b == g_opt * (1.0 + delta) or g_opt <= 0 else g_b / g_opt - 1.0
            cand, why, exc = attempt(g_b, eff)
            last_exc = exc or last_exc
            if cand is None:
                failures.append(why)
            elif target is not None and cand[1] > target * (1.0 + 1e-9):
                failures.append(f"backoff {delta:.3g}: gamma {cand[1]:.9g} above target")
            else:
                found.append(cand)
                if cand[-1] <= GAIN_OK:
                    break
                failures.append(f"backoff {delta:.3g}: normalized gain {cand[-1]:.3g} > "
                                f"{GAIN_OK:g}, backing off further")
            if target is not None and g_b == target * s:
                break
        return found, failures, last_exc

    target_infeasible = target_gamma is not None and target_gamma * s < g_opt * (1.0 - 1e-6)
    found, failures, last_exc = ladder(None if target_infeasible else target_gamma)
    if target_infeasible:
        best = min(c[1] for c in found) if found else g_opt / s
        raise InfeasibleError(problem, float(target_gamma), best)
    if not found:
        if last_exc is not None and len(failures) == sum("centering" in f for f in failures):
            raise SolverError(f"{problem} (centered design)", SOLVER, last_exc.status,
                              hint + f"; attempts: {'; '.join(failures)}")
        raise DesignError(
            f"{problem}: no reconstructed Q passed its checks ({'; '.join(failures)}); "
            "the problem is probably singular at its optimum -- try a target_gamma above "
            f"the optimal level {g_opt / s:.9g} or a larger backoff_max"
        )
    Qr, g_ver, Kx, Kw, g_b, delta, rho_Q, cond, gain = min(found, key=lambda c: c[-1]) \
        if all(c[-1] > GAIN_OK for c in found) else found[-1]
    notes.extend(failures)
    notes.append(f"design at backoff {delta:.3g} (normalized gain {gain:.3g})")
    Q = Qr if side == "right" else transpose(Qr)
    cert = _certificate(problem, timer, settings, delta, g_opt / s, g_b / s, g_ver, rho_Q,
                        cond, formulation=MM_FORMULATION, notes=notes)
    return ModelMatching(Q, g_ver, Kx, Kw, cert)


# --------------------------------------------------------------------------------------
# (c) general output feedback: elimination LMIs (Gahinet & Apkarian 1994)
# --------------------------------------------------------------------------------------

def _split(P: ct.StateSpace, n_u: int, n_y: int):
    A, B, C, D = ss_data(P)
    m1, p1 = B.shape[1] - n_u, C.shape[0] - n_y
    if m1 < 0 or p1 < 0:
        raise ValueError(f"plant has {B.shape[1]} inputs / {C.shape[0]} outputs; "
                         f"n_u={n_u}, n_y={n_y} do not fit")
    return (A, B[:, :m1], B[:, m1:], C[:p1], C[p1:], D[:p1, :m1], D[:p1, m1:],
            D[p1:, :m1], D[p1:, m1:])


def lft_closed_loop(P: ct.StateSpace, K: ct.StateSpace, n_u: int, n_y: int) -> ct.StateSpace:
    """Lower LFT ``w -> z`` of the plant ``P`` (inputs ``[w; u]``, outputs ``[z; y]``) and ``u = K y``.

    The algebraic loop ``y = ... + D22 u``, ``u = ... + Dk y`` is solved exactly
    (``I - D22 Dk`` must be invertible). States: plant's, then controller's.
    """
    A, B1, B2, C1, C2, D11, D12, D21, D22 = _split(P, n_u, n_y)
    Ak, Bk, Ck, Dk = ss_data(K)
    n, nk = A.shape[0], Ak.shape[0]
    E = np.linalg.inv(np.eye(n_y) - D22 @ Dk)
    # y = E (C2 x + D22 Ck xk + D21 w);  u = Ck xk + Dk y
    Yx, Yk, Yw = E @ C2, E @ D22 @ Ck, E @ D21
    Ux, Uk, Uw = Dk @ Yx, Ck + Dk @ Yk, Dk @ Yw
    Acl = np.block([[A + B2 @ Ux, B2 @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    Bcl = np.vstack([B1 + B2 @ Uw, Bk @ Yw])
    Ccl = np.hstack([C1 + D12 @ Ux, D12 @ Uk])
    Dcl = D11 + D12 @ Uw
    return ss(Acl.reshape(n + nk, n + nk), Bcl.reshape(n + nk, -1), Ccl.reshape(C1.shape[0], n + nk),
              Dcl, P.dt)


def _null(M: Array) -> Array:
    return sla.null_space(M) if M.size else np.eye(M.shape[1])


def hinf_syn(
    P: ct.StateSpace,
    n_u: int,
    n_y: int,
    *,
    settings: SolverSettings = OUTPUT_FEEDBACK_SETTINGS,
    problem: str = "H-infinity output-feedback synthesis",
) -> HinfSynthesis:
    """Full-order discrete H-infinity output-feedback controller ``u = K y`` by elimination LMIs.

    Plant ``P``: ``x+ = A x + B1 w + B2 u``, ``z = C1 x + D11 w + D12 u``,
    ``y = C2 x + D21 w + D22 u`` (last ``n_u`` inputs, last ``n_y`` outputs). With
    ``N_R`` a basis of ``ker [B2' D12']`` and ``N_S`` of ``ker [C2 D21]`` the level
    ``gamma`` is achievable iff there are symmetric ``R, S`` with (Gahinet & Apkarian 1994)::

        diag(N_R, I)' [ A R A' - R   A R C1'              B1  ]
                      [ C1 R A'      -gamma I + C1 R C1'  D11 ] diag(N_R, I) << 0,
                      [ B1'          D11'                 -gamma I ]

        diag(N_S, I)' [ A' S A - S   A' S B1              C1' ]
                      [ B1' S A      -gamma I + B1' S B1  D11'] diag(N_S, I) << 0,
                      [ C1           D11                  -gamma I ]

        [ R  I ; I  S ] >> 0 .

    Steps: (1) minimize ``gamma``; (2) at ``gamma_b = gamma_opt (1 + backoff)`` maximize the
    margin ``t`` of ``[R I; I S] >> t I`` with ``R, S`` bounded (well-conditioned
    ``I - S R``); (3) rebuild the closed-loop Lyapunov matrix ``X_cl = [S N; N' X22]``
    (``N M' = I - S R``) and solve the BRL, now an LMI in the controller matrices
    ``[Ak Bk; Ck Dk]``, for the least level. ``D22 != 0`` by loop shifting:
    ``K = K0 (I + D22 K0)^{-1}`` for the controller ``K0`` of the plant with ``D22 = 0``.
    The closed loop is re-formed from ``P`` and ``K`` (:func:`lft_closed_loop`), tested
    for stability and its norm recomputed by :func:`cpsdesign.norms.hinf_norm`.

    Raises
    ------
    DesignError
        If no backed-off controller passes the checks.
    SolverError
        If Clarabel does not return 'optimal'.
    """
    timer = _Timer()
    A, B1, B2, C1, C2, D11, D12, D21, D22 = _split(P, n_u, n_y)
    n, m1, p1 = A.shape[0], B1.shape[1], C1.shape[0]
    dt = P.dt
    eps = settings.eps
    # Scaling: diagonal state balancing of A, and z, w scaled to unit data norms.
    _, (scl, _perm) = sla.matrix_balance(A, permute=False, separate=True)
    T, Ti = np.diag(scl), np.diag(1.0 / scl)
    A, B1, B2, C1, C2 = Ti @ A @ T, Ti @ B1, Ti @ B2, C1 @ T, C2 @ T
    s_z = 1.0 / max(np.linalg.norm(np.hstack([C1, D11, D12]), 2), 1e-300)
    s_w = 1.0 / max(np.linalg.norm(np.vstack([B1, D11, D21]), 2), 1e-300)
    C1, D11, D12 = s_z * C1, s_z * D11, s_z * D12
    B1, D11, D21 = s_w * B1, s_w * D11, s_w * D21
    s = s_z * s_w                       # gamma_scaled = s * gamma

    t0 = time.perf_counter()
    N_R = sla.block_diag(_null(np.hstack([B2.T, D12.T])), np.eye(m1))
    N_S = sla.block_diag(_null(np.hstack([C2, D21])), np.eye(p1))
    # variables
    R = cp.Variable((n, n), symmetric=True, name="R")
    S = cp.Variable((n, n), symmetric=True, name="S")
    gamma = cp.Variable(name="gamma")
    gamma_b = cp.Parameter(nonneg=True, name="gamma_b")
    rho = cp.Parameter(nonneg=True, name="rho")
    tm = cp.Variable(name="t")

    def lmi_R(g):
        inner = cp.bmat([
            [A @ R @ A.T - R, A @ R @ C1.T, B1],
            [C1 @ R @ A.T, -g * np.eye(p1) + C1 @ R @ C1.T, D11],
            [B1.T, D11.T, -g * np.eye(m1)],
        ])
        return _sym(N_R.T @ inner @ N_R)

    def lmi_S(g):
        inner = cp.bmat([
            [A.T @ S @ A - S, A.T @ S @ B1, C1.T],
            [B1.T @ S @ A, -g * np.eye(m1) + B1.T @ S @ B1, D11.T],
            [C1, D11, -g * np.eye(p1)],
        ])
        return _sym(N_S.T @ inner @ N_S)

    coupling = cp.bmat([[R, np.eye(n)], [np.eye(n), S]])
    I_R, I_S, I_2n = np.eye(N_R.shape[1]), np.eye(N_S.shape[1]), np.eye(2 * n)
    rho1 = cp.Parameter(nonneg=True, name="rho_1")
    # (1) optimal level; R, S bounded (the central path otherwise drifts to huge R, S along
    # directions that do not improve gamma); the bound is raised if it is active
    opt = cp.Problem(cp.Minimize(gamma), [
        lmi_R(gamma) << -eps * I_R, lmi_S(gamma) << -eps * I_S,
        _sym(coupling) >> eps * I_2n,
        R << rho1 * np.eye(n), S << rho1 * np.eye(n),
    ])
    # (2) centered (R, S) at the backed-off level: one margin t for the two projected
    # LMIs and for R - t I >= S^{-1}; a solution at margin ~eps would leave the
    # reconstruction LMI (3) with margin ~eps, and a small R - S^{-1} makes I - X Y singular
    coupling_t = cp.bmat([[R - tm * np.eye(n), np.eye(n)], [np.eye(n), S]])
    center = cp.Problem(cp.Maximize(tm), [
        lmi_R(gamma_b) << -tm * I_R, lmi_S(gamma_b) << -tm * I_S,
        _sym(coupling_t) >> eps * I_2n,
        R << rho * np.eye(n), S << rho * np.eye(n),
    ])
    # (3) controller for fixed (X, Y) = (R, S): the change-of-variables form of the
    # closed-loop BRL (congruence with diag(Pi, Pi, I, I), X_cl Pi = [I Y; 0 N']),
    # affine in (A_h, B_h, C_h, D_h) and conditioned like R and S, not like X_cl
    Xp = cp.Parameter((n, n), symmetric=True, name="X")
    Yp = cp.Parameter((n, n), symmetric=True, name="Y")
    Ah = cp.Variable((n, n), name="A_hat")
    Bh = cp.Variable((n, n_y), name="B_hat")
    Ch = cp.Variable((n_u, n), name="C_hat")
    Dh = cp.Variable((n_u, n_y), name="D_hat")
    t_cl = cp.Variable(name="t_cl")
    I_n = np.eye(n)
    XY = cp.bmat([[Xp, I_n], [I_n, Yp]])
    AA = cp.bmat([[A @ Xp + B2 @ Ch, A + B2 @ Dh @ C2], [Ah, Yp @ A + Bh @ C2]])
    BB = cp.vstack([B1 + B2 @ Dh @ D21, Yp @ B1 + Bh @ D21])
    CC = cp.hstack([C1 @ Xp + D12 @ Ch, C1 + D12 @ Dh @ C2])
    DD = D11 + D12 @ Dh @ D21
    Zr = np.zeros
    brl_cv = cp.bmat([
        [XY, AA, BB, Zr((2 * n, p1))],
        [AA.T, XY, Zr((2 * n, m1)), CC.T],
        [BB.T, Zr((m1, 2 * n)), gamma_b * np.eye(m1), DD.T],
        [Zr((p1, 2 * n)), CC, DD, gamma_b * np.eye(p1)],
    ])
    # at the level gamma_b, maximize the margin t of the LMI (minimizing the level instead is
    # degenerate: the optimum sits on the boundary where the controller is not unique)
    k_cv = brl_cv.shape[0]
    ctrl = cp.Problem(cp.Maximize(t_cl), [_sym(brl_cv) >> t_cl * np.eye(k_cv),
                                          t_cl <= 1.0])
    timer.setup += time.perf_counter() - t0

    hint = ("check stabilizability of (A, B2) and detectability of (C2, A); try a larger "
            "backoff or relax tol_feas")
    rho1.value = 1e4
    for _ in range(4):
        _solve(opt, f"{problem} (optimal level)", settings, timer, hint)
        rho_opt = max(float(np.linalg.eigvalsh(R.value).max()),
                      float(np.linalg.eigvalsh(S.value).max()))
        if rho_opt < 0.9 * rho1.value:
            break
        rho1.value *= 100.0
    g_opt = float(gamma.value)

    # The reconstruction needs more room than model matching: start at 10x the back-off.
    backoff, failures = 10.0 * settings.backoff, []
    for _ in range(settings.backoff_tries + 1):
        gamma_b.value = g_opt * (1.0 + backoff)
        rho.value = 2.0 * max(rho_opt, 1.0)
        try:
            _solve(center, f"{problem} (centered R, S)", settings, timer, hint)
            Rv, Sv = 0.5 * (R.value + R.value.T), 0.5 * (S.value + S.value.T)
            Xp.value, Yp.value = Rv, Sv
            _solve(ctrl, f"{problem} (controller reconstruction)", settings, timer, hint)
        except SolverError as exc:
            # near the optimum the reconstruction SDPs are nearly infeasible: back off more
            failures.append(f"backoff {backoff:g}: {exc.status}")
            backoff *= 10.0
            continue
        # M N' = I - X Y, balanced split by the SVD
        U, sig, Vt = np.linalg.svd(np.eye(n) - Rv @ Sv)
        Mm, Nm = U * np.sqrt(sig), Vt.T * np.sqrt(sig)
        cond = {"I-XY": _cond(np.eye(n) - Rv @ Sv), "X": _cond(Rv), "Y": _cond(Sv)}
        Dk = Dh.value
        Ck = np.linalg.solve(Mm, (Ch.value - Dk @ C2 @ Rv).T).T          # (C_h - Dk C2 X) M^-T
        Bk = np.linalg.solve(Nm, Bh.value - Sv @ B2 @ Dk)
        rest = (Ah.value - Nm @ Bk @ C2 @ Rv - Sv @ B2 @ Ck @ Mm.T
                - Sv @ (A + B2 @ Dk @ C2) @ Rv)
        Ak = np.linalg.solve(Nm, np.linalg.solve(Mm, rest.T).T)
        cond["|Omega|"] = float(np.linalg.norm(np.block([[Ak, Bk], [Ck, Dk]]), 2))
        # undo the scalings: w, z and the plant state were scaled; the controller state is
        # its own, and u, y are unscaled, so (Ak, Bk, Ck, Dk) need no change
        K0 = ss(Ak, Bk, Ck, Dk, dt)
        if np.any(D22):
            Sd = np.eye(n_u) + Dk @ D22
            if np.linalg.cond(Sd) > 1e12:
                failures.append(f"backoff {backoff:g}: loop shift ill-posed")
                backoff *= 10.0
                continue
            K = ct.feedback(K0, static_gain(D22, dt), sign=-1)
            K = ss(*ss_data(K), dt)
        else:
            K = K0
        cl = lft_closed_loop(P, K, n_u, n_y)
        rho_cl = spectral_radius(cl.A)
        if rho_cl > 1.0 - SCHUR_MARGIN:
            failures.append(f"backoff {backoff:g}: closed loop spectral radius {rho_cl:.12g}")
        else:
            g_ver = hinf_norm(cl).gamma
            if g_ver <= float(gamma_b.value) / s * (1.0 + 1e-6):
                cert = _certificate(problem, timer, settings, backoff, g_opt / s,
                                    float(gamma_b.value) / s, g_ver, rho_cl, cond)
                return HinfSynthesis(K, g_ver, cl, cert)
            failures.append(f"backoff {backoff:g}: verified gamma {g_ver:.9g} > LMI level "
                            f"{float(gamma_b.value) / s:.9g}")
        backoff *= 10.0
    raise DesignError(f"{problem}: no reconstructed controller passed its checks "
                      f"({'; '.join(failures)})")


# --------------------------------------------------------------------------------------
# Riccati cross-check (tests and benchmarks only)
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RiccatiReference:
    """Result of :func:`riccati_hinf_bisection`.

    Attributes
    ----------
    gamma : float or None
        Best *validated* level: the recomputed closed-loop norm of the best SB10DD controller
        that stabilizes the loop; ``None`` when no SB10DD controller validated.
    level : float or None
        The SB10DD ``gamma`` argument that produced it.
    K : control.StateSpace or None
    calls, rejected : int
        SB10DD calls, and controllers SB10DD returned that failed validation.
    time : float
        Seconds.
    """

    gamma: float | None
    level: float | None
    K: ct.StateSpace | None
    calls: int
    rejected: int
    time: float


def riccati_hinf_bisection(
    P: ct.StateSpace, n_u: int, n_y: int, *, rtol: float = 1e-7, gamma_max: float = 1e8,
    max_calls: int = 200,
) -> RiccatiReference:
    """Independent Riccati reference: slycot ``SB10DD`` with gamma bisection, every controller validated.

    A level counts as achieved only when SB10DD returns a controller whose closed loop
    (:func:`lft_closed_loop`) is stable and whose recomputed norm is at most
    ``level * (1 + 1e-6)``. SB10DD is not a safe reference on singular problems (its
    admissibility test can accept destabilizing controllers), hence the validation.
    """
    import slycot

    t0 = time.perf_counter()
    A, B, C, D = ss_data(P)
    n, m = B.shape
    p = C.shape[0]
    calls = rejected = 0
    best: tuple[float, float, ct.StateSpace] | None = None

    def attempt(g: float) -> bool:
        nonlocal calls, rejected, best
        calls += 1
        try:
            # SB10DD may overwrite its array arguments: pass copies.
            out = slycot.sb10dd(n, m, p, int(n_u), int(n_y), g, A.copy(), B.copy(), C.copy(),
                                D.copy())
        except slycot.exceptions.SlycotError:  # SB10DD's INFO > 0: level not achieved
            return False
        Ak, Bk, Ck, Dk = out[1:5]
        K = ss(Ak, Bk, Ck, Dk, P.dt)
        cl = lft_closed_loop(P, K, n_u, n_y)
        if not is_schur(cl.A):
            rejected += 1
            return False
        g_ver = hinf_norm(cl).gamma
        if g_ver > g * (1.0 + 1e-6):
            rejected += 1
            return False
        if best is None or g_ver < best[0]:
            best = (g_ver, g, K)
        return True

    hi = 1.0
    while not attempt(hi):
        hi *= 2.0
        if hi > gamma_max or calls >= max_calls:
            return RiccatiReference(None, None, None, calls, rejected, time.perf_counter() - t0)
    lo = 0.0
    while hi - lo > rtol * hi and calls < max_calls:
        mid = 0.5 * (lo + hi)
        if attempt(mid):
            hi = min(mid, best[0]) if best is not None else mid
        else:
            lo = mid
    g_best, level, K = best
    return RiccatiReference(g_best, level, K, calls, rejected, time.perf_counter() - t0)
