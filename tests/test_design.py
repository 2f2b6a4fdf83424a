"""The design pipeline on the paper's case study (designs/robotino.yaml)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROBOTINO_YAML

from cpsdesign.lti.norms import hinf_norm
from cpsdesign.plantfile.read import load_plant
from cpsdesign.synthesis.pipeline import design
from cpsdesign.synthesis.resilient import gamma_r_y


@pytest.fixture(scope="module")
def robotino_design():
    return design(load_plant(ROBOTINO_YAML))


def test_gamma_theta_a_exact(robotino_design):
    # Closed forms: Q_uMC Q_r2 = -1.5 I (nominal) and -900 I (reconfigured), so
    # ||(I - Q_uMC Q_r2)^-1|| = 1/2.5 = 0.4 and 1/901 (the paper prints 0.4000 and 1.1099e-3).
    m = robotino_design.modes
    assert m["nominal"].gamma_theta_a == pytest.approx(0.4, rel=1e-9)
    assert m["reconfigured"].gamma_theta_a == pytest.approx(1 / 901, rel=1e-9)


def test_nominal_gamma_r_y_matches_paper(robotino_design):
    # Paper: gamma_r_y = 6.2406 for the initial Q's (reproduced by the covariance
    # ratio of docs/paper-errors.md, item 24).
    assert robotino_design.modes["nominal"].gamma_r_y == pytest.approx(6.2406, abs=5e-5)


def test_reconfigured_Q_r1_is_synthesized_and_near_optimal(robotino_design):
    m = robotino_design.modes["reconfigured"]
    assert m.origin["Q_r1"] == "synthesized"
    # Upper bound 1.18814: the optimum 1.188022 (validated SB10DD Riccati bisection) plus 1e-4
    # relative; lower bound: the same optimum less the LMI's 1e-6 verification slack.
    assert m.gamma_r_y <= 1.18814
    assert m.gamma_r_y >= 1.188022 * (1 - 1e-6)
    # Re-evaluated independently from the stored Q_r1 (level-set norm, not the LMI).
    again = gamma_r_y(robotino_design.factors, m.Q_r1, m.Q_r2, m.Q_uMC).gamma
    assert again == pytest.approx(m.gamma_r_y, rel=1e-9)
    cert = m.certificates["Q_r1"]
    assert cert.status == "optimal" and cert.solver == "CLARABEL"
    assert np.max(np.abs(np.linalg.eigvals(m.Q_r1.A))) < 1


def test_traditional_Q_not_worse_than_zero(robotino_design):
    t = robotino_design.traditional
    assert t.gamma <= hinf_norm(robotino_design.factors.T1).gamma * (1 + 1e-9)
    assert t.gamma < t.gamma_zero
