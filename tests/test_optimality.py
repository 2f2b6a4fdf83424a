"""Independent optimality reference for the model-matching problems (cpsdesign.verification.optimality).

Expected numbers come from closed forms (a removable row, optimum 2.5; one unstable zero of a
scalar ``T2``, optimum 4/3 by Nevanlinna--Pick), from the validated slycot SB10DD optimum of the
robotino reconfigured mode (1.188022536, as in tests/test_resilient.py), and from independent
methods: the bounded-real-lemma LMI designs of cpsdesign.synthesis.resilient / cpsdesign.synthesis.lmi (an achievable
level, so every lower bound must lie below it) and the frequency-wise Parrott bound of
cpsdesign.synthesis.resilient (separate code; nothing achievable lies below it).
"""

from __future__ import annotations

from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla

from cpsdesign.errors import DesignError
from cpsdesign.lti.factorization import coprime_factors
from cpsdesign.lti.norms import hinf_norm
from cpsdesign.lti.systems import block_diag, freqresp, is_schur, ss, ss_data, static_gain
from cpsdesign.plantfile.read import load_plant
from cpsdesign.synthesis.kalman import kalman_predictor, lq_gain
from cpsdesign.synthesis.lmi import model_matching
from cpsdesign.synthesis.pipeline import design
from cpsdesign.synthesis.resilient import gamma_r_y, parrott_lower_bound, synthesize_Q_r1, traditional_Q
from cpsdesign.verification.optimality import (
    independent_model_matching, independent_reference, problem_55, problem_56, problem_traditional,
)
from cpsdesign.verification.orthobasis import orthonormal_basis, transmission_zeros
from cpsdesign.verification.pick import pick_lower_bound

DESIGNS = Path(__file__).resolve().parents[1] / "designs"
#: Validated SB10DD optimum of problem (56) for the robotino reconfigured mode.
ROBOTINO_56 = 1.188022536


def _grid_peak(sys, n=5000):
    z = np.exp(1j * np.linspace(0.0, np.pi, n))
    return float(np.linalg.svd(freqresp(sys, z), compute_uv=False)[:, 0].max())


def _check_bracket(d, T1, T2, achieved, side="right"):
    """Properties every reference must have, against an achievable level from another method."""
    assert is_schur(ss_data(d.Q)[0])
    cl = ct.parallel(T1, ct.series(d.Q, T2) if side == "right" else ct.series(T2, d.Q))
    # the level is the norm of the returned Q, also on a dense grid (independent evaluation)
    assert _grid_peak(ss(*ss_data(cl), T1.dt)) <= d.gamma * (1 + 1e-9)
    assert d.lower_bound <= d.gamma
    assert d.lower_bound <= achieved * (1 + 1e-9)        # another method achieved this level
    assert d.gamma >= parrott_lower_bound(T1, T2, 2000, side=side) * (1 - 1e-12)


# ---------------------------------------------------------------------------- closed forms

def test_closed_form_removable_row():
    # T1 = [1/(z-0.3); 1/(z-0.6)], T2 = [1; 0]: Q = -1/(z-0.3) removes the first row, the
    # optimum is ||1/(z-0.6)||_inf = 1/(1-0.6) = 2.5 (closed form, also test_lmi.py).
    T1 = ss(np.diag([0.3, 0.6]), [[1.0], [1.0]], np.eye(2), [[0.0], [0.0]], 1.0)
    T2 = static_gain([[1.0], [0.0]], 1.0)
    d = independent_model_matching(T1, T2)
    assert d.gamma == pytest.approx(2.5, rel=1e-8)
    assert d.gamma >= 2.5 * (1 - 1e-9)                    # nothing beats the optimum
    assert d.lower_bound == pytest.approx(2.5, rel=1e-6)
    _check_bracket(d, T1, T2, 2.5)


