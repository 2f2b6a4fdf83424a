"""The switched plant side (issue 13, item 2): cpsdesign.simulation.moving_target.

Expected values: the nominal loop of the bundled simulator (simulate_modified, an independent implementation
of the same equations, same noise by seed); Theorem th1's identity (the switched loop equals the nominal one to
rounding); the reset variant's transient is the free response of the new mode's filters, which must decay.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

from cpsdesign import read_bundle
from cpsdesign.lti.tolerances import MOVING_TARGET_RTOL
from cpsdesign.simulation import ModifiedConfig, Scenario, simulate_modified
from cpsdesign.simulation.attacks import AdditiveAttack, Sinusoid
from cpsdesign.simulation.moving_target import moving_target_loop, simulate_moving_target

V_BAR = [0.1, 0.05, 0.02]


@pytest.fixture(scope="module")
def case():
    d = read_bundle(ROOT / "designs" / "golden" / "robotino")
    cfg = ModifiedConfig.from_design(d, ["nominal"])
    sc = Scenario(40.0, V_BAR, attacks=(AdditiveAttack("a_uMC", Sinusoid([0.05, 0, -0.05], 0.2 * np.pi), 10.0, 30.0),))
    seq = d.moving_target.switching.sequence(d.moving_target.kappa, 400, seed=11)
    return d, cfg, sc, seq


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_without_switching_it_is_the_bundled_simulators_nominal_loop(case):
    d, cfg, sc, _ = case
    ref = simulate_modified(cfg, sc, runs=8, seed=3)
    res = simulate_moving_target(cfg, d.moving_target, sc, runs=8, seed=3)
    for a, b in (("y", "y"), ("u", "u"), ("u_MC", "u_MC"), ("r_yu", "r_yu_a"), ("r", None)):
        want = ref.post["nominal"] if b is None else getattr(ref, b)
        assert _rel(getattr(res, a), want) < 1e-12, a


def test_switched_loop_equals_the_nominal_one_and_the_sent_signal_moves(case):
    d, cfg, _, seq = case
    sc = Scenario(40.0, V_BAR)  # attack-free
    assert np.count_nonzero(np.diff(seq)) == 19  # 400 samples, dwell 20, never the same mode twice
    nom = simulate_moving_target(cfg, d.moving_target, sc, runs=8, seed=3)
    sw = simulate_moving_target(cfg, d.moving_target, sc, runs=8, seed=3, modes=seq)
    for a in ("y", "u", "u_MC", "r_yu", "r"):
        assert _rel(getattr(sw, a), getattr(nom, a)) < MOVING_TARGET_RTOL, a
    assert _rel(sw.r_yu_i, nom.r_yu_i) > 0.05  # what an eavesdropper sees does change


def test_every_bank_computes_the_applied_u(case):
    # th1: u_i - u = -V_0i (X u + Y y - v_bar) = 0 for every bank, whichever mode is applied
    d, cfg, sc, seq = case
    sys = moving_target_loop(cfg, d.moving_target, 1)
    rng = np.random.default_rng(0)
    X = np.zeros(sys.A.shape[0])
    worst = 0.0
    for _ in range(200):
        e = rng.standard_normal(sys.B.shape[1])
        z = sys.C @ X + sys.D @ e
        u = z[sys.outputs["u"]]
        worst = max(worst, max(np.abs(z[sys.outputs[f"u{j}"]] - u).max() for j in range(4)) / np.abs(u).max())
        X = sys.A @ X + sys.B @ e
    assert worst < MOVING_TARGET_RTOL


def test_reset_banks_give_a_decaying_transient(case):
    d, cfg, _, seq = case
    sc = Scenario(40.0, V_BAR)
    nom = simulate_moving_target(cfg, d.moving_target, sc, runs=4, seed=3)
    rs = simulate_moving_target(cfg, d.moving_target, sc, runs=4, seed=3, modes=seq, banks="reset")
    dev = np.abs(rs.y - nom.y).max(axis=(0, 2)) / np.abs(nom.y).max()
    k_sw = np.flatnonzero(np.diff(seq)) + 1
    assert dev[k_sw + 1].min() > 1e-3             # a transient after every switch
    assert dev[k_sw + 19].max() < 1e-6            # decayed within the dwell (loop radius about 0.45)


def test_under_attack_the_switched_reconstruction_keeps_Q_r2_V_0i_minus_I_a_uMC(case):
    # r_yu - r_yu,nominal = Q_r2 (V_0i - I) a_uMC: zero before the attack starts (sample 100), not after
    d, cfg, sc, seq = case
    nom = simulate_moving_target(cfg, d.moving_target, sc, runs=2, seed=3)
    sw = simulate_moving_target(cfg, d.moving_target, sc, runs=2, seed=3, modes=seq)
    dev = np.abs(sw.y - nom.y).max(axis=(0, 2)) / np.abs(nom.y).max()
    assert dev[:100].max() < MOVING_TARGET_RTOL and dev[100:300].max() > 1e-6


def test_a_station_using_the_nominal_filters_breaks_the_loop(case):
    d, cfg, sc, seq = case
    nom = simulate_moving_target(cfg, d.moving_target, sc, runs=4, seed=3)
    wrong = simulate_moving_target(cfg, d.moving_target, sc, runs=4, seed=3, modes=seq, station="nominal")
    assert _rel(wrong.y, nom.y) > 1e-2
