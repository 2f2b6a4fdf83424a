"""Fixed-design sweeps: the design synthesized once at the base plant, evaluated on every family member.

The robotino plant with its nominal mode only (no stealthy detectors); the Monte Carlo per member is
small (4 runs of 300 samples), so a member costs about 0.1 s.
"""

from __future__ import annotations

import math

import pyarrow.parquet as pq
import pytest
import yaml
from conftest import ROBOTINO_YAML
from typer.testing import CliRunner

from cpsdesign.cli.app import EXIT_INVALID, EXIT_OK, app, point_exit_code
from cpsdesign.errors import InputError, SimulationError
from cpsdesign.sweep import load_sweep, read_results, results_schema, run_sweep, summarize
from cpsdesign.sweep.table import PARTS

ROBUST = {"runs": 4, "samples": 300, "seed": 1}
FAMILY = {"seed": 2, "members": 3, "draws": [{"path": "plant.A", "perturb": {"relative": 0.1}}]}


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    """The robotino plant file with its nominal mode only and its reference."""
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    del doc["design"]["modes"]["reconfigured"]
    del doc["report"], doc["design"]["stealthy"], doc["design"]["moving_target"]
    doc["scenarios"] = {"reference": doc["scenarios"]["reference"]}
    path = tmp_path_factory.mktemp("plant") / "nominal.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _sweep(tmp_path, plant, name, body):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"base": str(plant), **body}))
    return load_sweep(path)


def _nan_free(v):
    """``v`` with NaN (the bound of an interval claim) as None, so that equal rows compare equal."""
    if isinstance(v, list):
        return [_nan_free(x) for x in v]
    if isinstance(v, dict):
        return {k: _nan_free(x) for k, x in v.items()}
    return None if isinstance(v, float) and math.isnan(v) else v


def _rows(out):
    return [_nan_free({k: v for k, v in r.items() if k != "evaluate_seconds"}) for r in read_results(out).to_pylist()]


def test_fixed_design_same_table_on_1_and_2_workers_and_one_synthesis(tmp_path, plant, clients, monkeypatch):
    import cpsdesign.synthesis.pipeline as design_module

    calls = []
    real = design_module.design
    monkeypatch.setattr(design_module, "design", lambda *a, **k: calls.append(1) or real(*a, **k))
    sw = _sweep(tmp_path, plant, "fixed", {"fixed_design": True, "family": FAMILY, "robust": ROBUST})
    r1 = run_sweep(sw, tmp_path / "one", client=clients[0], exit_code=point_exit_code)
    r2 = run_sweep(sw, tmp_path / "two", client=clients[1], exit_code=point_exit_code)
    assert len(calls) == 2          # one synthesis per sweep (in-process workers would count theirs too)
    calls.clear()
    assert r1.evaluated == r2.evaluated == 3
    rows = _rows(tmp_path / "one")
    assert rows == _rows(tmp_path / "two")   # the Monte Carlo counts too: seeds come from the member
    for r in rows:
        # gamma_r_y_nominal is the design's: the paper's 6.2406 (designs/golden/robotino reproduces it);
        # gamma_theta_a is plant independent: the case study's 0.4.
        assert r["gamma_r_y_nominal.nominal"] == pytest.approx(6.2406, abs=5e-5)
        assert r["gamma_theta_a.nominal"] == pytest.approx(0.4, rel=1e-9)
        assert r["gamma_r_y.nominal"] != r["gamma_r_y_nominal.nominal"]
        assert r["member.spectral_radius.nominal"] < 1 and r["far.measured.fault.nominal"] is not None
        assert r["far.interval_lower"] < r["far.alpha"] == 0.01 < r["far.interval_upper"]
        ids = {c["id"] for c in r["claims"]}
        assert {"robust.stability.nominal", "robust.far.fault.nominal", "robust.far_measured.attack.nominal"} <= ids
        assert r["outcome"] == ("ok" if r["n_failed"] == 0 else "claims_failed")
    again = run_sweep(sw, tmp_path / "one", client=clients[0], resume=True, exit_code=point_exit_code)
    assert (again.skipped, again.evaluated, len(calls)) == (3, 0, 1)
    summary = summarize(sw, tmp_path / "one")
    assert len(summary.worst) == 3
    factors = [r["member.far_factor_max"] for r in summary.worst]
    assert factors == sorted(factors, reverse=True)
    assert "## Worst members" in (tmp_path / "one" / "summary.md").read_text()