def test_closed_form_unstable_zero():
    # T1 = z/(z-0.5), T2 = (z-2)/z: every T1 + T2 Q takes the value T1(2) = 4/3 at the unstable
    # zero z = 2, so the optimum is 4/3 (Nevanlinna--Pick, one point), attained by the constant
    # E = 4/3, i.e. Q = (4/3 - T1)/T2 = z/(3 (z - 0.5)) in RH_inf. Frequency-wise, T2 never
    # vanishes on the circle, so the Parrott bound is 0: only the Pick bound sees the zero.
    T1 = ss([[0.5]], [[1.0]], [[0.5]], [[1.0]], 1.0)
    T2 = ss([[0.0]], [[1.0]], [[-2.0]], [[1.0]], 1.0)
    assert transmission_zeros(T2) == pytest.approx([2.0], rel=1e-12)
    assert pick_lower_bound(T1, T2, np.array([0.5 + 0j])) == pytest.approx(4 / 3, rel=1e-8)
    assert pick_lower_bound(T1, T2, np.array([0.5 + 0j])) <= 4 / 3
    d = independent_model_matching(T1, T2)
    assert d.parrott_bound == pytest.approx(0.0, abs=1e-12)
    assert d.gamma == pytest.approx(4 / 3, rel=1e-8) and d.gamma >= 4 / 3 * (1 - 1e-9)
    assert d.lower_bound == pytest.approx(4 / 3, rel=1e-8)
    _check_bracket(d, T1, T2, 4 / 3)


def test_orthonormal_basis_gramian_and_zeros():
    # The basis states are orthonormal in H2: controllability Gramian I (Lyapunov solve).
    poles = (0j, 0.9 + 0j, 0.5 + 0.4j, -0.3 + 0j)
    A, b = orthonormal_basis(poles, 2, 0.1)
    assert A.shape == (10, 10)
    W = sla.solve_discrete_lyapunov(A, np.outer(b, b))
    assert np.abs(W - np.eye(10)).max() < 1e-10
    assert np.sort(np.abs(np.linalg.eigvals(A))) == pytest.approx(
        np.sort([0, 0, 0.9, 0.9, 0.3, 0.3] + [abs(0.5 + 0.4j)] * 4), abs=1e-6)
    # [(z-2)/z; (z-2)(z+0.5)/(z (z-0.3))] loses rank only at the common zero z = 2.
    T2 = ss(*ss_data(ct.tf2ss(ct.tf([[[1, -2, 0]], [[1, -1.5, -1]]],
                                    [[[1, 0, 0]], [[1, -0.3, 0]]], 1.0))), 1.0)
    z = transmission_zeros(T2)
    assert z == pytest.approx([2.0], rel=1e-8)
    assert np.linalg.svd(freqresp(T2, z)[0], compute_uv=False).min() < 1e-10


# ---------------------------------------------------------------------------- robotino

def test_robotino_reconfigured_56(robotino):
    f, rec = robotino.factors, robotino.modes["reconfigured"]
    P = problem_56(f, rec["Q_r2"], rec["Q_uMC"])
    d = independent_reference(P)
    lmi = synthesize_Q_r1(f, rec["Q_r2"], rec["Q_uMC"])
    assert d.gamma == pytest.approx(ROBOTINO_56, rel=1e-6)
    # the LMI's level carries its solver back-off (1e-9 relative here): not beaten beyond it
    assert d.gamma >= lmi.gamma_r_y * (1 - 1e-8)
    assert d.relative_gap <= 1e-6                         # certified by the Parrott bound
    _check_bracket(d, P.T1, P.T2, lmi.gamma_r_y)
    # the reference Q is a valid Q_r1: the paper's formula (eq16-21b) gives the same level
    again = gamma_r_y(f, d.Q, rec["Q_r2"], rec["Q_uMC"]).gamma
    assert again == pytest.approx(d.gamma, rel=1e-9)
    assert d.within(lmi.gamma_r_y, 1e-3) and d.times["total"] > 0
    assert independent_reference(P).gamma == d.gamma      # deterministic


