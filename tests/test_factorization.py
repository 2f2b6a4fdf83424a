"""Coprime factors (eq-TF-MN), the Bezout identity (eq-3a) and the Youla controller (eq-Youla)."""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cpsdesign.lti.factorization import bezout_residual, coprime_factors, youla_controller
from cpsdesign.lti.systems import freqresp, is_schur, ss
from cpsdesign.synthesis.kalman import kalman_predictor, lq_gain


def _random_plant(seed: int, n_x: int, n_u: int, n_y: int):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n_x, n_x)) * 1.1 / np.sqrt(n_x)  # often open-loop unstable
    B, C, D = rng.normal(size=(n_x, n_u)), rng.normal(size=(n_y, n_x)), rng.normal(size=(n_y, n_u))
    F = lq_gain(A, B, np.eye(n_x), np.eye(n_u))
    L = kalman_predictor(A, C, np.eye(n_x), np.eye(n_y)).L
    return rng, A, B, C, D, F, L


def test_robotino_bezout(robotino):
    # Bound 1e-10: the Bezout identity holds exactly, so only rounding remains (entries of the
    # factors are O(1e3)); 200-point grid.
    assert bezout_residual(robotino.factors, n_points=200) < 1e-10


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n_x=st.integers(1, 6), n_u=st.integers(1, 3), n_y=st.integers(1, 3))
def test_bezout_with_general_weights(seed, n_x, n_u, n_y):
    rng, A, B, C, D, F, L = _random_plant(seed, n_x, n_u, n_y)
    W = np.eye(n_y) + 0.3 * rng.normal(size=(n_y, n_y))
    V = np.eye(n_u) + 0.3 * rng.normal(size=(n_u, n_u))
    f = coprime_factors(A, B, C, D, F, L, 0.1, W=W, V=V)
    assert bezout_residual(f) < 1e-9


def test_printed_X_hat_fails_for_general_W(robotino):
    """The paper's X_hat = (A+BF, L, C+DF, W^-1) breaks eq-3a when W != I (module docstring)."""
    r = robotino
    W = np.diag([2.0, 3.0, 4.0])
    f = coprime_factors(r.A, r.B, r.C, r.D, r.F, r.L, r.dt, W=W)
    printed = dataclasses.replace(
        f, X_hat=ss(r.A + r.B @ r.F, r.L, r.C + r.D @ r.F, np.linalg.inv(W), r.dt))
    assert bezout_residual(f) < 1e-10
    assert bezout_residual(printed) > 1e-3


def test_factors_represent_plant():
    _, A, B, C, D, F, L = _random_plant(3, 4, 2, 3)
    f = coprime_factors(A, B, C, D, F, L, 0.1)
    z = np.exp(1j * np.linspace(0.1, 3.0, 13))
    G = freqresp(ss(A, B, C, D, 0.1), z)
    right = freqresp(f.N, z) @ np.linalg.inv(freqresp(f.M, z))
    left = np.linalg.solve(freqresp(f.M_hat, z), freqresp(f.N_hat, z))
    assert np.abs(G - right).max() < 1e-9 and np.abs(G - left).max() < 1e-9


def test_youla_controller_matches_transfer_formula():
    rng, A, B, C, D, F, L = _random_plant(7, 4, 2, 3)
    Q = ss(np.diag([0.3, -0.5]), rng.normal(size=(2, 3)), rng.normal(size=(2, 2)),
           rng.normal(size=(2, 3)), 0.1)
    f = coprime_factors(A, B, C, D, F, L, 0.1)
    K = youla_controller(A, B, C, D, F, L, Q)
    z = np.exp(1j * np.linspace(0.05, 3.1, 17))
    fr = lambda s: freqresp(s, z)  # noqa: E731
    # Independent: K = -(X + Q N_hat)^{-1} (Y - Q M_hat) from the factors' frequency responses.
    K_ref = -np.linalg.solve(fr(f.X) + fr(Q) @ fr(f.N_hat), fr(f.Y) - fr(Q) @ fr(f.M_hat))
    assert np.abs(fr(K) - K_ref).max() < 1e-9
    # Every Youla controller with Q in RH_inf stabilizes G (positive feedback u = K y).
    loop = ct.feedback(ss(A, B, C, D, 0.1), K, sign=+1)
    assert is_schur(loop.A)


def test_MN_and_T1_stack_factors(robotino):
    f = robotino.factors
    z = np.exp(1j * np.array([0.3, 2.0]))
    assert np.allclose(freqresp(f.MN, z), np.concatenate([freqresp(f.M, z), freqresp(f.N, z)], 1))
    assert np.allclose(freqresp(f.T1, z),
                       np.concatenate([-freqresp(f.Y_hat, z), freqresp(f.X_hat, z)], 1))
