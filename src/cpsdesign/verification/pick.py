"""Tangential Nevanlinna--Pick lower bound of an H-infinity model-matching problem.

The lower half of the bracket of :func:`cpsdesign.verification.optimality.independent_model_matching`:
interpolation constraints that every causal stable ``Q`` must meet bound ``gamma_opt`` from below.
"""

from __future__ import annotations

import control as ct
import numpy as np
import scipy.linalg as sla

from ..lti.systems import ss_data

#: Relative safety factor applied to the Pick bound on top of its rounding allowance.
PICK_ROUNDING = 1e-9


def pick_points(poles: tuple[complex, ...], zeros: np.ndarray | None = None) -> np.ndarray:
    """Points ``lambda = 1/z`` in the open unit disc for :func:`pick_lower_bound`: ``0`` (``z = inf``),
    three rings, ``1/z`` for the zeros of ``T2`` outside the unit circle (``T2`` loses rank
    there), and for each slow pole ``xi`` a patch at distances ``d (1 - |xi|)``, ``d = 1/4 ... 16``,
    from the circle within angles ``3 d (1 - |xi|)`` of ``+-arg xi`` (the scale the data vary on).
    """
    zeros = np.zeros(0, complex) if zeros is None else np.asarray(zeros)
    pts = [np.zeros(1, complex), 1.0 / zeros[np.abs(zeros) > 1.0 + 1e-9]]
    pts += [r * np.exp(1j * np.linspace(-np.pi, np.pi, 12, endpoint=False)) for r in (0.3, 0.6, 0.8)]
    for xi in poles:
        w = 1.0 - abs(xi)
        for d in (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0):
            if abs(xi) > 0.5 and d * w < 1.0:
                ang = np.angle(xi) + np.linspace(-3.0, 3.0, 7) * d * w
                pts.append((1.0 - d * w) * np.exp(1j * np.concatenate([ang, -ang])))
    return np.concatenate(pts).astype(complex)


def _at_lambda(sys: ct.StateSpace, lam: np.ndarray) -> np.ndarray:
    """``G(1/lambda) = D + lambda C (I - lambda A)^{-1} B`` at each ``lambda``: shape ``(len, p, m)``."""
    A, B, C, D = ss_data(sys)
    out = np.broadcast_to(D.astype(complex), (lam.size, *D.shape)).copy()
    if A.shape[0]:
        X = np.linalg.solve(np.eye(A.shape[0])[None] - lam[:, None, None] * A[None],
                            np.broadcast_to(B, (lam.size, *B.shape)))
        out += lam[:, None, None] * (C[None] @ X)
    return out


def pick_lower_bound(T1: ct.StateSpace, T2: ct.StateSpace, points: np.ndarray,
                     cond_rtol: float = 1e-9) -> float:
    """Tangential Nevanlinna--Pick lower bound of ``min_{Q in RH_inf} ||T1 + T2 Q||_inf``.

    In ``lambda = 1/z`` every ``E = T1 + T2 Q`` is analytic in the unit disc. At ``lambda_i`` and
    a unit vector ``u_i`` orthogonal to the range of ``T2(1/lambda_i)``, ``u_i^H E = x_i^H :=
    u_i^H T1`` whatever ``Q`` is, and ``||E||_inf <= gamma`` makes the Pick matrix
    ``[(gamma^2 u_i^H u_j - x_i^H x_j) / (1 - lambda_i conj(lambda_j))]`` positive semidefinite,
    also on any subset of the pairs. So ``gamma_opt^2 >= c^H P_x c / c^H P_u c`` for *every*
    ``c``: the subset is what a pivoted Cholesky factorization of ``P_u`` keeps (pivots above
    ``cond_rtol`` times its largest diagonal) and ``c`` the top generalized eigenvector on it.
    Near the unit circle one point gives the frequency-wise Parrott bound; inside, causality
    (and the zeros of ``T2`` outside the circle) enter. The quadratic forms carry a rounding
    allowance ``8 n eps |c|^T |P| |c|``; a direction counts as orthogonal to the range when its
    singular value is below ``1e-10`` times the largest over all points (exact at computed zeros
    of ``T2`` to their accuracy).
    """
    F1, F2 = _at_lambda(T1, points), _at_lambda(T2, points)
    U2, s2, _ = np.linalg.svd(F2)
    tiny = 1e-10 * max(float(s2.max(initial=0.0)), 1e-300)
    us, xs, ls = [], [], []
    for lam, f1, U, s in zip(points, F1, U2, s2):
        for u in U[:, int(np.count_nonzero(s > tiny)):].T:
            us.append(u)
            xs.append(f1.conj().T @ u)
            ls.append(lam)
    if not us:
        return 0.0
    U, X, lam = np.array(us), np.array(xs), np.array(ls)
    cauchy = 1.0 / (1.0 - lam[:, None] * lam[None, :].conj())
    Pu = (U.conj() @ U.T) * cauchy
    _, piv, rank, _ = sla.lapack.zpstrf(Pu, tol=cond_rtol * float(np.real(Pu.diagonal()).max()),
                                         lower=1)
    keep = np.sort(piv[:max(rank, 1)] - 1)
    Pu = Pu[np.ix_(keep, keep)]
    Px = (X[keep].conj() @ X[keep].T) * cauchy[np.ix_(keep, keep)]
    L = np.linalg.cholesky(Pu)
    M = sla.solve_triangular(L, sla.solve_triangular(L, Px, lower=True).conj().T, lower=True)
    y = np.linalg.eigh(0.5 * (M + M.conj().T))[1][:, -1]
    c = sla.solve_triangular(L.conj().T, y, lower=False)
    slack, ac = 8.0 * c.size * np.finfo(float).eps, np.abs(c)
    num = float(np.real(c.conj() @ Px @ c)) - slack * float(ac @ np.abs(Px) @ ac)
    den = float(np.real(c.conj() @ Pu @ c)) + slack * float(ac @ np.abs(Pu) @ ac)
    return float(np.sqrt(max(num, 0.0) / den)) * (1.0 - PICK_ROUNDING)