def test_robotino_traditional(robotino):
    P = problem_traditional(robotino.factors)
    d = independent_reference(P)
    lmi = traditional_Q(robotino.factors)
    assert d.gamma == pytest.approx(lmi.gamma, rel=1e-6)
    assert d.gamma >= lmi.gamma * (1 - 1e-8)
    assert d.Q.noutputs == 3 and d.Q.ninputs == 3
    _check_bracket(d, P.T1, P.T2, lmi.gamma)


def test_reference_does_not_depend_on_slycot(robotino, monkeypatch):
    """slycot's Riccati design is a recorded cross-check: with slycot hidden the reference (level, Q, bounds) is
    the same, and the references run are named (issue 21: what verify checks must not depend on optional
    packages)."""
    import importlib.util

    P = problem_traditional(robotino.factors)
    with_slycot = independent_reference(P)
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "slycot" else find_spec(name, *a))
    without = independent_reference(P)
    assert without.route == with_slycot.route == "grid"
    assert (without.gamma, without.lower_bound) == (with_slycot.gamma, with_slycot.lower_bound)
    z = np.exp(1j * np.linspace(0, np.pi, 50))
    assert np.array_equal(freqresp(without.Q, z), freqresp(with_slycot.Q, z))
    assert without.gamma_riccati is None and "slycot not installed" in without.references[-1]
    assert any(r.startswith("Parrott bound") for r in without.references)
    if find_spec("slycot") is not None:
        assert with_slycot.gamma_riccati is not None and "not used for the verdict" in with_slycot.references[-1]


def test_robotino_tampered_Q_r1_is_caught(robotino):
    # A bundle whose synthesized Q_r1 is replaced by 0.75 Q_r1 (gamma made consistent):
    # gamma_r_y rises from 1.18802 to 1.84441, 55 % above the independent level.
    f, rec = robotino.factors, robotino.modes["reconfigured"]
    lmi = synthesize_Q_r1(f, rec["Q_r2"], rec["Q_uMC"])
    A, B, C, D = ss_data(lmi.Q_r1)
    Q_t = ss(A, B, 0.75 * C, 0.75 * D, f.M.dt)
    tampered = gamma_r_y(f, Q_t, rec["Q_r2"], rec["Q_uMC"]).gamma
    P = problem_56(f, rec["Q_r2"], rec["Q_uMC"])
    d = independent_reference(P)
    # The tampered level by another route: the peak of sigma_max(T1 + T2 Q_t) on a frequency grid.
    assert _grid_peak(ct.parallel(P.T1, ct.series(Q_t, P.T2)), 20001) == pytest.approx(tampered, rel=1e-6)
    assert tampered > d.gamma * 1.5
    assert d.within(lmi.gamma_r_y) and not d.within(tampered)


# ---------------------------------------------------------------------------- other designs

@pytest.fixture(scope="module")
def designs():
    return {name: design(load_plant(DESIGNS / f"{name}.yaml"))
            for name in ("quadruple_tank", "cart_pendulum")}


@pytest.mark.parametrize("name", ["quadruple_tank", "cart_pendulum"])
def test_design_files_reconfigured_56(designs, name):
    # Both reconfigured modes synthesize Q_r1 by LMI; the reference must agree within 1e-4
    # and certify itself (lower bound within 1e-4 of its level).
    D = designs[name]
    m = D.modes["reconfigured"]
    assert m.origin["Q_r1"] == "synthesized"
    P = problem_56(D.factors, m.Q_r2, m.Q_uMC)
    d = independent_reference(P)
    assert d.gamma == pytest.approx(m.gamma_r_y, rel=1e-4)
    assert d.relative_gap <= 1e-4
    _check_bracket(d, P.T1, P.T2, m.gamma_r_y)


def test_quadruple_tank_traditional(designs):
    D = designs["quadruple_tank"]
    P = problem_traditional(D.factors)
    d = independent_reference(P)
    assert d.gamma == pytest.approx(D.traditional.gamma, rel=1e-4)
    _check_bracket(d, P.T1, P.T2, D.traditional.gamma)


