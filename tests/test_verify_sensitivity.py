"""verify rejects the harmful edits of a bundle, including consistent re-designs.

"2x worse" fault tolerance and resilience are the paper's levels doubled: gamma_r_y (eq16-21b) and
gamma_theta_a (eq16-21a).

Each case edits a fresh design (a tampered bundle, or a re-design whose stored levels and
detectors are made consistent with the changed parameter) and checks that verify fails, naming
the claim that catches it. Deterministic claims fail whatever the seed; the statistical one
(a lowered threshold seen in the false-alarm rate) is checked under five seeds. The full
five-seed runs with every suite are marked slow.
"""

from __future__ import annotations

from dataclasses import replace
from types import MappingProxyType

import numpy as np
import pytest
from conftest import ROOT, edited

from cpsdesign.plantfile.read import ModeSpec, load_plant
from cpsdesign.synthesis.pipeline import Design, design, design_mode
from cpsdesign.synthesis.resilient import gamma_r_y
from cpsdesign.verification.pipeline import verify

SEEDS = range(5)


@pytest.fixture(scope="module")
def robotino():
    return design(load_plant(ROOT / "designs" / "robotino.yaml"))


@pytest.fixture(scope="module")
def tank():
    return design(load_plant(ROOT / "designs" / "quadruple_tank.yaml"))


def redesigned(d: Design, mode: str, **given) -> Design:
    """``d`` with mode ``mode`` designed again from the given parameters, everything made consistent.

    The parameters not given keep their stored values; the stored origin (given / synthesized)
    and certificates are kept, as a tamperer who wants the bundle to look synthesized would.
    """
    m = d.modes[mode]
    spec = ModeSpec(given.get("Q_r1", m.Q_r1), given.get("Q_r2", m.Q_r2), given.get("Q_uMC", m.Q_uMC))
    glr = m.stealthy_multiplicative.calibration if m.stealthy_multiplicative is not None else None
    new = design_mode(mode, spec, d.plant_file, d.factors, d.kalman.Sigma_ry, glr)
    new = replace(new, origin=m.origin, certificates=m.certificates)
    return replace(d, modes=MappingProxyType({**d.modes, mode: new}))


def failed(report) -> set[str]:
    return {c.id for c in report.claims if not c.passed}


def _q_r1_scale_for_gamma(d: Design, factor: float) -> float:
    """The scale ``c`` of the synthesized Q_r1 whose gamma_r_y (the paper's fault-tolerance level, eq16-21b) is
    ``factor`` times the stored one (bisection on ``c`` in (0, 1); gamma_r_y grows as ``c`` leaves the optimum)."""
    m = d.modes["reconfigured"]
    target = factor * m.gamma_r_y
    lo, hi = 0.0, 1.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        g = gamma_r_y(d.factors, mid * m.Q_r1, m.Q_r2, m.Q_uMC).gamma
        lo, hi = (lo, mid) if g < target else (mid, hi)
    return 0.5 * (lo + hi)


CASES = {
    "mode deleted": (lambda d: edited(d, lambda doc: doc["modes"].pop("reconfigured")), "spec.modes"),
    "stealthy section removed": (lambda d: edited(d, _drop_stealthy), "spec.stealthy"),
    "Q_Psi x 1.1": (lambda d: edited(d, _scale_q_psi), "spec.Q_Psi.nominal"),
    "synthesized Q_r1 x 0.75, consistent": (
        lambda d: redesigned(d, "reconfigured", Q_r1=0.75 * d.modes["reconfigured"].Q_r1),
        "optimality.reconfigured.Q_r1"),
    "FTC 2x worse (gamma_r_y doubled), consistent": (
        lambda d: redesigned(d, "reconfigured", Q_r1=_q_r1_scale_for_gamma(d, 2.0) * d.modes["reconfigured"].Q_r1),
        "optimality.reconfigured.Q_r1"),
    # (I - c Q_uMC Q_r2)^-1 with Q_uMC Q_r2 = -900 I: 1 / (1 + 900 c) = 2 / 901 doubles gamma_theta_a.
    "resilience 2x worse (gamma_theta_a doubled), consistent": (
        lambda d: redesigned(d, "reconfigured", Q_uMC=((901 / 2 - 1) / 900) * d.modes["reconfigured"].Q_uMC),
        "spec.reconfigured.Q_uMC"),
}


def _drop_stealthy(doc):
    doc["stealthy"] = None
    for m in doc["modes"].values():
        m["detectors"].pop("stealthy_additive")
        m["detectors"].pop("stealthy_multiplicative")


def _scale_q_psi(doc):
    q = doc["modes"]["nominal"]["detectors"]["stealthy_additive"]["Q_Psi"]
    q["C"] = (1.1 * np.array(q["C"])).tolist()
    q["D"] = (1.1 * np.array(q["D"])).tolist()


@pytest.mark.parametrize("case", sorted(CASES))
def test_harmful_edit_fails_verify(robotino, case):
    edit, claim = CASES[case]
    report = verify(edit(robotino), scenarios="none")
    assert not report.passed and claim in failed(report), (case, failed(report))


def test_fresh_designs_pass_the_deterministic_claims(robotino, tank):
    for d in (robotino, tank):
        assert verify(d, scenarios="none").passed


def test_the_2x_worse_designs_are_2x_worse(robotino):
    ftc = CASES["FTC 2x worse (gamma_r_y doubled), consistent"][0](robotino)
    assert ftc.modes["reconfigured"].gamma_r_y == pytest.approx(2 * robotino.modes["reconfigured"].gamma_r_y, rel=1e-6)
    bad = CASES["resilience 2x worse (gamma_theta_a doubled), consistent"][0](robotino)
    assert bad.modes["reconfigured"].gamma_theta_a == pytest.approx(2 * robotino.modes["reconfigured"].gamma_theta_a,
                                                                    rel=1e-9)


def test_target_of_a_synthesized_Q_uMC_is_checked(tank):
    """The quadruple tank synthesizes Q_uMC for target_gamma 1e-3: a re-design at twice the level fails."""
    from cpsdesign.synthesis.resilient import synthesize_Q_uMC

    m = tank.modes["reconfigured"]
    worse = synthesize_Q_uMC(m.Q_r2, 2e-3).Q_uMC
    report = verify(redesigned(tank, "reconfigured", Q_uMC=worse), scenarios="none")
    assert "spec.reconfigured.Q_uMC.target" in failed(report)


@pytest.mark.parametrize("seed", [pytest.param(s, marks=pytest.mark.slow) if s else s for s in SEEDS])
def test_threshold_x09_on_a_non_robotino_plant(tank, seed):
    def lower(doc):
        doc["modes"]["nominal"]["detectors"]["attack"]["threshold"] *= 0.9
    report = verify(edited(tank, lower), seed=seed, scenarios="far")
    bad = failed(report)
    assert {"threshold.attack.nominal", "far.attack.nominal"} <= bad, bad


@pytest.mark.slow
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_harmful_edit_fails_verify_with_every_suite(robotino, case, seed):
    edit, claim = CASES[case]
    report = verify(edit(robotino), seed=seed, runs=20)
    assert claim in failed(report), (case, seed)
