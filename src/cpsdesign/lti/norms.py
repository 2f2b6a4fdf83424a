"""H-infinity norm of a stable discrete-time system, independent of any LMI.

This is the *verification* norm of cpsdesign: every H-infinity level claimed by a design
step (``eq16-21a``, ``eq16-21b``, the traditional configuration's model matching) is
recomputed here, by a method that shares nothing with the LMIs of :mod:`cpsdesign.synthesis.lmi`.

Method (level-set bisection of Boyd--Balakrishnan, with the quadratically convergent
midpoint update of Bruinsma--Steinbuch, discrete-time version). For ``G = (A, B, C, D)``
with ``A`` Schur, ``gamma`` is a singular value of ``G(e^{j theta})`` exactly when
``e^{j theta}`` is a finite generalized eigenvalue of the symplectic pencil
``M - z N`` (unknowns ``[x; q; u]``)::

    M = [ A       0    B           ]      N = [ I     0    0    ]
        [ 0       I    0           ]          [ C'C   A'   C'D  ]
        [ D'C     B'   D'D - g^2 I ]          [ 0     0    0    ]

which follows from ``z x = A x + B u``, ``y = C x + D u`` and the adjoint
``q = z (A' q + C' y)``, ``g^2 u = B' q + D' y``. The pencil never inverts
``g^2 I - D'D``, so levels arbitrarily close to ``sigma_max(D)`` are handled. The
iteration starts from a lower bound (``sigma_max(D)``, the response at ``z = +-1``, at
the pole angles and on a coarse grid), tests the level ``(1 + 2 rtol) * lower``, and
replaces the lower bound by the largest response at the midpoints of the intervals
between unit-circle eigenvalues; it stops when the test level has no unit-circle
eigenvalue, so the returned ``gamma`` satisfies ``gamma <= ||G||_inf <= (1 + 2 rtol) gamma``
(up to the eigenvalue accuracy of the QZ algorithm). The peak frequency is finally
polished by a bounded scalar maximization.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from ..errors import DesignError
from .systems import Array, circle_grid, freqresp, spectral_radius, ss_data

__all__ = ["DEFAULT_MAX_ITER", "DEFAULT_RTOL", "HinfNorm", "grid_norm", "hinf_norm"]

#: Relative tolerance of the returned norm.
DEFAULT_RTOL = 1e-10
#: Level tests (symplectic-pencil eigenvalue problems) allowed before giving up.
DEFAULT_MAX_ITER = 100


@dataclass(frozen=True)
class HinfNorm:
    """Result of :func:`hinf_norm`.

    Attributes
    ----------
    gamma : float
        ``||G||_inf`` (a lower bound within ``rtol`` relative of the true norm).
    theta : float
        Peak frequency in rad/sample, in ``[0, pi]``.
    omega : float
        Peak frequency in rad/s (``theta / dt``; ``dt = 1`` if the system has no sample time).
    iterations : int
        Number of level tests (symplectic-pencil eigenvalue problems) performed.
    rtol : float
        Relative tolerance requested.
    spectral_radius : float
        Spectral radius of ``A`` (``< 1``).
    """

    gamma: float
    theta: float
    omega: float
    iterations: int
    rtol: float
    spectral_radius: float


def _sigma_max(A: Array, B: Array, C: Array, D: Array, theta: Array) -> Array:
    """Largest singular value of ``G(e^{j theta})`` for each ``theta``."""
    z = np.exp(1j * np.atleast_1d(theta))
    n = A.shape[0]
    if n == 0:
        H = np.broadcast_to(D.astype(complex), (z.size, *D.shape))
    else:
        pencil = z[:, None, None] * np.eye(n) - A[None]
        H = C[None] @ np.linalg.solve(pencil, np.broadcast_to(B, (z.size, *B.shape))) + D[None]
    return np.linalg.svd(H, compute_uv=False)[:, 0]


def _unit_circle_angles(A: Array, B: Array, C: Array, D: Array, gamma: float, tol: float) -> Array:
    """Angles in ``[0, pi]`` of the unit-circle eigenvalues of the pencil at level ``gamma``."""
    n, m = B.shape
    # Scale the input by 1/gamma so that the level tested is 1 (keeps the pencil balanced).
    Bs, Ds = B / gamma, D / gamma
    Z = np.zeros
    M = np.block([
        [A, Z((n, n)), Bs],
        [Z((n, n)), np.eye(n), Z((n, m))],
        [Ds.T @ C, Bs.T, Ds.T @ Ds - np.eye(m)],
    ])
    N = np.block([
        [np.eye(n), Z((n, n)), Z((n, m))],
        [C.T @ C, A.T, C.T @ Ds],
        [Z((m, n)), Z((m, n)), Z((m, m))],
    ])
    alpha, beta = sla.eig(M, N, right=False, homogeneous_eigvals=True)
    finite = np.abs(beta) > 1e-12 * np.maximum(np.abs(alpha), 1.0)
    lam = alpha[finite] / beta[finite]
    on_circle = np.abs(np.abs(lam) - 1.0) < tol
    theta = np.angle(lam[on_circle])
    return np.unique(np.round(np.abs(theta), 14))


#: Looser unit-circle tolerance of the confirmation step (:func:`_missed_crossing`).
CONFIRM_CIRCLE_TOL = 1e-4


def _missed_crossing(A: Array, B: Array, C: Array, D: Array, level: float,
                     improve: float) -> tuple[float, float] | None:
    """A peak above ``improve`` near an eigenvalue the strict unit-circle test missed, or ``None``.

    Near a peak two crossings of the test level nearly coincide and the pencil's eigenvalues
    there are ill-conditioned: rounding can move them off the circle by more than the strict
    tolerance, and the iteration would stop below the norm. Before stopping, eigenvalues within
    :data:`CONFIRM_CIRCLE_TOL` of the circle are taken as candidates and the response is
    maximized around each; a value above ``improve`` continues the iteration.
    """
    cand = _unit_circle_angles(A, B, C, D, level, CONFIRM_CIRCLE_TOL)
    best = None
    for t in cand:
        res = minimize_scalar(lambda x: -_sigma_max(A, B, C, D, np.array([x]))[0],
                              bounds=(max(0.0, t - 1e-3), min(np.pi, t + 1e-3)), method="bounded",
                              options={"xatol": 1e-13})
        value = float(-res.fun)
        if value > improve and (best is None or value > best[0]):
            best = (value, float(res.x))
    return best


def hinf_norm(sys: ct.StateSpace, rtol: float = DEFAULT_RTOL, *, circle_tol: float = 1e-7,
              max_iter: int = DEFAULT_MAX_ITER) -> HinfNorm:
    """H-infinity norm ``max_theta sigma_max(G(e^{j theta}))`` of a stable discrete system.

    Parameters
    ----------
    sys : control.StateSpace
        Discrete-time system ``(A, B, C, D)``; ``A`` must be Schur (spectral radius < 1).
        A zero-state system (static gain) returns ``sigma_max(D)``.
    rtol : float
        Relative tolerance of the result.
    circle_tol : float
        An eigenvalue ``lambda`` of the pencil counts as on the unit circle when
        ``| |lambda| - 1 | < circle_tol``. Spurious hits only cost an extra iteration.
    max_iter : int
        Level tests allowed; the iteration must have stopped by then.

    Returns
    -------
    HinfNorm

    Raises
    ------
    DesignError
        If ``A`` is not Schur (the norm of an unstable system is not an H-infinity norm), or
        if the iteration has not stopped after ``max_iter`` level tests (every test level
        still crossed the unit circle; the lower bound then carries no ``rtol`` guarantee).
    """
    A, B, C, D = ss_data(sys)
    dt = 1.0 if sys.dt in (None, True) else float(sys.dt)
    rho = spectral_radius(A)
    if rho >= 1.0:
        raise DesignError(
            f"H-infinity norm of an unstable system requested (spectral radius {rho:.12g} >= 1)"
        )
    n = A.shape[0]
    if n == 0 or B.shape[1] == 0 or C.shape[0] == 0:
        g = float(np.linalg.norm(D, 2)) if D.size else 0.0
        return HinfNorm(g, 0.0, 0.0, 0, rtol, rho)

    gamma, theta = _initial_bound(A, B, C, D)
    if gamma == 0.0:
        return HinfNorm(0.0, 0.0, 0.0, 0, rtol, rho)
    iterations = 0
    for _ in range(max_iter):
        iterations += 1
        step = _level_step(A, B, C, D, gamma, rtol, circle_tol)
        if step is None:
            break
        gamma, theta = step
    else:
        raise DesignError(
            f"H-infinity norm: the level-set iteration did not converge in {max_iter} level "
            f"tests (every test level crossed the unit circle and raised the lower bound, now "
            f"{gamma:.12g} at theta {theta:.6g} rad/sample, which carries no rtol guarantee); "
            "raise max_iter, loosen rtol, or check the conditioning of the realization"
        )
    # The value is a lower bound whatever the polish does.
    gamma, theta = _polished_peak(A, B, C, D, gamma, theta)
    return HinfNorm(gamma, theta, theta / dt, iterations, rtol, rho)


def _initial_bound(A: Array, B: Array, C: Array, D: Array) -> tuple[float, float]:
    """Largest ``sigma_max`` over ``z = +-1``, the pole angles and a coarse grid: ``(gamma, theta)``.

    ``D`` is the value "at infinity" in continuous time; in discrete time it is not attained,
    so it enters only through the frequencies themselves.
    """
    poles = np.linalg.eigvals(A)
    candidates = np.concatenate([
        [0.0, np.pi], np.abs(np.angle(poles[np.abs(poles) > 1e-12])), circle_grid(33)[0]
    ])
    values = _sigma_max(A, B, C, D, candidates)
    k = int(np.argmax(values))
    return float(values[k]), float(candidates[k])


def _level_step(A: Array, B: Array, C: Array, D: Array, gamma: float, rtol: float,
                circle_tol: float) -> tuple[float, float] | None:
    """One level test at ``gamma (1 + 2 rtol)``: a better ``(gamma, theta)``, or ``None`` when converged.

    Between the unit-circle crossings of the level the midpoints are tried; when no midpoint
    improves (spurious crossings, or the peak within tolerance of an edge) every interval is
    polished locally, and only if that does not improve either has the iteration converged.
    """
    level = gamma * (1.0 + 2.0 * rtol)
    better = gamma * (1.0 + rtol)
    angles = _unit_circle_angles(A, B, C, D, level, circle_tol)
    if angles.size == 0:
        return _missed_crossing(A, B, C, D, level, better)
    edges = np.unique(np.concatenate([[0.0], angles, [np.pi]]))
    mids = 0.5 * (edges[:-1] + edges[1:])
    vals = _sigma_max(A, B, C, D, mids)
    k = int(np.argmax(vals))
    if vals[k] > better:
        return float(vals[k]), float(mids[k])
    found = None
    for lo, hi in zip(edges[:-1], edges[1:]):
        res = minimize_scalar(
            lambda t: -_sigma_max(A, B, C, D, np.array([t]))[0],
            bounds=(lo, hi), method="bounded", options={"xatol": 1e-12},
        )
        if -res.fun > better:
            found = (float(-res.fun), float(res.x))
            better = found[0] * (1.0 + rtol)
    return found


def _polished_peak(A: Array, B: Array, C: Array, D: Array, gamma: float,
                   theta: float) -> tuple[float, float]:
    """Local maximization of ``sigma_max`` around the peak frequency ``theta``."""
    width = max(1e-3, 1e-2 * np.pi)
    res = minimize_scalar(
        lambda t: -_sigma_max(A, B, C, D, np.array([t]))[0],
        bounds=(max(0.0, theta - width), min(np.pi, theta + width)), method="bounded",
        options={"xatol": 1e-13},
    )
    if -res.fun > gamma:
        return float(-res.fun), float(res.x)
    return gamma, theta


def grid_norm(sys: ct.StateSpace, n_points: int = 2000) -> float:
    """``max sigma_max(G(e^{j theta}))`` on an even grid of ``theta`` in ``[0, pi]`` (a lower bound)."""
    _, z = circle_grid(n_points)
    H = freqresp(sys, z)
    return float(np.max(np.linalg.svd(H, compute_uv=False)[:, 0]))
