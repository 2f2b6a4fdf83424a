"""A nominal design evaluated on a member plant (cpsdesign.verification.robust)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from cpsdesign.errors import SimulationError
from cpsdesign.plantfile.read import Plant
from cpsdesign.verification.robust import evaluate_on_member, member_loop, stationary_outputs

ROOT_GOLDEN = "designs/golden/robotino"


def _member(d, A_scale=None, B_scale=1.0, name="member"):
    p = d.plant
    A = p.A if A_scale is None else p.A * A_scale
    return replace(p, name=name, A=A, B=B_scale * p.B)


def test_the_nominal_plant_as_member_reproduces_the_theory(robotino_design):
    # On the design's own plant: r_y ~ N(0, Sigma_ry) (eq-observer-ka), so J_rel ~ chi2(n_y) and its rate
    # is alpha; R_bar's output is N(0, I) white (Theorem th6, eq-post-filter), so the attack detector's
    # rate is alpha too; the tracking reference moves neither (zero mean). gamma_r_y is the design's.
    d = robotino_design
    ev = evaluate_on_member(d, d.plant, runs=0)
    assert ev.passed and not ev.notes
    for name, m in ev.modes.items():
        assert m.gamma_r_y == pytest.approx(d.modes[name].gamma_r_y, rel=1e-9)
        assert m.gamma_theta_a == d.modes[name].gamma_theta_a
        assert np.allclose(m.Sigma_ry, d.kalman.Sigma_ry, rtol=1e-9, atol=0)
        for r in m.detectors:
            assert r.predicted == pytest.approx(d.fault_detector.far, abs=1e-9), (name, r.detector)
            assert r.interval[0] < d.fault_detector.far < r.interval[1]
    loop = member_loop(d, d.plant, "nominal")
    mo = stationary_outputs(loop, d.plant.Sigma_w, d.plant.Sigma_nu, np.array([0.1, 0.05, 0.02]))
    assert np.allclose(mo["post"][1], np.eye(3), atol=1e-9) and np.allclose(mo["r_y"][0], 0, atol=1e-12)
    assert np.allclose(mo["y"][0], [0.1, 0.05, 0.02], rtol=1e-9)   # unit DC gain of T = N(1)^{-1}


def test_a_member_with_a_larger_far_fails_and_the_monte_carlo_confirms_it(robotino_design):
    # Every entry of A scaled by 1.2 +- 0.2 (seeded): the predicted rates (exact, stationary law) are
    # about 0.0153, outside the nominal alpha's interval [0.0092, 0.01082]; the simulator with the member as
    # true process measures the same rate (Student t over 20 independent runs), and its 99% interval
    # excludes alpha: the failure is real, not an artefact of the prediction.
    d = robotino_design
    rng = np.random.default_rng(1)
    q = _member(d, A_scale=1 + 0.2 * rng.uniform(-1, 1, (3, 3)))
    ev = evaluate_on_member(d, q, runs=20, samples=2000, seed=3)
    failed = set(ev.failed)
    assert failed == {f"robust.far.{k}.{m}" for k in ("fault", "attack") for m in d.modes}
    for m in ev.modes.values():
        assert m.spectral_radius < 0.5 and m.gamma_r_y != m.gamma_r_y_nominal
        for r in m.detectors:
            assert 0.014 < r.predicted < 0.017
            lo, hi = r.measured_interval
            assert lo <= r.predicted <= hi and lo > d.fault_detector.far
            assert r.n == 20 * 2000 and r.runs == 20
    measured = [c for c in ev.claims if c.id.startswith("robust.far_measured.")]
    assert len(measured) == 4 and all(c.passed and c.level is not None for c in measured)


def test_the_reference_biases_the_residual_of_a_member(robotino_design):
    # B off by 10%: the tracking input u ~ 1e2 (v_bar = scenarios.reference) leaves a constant residual
    # (C (x - x_hat) has a nonzero mean), which the exact law includes as the noncentrality (measured:
    # rate 0.027); the Monte Carlo (same reference) agrees. Without the reference the rate is alpha to
    # 1.1e-7 relative (the covariance barely moves).
    d = robotino_design
    q = _member(d, B_scale=1.1)
    ev = evaluate_on_member(d, q, modes=["nominal"], runs=20, samples=2000, seed=5)
    r = ev.modes["nominal"].detectors[0]
    assert r.predicted > 2 * d.fault_detector.far
    assert r.measured_interval[0] <= r.predicted <= r.measured_interval[1]
    ev0 = evaluate_on_member(d, q, modes=["nominal"], runs=0, reference=np.zeros(3))
    assert ev0.modes["nominal"].detectors[0].predicted == pytest.approx(d.fault_detector.far, rel=1e-5)


def test_an_unstable_member_is_a_failed_result_not_an_exception(robotino_design):
    d = robotino_design
    A = d.plant.A.copy()
    A[0, 0] = 1.6                      # an unstable mode at about 1.6 that B F (~1e-3) cannot move
    ev = evaluate_on_member(d, replace(d.plant, A=A), runs=20, samples=100)
    assert not ev.passed and ev.rho_A_plus_BF > 1.5
    for name, m in ev.modes.items():
        assert m.spectral_radius > 1.5 and m.gamma_r_y is None and m.detectors == ()
        assert f"robust.stability.{name}" in ev.failed and f"robust.far.fault.{name}" in ev.failed
    c = next(c for c in ev.claims if c.id == "robust.stability.nominal")
    assert c.value == pytest.approx(ev.modes["nominal"].spectral_radius)


def test_a_member_with_another_feedthrough_is_predicted_but_not_simulated(robotino_design):
    d = robotino_design
    q = replace(d.plant, D=np.full((3, 3), 1e-6))
    ev = evaluate_on_member(d, q, modes=["nominal"], runs=4, samples=100)
    assert any("not simulated" in n and "feedthrough" in n for n in ev.notes)
    r = ev.modes["nominal"].detectors[0]
    assert r.predicted is not None and r.measured is None
    assert not any(c.id.startswith("robust.far_measured") for c in ev.claims)


def test_bundle_path_and_input_errors(robotino_design):
    d = robotino_design
    ev = evaluate_on_member(ROOT_GOLDEN, d.plant, modes=["nominal"], runs=0)
    assert ev.passed
    small = Plant("p", d.plant.dt, np.eye(2) * 0.5, np.ones((2, 3)), np.ones((3, 2)), d.plant.D, np.eye(2), np.eye(3))
    with pytest.raises(SimulationError, match=r"the member has \(n_x, n_u, n_y\) = \(2, 3, 3\)"):
        evaluate_on_member(d, small)
    with pytest.raises(SimulationError, match="sample time 0.2"):
        evaluate_on_member(d, replace(d.plant, dt=0.2))
    with pytest.raises(SimulationError, match="runs must be 0 or at least 2"):
        evaluate_on_member(d, d.plant, runs=1)
