"""What a design is does not change with its realization, a rank cut at rounding level or an SDP solved again
inside its certificate; a meaningfully different design is caught by both ``diff`` and ``verify``.

Every case starts from the fresh robotino design (session fixture) and compares with ``diff_designs`` at
its default per-item tolerances and with ``verify(..., scenarios="none")`` (the analytic claims).
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

import numpy as np
import pytest
from conftest import edited

from cpsdesign.bundle.diff import diff_designs
from cpsdesign.verification.pipeline import verify


def _similar(sys_doc: dict, T: np.ndarray) -> None:
    """``sys_doc`` (a bundle's SS) replaced in place by the realization with state ``T^-1 x``."""
    A, B, C = (np.array(sys_doc[k], float) for k in "ABC")
    Ti = np.linalg.inv(T)
    sys_doc["A"], sys_doc["B"], sys_doc["C"] = (Ti @ A @ T).tolist(), (Ti @ B).tolist(), (C @ T).tolist()


def _transform_every_parameter(doc: dict) -> None:
    """Every mode's Q_r1, Q_r2 and Q_uMC in other state coordinates; the attack detector's innovation filter
    R of Q_r1 (Theorem th6) lives in Q_r1's coordinates, so it and its state covariance P move with it."""
    rng = np.random.default_rng(3)
    for mode in doc["modes"].values():
        for name in ("Q_r1", "Q_r2", "Q_uMC"):
            n = len(mode[name]["A"])
            if not n:
                continue
            # Well conditioned (cond < 3): the transform itself adds only rounding.
            T = np.eye(n) + 0.3 * rng.uniform(-1.0, 1.0, (n, n)) / n
            _similar(mode[name], T)
            if name == "Q_r1":
                attack = mode["detectors"]["attack"]
                _similar(attack["R"], T)
                Ti = np.linalg.inv(T)
                attack["P"] = (Ti @ np.array(attack["P"], float) @ Ti.T).tolist()


def test_a_similarity_transform_of_every_parameter_changes_nothing(robotino_design):
    d = edited(robotino_design, _transform_every_parameter)
    assert not np.allclose(d.modes["nominal"].Q_uMC.A, robotino_design.modes["nominal"].Q_uMC.A)
    report = diff_designs(robotino_design, d)
    assert report.agree, [(x.path, x.change, x.tolerance) for x in report.moved]
    claims = verify(d, scenarios="none")
    assert claims.passed, [c.id for c in claims.failed]


def test_an_sdp_solved_again_at_another_tolerance_inside_its_certificate_agrees(robotino_design, monkeypatch):
    # The synthesized Q_r1 of the reconfigured mode and the traditional Q are SDP outputs. Solved again
    # with Clarabel's tolerances 10 times looser (1e-7, still inside what their certificates state),
    # the design agrees with the default one through diff and verifies.
    from cpsdesign.plantfile.read import load_plant
    from cpsdesign.synthesis import resilient
    from cpsdesign.synthesis.pipeline import design
    from conftest import ROBOTINO_YAML

    original = resilient.model_matching

    def looser(*args, settings, **kwargs):
        return original(*args, settings=dataclasses.replace(settings, tol_gap_abs=1e-7, tol_gap_rel=1e-7,
                                                            tol_feas=1e-7), **kwargs)

    monkeypatch.setattr(resilient, "model_matching", looser)
    d = design(load_plant(ROBOTINO_YAML))
    cert = d.modes["reconfigured"].certificates["Q_r1"]
    assert "1e-07" in repr(cert) or "1e-7" in repr(cert)
    report = diff_designs(robotino_design, d)
    assert report.agree, [(x.path, x.change, x.tolerance) for x in report.moved]
    assert verify(d, scenarios="none").passed


def _scale_Q_r1_response(doc: dict) -> None:
    # A 1e-3 change of the synthesized Q_r1's frequency response (its C and D scaled).
    q = doc["modes"]["reconfigured"]["Q_r1"]
    q["C"] = (1.001 * np.array(q["C"], float)).tolist()
    q["D"] = (1.001 * np.array(q["D"], float)).tolist()


def _threshold_up(doc: dict) -> None:
    att = doc["modes"]["nominal"]["detectors"]["attack"]
    att["threshold"] = att["threshold"] * (1.0 + 1e-6)


@pytest.mark.parametrize("edit, claim", [(_scale_Q_r1_response, "gamma_r_y.reconfigured"),
                                         (_threshold_up, "threshold.attack.nominal")])
def test_a_meaningfully_different_design_is_caught_by_diff_and_verify(robotino_design, edit, claim):
    d = edited(robotino_design, edit)
    assert not diff_designs(robotino_design, d).agree
    failed = {c.id for c in verify(d, scenarios="none").failed}
    assert claim in failed, sorted(failed)


def test_a_missing_mode_is_caught_by_diff_and_verify(robotino_design):
    modes = {k: v for k, v in robotino_design.modes.items() if k != "reconfigured"}
    d = dataclasses.replace(robotino_design, modes=MappingProxyType(modes))
    report = diff_designs(robotino_design, d)
    assert not report.agree and any(x.path.startswith("modes.reconfigured") for x in report.moved)
    assert not verify(d, scenarios="none").passed
