"""State feedback and the Kalman residual generator (eq-observer-ka)."""

from __future__ import annotations

import numpy as np
import pytest

from cpsdesign.errors import DesignError
from cpsdesign.lti.factorization import feedforward
from cpsdesign.lti.systems import is_schur, uncontrollable_modes
from cpsdesign.synthesis.kalman import dare_filter_residual, kalman_predictor, lq_gain


def test_robotino_F_reproduces_paper_feedforward(robotino):
    # Expected T: the paper's published feedforward (section "An experimental study");
    # the YAML's F was derived from it (docs/paper-errors.md, item 9). Bound 1e-3 absolute:
    # T is printed to 4 decimals.
    r = robotino
    T = feedforward(r.A, r.B, r.C, r.D, r.F)
    assert np.abs(T - r.T).max() < 1e-3


def test_robotino_kalman(robotino):
    r = robotino
    kp = kalman_predictor(r.A, r.C, r.Sigma_w, r.Sigma_nu)
    assert kp.dare_residual < 1e-10
    assert dare_filter_residual(r.A, r.C, r.Sigma_w, r.Sigma_nu, kp.P) < 1e-10
    assert is_schur(r.A - kp.L @ r.C) and is_schur(r.A + r.B @ r.F)
    # Sigma_ry = C P C^T + Sigma_nu and L = A P C^T Sigma_ry^-1 (eq-observer-ka).
    assert np.allclose(kp.Sigma_ry, r.C @ kp.P @ r.C.T + r.Sigma_nu, rtol=1e-12)
    assert np.allclose(kp.L @ kp.Sigma_ry, r.A @ kp.P @ r.C.T, rtol=1e-12)


def test_kalman_residual_covariance_by_simulation(robotino):
    """Sample covariance of r_y under H0 matches Sigma_ry (independent of the DARE)."""
    r = robotino
    rng = np.random.default_rng(1)
    n, T = 3, 40_000
    x = np.zeros(n)
    xh = np.zeros(n)
    Lw, Lv = np.linalg.cholesky(r.Sigma_w), np.linalg.cholesky(r.Sigma_nu)
    res = np.empty((T, 3))
    for k in range(T):
        y = r.C @ x + Lv @ rng.standard_normal(3)
        ry = y - r.C @ xh
        res[k] = ry
        x = r.A @ x + Lw @ rng.standard_normal(n)
        xh = r.A @ xh + r.L @ ry
    S = np.cov(res[1000:].T)
    # Diagonal: variance estimates of N ~ 39k samples; 5 standard errors (sqrt(2/N) relative).
    rel = np.abs(np.diag(S) / np.diag(r.Sigma_ry) - 1)
    assert rel.max() < 5 * np.sqrt(2 / (T - 1000))


def test_lq_gain_sign_convention():
    A = np.array([[1.2, 1.0], [0.0, 0.9]])
    B = np.array([[0.0], [1.0]])
    F = lq_gain(A, B, np.eye(2), np.eye(1))
    assert is_schur(A + B @ F)


def test_uncontrollable_modes_pbh():
    A = np.diag([1.5, 0.5])
    assert uncontrollable_modes(A, np.array([[0.0], [1.0]])) == [1.5]
    assert uncontrollable_modes(A, np.array([[1.0], [0.0]])) == []


def test_dare_without_stabilizing_solution():
    # Mode on the unit circle not excited by Sigma_w: no stabilizing solution.
    A = np.diag([1.0, 0.5])
    with pytest.raises(DesignError, match="no stabilizing solution|not Schur"):
        kalman_predictor(A, np.array([[0.0, 1.0]]), np.diag([0.0, 1.0]), np.eye(1))