def test_a_destabilized_member_is_recorded_as_failed(tmp_path, plant, clients):
    # A[0][0] in [1.5, 2]: an unstable mode that B F (entries ~1e-3) cannot move.
    fam = {"seed": 0, "members": 2, "draws": [{"path": "plant.A[0][0]", "uniform": [1.5, 2.0]}]}
    sw = _sweep(tmp_path, plant, "unstable", {"fixed_design": True, "family": fam, "robust": ROBUST})
    res = run_sweep(sw, tmp_path / "out", client=clients[1], exit_code=point_exit_code)
    assert (res.evaluated, res.failed) == (2, 2)
    for r in read_results(tmp_path / "out").to_pylist():
        assert (r["outcome"], r["exit_code"]) == ("claims_failed", 1), r["message"]
        assert r["member.spectral_radius.nominal"] > 1.4 and r["member.radius_max"] > 1.4
        assert "robust.stability.nominal" in r["failed_claims"].split(",")
        assert r["far.predicted.fault.nominal"] is None and r["gamma_r_y.nominal"] is None
    worst = summarize(sw, tmp_path / "out").worst
    assert worst[0]["member.radius_max"] >= worst[1]["member.radius_max"]


def test_a_member_that_cannot_be_evaluated_is_an_error_row(tmp_path, plant, clients):
    fam = {"seed": 0, "members": 1, "draws": [{"path": "plant.dt", "uniform": [0.2, 0.3]}]}
    sw = _sweep(tmp_path, plant, "dt", {"fixed_design": True, "family": fam, "robust": {"runs": 0}})
    run_sweep(sw, tmp_path / "out", client=clients[0], exit_code=point_exit_code)
    (r,) = read_results(tmp_path / "out").to_pylist()
    assert (r["outcome"], r["error"]) == ("error", "SimulationError")
    assert r["exit_code"] == point_exit_code(SimulationError, None)
    assert "the member has sample time" in r["message"]


def test_fixed_design_parquet_schema(tmp_path, plant, clients):
    sw = _sweep(tmp_path, plant, "schema", {"fixed_design": True, "family": {**FAMILY, "members": 1},
                                            "robust": {"runs": 0}, "keep": {"claims": False}})
    run_sweep(sw, tmp_path / "out", client=clients[0])
    (f,) = sorted((tmp_path / "out" / PARTS).glob("part-*.parquet"))
    schema = pq.read_schema(f)
    assert schema.equals(results_schema(sw), check_metadata=False)
    for col in ("member.radius_max", "far.predicted.attack.nominal", "gamma_r_y_nominal.nominal", "evaluate_seconds"):
        assert col in schema.names
    assert "synth_seconds" not in schema.names and "threshold.fault" not in schema.names
    (r,) = read_results(tmp_path / "out").to_pylist()
    assert r["far.measured.fault.nominal"] is None and r["far.predicted.fault.nominal"] is not None


@pytest.mark.parametrize("body, match", [
    ({"fixed_design": True, "grid": [{"path": "plant.A", "scale": [1.0]}]},
     r"<document>: expected fixed_design with a family and without grid, search or verify .*; found grid"),
    ({"fixed_design": True, "family": FAMILY, "verify": False},
     r"<document>: expected fixed_design with a family .*; found verify"),
    ({"family": FAMILY, "robust": {"runs": 4}}, r"<document>: expected robust options only with fixed_design"),
    ({"fixed_design": True, "family": FAMILY, "robust": {"runs": 1}},
     r"robust: expected runs 0 \(predictions only\) or at least 2"),
    ({"fixed_design": True, "family": FAMILY, "robust": {"runs": 4, "sample": 3}},
     r"robust: expected only known keys; found unknown key 'sample'"),
    ({"fixed_design": "yes", "family": FAMILY}, r"fixed_design: expected .*boolean; found the string 'yes'"),
    ({"fixed_design": True, "family": {"members": 2, "draws": [{"path": "design.far", "uniform": [0.01, 0.1]}]}},
     r"family\.draws\[0\]\.path: expected a path under plant \(a fixed design varies the plant only\); found 'design.far'"),
])
def test_fixed_design_schema_errors_by_yaml_path(tmp_path, plant, body, match):
    with pytest.raises(InputError, match=match):
        _sweep(tmp_path, plant, "bad", body)


