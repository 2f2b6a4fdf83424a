"""Solver plumbing of the LMI routes: settings, solving with status handling, certificates.

Every SDP of :mod:`cpsdesign.synthesis.lmi` is a cvxpy problem solved by Clarabel through :func:`solve`,
which accumulates the setup and solve times and iterations of one task in a :class:`Timer`
and turns any status other than the accepted ones (by default only 'optimal') into a
:class:`~cpsdesign.errors.SolverError` that says what to try. :func:`certificate` records
how a result was obtained and checked.

Strict inequalities are imposed with a margin ``eps = margin_factor * tol_feas``
(:attr:`SolverSettings.eps`, relative to the solver tolerance on data normalized to
``gamma <= 1``), written ``<< -eps * I``.

cvxpy (about 0.8 s to import) is imported where a problem is built or solved, not by
``import cpsdesign.synthesis.lmi``: commands that read a design but solve no LMI (verify, diff, report,
export) do not load it.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import control as ct
import numpy as np

from ...errors import DesignError, SolverError
from ...lti.systems import Array, is_schur, spectral_radius, ss_data

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = [
    "ANALYSIS_SETTINGS", "CERTIFIED_STATUSES", "Certificate", "DEFAULT_SETTINGS", "LARGE_ROUTES",
    "RICCATI_SOLVER", "SOLVER", "STABILIZING",
    "SolverSettings", "Timer", "backoffs", "certificate", "condition_number", "require_stable",
    "solve", "sym",
]

SOLVER = "CLARABEL"
#: The solver named by certificates of the central Riccati design (no SDP is solved there).
RICCATI_SOLVER = "scipy.linalg.solve_discrete_are"
#: Status of a certificate whose design is the central controller of a stabilizing DARE
#: solution (residual, inertia and closed-loop stability checked; :mod:`cpsdesign.synthesis.lmi.level`).
STABILIZING = "stabilizing"
#: Certificate statuses that count as success: an 'optimal' SDP, or a stabilizing DARE solution.
CERTIFIED_STATUSES = ("optimal", STABILIZING)
#: Routes of :attr:`SolverSettings.large_route`.
LARGE_ROUTES = ("riccati", "lmi")
#: cvxpy's status strings (``cvxpy.OPTIMAL``, ``cvxpy.OPTIMAL_INACCURATE``), without importing it.
OPTIMAL, OPTIMAL_INACCURATE = "optimal", "optimal_inaccurate"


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
    large_route : {"riccati", "lmi"}
        Design of model-matching problems large enough for the level-first route
        (:data:`cpsdesign.synthesis.lmi.matching.LEVEL_FIRST_MIN_STATES` states or more): the
        central full-information controller of the DARE at the backed-off level ("riccati",
        no SDP), or the elimination LMI solved once there ("lmi", an LMI certificate at the cost
        of one SDP: about 2.5 s at 27 states, 29 s at 47 on the benchmark machine). Either
        design is verified by :func:`cpsdesign.lti.norms.hinf_norm`; the other route is the fallback.
    chordal_decomposition : bool
        Clarabel's chordal decomposition of sparse PSD cones (with dual completion). Off for
        :data:`ANALYSIS_SETTINGS`: on the bounded-real LMI at tolerance 1e-9 it made the status
        depend on rounding (one random 6-state system: 'optimal' for 5 of 12 sign flips and
        1e-13 similarity transforms of its balanced realization, 12 of 12 without it).
    """

    tol_gap_abs: float = 1e-8
    tol_gap_rel: float = 1e-8
    tol_feas: float = 1e-8
    max_iter: int = 200
    margin_factor: float = 1.0
    backoff: float = 1e-6
    backoff_tries: int = 4
    backoff_max: float = 5e-4
    large_route: str = "riccati"
    chordal_decomposition: bool = True

    def __post_init__(self):
        if self.large_route not in LARGE_ROUTES:
            raise ValueError(f"large_route must be one of {LARGE_ROUTES}; found {self.large_route!r}")

    @property
    def eps(self) -> float:
        """Strictness margin ``margin_factor * tol_feas``."""
        return self.margin_factor * self.tol_feas

    def clarabel_options(self) -> dict:
        """Keyword arguments of ``cvxpy.Problem.solve`` for Clarabel."""
        return dict(tol_gap_abs=self.tol_gap_abs, tol_gap_rel=self.tol_gap_rel,
                    tol_feas=self.tol_feas, max_iter=self.max_iter,
                    chordal_decomposition_enable=self.chordal_decomposition)