@pytest.mark.slow
def test_cart_pendulum_traditional(designs):
    # Open-loop unstable, one input, three outputs: Parrott gives only 31.8 of ~159.67, the
    # Pick bound (causality, slow poles) closes the gap to 1e-5.
    D = designs["cart_pendulum"]
    P = problem_traditional(D.factors)
    d = independent_reference(P)
    assert d.gamma == pytest.approx(D.traditional.gamma, rel=1e-4)
    assert d.parrott_bound < 0.25 * d.gamma and d.relative_gap <= 1e-4
    _check_bracket(d, P.T1, P.T2, D.traditional.gamma)


# ---------------------------------------------------------------------------- random plants

def _first_order(rng, dt, strictly_proper):
    d = 0.0 if strictly_proper else rng.uniform(0.2, 1.5) * rng.choice([-1, 1])
    b = rng.uniform(0.5, 2.0) * rng.choice([-1, 1])
    return ss([[rng.uniform(-0.8, 0.8)]], [[1.0]], [[b]], [[d]], dt)


def _diag(rng, rows, cols, dt, strictly_proper):
    """rows x cols, first-order SISO entries on the diagonal."""
    k = min(rows, cols)
    A, B, C, D = ss_data(block_diag([_first_order(rng, dt, strictly_proper) for _ in range(k)]))
    Bf, Cf, Df = np.zeros((k, cols)), np.zeros((rows, k)), np.zeros((rows, cols))
    Bf[:, :k], Cf[:k], Df[:k, :k] = B, C, D
    return ss(A, Bf, Cf, Df, dt)


def _random_case(seed):
    """Open-loop unstable plant, LQ gain, Kalman gain, diagonal Q_r2 / Q_uMC (seeded)."""
    rng = np.random.default_rng(seed)
    dt, n_x, n_u, n_y = 0.1, int(rng.integers(2, 7)), int(rng.integers(1, 4)), int(rng.integers(1, 4))
    A = rng.standard_normal((n_x, n_x))
    A *= rng.uniform(1.02, 1.3) / max(abs(np.linalg.eigvals(A)))
    B, C = rng.standard_normal((n_x, n_u)), rng.standard_normal((n_y, n_x))
    D = 0.3 * rng.standard_normal((n_y, n_u))
    F = lq_gain(A, B, np.eye(n_x), np.eye(n_u))
    L = kalman_predictor(A, C, np.eye(n_x), 0.5 * np.eye(n_y)).L
    factors = coprime_factors(A, B, C, D, F, L, dt)
    Q_r2 = _diag(rng, n_y, n_u, dt, seed % 2 == 0)
    Q_uMC = _diag(rng, n_u, n_y, dt, seed % 3 == 1)       # strictly proper: singular for SB10DD
    for _ in range(60):
        try:
            return factors, Q_r2, Q_uMC, problem_56(factors, Q_r2, Q_uMC)
        except DesignError:                               # shrink the loop gain (small gain)
            A_, B_, C_, D_ = ss_data(Q_uMC)
            Q_uMC = ss(A_, B_, 0.7 * C_, 0.7 * D_, dt)
    raise RuntimeError("no admissible random Q_r2, Q_uMC")


def _check_random(seed, rel=1e-3):
    factors, Q_r2, Q_uMC, P = _random_case(seed)
    lmi = synthesize_Q_r1(factors, Q_r2, Q_uMC)
    d = independent_reference(P)
    assert d.gamma == pytest.approx(lmi.gamma_r_y, rel=rel)
    # The LMI level is not an exact optimum (its strictness margin makes it conservative, by
    # up to 2e-6 relative on these seeds), so it bounds the reference only loosely from below.
    assert d.gamma >= lmi.gamma_r_y * (1 - 1e-5)
    _check_bracket(d, P.T1, P.T2, lmi.gamma_r_y)
    return d


