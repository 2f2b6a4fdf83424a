"""Well-posed checks of LQ / Kalman gains (issue 21, items 1 and 2).

``lq_gain`` solves badly scaled but well-conditioned problems to rounding; ``lq_check`` measures a stored
gain's distance from the optimum (one Newton step) and its condition number.

Where the expected numbers come from: the reference gains are ``scipy.linalg.solve_discrete_are`` on the
balanced weights (an independent solve, no refinement); the Newton-step distance of a gain perturbed by a
known amount is, to first order, that amount; the first-order condition number is compared with a
finite-difference estimate; the robotino's condition numbers (2.9, 3.9, 4.8 for ``F_i``) were measured with
this code and are asserted only to be below 10.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from conftest import ROBOTINO_YAML

from cpsdesign.plantfile.read import load_plant
from cpsdesign.synthesis.kalman import kalman_predictor, lq_check, lq_gain


@pytest.fixture(scope="module")
def plant():
    return load_plant(ROBOTINO_YAML).plant


@pytest.mark.parametrize("q", [1e6, 1e7, 1e8])
def test_lq_gain_is_accurate_and_independent_of_the_weights_scaling(plant, q):
    p = plant
    F1 = lq_gain(p.A, p.B, q * np.eye(3), np.eye(3))
    F2 = lq_gain(p.A, p.B, np.eye(3), np.eye(3) / q)
    # the gain depends only on the ratio of Q to R: equal to rounding (measured 1.7e-16 to 4.9e-16)
    np.testing.assert_allclose(F1, F2, rtol=1e-13, atol=0)
    c = lq_check(p.A, p.B, q * np.eye(3), np.eye(3), F1)
    # rounding level: Newton distance measured 0, DARE residual of F's cost <= 1.6e-16, cond 2.9 to 4.8
    assert c.error <= 1e-13 and c.dare_residual <= 1e-13 and c.cond < 10, c
    # the independent reference: scipy's DARE solution of the balanced weights (Q = I, R = I / q)
    P = sla.solve_discrete_are(p.A, p.B, np.eye(3), np.eye(3) / q)
    F_ref = -np.linalg.solve(np.eye(3) / q + p.B.T @ P @ p.B, p.B.T @ P @ p.A)
    np.testing.assert_allclose(F1, F_ref, rtol=1e-11, atol=0)


def test_newton_distance_measures_a_known_perturbation(plant):
    p = plant
    Q, R = np.eye(3), 1e-7 * np.eye(3)
    F = lq_gain(p.A, p.B, Q, R)
    E = np.random.default_rng(1).standard_normal(F.shape)
    for eps in (1e-4, 1e-6):
        Fp = F + eps * np.linalg.norm(F) * E / np.linalg.norm(E)
        # first order: the distance of Fp from the optimum F is eps (Newton's error is O(eps^2))
        assert lq_check(p.A, p.B, Q, R, Fp).error == pytest.approx(eps, rel=1e-2)


def test_kalman_gain_is_checked_by_duality(plant):
    p = plant
    L = kalman_predictor(p.A, p.C, p.Sigma_w, 4.0 * p.Sigma_nu).L
    c = lq_check(p.A.T, p.C.T, p.Sigma_w, 4.0 * p.Sigma_nu, -L.T)
    # scipy's filtering DARE without refinement: rounding level (measured 4.1e-15), cond measured 2.7
    assert c.error <= 1e-13 and c.cond < 10, c
    assert c.radius == pytest.approx(max(abs(np.linalg.eigvals(p.A - L @ p.C))), rel=1e-12)


def test_condition_number_matches_finite_differences(plant):
    p = plant
    Q, R = np.eye(3), 1e-7 * np.eye(3)
    F = lq_gain(p.A, p.B, Q, R)
    cond = lq_check(p.A, p.B, Q, R, F).cond
    rng = np.random.default_rng(0)
    worst, eps = 0.0, 1e-7
    for _ in range(20):
        dA, dB = rng.standard_normal((3, 3)), rng.standard_normal((3, 3))
        dA *= eps * np.linalg.norm(p.A) / np.linalg.norm(dA)
        dB *= eps * np.linalg.norm(p.B) / np.linalg.norm(dB)
        Fp = lq_gain(p.A + dA, p.B + dB, Q, R)
        worst = max(worst, np.linalg.norm(Fp - F) / np.linalg.norm(F) / (np.sqrt(2) * eps))
    # cond bounds every direction's amplification; 20 random directions come within a factor 20 of it
    assert cond / 20 <= worst <= cond * 1.01, (worst, cond)


def test_unstable_gain_has_no_optimality_check(plant):
    p = plant
    c = lq_check(p.A, p.B, np.eye(3), np.eye(3), np.zeros((3, 3)) + 1e5)
    assert c.error == np.inf and c.cond == np.inf and c.radius > 1

