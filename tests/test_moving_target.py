"""Theorem th1 (eq-observera): a plant side with other gains (F_i, L_i) realizes the nominal controller.

Expected values are identities, not stored numbers: the mode's map (y, v) -> u must equal the nominal
one, [K  I] with K = -X^{-1} Y from the nominal coprime factors (eq-TF-MN), on a frequency grid and in the
time domain from zero state; the paper's alternative post-filter M_i Q_i must not.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

from cpsdesign import read_bundle
from cpsdesign.errors import DesignError
from cpsdesign.lti.systems import circle_grid, freqresp, lsim
from cpsdesign.synthesis.kalman import kalman_predictor, lq_gain
from cpsdesign.synthesis.moving_target import (
    MOVING_TARGET_RTOL, moving_target_mode, nominal_plant_side, plant_side_system,
)


@pytest.fixture(scope="module")
def robotino():
    d = read_bundle(ROOT / "designs" / "golden" / "robotino")
    p = d.plant
    F_i = lq_gain(p.A, p.B, 10.0 * np.eye(p.n_x), np.eye(p.n_u))
    L_i = kalman_predictor(p.A, p.C, p.Sigma_w, 4.0 * p.Sigma_nu).L
    return d, F_i, L_i


def _nominal_map(d, z):
    f = d.factors
    K = -np.linalg.solve(freqresp(f.X, z), freqresp(f.Y, z))
    return np.concatenate([K, np.broadcast_to(np.eye(d.plant.n_u), K.shape[:1] + (d.plant.n_u,) * 2)], axis=2)


def test_nominal_plant_side_is_the_controller_K(robotino):
    d, _, _ = robotino
    p, f = d.plant, d.factors
    side = nominal_plant_side(p.A, p.B, p.C, p.D, d.F, d.kalman.L, f, p.dt)
    _, z = circle_grid(100)
    G0 = _nominal_map(d, z)
    np.testing.assert_allclose(freqresp(side, z), G0, atol=1e-10 * np.abs(G0).max())


def _mode(robotino):
    d, F_i, L_i = robotino
    p = d.plant
    m = moving_target_mode(p.A, p.B, p.C, p.D, d.F, d.kalman.L, F_i, L_i, p.dt)
    return d, p, m, F_i, L_i


def test_mode_realizes_the_nominal_plant_side(robotino):
    d, p, m, F_i, L_i = _mode(robotino)
    assert m.error <= MOVING_TARGET_RTOL
    assert not np.allclose(F_i, d.F) and not np.allclose(L_i, d.kalman.L)  # a different mode indeed
    _, z = circle_grid(150, include_nyquist=False)
    mode = plant_side_system(p.A, p.B, p.C, p.D, F_i, L_i, m.Q_i, m.prefilter, p.dt)
    G0 = _nominal_map(d, z)
    np.testing.assert_allclose(freqresp(mode, z), G0, atol=1e-9 * np.abs(G0).max())


def test_mode_and_nominal_agree_in_the_time_domain_from_zero_state(robotino):
    d, p, m, F_i, L_i = _mode(robotino)
    nominal = nominal_plant_side(p.A, p.B, p.C, p.D, d.F, d.kalman.L, d.factors, p.dt)
    mode = plant_side_system(p.A, p.B, p.C, p.D, F_i, L_i, m.Q_i, m.prefilter, p.dt)
    yv = np.random.default_rng(0).standard_normal((300, p.n_y + p.n_u))
    u0, u1 = lsim(nominal, yv), lsim(mode, yv)
    np.testing.assert_allclose(u1, u0, atol=1e-9 * np.abs(u0).max())


def _random_case(seed):
    rng = np.random.default_rng(seed)
    n, m_, q, dt = 5, 2, 3, 0.05
    A = rng.standard_normal((n, n))
    A *= rng.uniform(0.7, 1.3) / max(abs(np.linalg.eigvals(A)))
    B, C, D = rng.standard_normal((n, m_)), rng.standard_normal((q, n)), 0.2 * rng.standard_normal((q, m_))
    F, L = lq_gain(A, B, np.eye(n), np.eye(m_)), kalman_predictor(A, C, np.eye(n), np.eye(q)).L
    F_i = lq_gain(A, B, rng.uniform(0.1, 10) * np.eye(n), np.eye(m_))
    L_i = kalman_predictor(A, C, np.eye(n), rng.uniform(0.1, 10) * np.eye(q)).L
    return A, B, C, D, F, L, F_i, L_i, dt


def test_the_papers_alternative_post_filter_M_i_Q_i_does_not_realize_K():
    # eq-observera prints r_Q_i = M_i Q_i r_y_i once: with that post-filter (and its prefilter
    # X_i + M_i Q_i N_hat_i) the plant side is another controller.
    A, B, C, D, F, L, F_i, L_i, dt = _random_case(3)
    m = moving_target_mode(A, B, C, D, F, L, F_i, L_i, dt)
    MQ = m.factors.M * m.Q_i
    wrong = plant_side_system(A, B, C, D, F_i, L_i, MQ, m.factors.X + MQ * m.factors.N_hat, dt)
    right = plant_side_system(A, B, C, D, F_i, L_i, m.Q_i, m.prefilter, dt)
    _, z = circle_grid(100)
    G = freqresp(right, z)
    assert np.abs(freqresp(wrong, z) - G).max() > 1e-2 * np.abs(G).max()


@pytest.mark.parametrize("seed", range(6))
def test_random_plants_and_modes(seed):
    assert moving_target_mode(*_random_case(seed)).error <= MOVING_TARGET_RTOL


def test_unstable_observer_gain_is_refused(robotino):
    d, F_i, _ = robotino
    p = d.plant
    with pytest.raises(DesignError, match="A - L_i C is not Schur"):
        moving_target_mode(p.A, p.B, p.C, p.D, d.F, d.kalman.L, F_i, np.zeros_like(d.kalman.L) - 5.0, p.dt)