@pytest.mark.parametrize("seed", [0, 1, 3, 5, 6, 7, 8, 10, 11])
def test_random_plants(seed):
    _check_random(seed)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 4, 9])
def test_random_plants_slow(seed):
    # seed 2: one column, the Pick bound stays 1.5e-4 below the optimum and the reference (the grid
    # route) 2.0e-3 above the LMI level (slycot's Riccati design, 8e-4 above, is a cross-check only: it
    # no longer decides the reference, so the claim loses sensitivity here but never fails a correct
    # design); seeds 4, 9: p = 6, m = q = 3.
    _check_random(seed, rel=2.5e-3 if seed == 2 else 1e-3)


# ---------------------------------------------------------------------------- problem (55)

def _random_Q_r2(seed):
    rng = np.random.default_rng(40 + seed)
    n_u, n = 1 + seed % 2, 3
    A = rng.standard_normal((n, n))
    A *= 0.8 / max(abs(np.linalg.eigvals(A)))
    return ss(A, rng.standard_normal((n, n_u)), rng.standard_normal((2, n)),
              0.3 * rng.standard_normal((2, n_u)), 0.1)


@pytest.mark.parametrize("seed", [1, 3])
def test_problem_55_left(seed):
    # Square Q_r2 (2 x 2) with an unstable zero z0 (2.947 resp. 1.285): at z0 some direction v
    # has Q_r2(z0) v = 0, so (I + Q Q_r2)(z0) v = v and the optimum is at least 1; the left
    # model matching by LMI reaches 1.
    Q_r2 = _random_Q_r2(seed)
    P = problem_55(Q_r2)
    assert P.side == "left"
    d = independent_reference(P)
    lmi = model_matching(P.T1, Q_r2, side="left")
    assert d.Q.noutputs == 2 and d.Q.ninputs == 2
    assert d.gamma == pytest.approx(1.0, rel=1e-6) and lmi.gamma == pytest.approx(1.0, rel=1e-6)
    assert d.lower_bound == pytest.approx(1.0, rel=1e-8)
    cl = ss(*ss_data(ct.parallel(P.T1, ct.series(Q_r2, d.Q))), 0.1)
    assert hinf_norm(cl).gamma == pytest.approx(d.gamma, rel=1e-9)
    _check_bracket(d, P.T1, Q_r2, lmi.gamma, side="left")


def test_problem_55_stable_left_inverse():
    # A tall Q_r2 (2 x 1) with D of full column rank has a stable left inverse here, so
    # Q = -Q_r2^-L gives I + Q Q_r2 = 0: the optimum is 0 (closed form).
    Q_r2 = _random_Q_r2(0)
    d = independent_reference(problem_55(Q_r2))
    assert d.gamma < 1e-10 and d.lower_bound == 0.0


# ---------------------------------------------------------------------------- errors

def test_errors():
    T1 = ss(np.diag([0.3, 0.6]), [[1.0], [1.0]], np.eye(2), [[0.0], [0.0]], 1.0)
    T2 = static_gain([[1.0], [0.0]], 1.0)
    with pytest.raises(DesignError, match="T1 is not stable"):
        independent_model_matching(ss([[1.2]], [[1.0]], [[1.0], [0.0]], [[0.0], [0.0]], 1.0), T2)
    with pytest.raises(DesignError, match="T1 has 2 outputs, T2 has 3"):
        independent_model_matching(T1, static_gain(np.ones((3, 1)), 1.0))
    with pytest.raises(DesignError, match="side must be 'right' or 'left'"):
        independent_model_matching(T1, T2, side="middle")
    with pytest.raises(DesignError, match=r"\(I - Q_r2 Q_uMC\)\^\{-1\} is not stable"):
        G = ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 1.0)             # loop gain 2 / (1 - 0.5)
        f = coprime_factors(np.array([[0.5]]), np.eye(1), np.eye(1), np.zeros((1, 1)),
                            np.zeros((1, 1)), np.zeros((1, 1)), 1.0)
        problem_56(f, G, static_gain([[2.0]], 1.0))
