"""Post-filters: the innovation (whitening) filter ``R`` of Theorem ``th6`` and ``R_bar`` of ``eq-post-filter``.

Theorem ``th6`` (``eq16-14``). A stable ``G = (A, B, C, D)`` (there: ``Q_r1``) is driven by white
``w ~ N(0, Sigma_in)`` (there: ``r_y ~ N(0, Sigma_ry)``). Its output ``z = G w`` is the
measurement of the model::

    x+ = A x + B w,   z = C x + D w,
    E[B w (B w)^T] = B Sigma_in B^T,  E[D w (D w)^T] = D Sigma_in D^T,  E[B w (D w)^T] = B Sigma_in D^T,

whose steady-state Kalman predictor with correlated noises has::

    P = A P A^T + B S B^T - L Sigma L^T,    Sigma = C P C^T + D S D^T,
    L = (A P C^T + B S D^T) Sigma^{-1}        (S = Sigma_in),

and innovation ``e = z - C x_hat ~ N(0, Sigma)`` white. The post-filter
``R = (A - L C, -L, W C, W)``, ``W = Sigma^{-1/2}`` (the symmetric inverse square root),
maps ``z`` to ``W e``, so ``R G w ~ N(0, I)`` is white. Nothing here needs ``D`` to have
full row rank (the paper's assumption after ``eq16-13``): what is needed is ``Sigma > 0``,
which holds for the case study's strictly proper ``Q_r1 = 1/(z - 0.1) I``
(there ``P = Sigma_ry``, ``L = 0.1 I``, ``A - L C = 0`` and ``R G`` is ``W z^{-1}``).

Correction to the paper (``docs/paper-errors.md``): ``th6`` writes ``R Q_r1 = (A - LC, B - LD,
Sigma^{-1} C, Sigma^{-1} D)``; with ``R`` as in ``eq16-14`` the output matrices carry
``Sigma^{-1/2}`` (:func:`whitened_system`). The realization of ``R`` built here is the single source of truth
used by the attack detector, the switch-off detector and the bundle.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike

from ..errors import DesignError
from ..lti.systems import (
    Array, freqresp, is_schur, require_finite, spectral_radius, ss, ss_data, static_gain, stationary_autocovariances,
    unit_circle,
)
from .chi2 import ChiSquareDetector, ChiSquareTest, chi2_test

__all__ = [
    "AttackDetector", "DARE_RTOL", "InnovationFilter", "SIGMA_RTOL", "WhitenessCheck",
    "attack_detector", "innovation_dare_residual", "innovation_filter", "post_filter",
    "post_filter_error", "whitened_system", "whiteness_check",
]

#: ``Sigma`` counts as singular when ``lambda_min <= SIGMA_RTOL * lambda_max``.
SIGMA_RTOL = 1e-10
#: Largest accepted relative residual of the filter DARE.
DARE_RTOL = 1e-9


@dataclass(frozen=True)
class InnovationFilter:
    """The whitening post-filter of a system driven by white noise (Theorem ``th6``).

    Attributes
    ----------
    R : control.StateSpace
        ``(A - L C, -L, W C, W)`` (``eq16-14``); ``R G w ~ N(0, I)``.
    L : (n, p) array
        Kalman predictor gain.
    P : (n, n) array
        Stabilizing DARE solution (one-step prediction error covariance).
    Sigma : (p, p) array
        Innovation covariance ``C P C^T + D Sigma_in D^T`` (the paper's ``Sigma_r,1``), ``> 0``.
    W : (p, p) array
        ``Sigma^{-1/2}``, symmetric.
    dare_residual : float
        ``||DARE(P)||_F / (||P||_F + ||B Sigma_in B^T||_F)``.
    """

    R: ct.StateSpace
    L: Array
    P: Array
    Sigma: Array
    W: Array
    dare_residual: float


def _sym(M: Array) -> Array:
    """Symmetric part of ``M`` (``M`` itself, bitwise, when it is exactly symmetric)."""
    return 0.5 * (M + M.T)


def _inv_sqrt(S: Array, what: str) -> Array:
    lam, V = np.linalg.eigh(S)
    if lam[-1] <= 0.0 or lam[0] <= SIGMA_RTOL * lam[-1]:
        raise DesignError(
            f"{what} is not positive definite (eigenvalues {lam.min():.3e} .. {lam.max():.3e}): "
            "a combination of the filtered signal is exactly predictable from its past, so no "
            "whitening post-filter exists (Theorem th6 needs Sigma_r,1 > 0)"
        )
    return (V / np.sqrt(lam)) @ V.T


def innovation_filter(G: ct.StateSpace, Sigma_in: ArrayLike, *, what: str = "Q_r1") -> InnovationFilter:
    """Innovation (whitening) post-filter of ``G`` driven by ``w ~ N(0, Sigma_in)`` (``eq16-14``).

    Parameters
    ----------
    G : control.StateSpace
        Stable discrete system (``Q_r1`` for the attack detector; any stable realization,
        minimal or not, with no uncontrollable modes on the unit circle).
    Sigma_in : (m, m) array_like
        Covariance of the white input (``Sigma_ry``).
    what : str
        Name of ``G`` used in error messages.

    Returns
    -------
    InnovationFilter

    Raises
    ------
    DesignError
        If ``G`` is unstable, the DARE has no stabilizing solution, the innovation
        covariance is singular (``th6`` needs ``Sigma > 0``), ``A - L C`` is not Schur or the
        DARE residual exceeds :data:`DARE_RTOL`.
    """
    A, B, C, D = ss_data(G)
    # A covariance is symmetric; a stored one (or one from another machine) only up to rounding, and
    # scipy's DARE rejects an asymmetry above 100 ulp. The symmetric part is the same covariance.
    S = _sym(np.atleast_2d(np.asarray(Sigma_in, dtype=float)))
    dt = G.dt
    n, p = A.shape[0], C.shape[0]
    if not is_schur(A):
        raise DesignError(f"{what} is not stable (spectral radius {spectral_radius(A):.6g})")
    Rn = _sym(D @ S @ D.T)
    if n == 0:
        Sigma = Rn
        W = _inv_sqrt(Sigma, f"D Sigma D^T of the static {what}")
        return InnovationFilter(static_gain(W, dt), np.zeros((0, p)), np.zeros((0, 0)), Sigma, W, 0.0)
    Qn, Sn = _sym(B @ S @ B.T), B @ S @ D.T
    try:
        # Dual (filtering) form of scipy's control DARE, with the cross term s.
        P = sla.solve_discrete_are(A.T, C.T, Qn, Rn, s=Sn)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(
            f"the Kalman filter DARE of the post-filter for {what} has no stabilizing solution "
            f"({exc}); Theorem th6 needs Sigma_r,1 = C P C^T + D Sigma D^T > 0"
        ) from exc
    require_finite(f"the post-filter DARE's solution P for {what}", P)
    P = 0.5 * (P + P.T)
    Sigma = C @ P @ C.T + Rn
    Sigma = 0.5 * (Sigma + Sigma.T)
    W = _inv_sqrt(Sigma, f"Sigma_r,1 = C P C^T + D Sigma D^T of {what}")
    K = A @ P @ C.T + Sn
    L = np.linalg.solve(Sigma, K.T).T
    dare_residual = innovation_dare_residual(G, S, P, L)
    A_L = A - L @ C
    if not is_schur(A_L):
        raise DesignError(f"A - L C of the post-filter for {what} is not Schur "
                          f"(spectral radius {spectral_radius(A_L):.6g})")
    if not dare_residual <= DARE_RTOL:
        raise DesignError(f"post-filter DARE residual for {what} is {dare_residual:.3e} > {DARE_RTOL:g}")
    R = ss(A_L, -L, W @ C, W, dt)
    return InnovationFilter(R=R, L=L, P=P, Sigma=Sigma, W=W, dare_residual=dare_residual)


def innovation_dare_residual(G: ct.StateSpace, Sigma_in: ArrayLike, P: ArrayLike, L: ArrayLike) -> float:
    """Relative residual ``||A P A^T + B S B^T - (A P C^T + B S D^T) L^T - P||_F / (||P||_F + ||B S B^T||_F)``.

    The filter DARE of :func:`innovation_filter` at ``P`` with gain ``L`` (``S = Sigma_in``);
    0 for a static ``G``.
    """
    A, B, C, D = ss_data(G)
    if A.shape[0] == 0:
        return 0.0
    S = np.atleast_2d(np.asarray(Sigma_in, dtype=float))
    P, L = np.asarray(P, dtype=float), np.asarray(L, dtype=float)
    Qn = B @ S @ B.T
    res = A @ P @ A.T + Qn - (A @ P @ C.T + B @ S @ D.T) @ L.T - P
    return float(np.linalg.norm(res) / (np.linalg.norm(P) + np.linalg.norm(Qn)))


def whitened_system(G: ct.StateSpace, filt: InnovationFilter) -> ct.StateSpace:
    """``R G = (A - L C, B - L D, W C, W D)`` with ``W = Sigma^{-1/2}`` (``th6`` corrected: ``W``, not ``Sigma^{-1}``).

    A realization with the states of ``G`` only; :func:`whiteness_check` uses the series
    connection instead, so the two are independent.
    """
    A, B, C, D = ss_data(G)
    return ss(A - filt.L @ C, B - filt.L @ D, filt.W @ C, filt.W @ D, G.dt)


def post_filter(R: ct.StateSpace, Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace) -> ct.StateSpace:
    """``R_bar = R (I - Q_r2 Q_uMC)`` of ``eq-post-filter`` (states of ``R``, ``Q_r2``, ``Q_uMC``)."""
    k = R.ninputs
    return ct.series(ct.parallel(static_gain(np.eye(k), R.dt), -ct.series(Q_uMC, Q_r2)), R)


def post_filter_error(post: ct.StateSpace, R: ct.StateSpace, Q_r2: ct.StateSpace,
                      Q_uMC: ct.StateSpace, n_points: int = 200) -> float:
    """``max |R_bar(z) - R(z) (I - Q_r2(z) Q_uMC(z))|`` over ``n_points`` of the unit circle.

    The right-hand side is evaluated from the three frequency responses, independently of
    the interconnection that built ``post``. Relative to ``max(1, max |R_bar(z)|)``.
    """
    _, z = unit_circle(R.dt, n_points)
    lhs = freqresp(post, z)
    rhs = freqresp(R, z) @ (np.eye(R.ninputs) - freqresp(Q_r2, z) @ freqresp(Q_uMC, z))
    return float(np.abs(lhs - rhs).max() / max(1.0, np.abs(lhs).max()))


@dataclass(frozen=True)
class WhitenessCheck:
    """Stationary second moments of ``R G w`` with ``w ~ N(0, Sigma_in)`` white.

    Attributes
    ----------
    covariance_error : float
        ``max |E[e e^T] - I|`` (entrywise).
    lag_errors : (max_lag,) array
        ``max |E[e(k + l) e(k)^T]|`` for ``l = 1..max_lag``.
    """

    covariance_error: float
    lag_errors: Array

    @property
    def max_error(self) -> float:
        """The largest of all errors."""
        return float(max(self.covariance_error, self.lag_errors.max(initial=0.0)))


def whiteness_check(G: ct.StateSpace, R: ct.StateSpace, Sigma_in: ArrayLike,
                    max_lag: int = 10) -> WhitenessCheck:
    """Lyapunov check that ``R G w`` is white with identity covariance for ``w ~ N(0, Sigma_in)``.

    Uses the series connection of ``G`` and ``R`` (both sets of states) and
    :func:`cpsdesign.lti.systems.stationary_autocovariances`.
    """
    gam = stationary_autocovariances(ct.series(G, R), Sigma_in, max_lag)
    cov_err = float(np.abs(gam[0] - np.eye(gam.shape[1])).max())
    lag_err = np.abs(gam[1:]).reshape(max_lag, -1).max(axis=1)
    return WhitenessCheck(covariance_error=cov_err, lag_errors=lag_err)


@dataclass(frozen=True)
class AttackDetector(ChiSquareDetector):
    """Attack detector of Algorithm 1: post-filters and the chi-square test on ``r_bar_eta_a``.

    Attributes
    ----------
    innovation : InnovationFilter
        ``R`` of ``eq16-14`` for ``Q_r1`` driven by ``r_y ~ N(0, Sigma_ry)``.
    post_filter : control.StateSpace
        ``R_bar = R (I - Q_r2 Q_uMC)`` (``eq-post-filter``), applied to ``r_yu^a - Q_r2 v``.
    test : ChiSquareTest
        ``J = r_bar^T r_bar`` vs ``chi2_{1-alpha}(k_y)`` (second ``eq15-55a``).
    """

    innovation: InnovationFilter
    post_filter: ct.StateSpace
    test: ChiSquareTest

    @property
    def R(self) -> ct.StateSpace:
        return self.innovation.R


def attack_detector(Q_r1: ct.StateSpace, Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace,
                    Sigma_ry: ArrayLike, far: float) -> AttackDetector:
    """Design the attack detector of Algorithm 1 for one mode (Theorems ``th4a``, ``th6``).

    Parameters
    ----------
    Q_r1, Q_r2, Q_uMC : control.StateSpace
        The mode's parameters (``k_y x k_y``, ``k_y x k_u``, ``k_u x k_y``).
    Sigma_ry : (k_y, k_y) array_like
        Covariance of the Kalman residual ``r_y``.
    far : float
        False-alarm rate of the chi-square test.
    """
    filt = innovation_filter(Q_r1, Sigma_ry, what="Q_r1")
    return AttackDetector(innovation=filt, post_filter=post_filter(filt.R, Q_r2, Q_uMC),
                          test=chi2_test(Q_r1.noutputs, far))