DEFAULT_SETTINGS = SolverSettings()

#: Analysis (one well-posed SDP): tighter tolerances, since the margin biases gamma by about
#: ``kappa * eps`` (kappa ~ 1e2..1e3 on random systems); no chordal decomposition (its status at these
#: tolerances depended on rounding of the realization, see :class:`SolverSettings`).
ANALYSIS_SETTINGS = SolverSettings(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9, chordal_decomposition=False)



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
        Independently recomputed H-infinity norm (:func:`cpsdesign.lti.norms.hinf_norm`).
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


class Timer:
    """Accumulates setup/solve time and iterations over the solves of one task.

    Attributes
    ----------
    t0 : float
        ``time.perf_counter()`` at the start of the task.
    setup, solve : float
        Seconds of problem construction / cvxpy compilation, and of the solver.
    iterations, solves : int
        Solver iterations and number of solves so far.
    status : str
        Status of the last solve.
    """

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.setup = 0.0
        self.solve = 0.0
        self.iterations = 0
        self.solves = 0
        self.status = ""


def sym(E: cp.Expression) -> cp.Expression:
    """Symmetric part ``(E + E') / 2``, so that cvxpy accepts ``E`` in a semidefinite constraint."""
    return 0.5 * (E + E.T)


def solve(prob: cp.Problem, what: str, settings: SolverSettings, timer: Timer, hint: str,
          accept: tuple[str, ...] = (OPTIMAL,)) -> str:
    """Solve ``prob`` with Clarabel and return its status.

    Parameters
    ----------
    prob : cvxpy.Problem
    what : str
        What is being solved (for the error message).
    settings : SolverSettings
    timer : Timer
        Receives the setup and solve time, the iterations and the status.
    hint : str
        What to try when the solve fails (carried by the error).
    accept : tuple of str
        Statuses that count as success (default: only 'optimal').

    Raises
    ------
    SolverError
        If Clarabel fails or returns a status not in ``accept``; it names the solver, the
        status and ``hint``.
    """
    import cvxpy as cp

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


def solved(x: cp.Expression) -> np.ndarray:
    """The value of ``x``: a parameter's once set, a variable's after :func:`solve` accepted its problem (cvxpy
    types ``value`` as optional)."""
    v = x.value
    assert v is not None, "an LMI variable without a value: its problem was not solved"
    return v


def backoffs(settings: SolverSettings) -> list[float]:
    """``settings.backoff``, 10x, 100x, ... (``backoff_tries`` at most), capped at ``backoff_max``."""
    deltas, d = [], settings.backoff
    for _ in range(settings.backoff_tries):
        deltas.append(min(d, settings.backoff_max))
        if d >= settings.backoff_max:
            break
        d *= 10.0
    return deltas


def certificate(problem: str, timer: Timer, settings: SolverSettings, *, backoff: float,
                gamma_lmi: float, gamma_backoff: float, gamma_verified: float,
                spectral_radius: float, cond: dict, formulation: str = "",
                notes=(), solver: str = SOLVER) -> Certificate:
    """:class:`Certificate` of a task from its timer and settings (``total_time`` ends now)."""
    return Certificate(
        problem=problem, solver=solver, status=timer.status, iterations=timer.iterations,
        solves=timer.solves, tol_gap_abs=settings.tol_gap_abs, tol_gap_rel=settings.tol_gap_rel,
        tol_feas=settings.tol_feas, margin=settings.eps, backoff=backoff, gamma_lmi=gamma_lmi,
        gamma_backoff=gamma_backoff, gamma_verified=gamma_verified,
        spectral_radius=spectral_radius, cond=dict(cond), setup_time=timer.setup,
        solve_time=timer.solve, total_time=time.perf_counter() - timer.t0,
        formulation=formulation, notes=tuple(notes),
    )


def require_stable(sys: ct.StateSpace, what: str) -> None:
    """Raise :class:`~cpsdesign.errors.DesignError` unless ``sys`` is Schur stable."""
    A = ss_data(sys)[0]
    if not is_schur(A):
        raise DesignError(f"{what} is not stable (spectral radius {spectral_radius(A):.12g})")


def condition_number(M: Array) -> float:
    """2-norm condition number of ``M`` (1 for an empty matrix)."""
    return float(np.linalg.cond(M)) if M.size else 1.0
