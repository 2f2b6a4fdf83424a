"""The regular detector's law under a multiplicative attack on ``r_yu``: a static ``Pi_a`` (``eq-sa-de``), or the attacker's Kalman design of ``eq-sa-de1`` in its LTI limit.

**Attacked loop.** With ``Psi`` off, ``r_yu^a = Pi_a (r_yu - zeta_hat) + zeta_hat`` in ``eq15-38`` and
``eq15-38c`` gives (for ``Pi_a = -I`` this is ``eq-sa-fd``)::

    e = r_yu^a - Q_r2 v = (I - Pi_a Q_r2 Q_uMC)^{-1} (Pi_a Q_r1 r_y + (I - Pi_a)(zeta_hat - Q_r2 v)),

so the regular residual ``R_bar e`` is Gaussian with the stationary covariance of
``G_s = R_bar (I - Pi_a Q_r2 Q_uMC)^{-1} Pi_a Q_r1`` driven by ``r_y ~ N(0, Sigma_ry)`` and, per run, the
DC mean of ``G_d = R_bar (I - Pi_a Q_r2 Q_uMC)^{-1} (I - Pi_a)`` on ``zeta_hat - Q_r2(1) v``. Its alarm
probability is :func:`cpsdesign.verification.quadform.gaussian_quadratic_sf`. The composition holds for a dynamic
``Pi_a(z)`` as well (operators in that order).

**Kalman design.** The attacker's filter of ``eq-sa-de1`` (:class:`cpsdesign.simulation.attacks.KalmanStealthyAttack`)
has the time-varying gains ``K(k)``, ``Xi(k)``. Its covariance recursion is the Riccati recursion of the
filter of the model ``(A_Pi, C_Pi, W_Pi, Sigma_hat)``, so ``P(k)`` tends to the stabilizing solution
``P_inf`` of the DARE ``P = A_Pi P A_Pi^T - A_Pi P C_Pi^T (C_Pi P C_Pi^T + Sigma_hat)^{-1} C_Pi P A_Pi^T + W_Pi``
(``P0 = Sigma_hat > 0``). Then ``K_inf = A_Pi P_inf C_Pi^T Sigma_Delta^{-1}``,
``Sigma_Delta = C_Pi P_inf C_Pi^T + Sigma_hat``, ``Xi_inf = Sigma_hat^{1/2} U Sigma_Delta^{-1/2}`` and the
attack is LTI::

    Delta = [I - C_Pi (zI - A_Pi + K_inf C_Pi)^{-1} K_inf] (r_yu - zeta_hat),   r_yu^a - zeta_hat = Xi_inf Delta,
    Pi_a(z) = Xi_inf [I - C_Pi (zI - A_Pi + K_inf C_Pi)^{-1} K_inf],

one per run (each run's attacker fits ``A_Pi``, ``Sigma_hat`` to its own eavesdropped data). The limit
comes from the DARE (:func:`scipy.linalg.solve_discrete_are`), not from the simulator's recursion; the
recursion only says from which sample its gains are within :data:`GAIN_TOL` of the limit. With the paper's
recursion (``W_Pi = 0``) and a Schur ``A_Pi``, ``P = 0`` solves the DARE and is stabilizing
(``A_Pi - K C_Pi = A_Pi``), so ``K_inf = 0`` and ``Pi_a = Sigma_hat^{1/2} U Sigma_hat^{-1/2}`` -- ``-I``
for ``U = -I``: asymptotically the paper's Kalman attack is the static attack ``Pi_a = -I``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg as sl

from ...errors import SimulationError
from ...lti.systems import (
    Array, freqresp, inv_I_minus, require_finite, spectral_radius, ss, ss_data, stationary_autocovariances,
)
from ...simulation.attacks import KalmanStealthyAttack
from .. import quadform
from .cases import SETTLE_DECAY

#: The attacker's gains count as converged once ``||(K(k) - K_inf) C_Pi||_2 <= GAIN_TOL`` and
#: ``||Xi(k) - Xi_inf||_2 <= GAIN_TOL ||Xi_inf||_2`` in every run (the decay every transient has before a
#: statistic is measured, :data:`cpsdesign.verification.montecarlo.cases.SETTLE_DECAY`).
GAIN_TOL = SETTLE_DECAY


@dataclass(frozen=True, eq=False)
class RegularLaw:
    """The regular detector under a multiplicative attack, per run.

    Attributes
    ----------
    p : (runs,) array
        Per-sample alarm probability of each run once the attacked loop is stationary.
    start : int
        First sample of the prediction: the attack's start, plus ``converged``, plus the attacked loop's
        settling (every mode decayed by :data:`cpsdesign.verification.montecarlo.cases.SETTLE_DECAY`).
    converged : int
        Samples after the attack's start from which the attacker's gains stay within :data:`GAIN_TOL` of
        their limit (0 for a static ``Pi_a``; -1: not within the attack).
    """

    p: Array
    start: int
    converged: int = 0


@dataclass(frozen=True, eq=False)
class AttackChannels:
    """Each run's LTI multiplicative attack channel and from when it holds.

    Attributes
    ----------
    pairs : list of (control.StateSpace, control.StateSpace)
        Per run, ``Pi_a(z)`` and ``I - Pi_a(z)``.
    converged : int
        Samples after the attack's start from which the channel is LTI (0 for a static ``Pi_a``; -1: not
        within the attack).
    """

    pairs: list[tuple[ct.StateSpace, ct.StateSpace]]
    converged: int


@dataclass(frozen=True, eq=False)
class KalmanLimit:
    """The LTI limit of each run's attacker filter (module docstring).

    Attributes
    ----------
    A, C : (runs, n, n), (runs, n_y, n) arrays
        The attacker's model ``A_Pi``, ``C_Pi``.
    P, K, Xi : (runs, n, n), (runs, n, n_y), (runs, n_y, n_y) arrays
        ``P_inf`` (stabilizing DARE solution), ``K_inf``, ``Xi_inf``.
    converged : int
        First ``j`` (samples after the attack's start) from which every run's ``K(j)``, ``Xi(j)`` of the
        recursion stay within :data:`GAIN_TOL` of ``K_inf``, ``Xi_inf`` over the horizon; -1 if none.
    """

    A: Array
    C: Array
    P: Array
    K: Array
    Xi: Array
    converged: int

    def channels(self, dt: float) -> list[tuple[ct.StateSpace, ct.StateSpace]]:
        """Each run's ``(Pi_a(z), I - Pi_a(z))``: states ``x_Pi``, ``x^+ = (A - K C) x + K r``,
        ``Pi_a r = Xi (r - C x)``."""
        out = []
        for A, C, K, Xi in zip(self.A, self.C, self.K, self.Xi):
            F, n_y = A - K @ C, Xi.shape[0]
            out.append((ss(F, K, -Xi @ C, Xi, dt), ss(F, K, Xi @ C, np.eye(n_y) - Xi, dt)))
        return out


def _sym_pow(S: Array, p: float) -> Array:
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    return (V * w ** p) @ V.T


def _dare(A: Array, C: Array, W: Array, S: Array) -> Array:
    """Stabilizing solution of the filter DARE of ``(A, C, W, S)`` (module docstring)."""
    try:
        P = sl.solve_discrete_are(A.T, C.T, W, S)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SimulationError(f"the attacker's Riccati equation (eq-sa-de1) has no stabilizing solution: "
                              f"{exc}") from None
    require_finite("the attacker's Riccati solution (eq-sa-de1)", P, error=SimulationError)
    K = A @ P @ C.T @ np.linalg.inv(C @ P @ C.T + S)
    if spectral_radius(A - K @ C) >= 1.0:
        raise SimulationError("the attacker's Riccati equation (eq-sa-de1) has no stabilizing solution "
                              f"(spectral radius of A_Pi - K C_Pi: {spectral_radius(A - K @ C):.6g})")
    return 0.5 * (P + P.T)


def kalman_limit(attack: KalmanStealthyAttack, runs: int, n_steps: int, tol: float = GAIN_TOL) -> KalmanLimit:
    """The LTI limit of ``attack``'s filter per run, and from when its recursion is within ``tol`` of it.

    Parameters
    ----------
    attack : KalmanStealthyAttack
        One attacker design per run (``eq-sa-de1``; arrays with or without a leading runs axis).
    runs, n_steps : int
        Runs, and samples of the attack over which the recursion's gains are compared with the limit.
    tol : float
        :data:`GAIN_TOL`.

    Raises
    ------
    SimulationError
        If a run's DARE has no stabilizing solution.
    """
    S = np.broadcast_to(np.asarray(attack.Sigma_hat, float), (runs,) + np.shape(attack.Sigma_hat)[-2:])
    A = np.broadcast_to(np.asarray(attack.A_Pi, float), (runs,) + np.shape(attack.A_Pi)[-2:])
    C = np.broadcast_to(np.asarray(attack.C_Pi, float), (runs,) + np.shape(attack.C_Pi)[-2:])
    n, n_y = A.shape[-1], S.shape[-1]
    U = -np.eye(n_y) if attack.U is None else np.asarray(attack.U, float)
    W = np.zeros((n, n)) if attack.W_Pi is None else np.asarray(attack.W_Pi, float)
    P = np.array([_dare(A[r], C[r], W, S[r]) for r in range(runs)])
    SD = C @ P @ np.swapaxes(C, -1, -2) + S
    K = A @ P @ np.swapaxes(C, -1, -2) @ np.linalg.inv(SD)
    Xi = np.array([_sym_pow(S[r], 0.5) @ U @ _sym_pow(SD[r], -0.5) for r in range(runs)])
    K_t, Xi_t, _ = attack.gains(runs, n_steps)
    err_K = np.linalg.norm((K_t - K) @ C, 2, axis=(-2, -1)).max(axis=1)
    err_Xi = (np.linalg.norm(Xi_t - Xi, 2, axis=(-2, -1)) / np.linalg.norm(Xi, 2, axis=(-2, -1))).max(axis=1)
    bad = np.flatnonzero(~((err_K <= tol) & (err_Xi <= tol)))
    converged = 0 if bad.size == 0 else (int(bad[-1]) + 1 if bad[-1] + 1 < n_steps else -1)
    return KalmanLimit(np.array(A), np.array(C), P, K, Xi, converged)


def attacked_regular_law(mode, Pi: ct.StateSpace, I_minus_Pi: ct.StateSpace, offsets: Array,
                         Sigma_ry: Array) -> tuple[Array, float]:
    """Alarm probabilities of the regular detector of ``mode`` for runs sharing ``Pi_a`` (module docstring).

    Parameters
    ----------
    mode : ModeDesign
        The active mode: ``Q_r1``, ``Q_r2``, ``Q_uMC`` and the attack detector (``R_bar``, threshold).
    Pi, I_minus_Pi : StateSpace
        ``Pi_a(z)`` and ``I - Pi_a(z)`` (``n_y x n_y``; static gains for ``eq-sa-de``).
    offsets : (runs, n_y) array
        ``zeta_hat - Q_r2(1) v`` of each run.
    Sigma_ry : (n_y, n_y) array
        Covariance of the white ``r_y``.

    Returns
    -------
    p : (runs,) array
        Per-sample alarm probability of each run in the stationary attacked loop.
    radius : float
        Spectral radius of the attacked loop ``(I - Pi_a Q_r2 Q_uMC)^{-1}``.
    """
    m, one = mode, np.array([1.0])
    loop = inv_I_minus(Pi * m.Q_r2 * m.Q_uMC)
    G_s = m.attack.post_filter * loop * Pi * m.Q_r1
    G_d = m.attack.post_filter * loop * I_minus_Pi
    Sigma = stationary_autocovariances(G_s, Sigma_ry, 0)[0]
    means = offsets @ np.real(freqresp(G_d, one)[0]).T
    p = np.asarray(quadform.gaussian_quadratic_sf(m.attack.threshold, means, 0.5 * (Sigma + Sigma.T)), float)
    return p, spectral_radius(ss_data(loop)[0])


__all__ = ["AttackChannels", "GAIN_TOL", "KalmanLimit", "RegularLaw", "attacked_regular_law", "kalman_limit"]