def test_cli_fixed_design_sweep(tmp_path, plant):
    f = tmp_path / "cli.yaml"
    f.write_text(yaml.safe_dump({"base": str(plant), "fixed_design": True, "robust": {"runs": 0},
                                 "family": {"seed": 0, "members": 2,
                                            "draws": [{"path": "plant.A[0][0]", "uniform": [1.5, 2.0]}]}}))
    res = CliRunner().invoke(app, ["sweep", str(f), "-o", str(tmp_path / "r"), "--workers", "1"])
    assert res.exit_code == EXIT_OK, res.output
    assert "2 points (2 evaluated, 0 already in the table, 2 failed)" in res.output
    assert "worst: member" in res.output and "claims_failed, member.radius_max = 1." in res.output
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"base": str(plant), "robust": {"runs": 0}, "family": {"members": 1, "draws": [
        {"path": "plant.A", "perturb": {"relative": 0.1}}]}}))
    res = CliRunner().invoke(app, ["sweep", str(bad), "-o", str(tmp_path / "r2")])
    assert res.exit_code == EXIT_INVALID and "robust options only with fixed_design" in res.output


EXAMPLE = ROBOTINO_YAML.parent / "sweeps" / "robotino_robust.yaml"


def test_robotino_robust_example_is_a_valid_fixed_design_sweep():
    sw = load_sweep(EXAMPLE)
    assert sw.fixed_design and sw.doc.family.members == 50
    assert [d.path for d in sw.doc.family.draws] == ["plant.A"]


@pytest.mark.slow
def test_robotino_robust_example_reproduces_its_header(tmp_path, clients):
    # The numbers of the file's header comment (measured by this sweep; seeded, so reproduced exactly).
    sw = load_sweep(EXAMPLE)
    res = run_sweep(sw, tmp_path / "out", client=clients[1], exit_code=point_exit_code)
    assert (res.evaluated, res.failed) == (50, 22)
    rows = read_results(tmp_path / "out").to_pylist()
    assert max(r["member.radius_max"] for r in rows) == pytest.approx(0.4695, abs=1e-4)
    far = [r["far.predicted.fault.nominal"] for r in rows]
    assert (min(far), max(far)) == (pytest.approx(0.01012, abs=1e-5), pytest.approx(0.01348, abs=1e-5))
    assert not any("far_measured" in (r["failed_claims"] or "") for r in rows)
    worst = summarize(sw, tmp_path / "out").worst[0]
    assert (worst["family.member"], round(worst["member.far_factor_max"], 3)) == (28, 1.348)


def test_a_member_row_is_the_library_evaluation(tmp_path, plant, clients):
    # The sweep adds nothing to the numbers: a row equals evaluate_on_member of the fresh base design on
    # the member's plant with the member's seed (the design travelled as its bundle document).
    from cpsdesign.plantfile.read import parse_plant, parse_plant_section
    from cpsdesign.sweep import apply_point, grid_points, make_point
    from cpsdesign.synthesis.pipeline import design
    from cpsdesign.verification.robust import evaluate_on_member

    sw = _sweep(tmp_path, plant, "lib", {"fixed_design": True, "family": {**FAMILY, "members": 1}, "robust": ROBUST})
    run_sweep(sw, tmp_path / "out", client=clients[0])
    (row,) = read_results(tmp_path / "out").to_pylist()
    point = make_point(next(grid_points(sw)), ROBUST["seed"])
    ev = evaluate_on_member(design(parse_plant(sw.base)), parse_plant_section(apply_point(sw, point.params)),
                            runs=ROBUST["runs"], samples=ROBUST["samples"], seed=point.seed)
    r = ev.modes["nominal"]
    assert row["seed"] == point.seed and row["gamma_r_y.nominal"] == r.gamma_r_y
    for det in r.detectors:
        assert row[f"far.predicted.{det.detector}.nominal"] == det.predicted
        assert row[f"far.measured.{det.detector}.nominal"] == det.measured
    assert row["failed_claims"] == ",".join(ev.failed)
