"""Well-posed checks of LQ / Kalman gains (issue 21, items 1 and 2).

``lq_gain`` solves badly scaled but well-conditioned problems to rounding; ``lq_check`` measures a stored
gain's distance from the optimum (one Newton step) and its condition number. The claims
``specification.moving_target.gains.<i>`` and ``spec.state_feedback`` check a stored gain by its optimality
conditions with a bound from its condition number, so that data perturbed at 1e-12 passes and a gain 1e-3
off, or the gain of other weights, fails; synth warns about, or refuses, ill-conditioned weights with their
YAML path.

Where the expected numbers come from: the reference gains are ``scipy.linalg.solve_discrete_are`` on the
balanced weights (an independent solve, no refinement); the Newton-step distance of a gain perturbed by a
known amount is, to first order, that amount; the first-order condition number is compared with a
finite-difference estimate; the robotino's condition numbers (2.9, 3.9, 4.8 for ``F_i``) were measured with
this code and are asserted only to be below 10.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla
from conftest import ROBOTINO_YAML
from typer.testing import CliRunner

from cpsdesign.cli.app import app
from cpsdesign.errors import DesignError, DesignWarning
from cpsdesign.lti.tolerances import LQ_COND_MAX, LQ_COND_WARN
from cpsdesign.plantfile.read import load_plant
from cpsdesign.synthesis import kalman
from cpsdesign.synthesis.kalman import check_gain_conditioning, kalman_predictor, lq_check, lq_gain
from cpsdesign.synthesis.pipeline import design
from cpsdesign.verification.moving_target import gains_claim
from cpsdesign.verification.specification import specification_claims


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


# ---------------------------------------------------------------------------------------------------------------
# The claim specification.moving_target.gains.<i> and synth's report of ill-conditioned weights


@pytest.fixture(scope="module")
def robotino():
    return design(load_plant(ROBOTINO_YAML))


def test_gains_claim_passes_rounding_and_fails_wrong_gains(robotino):
    d, p = robotino, robotino.plant
    asked = d.plant_file.design.moving_target.modes
    rng = np.random.default_rng(3)
    for i, m in enumerate(d.moving_target.modes):
        ok = gains_claim(i, p, m, asked[i])
        # value: rounding (measured <= 4.1e-15, the Kalman gains'); bound max(1, cond) * 1e-9 with cond 1.6 to 4.8
        assert ok.passed and ok.value <= 1e-13 and 1e-9 <= ok.bound <= 1e-8, ok
        # the plant perturbed at 1e-12 relative (the verdict-stability test of issue 21): passes by a factor 1e3;
        # to first order the distance is at most cond * 1e-12
        pert = replace(p, A=p.A * (1 + 1e-12 * rng.uniform(-1, 1, p.A.shape)),
                       B=p.B * (1 + 1e-12 * rng.uniform(-1, 1, p.B.shape)))
        c = gains_claim(i, pert, m, asked[i])
        assert c.passed and c.value <= 1e-3 * c.bound, c
        # F_i 1e-3 off (relative, entrywise): the Newton distance is of order 1e-3
        bad = replace(m, F_i=m.F_i * (1 + 1e-3 * rng.choice([-1.0, 1.0], m.F_i.shape)))
        c = gains_claim(i, p, bad, asked[i])
        assert not c.passed and c.value >= 1e-4, c
        bad = replace(m, L_i=m.L_i * (1 + 1e-3 * rng.choice([-1.0, 1.0], m.L_i.shape)))
        assert not gains_claim(i, p, bad, asked[i]).passed
    modes = d.moving_target.modes
    # the gain of the neighbouring mode's weights (Q / R ten times larger) fails (measured 0.76)
    assert not gains_claim(0, p, replace(modes[0], F_i=modes[1].F_i), asked[0]).passed
    # the gain of twice mode 2's weight ratio fails (by more than 0.1: measured 0.24)
    Q, R = asked[2].lqr
    c = gains_claim(2, p, replace(modes[2], F_i=lq_gain(p.A, p.B, 2 * Q, R)), asked[2])
    assert not c.passed and c.value > 0.1, c


def test_unstable_stored_gain_fails_the_claim(robotino):
    d, p = robotino, robotino.plant
    m = d.moving_target.modes[1]
    c = gains_claim(1, p, replace(m, F_i=np.zeros_like(m.F_i) + 1e5), d.plant_file.design.moving_target.modes[1])
    assert not c.passed and "spectral radius" in c.description


def test_state_feedback_claim_checks_the_lq_gain_by_its_optimality(robotino):
    d = robotino
    spec = replace(d.plant_file.design, F=None, lqr_Q=np.eye(3), lqr_R=1e-6 * np.eye(3))
    F = lq_gain(d.plant.A, d.plant.B, spec.lqr_Q, spec.lqr_R)
    lq = replace(d, F=F, plant_file=replace(d.plant_file, design=spec))
    c = next(c for c in specification_claims(lq) if c.id == "spec.state_feedback")
    assert c.passed and c.value <= 1e-13 and "cond" in c.description, c
    off = replace(lq, F=F * (1 + 1e-3))
    # a common relative change of 1e-3 moves the gain by 1e-3 off the optimum: the Newton distance is 1e-3
    c = next(c for c in specification_claims(off) if c.id == "spec.state_feedback")
    assert not c.passed and c.value == pytest.approx(1e-3, rel=0.05), c


def _ill_conditioned(eps: float):
    """A nearly uncontrollable, nearly critical double integrator: the gain's condition number grows like
    1 / eps (measured 8.6e4 for eps = 1e-5, 8.7e6 for 1e-7)."""
    A, B = np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.0], [eps]])
    Q, R = np.diag([1.0, 0.0]), np.eye(1)
    return lq_check(A, B, Q, R, lq_gain(A, B, Q, R))


def test_ill_conditioned_weights_warn_with_their_yaml_path():
    c = _ill_conditioned(1e-5)
    assert LQ_COND_WARN < c.cond <= LQ_COND_MAX, c
    where = "design.moving_target.modes[2].F.lqr"
    with pytest.warns(DesignWarning, match=re.escape(where) + ".*ill-conditioned"):
        check_gain_conditioning({where: c})


def test_too_ill_conditioned_weights_are_refused_with_their_yaml_path():
    c = _ill_conditioned(1e-7)
    assert c.cond > LQ_COND_MAX, c
    with pytest.raises(DesignError, match=r"design\.state_feedback\.lqr is ill-conditioned"):
        check_gain_conditioning({"design.state_feedback.lqr": c})


def test_a_gain_off_its_optimum_is_refused():
    c = replace(_ill_conditioned(1e-5), cond=2.0, error=1e-6)   # bound 2e-9
    with pytest.raises(DesignError, match="from the optimum"):
        check_gain_conditioning({"design.moving_target.modes[0].F.lqr": c})


def test_the_robotino_design_raises_no_design_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error", DesignWarning)
        design(load_plant(ROBOTINO_YAML))


def test_synth_prints_design_warnings_on_stderr(tmp_path, monkeypatch):
    # every condition number (robotino: 1.6 to 4.8) above a warning level of 1: one warning a derived gain
    monkeypatch.setattr(kalman, "LQ_COND_WARN", 1.0)
    res = CliRunner().invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    lines = [line for line in res.output.splitlines() if line.startswith("warning: ")]
    assert len(lines) == 6, res.output     # three modes, F.lqr and L.kalman each
    assert lines[0].startswith("warning: design.moving_target.modes[0].F.lqr: "), lines
