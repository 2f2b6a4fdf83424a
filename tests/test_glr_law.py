"""The attacked ``r_PDD`` model behind the GLR claim (``cpsdesign.verification.montecarlo.glr_law``).

Expected values come from theorems, not from stored numbers: with ``Pi_a = I`` (no attack) the model
must reduce to the attack-free ``r_bar_PDD = R_PDD Gamma r_y``, which is white ``N(0, I)`` (Theorem
``th6`` applied to ``eq-PFD3``) with zero mean; and the model's mean under ``Pi_a = -I`` must equal
the noise-free closed-loop simulation of the attacked loop (an independent route: the simulator's
step equations).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT

from cpsdesign import read_bundle
from cpsdesign.lti.systems import static_gain, stationary_autocovariances
from cpsdesign.verification.montecarlo.glr_law import attacked_pdd, model_glr_rates


@pytest.fixture(scope="module")
def robotino():
    return read_bundle(ROOT / "designs" / "golden" / "robotino")


def _static(Pi, dt, runs):
    n = Pi.shape[0]
    return [(static_gain(Pi, dt), static_gain(np.eye(n) - Pi, dt))] * runs


def test_no_attack_gives_the_white_attack_free_residual(robotino):
    d = robotino
    md, dt, n_y = d.modes["nominal"], d.plant.dt, d.plant.n_y
    zeta = np.array([[0.3, -1.0, 2.0]])
    law = attacked_pdd(md, _static(np.eye(n_y), dt, 1), zeta, np.array([1.0, 2.0, 3.0]), 1e-6)
    np.testing.assert_allclose(law.mean, 0.0, atol=1e-9)
    G = stationary_autocovariances(law.G_s[0], d.kalman.Sigma_ry, 3)
    np.testing.assert_allclose(G[0], np.eye(n_y), atol=1e-7)
    np.testing.assert_allclose(G[1:], 0.0, atol=1e-7)


def test_model_rates_under_H0_match_the_calibrated_false_alarm_rate(robotino):
    # With Pi_a = I the model is the GLR's null law, so its window alarm rate is the calibrated alpha.
    # Bound: 4 standard deviations of a binomial rate with one trial per non-overlapping window
    # (20 runs x 2000 / N); overlapping windows add no independent information beyond those.
    d = robotino
    md = d.modes["nominal"]
    sm = md.stealthy_multiplicative
    law = attacked_pdd(md, _static(np.eye(d.plant.n_y), d.plant.dt, 20), np.zeros((20, 3)), np.zeros(3), 1e-6)
    rates = model_glr_rates(law, d.kalman.Sigma_ry, sm.window, sm.threshold, [2000], np.random.default_rng(0))
    assert abs(rates.mean() - sm.calibration.far) < 4 * np.sqrt(sm.calibration.far / (20 * 2000 / sm.window))


def test_unstable_attacked_loop_is_reported(robotino):
    # An attack channel with an unstable mode (z = 1.2) leaves the attacked loop without a stationary law.
    from cpsdesign.errors import SimulationError
    from cpsdesign.lti.systems import ss

    d = robotino
    md, n_y, dt = d.modes["nominal"], d.plant.n_y, d.plant.dt
    I = np.eye(n_y)
    Pi = ss(1.2 * I, I, I, -I, dt)
    channel = [(Pi, ss(1.2 * I, I, -I, 2 * I, dt))]
    with pytest.raises(SimulationError, match="unstable with Psi on"):
        attacked_pdd(md, channel, np.zeros((1, n_y)), np.zeros(n_y), 1e-6)


def test_model_mean_equals_the_noise_free_attacked_simulation(robotino):
    # The closed-loop simulator, noise off, Psi on throughout, Pi_a = -I from 10 s: once the attacked loop
    # has settled, its whitened r_PDD is the model's mean (to rounding relative to the mean's size).
    from dataclasses import replace

    from cpsdesign.simulation import simulate_modified
    from cpsdesign.simulation.attacks import MultiplicativeAttack
    from cpsdesign.verification.montecarlo.arms import stealthy_config
    from cpsdesign.verification.montecarlo.traces import context

    d = robotino
    ctx = context(d, runs=1)
    n_y, dt = d.plant.n_y, d.plant.dt
    zeta = np.array([0.5, -0.2, 1.0])
    scen = replace(ctx.scenario(40.0, psi_events=((0.0, True),)), noise=False,
                   attacks=(MultiplicativeAttack(10.0, 40.0, zeta, -np.eye(n_y)),))
    r = simulate_modified(stealthy_config(ctx), scen, runs=1, seed=0, record=())
    law = attacked_pdd(d.modes[ctx.cases.nominal], _static(-np.eye(n_y), dt, 1), zeta[None, :],
                       ctx.T @ ctx.cases.reference, 1e-9)
    k = int(round(10.0 / dt)) + law.settle
    assert k < r.post["pdd"].shape[1]
    sim = r.post["pdd"][0, k:]
    np.testing.assert_allclose(sim, np.broadcast_to(law.mean[0], sim.shape), rtol=0,
                               atol=1e-8 * np.abs(law.mean).max())


@pytest.mark.slow
def test_cart_glr_claim_is_a_prediction_and_catches_a_wrong_attack_model(monkeypatch):
    # designs/golden/cart_pendulum: its multiplicative phases hold ~1200 settled GLR windows per run, so the
    # claim compares the closed loop with the model (relation "~", a sign-flip p-value). If the model
    # assumed a weaker attack (Pi_a = -0.5 I while the loop is attacked with -I) the claim must fail (every random sign pattern is less extreme).
    from cpsdesign.verification.montecarlo import glr_law, stealthy
    from cpsdesign.verification.montecarlo.channel_law import AttackChannels
    from cpsdesign.verification.montecarlo.traces import context

    d = read_bundle(ROOT / "designs" / "golden" / "cart_pendulum")
    claim = next(c for c in stealthy.stealthy_suite(context(d, runs=60, seed=1))
                 if c.id == "stealthy.multiplicative.glr")
    assert claim.relation == "~" and claim.p_value > 1e-3
    assert 0.5 < claim.value < 0.9  # detected, but not always: the comparison is informative

    n_y, dt = d.plant.n_y, d.plant.dt
    weaker = AttackChannels(_static(-0.5 * np.eye(n_y), dt, 60), 0)
    monkeypatch.setattr(glr_law, "multiplicative_channels", lambda ctx, data: weaker)
    wrong = next(c for c in stealthy.stealthy_suite(context(d, runs=60, seed=1))
                 if c.id == "stealthy.multiplicative.glr")
    # the smallest p-value the sign-flip test resolves is 1 / (200000 + 1): every sign pattern was less extreme
    assert wrong.p_value <= 1e-5
