"""Level-first route of the full-information synthesis: the optimal level by an exact Riccati test.

The model-matching problems ``eq16-21a`` / ``eq16-21b`` ("(55)", "(56)") are full-information
H-infinity problems (:mod:`cpsdesign.synthesis.lmi.full_information`). Their infimum is found here by
bisection on an exact test, the full-information H-infinity DARE (:func:`fi_riccati`). At the
backed-off level ``gamma_b`` the DARE solution gives either the design itself, the central
controller (:func:`central_gain`), or the coordinates ``x = T x~`` in which the elimination LMI
is solved once, centered at ``gamma_b`` (:func:`riccati_coordinates`; ``T T' = R0 = P^{-1}``, so
that the LMI's centered ``R~`` is near ``I``). Where the test cannot decide (no stabilizing
solution even at the level of ``Q = 0``, as on singular problems) the caller falls back to the
LMI's own minimization (:mod:`cpsdesign.synthesis.lmi.matching`).

Why: one interior-point SDP of the elimination LMI has ``n (n + 1) / 2`` variables and dense
cones; Clarabel factors a dense KKT system of about ``n^2`` rows per iteration, so its cost
grows about like ``n^6`` (2.5 s at ``n = 27``, 29 s at ``n = 47`` on the benchmark machine),
and the minimization with re-coordination needs 3 to 5 of them. The bisection takes about 35
DARE solves of ``n``-state problems (milliseconds each) and the central controller one more.
The DARE point itself is no LMI certificate near the optimum: ``X`` is singular or has
condition numbers near 1e12 there, and ``R = gamma_b X^{-1}`` violates the elimination LMI by
rounding-amplified amounts (1e-6 to 5e-4), which is why the ``"lmi"`` route centers.

"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from ...lti.systems import SCHUR_MARGIN, Array, spectral_radius
from .full_information import FIData

__all__ = [
    "DARE_RESIDUAL_RTOL", "LEVEL_BISECTION_RTOL", "ROOT_EIG_FLOOR", "START_EPS", "central_gain",
    "fi_riccati", "riccati_coordinates", "riccati_level",
]

#: Relative width at which the level bisection stops: far below the smallest back-off (1e-6),
#: so that the backed-off level is feasible and within ``backoff (1 + 1e-4)`` of the infimum.
LEVEL_BISECTION_RTOL = 1e-10
#: A DARE solution counts only when its residual is below this relative to the sum of the norms
#: of its terms (``A'XA``, ``X``, ``Q``, ``G'M^{-1}G``) plus ``||X||^2``: scipy's solver can
#: return garbage instead of failing, but near the optimal level ``X`` grows like the inverse
#: distance to it and the residual of a correct solution like ``||X||^2`` (measured on a 16-state
#: problem: 5e-11 ``||X||^2`` at 1e-6 above the level, 3e-10 at 1e-7). The test errs towards
#: "achievable": a level it wrongly accepts is caught by the LMI at that level, which must be
#: feasible for the level-first route to be taken.
DARE_RESIDUAL_RTOL = 1e-8
#: Perturbations ``eps`` of ``C1'C1`` tried for the coordinates, relative to the back-off
#: ``gamma_b - gamma_level``: the perturbed DARE's level is raised by about ``eps``, and
#: ``eps > 0`` keeps ``X_eps`` positive definite where ``C1'C1`` is singular; the last, 0, is
#: the unperturbed solution (its small eigenvalues floored by :data:`ROOT_EIG_FLOOR`), for
#: problems whose perturbed DARE has no stabilizing solution at the backed-off level.
START_EPS = (0.5, 0.2, 0.05, 1e-2, 1e-3, 0.0)
#: Eigenvalues of ``X_eps`` below this times the largest are raised to it in ``T`` (as the
#: re-coordination of :mod:`cpsdesign.synthesis.lmi.matching` does).
ROOT_EIG_FLOOR = 1e-12


def _dare_data(data: FIData, gamma: float, eps: float = 0.0):
    A, B1, B2, C1, D11, D12 = data.arrays()
    m = B1.shape[1]
    B, D = np.hstack([B1, B2]), np.hstack([D11, D12])
    Rg = D.T @ D
    Rg[:m, :m] -= gamma ** 2 * np.eye(m)
    return A, B, C1.T @ C1 + eps * np.eye(A.shape[0]), Rg, C1.T @ D, m


def fi_riccati(data: FIData, gamma: float, eps: float = 0.0) -> Array | None:
    """Stabilizing solution ``X >= 0`` of the full-information H-infinity DARE at ``gamma``, or ``None``.

    ``X = A'XA + Q - (B'XA + S')' M^{-1} (B'XA + S')``, ``M = D'D - diag(gamma^2 I, 0) + B'XB``
    with ``B = [B1 B2]``, ``D = [D11 D12]``, ``Q = C1'C1 + eps I``, ``S = C1'D``. The level is
    achievable (``eps = 0``) iff such an ``X`` exists with ``M_uu >> 0``, the Schur
    complement ``M_ww - M_wu M_uu^{-1} M_uw << 0`` and ``A + B F`` Schur,
    ``F = -M^{-1}(B'XA + S')`` (the discrete full-information theorem, e.g. Green & Limebeer
    1995, sec. 11.3). Every one of these is checked, and the residual.
    """
    A, B, Q, Rg, S, m = _dare_data(data, gamma, eps)
    try:
        X = sla.solve_discrete_are(A, B, Q, Rg, s=S)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(X)):
        return None
    X = 0.5 * (X + X.T)
    M = Rg + B.T @ X @ B
    G = B.T @ X @ A + S.T
    try:
        F = -np.linalg.solve(M, G)
        sla.cholesky(M[m:, m:])
        Sw = M[:m, :m] - M[:m, m:] @ np.linalg.solve(M[m:, m:], M[m:, :m])
        sla.cholesky(-0.5 * (Sw + Sw.T))
    except (np.linalg.LinAlgError, sla.LinAlgError):
        return None
    terms = (A.T @ X @ A, X, Q, G.T @ F)
    scale = sum(np.linalg.norm(t, 2) for t in terms) + np.linalg.norm(X, 2) ** 2
    if np.linalg.norm(terms[0] - terms[1] + terms[2] + terms[3], 2) > DARE_RESIDUAL_RTOL * scale:
        return None
    if spectral_radius(A + B @ F) > 1.0 - SCHUR_MARGIN:
        return None
    if np.linalg.eigvalsh(X)[0] < -DARE_RESIDUAL_RTOL * np.linalg.norm(X, 2):
        return None
    return X


def riccati_level(data: FIData, hi: float, rtol: float = LEVEL_BISECTION_RTOL) -> float | None:
    """Infimum of the achievable levels by bisection on :func:`fi_riccati` in ``[0, hi]``.

    ``hi`` must be achievable (``Q = 0`` attains it); ``None`` when the test fails there (a
    problem the Riccati test cannot decide, e.g. singular at every level).
    """
    if fi_riccati(data, hi) is None:
        return None
    lo = 0.0
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if fi_riccati(data, mid) is not None:
            hi = mid
        else:
            lo = mid
    return hi


def riccati_coordinates(data: FIData, gamma_b: float, gap: float) -> tuple[Array, Array] | None:
    """``T``, ``T^{-1}`` with ``T T' = R0 = P^{-1}``, ``P = X_eps / gamma_b``; ``None`` without a solution.

    The elimination LMI is the bounded-real inequality ``|x+|_P^2 - |x|_P^2 + |z|^2 / gamma -
    gamma |w|^2 < 0`` (:func:`~cpsdesign.synthesis.lmi.full_information.fi_gain`), the DARE's ``x'Xx``
    the same with ``|z|^2 - gamma^2 |w|^2``: hence ``P = X / gamma``. ``X_eps`` solves the
    DARE with ``C1'C1 + eps I`` (:func:`fi_riccati`), ``eps`` running through
    :data:`START_EPS` times ``gap``, so that it satisfies the strict Riccati inequality of the
    unperturbed problem: ``R0`` is a strictly feasible point of the LMI at ``gamma_b`` up to
    rounding, and ``R~ = I`` in the new coordinates.
    """
    for f in START_EPS:
        X = fi_riccati(data, gamma_b, f * gap)
        if X is None:
            continue
        w, V = np.linalg.eigh(X / gamma_b)
        if not w[-1] > 0.0:
            continue
        w = np.clip(w, ROOT_EIG_FLOOR * w[-1], None)
        return V / np.sqrt(w), (V * np.sqrt(w)).T
    return None


def central_gain(data: FIData, X: Array) -> tuple[Array, Array]:
    """Gains of the central full-information controller ``u = Kx x + Kw w`` from the DARE solution ``X``.

    ``u`` minimizes ``|x+|_X^2 + |z|^2`` for the given ``(x, w)`` (the ``-gamma^2 |w|^2`` term
    of the Riccati form does not depend on ``u``):
    ``[Kx Kw] = -(B2'XB2 + D12'D12)^{-1} (B2'X[A B1] + D12'[C1 D11])``. With ``X`` the
    stabilizing solution of :func:`fi_riccati` at ``gamma``, the closed loop has level below
    ``gamma`` (the discrete full-information theorem; Green & Limebeer 1995, sec. 11.3). It is
    :func:`~cpsdesign.synthesis.lmi.full_information.fi_gain` at ``R = gamma X^{-1}``, computed without
    inverting ``X``, which is singular where ``z`` does not see the state and ill-conditioned
    near the optimal level.
    """
    A, B1, B2, C1, D11, D12 = data.arrays()
    Muu = B2.T @ X @ B2 + D12.T @ D12
    Mux = B2.T @ X @ np.hstack([A, B1]) + D12.T @ np.hstack([C1, D11])
    K = -np.linalg.solve(0.5 * (Muu + Muu.T), Mux)
    n = A.shape[0]
    return K[:, :n], K[:, n:]
