"""verify's moving-target claims (issue 13, items 3 and 4).

Expected outcomes: a correct design passes; a station that reconstructs r_yu with the nominal filters while
the plant switches, or tampered stored filters, fail the claims that say so; the stealthy additive attack
designed on the nominal loop is invisible without switching (rate alpha, its exact law) and detected with it
(the predicted rate of its signature R Q_r2 (V_0i - I) a_uMC), for 5 seeds.
"""

from __future__ import annotations

from dataclasses import replace

import pytest
from conftest import ROOT

from cpsdesign import read_bundle
from cpsdesign.lti.systems import ss, ss_data
from cpsdesign.synthesis.moving_target import MovingTargetDesign
from cpsdesign.verification import stats
from cpsdesign.verification.montecarlo import moving_target as mts
from cpsdesign.verification.pipeline import verify


@pytest.fixture(scope="module")
def robotino():
    return read_bundle(ROOT / "designs" / "golden" / "robotino")


def _by_id(report):
    return {c.id: c for c in report.claims}


def test_structural_claims_catch_a_tampered_filter(robotino):
    mt = robotino.moving_target
    A, B, C, D = ss_data(mt.modes[1].Q_i)
    bad = replace(mt.modes[1], Q_i=ss(A, B, 1.001 * C, D, robotino.plant.dt))
    tampered = replace(robotino, moving_target=MovingTargetDesign((mt.modes[0], bad, mt.modes[2]), mt.switching))
    claims = _by_id(verify(tampered, scenarios="none"))
    assert not claims["moving_target.filters.1"].passed
    assert claims["moving_target.filters.0"].passed and claims["moving_target.realization.1"].passed


def test_a_station_with_the_nominal_filters_is_caught(robotino, monkeypatch):
    monkeypatch.setattr(mts, "STATION", "nominal")
    report = verify(robotino, scenarios="moving_target", runs=10, seed=0)
    claims = _by_id(report)
    assert not report.passed
    assert not claims["moving_target.exact"].passed
    assert not claims["moving_target.far"].passed  # the regular detector alarms on the unreconstructed signal


@pytest.mark.parametrize("seed", [0] + [pytest.param(s, marks=pytest.mark.slow) for s in range(1, 5)])
def test_stealthy_additive_attack_invisible_without_switching_detected_with_it(robotino, seed):
    claims = _by_id(verify(robotino, scenarios="moving_target", runs=10, seed=seed))
    static, switched = claims["moving_target.additive.static"], claims["moving_target.additive.switched"]
    assert static.passed and switched.passed and claims["moving_target.exact"].passed
    assert static.bound == pytest.approx(robotino.modes["nominal"].attack.far)  # predicted: alpha, invisible
    # detected: the switched alarm rate is far above alpha (99.9 % Clopper-Pearson bounds apart)
    lo = stats.clopper_pearson(switched.k, switched.n, 1e-3).lower
    hi = stats.clopper_pearson(static.k, static.n, 1e-3).upper
    assert lo > 10 * hi and switched.bound > 0.5


def test_the_figure_shows_the_claims_own_runs(robotino, tmp_path):
    from cpsdesign.report.figures import moving_target_figure, save_figure
    from cpsdesign.simulation.attacks import sample_index
    from cpsdesign.verification.montecarlo.traces import context

    claims = _by_id(verify(robotino, scenarios="moving_target", runs=3, seed=2))
    tr = mts.moving_target_traces(context(robotino, runs=3, seed=2))
    c = context(robotino, runs=3, seed=2).cases.stealthy
    k0, k1 = sample_index(c.additive.start, 0.1), sample_index(c.additive.end, 0.1)
    assert int((tr.J_switched[:, k0:k1] > tr.threshold).sum()) == claims["moving_target.additive.switched"].k
    assert int((tr.J_static[:, k0:k1] > tr.threshold).sum()) == claims["moving_target.additive.static"].k
    png, pdf = save_figure(moving_target_figure(tr, robotino), tmp_path / "g")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and pdf.read_bytes()[:4] == b"%PDF"


def test_a_design_without_the_modes_its_plant_file_asks_for_fails_the_specification(robotino):
    claims = _by_id(verify(replace(robotino, moving_target=None), scenarios="none"))
    assert not claims["specification.moving_target"].passed
    assert "asks for design.moving_target" in claims["specification.moving_target"].description


def test_a_wild_plant_in_the_bundle_fails_claims_instead_of_crashing(tmp_path):
    # the fuzz campaign's plant.A[0][0] = 1e30: the LQ / Riccati recomputations raise solver errors (slycot's
    # SlycotArithmeticError, a stationary covariance of an unstable system); verify must report failed claims
    import hashlib
    import json
    import shutil

    from typer.testing import CliRunner

    from cpsdesign.cli.app import app

    b = tmp_path / "b"
    shutil.copytree(ROOT / "designs" / "golden" / "robotino", b)
    doc = json.loads((b / "bundle.json").read_text())
    doc["plant"]["A"][0][0] = 1e30
    data = json.dumps(doc).encode()
    (b / "bundle.json").write_bytes(data)
    (b / "manifest.json").write_text(json.dumps({"files": {"bundle.json": hashlib.sha256(data).hexdigest()}}))
    res = CliRunner().invoke(app, ["verify", str(b), "-q", "--scenarios", "none"])
    assert res.exit_code == 1, res.output
    assert "detectors.nominal" in res.output and "moving_target.realization.0" in res.output


def test_one_run_decides_the_per_run_tests(robotino):
    """Issue 22: `verify --runs 1` failed stealthy.multiplicative.regular (0.925373 ~ 0.929349, p = 0) and
    moving_target.multiplicative (1 ~ 0.908); with one run they are decided by Hoeffding's bound (p = 1 here)."""
    report = verify(robotino, scenarios=["stealthy", "moving_target"], runs=1, seed=0)
    claims = _by_id(report)
    for id_ in ("stealthy.multiplicative.regular", "moving_target.multiplicative"):
        assert claims[id_].passed and 0.0 <= claims[id_].p_value <= 1.0
    assert report.passed, [c.id for c in report.claims if not c.passed]


def test_identification_is_not_applicable_with_a_zero_reference(robotino):
    """Issue 24: without scenarios.reference the noise-free loop is at rest and switching's bias is exactly 0 (before:
    `0 >= 2` failed every verify of such a design). The claim passes on the stated comparison and says why."""
    pf = robotino.plant_file
    zero = replace(robotino, plant_file=replace(pf, scenarios=replace(pf.scenarios, reference=None)))
    claims = _by_id(verify(zero, scenarios="moving_target", runs=2, seed=0))
    c = claims["moving_target.identification"]
    assert c.passed and "not applicable" in c.description and (c.value, c.relation, c.bound) == (0.0, "<=", 0.0)


def test_switch_off_power_claims_keep_samples_when_runs_are_short(robotino):
    """Issue 22: runs shorter than a switch-off window (s + 1 samples; --runs above ~1e5/(s+1), here --far-samples
    20 over 2 runs) left switch_off.power.* without samples (`nan <= nan`); every run now holds a window."""
    claims = _by_id(verify(robotino, scenarios="far", runs=2, seed=0, far_samples=20))
    power = [c for i, c in claims.items() if i.startswith("switch_off.power.")]
    assert len(power) == 4 and all(c.passed and c.n >= 2 for c in power)
