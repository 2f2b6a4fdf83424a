"""State feedback and the plant-side Kalman residual generator.

Model (``eq2-b``)::

    x(k+1) = A x(k) + B u(k) + E_f f(k) + w(k),   w ~ N(0, Sigma_w)
    y(k)   = C x(k) + D u(k) + F_f f(k) + nu(k),  nu ~ N(0, Sigma_nu)

The residual generator (``eq-observer-ka``) is the one-step Kalman predictor::

    x_hat(k+1) = A x_hat(k) + B u(k) + L r_y(k),   r_y(k) = y(k) - C x_hat(k) - D u(k)
    L = A P C^T Sigma_ry^{-1},   Sigma_ry = C P C^T + Sigma_nu,
    P = A P A^T + Sigma_w - A P C^T Sigma_ry^{-1} C P A^T,

so that ``r_y ~ N(0, Sigma_ry)`` in the fault-free case.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg as sla

from ..errors import DesignError
from ..lti.systems import Array, is_schur, require_finite, spectral_radius

__all__ = [
    "KalmanPredictor", "dare_filter_residual", "kalman_predictor", "lq_gain",
]


@dataclass(frozen=True)
class KalmanPredictor:
    """Result of :func:`kalman_predictor`.

    Attributes
    ----------
    L : (n_x, n_y) array
        Predictor gain of ``eq-observer-ka``.
    P : (n_x, n_x) array
        Stabilizing solution of the filtering DARE (prediction error covariance).
    Sigma_ry : (n_y, n_y) array
        Residual covariance ``C P C^T + Sigma_nu``.
    dare_residual : float
        Relative residual of the DARE, ``||res||_F / max(1, ||P||_F)``.
    """

    L: Array
    P: Array
    Sigma_ry: Array
    dare_residual: float



def dare_filter_residual(A: Array, C: Array, Sigma_w: Array, Sigma_nu: Array, P: Array) -> float:
    """Relative residual of the filtering DARE of ``eq-observer-ka`` at ``P``."""
    S = C @ P @ C.T + Sigma_nu
    K = A @ P @ C.T
    res = A @ P @ A.T + Sigma_w - K @ np.linalg.solve(S, K.T) - P
    return float(np.linalg.norm(res) / max(1.0, np.linalg.norm(P)))


def kalman_predictor(A: Array, C: Array, Sigma_w: Array, Sigma_nu: Array) -> KalmanPredictor:
    """Steady-state Kalman predictor gain and residual covariance (``eq-observer-ka``).

    Parameters
    ----------
    A, C : arrays
        Plant state and output matrices; ``(A, C)`` must be detectable.
    Sigma_w, Sigma_nu : arrays
        Process and measurement noise covariances, ``Sigma_w >= 0``, ``Sigma_nu > 0``.

    Raises
    ------
    DesignError
        If the DARE has no stabilizing solution or the result fails its checks
        (``A - L C`` Schur, ``Sigma_ry > 0``, DARE residual).
    """
    try:
        P = sla.solve_discrete_are(A.T, C.T, Sigma_w, Sigma_nu)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(
            f"the filtering DARE has no stabilizing solution ({exc}); check that (A, C) is "
            "detectable and that Sigma_w excites every mode on the unit circle"
        ) from exc
    require_finite("the filtering DARE's solution P", P)
    P = 0.5 * (P + P.T)
    Sigma_ry = C @ P @ C.T + Sigma_nu
    Sigma_ry = 0.5 * (Sigma_ry + Sigma_ry.T)
    if np.linalg.eigvalsh(Sigma_ry).min() <= 0:
        raise DesignError("Sigma_ry = C P C^T + Sigma_nu is not positive definite")
    L = np.linalg.solve(Sigma_ry, (A @ P @ C.T).T).T
    if not is_schur(A - L @ C):
        raise DesignError(f"A - L C is not Schur (spectral radius {spectral_radius(A - L @ C):.6g})")
    res = dare_filter_residual(A, C, Sigma_w, Sigma_nu, P)
    return KalmanPredictor(L=L, P=P, Sigma_ry=Sigma_ry, dare_residual=res)


def lq_gain(A: Array, B: Array, Q: Array, R: Array) -> Array:
    """Discrete LQ state feedback in the paper's sign convention ``u = F x`` (``A + B F`` Schur).

    Uses ``control.dlqr`` (which returns ``K`` with ``u = -K x``), so ``F = -K``.
    """
    try:
        K, _, _ = ct.dlqr(A, B, Q, R)
        require_finite("the LQ gain", K)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError, ct.ControlArgument) as exc:
        # ArithmeticError: slycot's SlycotArithmeticError, where python-control solves with slycot.
        raise DesignError(f"the LQ Riccati equation has no stabilizing solution ({exc})") from exc
    F = -np.asarray(K, dtype=float)
    if not is_schur(A + B @ F):
        raise DesignError(f"A + B F is not Schur (spectral radius {spectral_radius(A + B @ F):.6g})")
    return F
