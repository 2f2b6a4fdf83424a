"""State feedback and the plant-side Kalman residual generator.

Model (``eq2-b``)::

    x(k+1) = A x(k) + B u(k) + E_f f(k) + w(k),   w ~ N(0, Sigma_w)
    y(k)   = C x(k) + D u(k) + F_f f(k) + nu(k),  nu ~ N(0, Sigma_nu)

The residual generator (``eq-observer-ka``) is the one-step Kalman predictor::

    x_hat(k+1) = A x_hat(k) + B u(k) + L r_y(k),   r_y(k) = y(k) - C x_hat(k) - D u(k)
    L = A P C^T Sigma_ry^{-1},   Sigma_ry = C P C^T + Sigma_nu,
    P = A P A^T + Sigma_w - A P C^T Sigma_ry^{-1} C P A^T,

so that ``r_y ~ N(0, Sigma_ry)`` in the fault-free case.

The state feedback ``u = F x_hat`` of ``eq-observera0`` (and each moving-target mode's ``F_i`` of Theorem
``th1``) may be the LQ gain of weights ``Q, R``: ``F = -(R + B^T P B)^{-1} B^T P A`` with ``P`` the stabilizing
solution of ``P = A^T P A - A^T P B (R + B^T P B)^{-1} B^T P A + Q`` (:func:`lq_gain`). A stored gain is checked
by its optimality conditions and its condition number (:func:`lq_check`); by duality the same check applies to
the predictor gain ``L`` of ``eq-observer-ka``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..errors import DesignError, DesignWarning
from ..lti.systems import Array, is_schur, require_finite, spectral_radius
from ..lti.tolerances import LQ_COND_MAX, LQ_COND_WARN, LQ_DATA_RTOL

__all__ = [
    "LQ_REFINE_STEPS", "KalmanPredictor", "LqCheck", "check_gain_conditioning", "dare_filter_residual",
    "kalman_predictor", "lq_check", "lq_condition", "lq_gain",
]

#: Newton (Hewer) refinement steps :func:`lq_gain` takes at most after the Schur-method solve.
LQ_REFINE_STEPS = 3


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
        # covariances are symmetric, stored ones only up to rounding (scipy rejects > 100 ulp)
        P = sla.solve_discrete_are(A.T, C.T, 0.5 * (Sigma_w + Sigma_w.T), 0.5 * (Sigma_nu + Sigma_nu.T))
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


def _newton_step(A: Array, B: Array, Q: Array, R: Array, F: Array) -> tuple[Array, Array]:
    """One Newton (Hewer) step of the LQ problem ``(A, B, Q, R)`` from a stabilizing gain ``F``.

    Returns
    -------
    F_next : (n_u, n_x) array
        ``-(R + B^T P_F B)^{-1} B^T P_F A``; ``F_next - F_opt = O(||F - F_opt||^2)`` (quadratic convergence).
    P_F : (n_x, n_x) array
        The cost of ``F``: ``P_F = (A + B F)^T P_F (A + B F) + Q + F^T R F``.
    """
    P = sla.solve_discrete_lyapunov((A + B @ F).T, Q + F.T @ R @ F)
    P = 0.5 * (P + P.T)
    return -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), P


def _refine(A: Array, B: Array, Q: Array, R: Array, F: Array) -> Array:
    """At most :data:`LQ_REFINE_STEPS` Newton steps from the stabilizing ``F``, while they shrink."""
    step = np.inf
    for _ in range(LQ_REFINE_STEPS):
        try:
            F_next, _ = _newton_step(A, B, Q, R, F)
        except (np.linalg.LinAlgError, ValueError):  # pragma: no cover - F is stabilizing
            break
        next_step = float(np.linalg.norm(F_next - F) / max(np.linalg.norm(F_next), 1e-300))
        if not (np.all(np.isfinite(F_next)) and is_schur(A + B @ F_next)) or next_step >= step:
            break
        F, step = F_next, next_step
        if step <= 4 * np.finfo(float).eps:
            break
    return F


def lq_gain(A: Array, B: Array, Q: Array, R: Array) -> Array:
    """Discrete LQ state feedback in the paper's sign convention ``u = F x`` (``eq-observera0``; ``A + B F`` Schur).

    The stabilizing DARE solution comes from :func:`scipy.linalg.solve_discrete_are` (the same solver whether or
    not slycot is installed) on the weights divided by one common factor ``c`` that makes ``||Q|| / c`` and
    ``||B (R / c)^{-1} B^T||`` equal (the gain does not depend on ``c``; ``Q = 1e8 I, R = I`` with ``B`` of
    order 1e-4 would otherwise give a pencil whose blocks differ by 1e15). The gain is then refined by at most
    :data:`LQ_REFINE_STEPS` Newton (Hewer) steps on the unscaled problem. (``control.dlqr`` through slycot left
    relative DARE residuals up to 5e-2 on the robotino's former moving-target weights, a problem of condition
    number below 5: :func:`lq_check`.)

    Parameters
    ----------
    A, B : arrays
        The plant; ``(A, B)`` stabilizable.
    Q, R : arrays
        Weights, ``Q >= 0``, ``R > 0``.

    Raises
    ------
    DesignError
        If the DARE has no stabilizing solution or ``A + B F`` is not Schur.
    """
    A, B, Q, R = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R))
    Q, R = 0.5 * (Q + Q.T), 0.5 * (R + R.T)   # weights symmetric up to rounding (scipy rejects > 100 ulp)
    try:
        nq, ng = np.linalg.norm(Q), np.linalg.norm(B @ np.linalg.solve(R, B.T))
        c = float(np.sqrt(nq / ng)) if nq > 0 and ng > 0 else 1.0
        P = sla.solve_discrete_are(A, B, Q / c, R / c) * c
        require_finite("the LQ Riccati solution", P)
        F = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        raise DesignError(f"the LQ Riccati equation has no stabilizing solution ({exc})") from exc
    if not is_schur(A + B @ F):
        raise DesignError(f"A + B F is not Schur (spectral radius {spectral_radius(A + B @ F):.6g})")
    return _refine(A, B, Q, R, F)


@dataclass(frozen=True)
class LqCheck:
    """Result of :func:`lq_check`: how well a stored gain satisfies the LQ optimality conditions.

    Attributes
    ----------
    cond : float
        Relative normwise condition number of the LQ gain in ``(A, B, Q, R)`` (:func:`lq_condition`):
        ``||dF||_F / ||F||_F <= cond * sqrt(sum_X (||dX||_F / ||X||_F)^2)`` to first order. (Not called
        ``kappa``: the paper's ``kappa`` is the number of moving-target modes.)
    error : float
        ``||F - F_next||_F / ||F||_F`` for one Newton step ``F_next`` from ``F``: to first order the relative
        distance of ``F`` from the optimal gain (Newton converges quadratically). ``inf`` if ``A + B F`` is not
        Schur.
    radius : float
        Spectral radius of ``A + B F``.
    dare_residual : float
        Relative residual ``||A^T P A - A^T P B (R + B^T P B)^{-1} B^T P A + Q - P||_F / ||P||_F`` of the cost
        ``P`` of ``F``.
    """

    cond: float
    error: float
    radius: float
    dare_residual: float

    @property
    def bound(self) -> float:
        """``max(1, cond) * LQ_DATA_RTOL``: the largest :attr:`error` of a gain computed from data correct to
        :data:`~cpsdesign.lti.tolerances.LQ_DATA_RTOL` (relative)."""
        return max(1.0, self.cond) * LQ_DATA_RTOL


def _gain_derivative(A: Array, B: Array, Q: Array, R: Array, F: Array, P: Array, S: Array, lu,
                     dA: Array, dB: Array, dQ: Array, dR: Array) -> Array:
    """``dF`` of the LQ gain for the data perturbation ``(dA, dB, dQ, dR)`` (linearized DARE; ``S = R + B^T P B``,
    ``lu`` the factorization of ``X -> X - A_F^T X A_F``)."""
    n = A.shape[0]
    T = (A + B @ F).T @ P @ (dA + dB @ F)
    rhs = dQ + F.T @ dR @ F + T + T.T
    dP = sla.lu_solve(lu, rhs.ravel(order="F")).reshape((n, n), order="F")
    return -np.linalg.solve(S, dB.T @ P @ A + B.T @ dP @ A + B.T @ P @ dA
                            + (dR + dB.T @ P @ B + B.T @ P @ dB + B.T @ dP @ B) @ F)


def _unit_perturbations(X: Array, symmetric: bool):
    """An orthonormal basis (Frobenius) of the perturbations of ``X`` (of the symmetric ones if ``symmetric``)."""
    for idx in np.ndindex(X.shape):
        if symmetric and idx[0] > idx[1]:
            continue
        E = np.zeros(X.shape)
        E[idx] = 1.0
        yield (E + E.T) / np.sqrt(2.0) if symmetric and idx[0] != idx[1] else E


def lq_condition(A: Array, B: Array, Q: Array, R: Array, F: Array, P: Array) -> float:
    """:attr:`LqCheck.cond` at the stabilizing gain ``F`` with cost ``P`` (first-order perturbation theory).

    With ``A_F = A + B F`` and ``S = R + B^T P B`` the linearized DARE and gain are
    ``dP - A_F^T dP A_F = dQ + F^T dR F + A_F^T P (dA + dB F) + (dA + dB F)^T P A_F`` and
    ``S dF = -(dB^T P A + B^T dP A + B^T P dA) - (dR + dB^T P B + B^T P dB + B^T dP B) F``. The Jacobian is
    evaluated on an orthonormal basis of each data matrix's perturbations (symmetric for ``Q``, ``R``) scaled by
    that matrix's norm; the result is its spectral norm over ``||F||_F``. The Lyapunov operator is factored as
    an ``n_x^2 x n_x^2`` matrix (``O(n_x^6)``: a second for ``n_x = 40``).
    """
    n, A_F = A.shape[0], A + B @ F
    lu = sla.lu_factor(np.eye(n * n) - np.kron(A_F.T, A_F.T))   # X - A_F^T X A_F on column-major vec(X)
    S = R + B.T @ P @ B
    data = {"A": A, "B": B, "Q": Q, "R": R}
    cols = []
    for name, X in data.items():
        scale = float(np.linalg.norm(X))
        if scale == 0.0:
            continue
        for E in _unit_perturbations(X, symmetric=name in "QR"):
            d = {k: (scale * E if k == name else np.zeros_like(v)) for k, v in data.items()}
            cols.append(_gain_derivative(A, B, Q, R, F, P, S, lu, d["A"], d["B"], d["Q"], d["R"]).ravel())
    if not cols:
        return 0.0
    return float(np.linalg.norm(np.array(cols).T, 2) / max(np.linalg.norm(F), 1e-300))


def lq_check(A: Array, B: Array, Q: Array, R: Array, F: Array) -> LqCheck:
    """Check a gain ``F`` (``u = F x``) against the LQ problem ``(A, B, Q, R)`` by its optimality conditions.

    Nothing is solved that could be ill-posed for a well-conditioned problem: the cost of ``F`` (a Lyapunov
    equation of the closed loop), one Newton step from ``F`` and the gain's condition number. By duality the
    predictor gain ``L`` of ``eq-observer-ka`` (:func:`kalman_predictor`) is checked as
    ``lq_check(A.T, C.T, Sigma_w, Sigma_nu, -L.T)``.
    """
    A, B, Q, R, F = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, Q, R, F))
    rho = spectral_radius(A + B @ F)
    if not is_schur(A + B @ F):
        return LqCheck(cond=np.inf, error=np.inf, radius=rho, dare_residual=np.inf)
    F_next, P = _newton_step(A, B, Q, R, F)
    error = float(np.linalg.norm(F - F_next) / max(np.linalg.norm(F), 1e-300))
    res = A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q - P
    return LqCheck(cond=lq_condition(A, B, Q, R, F, P), error=error, radius=rho,
                   dare_residual=float(np.linalg.norm(res) / max(np.linalg.norm(P), 1e-300)))


def check_gain_conditioning(checks: dict[str, LqCheck]) -> None:
    """Refuse or warn about ill-conditioned derived gains, and refuse a computed gain that misses its optimum.

    Parameters
    ----------
    checks : dict
        :func:`lq_check` of each derived gain, keyed by the YAML path of its weights
        (``design.state_feedback.lqr``, ``design.moving_target.modes[2].F.lqr``, ``...L.kalman``).

    Raises
    ------
    DesignError
        Naming the path, if a gain's condition number exceeds :data:`~cpsdesign.lti.tolerances.LQ_COND_MAX`
        (its weights do not determine it well enough for ``verify`` to check it), or its Newton-step distance
        exceeds :attr:`LqCheck.bound`.

    Warns
    -----
    DesignWarning
        Naming the path, if a gain's condition number exceeds :data:`~cpsdesign.lti.tolerances.LQ_COND_WARN`.
    """
    for at, c in checks.items():
        what = "LQ weights Q, R" if "lqr" in at else "Kalman covariance scales"
        if not c.cond <= LQ_COND_MAX:
            raise DesignError(f"{at} is ill-conditioned: the gain's relative condition number in its Riccati "
                              f"problem is {c.cond:.3g} (> {LQ_COND_MAX:g}), so the {what} do not determine it to "
                              "1e-3 and verify could not check it; choose weights of a better conditioned problem")
        if c.cond > LQ_COND_WARN:
            warnings.warn(DesignWarning(f"{at}: the Riccati problem of the {what} is ill-conditioned (relative "
                                        f"condition number of the gain {c.cond:.3g} > {LQ_COND_WARN:g}: rounding "
                                        f"alone moves the gain by about {c.cond * np.finfo(float).eps:.1g} "
                                        "relative)"), stacklevel=2)
        if not c.error <= c.bound:
            raise DesignError(f"the computed gain of {at} is {c.error:.3g} (relative, one Newton step) from the "
                              f"optimum of its {what}, more than max(1, cond) * {LQ_DATA_RTOL:g} = {c.bound:.3g}")
