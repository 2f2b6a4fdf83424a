"""Design campaigns (cpsdesign.sweep, 'cpsdesign sweep') on in-process Dask clusters.

The sweeps are tiny: the robotino plant with its nominal mode only (no stealthy detectors) and
verify restricted to the false-alarm suite, so one point is a synth + verify of about 4 s.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import ROBOTINO_YAML
from distributed import LocalCluster
from typer.testing import CliRunner

from cpsdesign.cli.app import EXIT_INVALID, EXIT_OK, app, point_exit_code
from cpsdesign.errors import InputError, OutputExistsError
from cpsdesign.sweep import (
    apply_point, grid_points, load_sweep, make_point, read_results, results_schema, run_sweep, summarize,
)
from cpsdesign.sweep.table import PARTS

ROOT = ROBOTINO_YAML.parents[1]
#: Columns that are wall times (they differ between runs of the same point).
TIMES = ("synth_seconds", "verify_seconds")


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    """The robotino plant file with its nominal mode only."""
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    del doc["design"]["modes"]["reconfigured"]
    for key in ("scenarios", "report"):
        del doc[key]
    del doc["design"]["stealthy"]
    path = tmp_path_factory.mktemp("plant") / "nominal.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _sweep_file(tmp_path, plant, name, body: dict):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"base": str(plant), **body}))
    return load_sweep(path)


def _rows(table, ids=None) -> list[dict]:
    rows = [{k: v for k, v in r.items() if k not in TIMES} for r in table.to_pylist()]
    return [r for r in rows if ids is None or r["point_id"] in ids]


FAR_GRID = {"grid": [{"path": "design.far", "values": [0.01, 0.05]}],
            "verify": {"scenarios": "far", "runs": 2, "seed": 3}}
FAR_GRID_EXTENDED = {"grid": [{"path": "design.far", "values": [0.01, 0.05, 0.02]}],
                     "verify": {"scenarios": "far", "runs": 2, "seed": 3}}


def test_same_table_for_1_and_2_workers_extended_and_resumed(tmp_path, plant, clients):
    one, two = clients
    small = _sweep_file(tmp_path, plant, "small", FAR_GRID)
    big = _sweep_file(tmp_path, plant, "big", FAR_GRID_EXTENDED)
    r1 = run_sweep(small, tmp_path / "one", client=one, exit_code=point_exit_code)
    assert (r1.evaluated, r1.failed) == (2, 0)
    r2 = run_sweep(big, tmp_path / "two", client=two, exit_code=point_exit_code)
    assert (r2.evaluated, r2.failed) == (3, 0)
    t1, t2 = read_results(tmp_path / "one"), read_results(tmp_path / "two")
    ids = set(t1["point_id"].to_pylist())
    # Every value (gammas, thresholds, Monte Carlo counts of the false-alarm claims) is the same
    # whether the point ran alone on one worker or among three on two.
    assert _rows(t2, ids) == _rows(t1)
    far = {r["design.far"]: r for r in t1.to_pylist()}
    assert far[0.01]["seed"] != far[0.05]["seed"]
    counts = {c["id"]: c["value"] for c in far[0.01]["claims"] if c["id"] == "far.attack.nominal"}
    assert 0 < counts["far.attack.nominal"] < 1  # a measured rate: the Monte Carlo ran
    # Resuming the small sweep's results with the extended sweep evaluates only the new point.
    shutil.copytree(tmp_path / "one", tmp_path / "resumed")
    r3 = run_sweep(big, tmp_path / "resumed", client=one, resume=True, exit_code=point_exit_code)
    assert (r3.points, r3.skipped, r3.evaluated) == (3, 2, 1)
    assert _rows(read_results(tmp_path / "resumed")) == _rows(t2)
    # The sweep's results directory is not overwritten without --force or --resume.
    with pytest.raises(OutputExistsError, match="exists; pass --force"):
        run_sweep(small, tmp_path / "one", client=one)


def test_failing_point_recorded_with_exit_code(tmp_path, plant, clients):
    sw = _sweep_file(tmp_path, plant, "fail", {"grid": [{"path": "design.far", "values": [0.01, 2.0]}],
                                               "verify": False})
    res = run_sweep(sw, tmp_path / "out", client=clients[1], exit_code=point_exit_code)
    assert (res.evaluated, res.failed) == (2, 1)
    rows = {r["design.far"]: r for r in read_results(tmp_path / "out").to_pylist()}
    bad, good = rows[2.0], rows[0.01]
    assert (bad["outcome"], bad["exit_code"], bad["error"]) == ("error", EXIT_INVALID, "InputError")
    assert "design.far: expected a value < 1; found 2.0" in bad["message"]
    assert bad["gamma_r_y.nominal"] is None
    assert (good["outcome"], good["exit_code"], good["n_claims"]) == ("ok", EXIT_OK, None)
    # gamma_r_y of the nominal design: the paper's 6.2406 (designs/golden/robotino reproduces it).
    assert good["gamma_r_y.nominal"] == pytest.approx(6.2406, abs=5e-5)


def _dies(doc, point, *args):
    raise MemoryError("the worker ran out of memory")


def test_a_task_that_does_not_return_is_recorded(tmp_path, plant, clients, monkeypatch):
    monkeypatch.setattr("cpsdesign.sweep.run.evaluate_point", _dies)
    sw = _sweep_file(tmp_path, plant, "dies", {"grid": [{"path": "design.far", "values": [0.01]}], "verify": False})
    res = run_sweep(sw, tmp_path / "out", client=clients[0], exit_code=point_exit_code)
    assert (res.evaluated, res.failed) == (1, 1)
    (row,) = read_results(tmp_path / "out").to_pylist()
    assert (row["outcome"], row["exit_code"], row["error"]) == ("error", 70, "MemoryError")
    assert row["message"] == "the task did not return: MemoryError: the worker ran out of memory"


def test_parquet_schema_is_explicit(tmp_path, plant, clients):
    sw = _sweep_file(tmp_path, plant, "schema", {"grid": [{"path": "design.switch_off.s", "values": [30]}],
                                                 "verify": False, "keep": {"claims": False}})
    run_sweep(sw, tmp_path / "out", client=clients[0])
    files = sorted((tmp_path / "out" / PARTS).glob("part-*.parquet"))
    assert len(files) == 1
    schema = pq.read_schema(files[0])
    assert schema.equals(results_schema(sw), check_metadata=False)
    assert schema.field("design.switch_off.s").type == pa.int64()
    assert schema.field("gamma_r_y.nominal").type == pa.float64()
    assert schema.field("exit_code").type == pa.int32()
    assert "claims" not in schema.names
    assert schema.metadata[b"format"] == b"cpsdesign-sweep/1"


def test_delay_columns_hold_the_delay_claims_details(tmp_path, plant, clients):
    # the columns are the verify claims' measured and predicted median delays (claims.details),
    # null for a suite that did not run; a synth-only sweep has no delay columns at all
    sw = _sweep_file(tmp_path, plant, "delays", {"grid": [{"path": "design.far", "values": [0.01]}],
                                                 "verify": {"scenarios": "fault", "runs": 4, "seed": 1}})
    run_sweep(sw, tmp_path / "out", client=clients[0], exit_code=point_exit_code)
    (row,) = read_results(tmp_path / "out").to_pylist()
    (claim,) = [c for c in row["claims"] if c["id"] == "fault.detection.delay"]
    assert f"predicted median delay {row['fault.detection.delay.predicted_s']:.4g} s" in claim["description"]
    assert f"measured median delay {row['fault.detection.delay.measured_s']:.4g} s" in claim["description"]
    assert row["attack.detection.delay.measured_s"] is None and row["switch.off.delay.predicted_s"] is None
    synth_only = _sweep_file(tmp_path, plant, "nodelays", {"grid": [{"path": "design.far", "values": [0.01]}],
                                                           "verify": False})
    assert "fault.detection.delay.measured_s" not in results_schema(synth_only).names


def test_unset_and_set_apply_to_the_base(tmp_path, plant):
    sw = _sweep_file(tmp_path, plant, "unset", {"unset": ["plant.faults"], "set": {"design.switch_off.L0": 2e-4},
                                                "grid": [{"path": "design.far", "values": [0.1]}]})
    assert "faults" not in sw.base["plant"] and sw.base["design"]["switch_off"]["L0"] == 2e-4
    assert apply_point(sw, {"design.far": 0.1})["design"]["far"] == 0.1


def test_point_ids_and_seeds_depend_only_on_the_parameters():
    a = make_point({"design.far": 0.01, "scale(plant.A)": 1.5}, root_seed=0)
    b = make_point({"scale(plant.A)": 1.5, "design.far": 0.01}, root_seed=0)
    c = make_point({"design.far": 0.01, "scale(plant.A)": 1.5}, root_seed=1)
    assert (a.id, a.seed) == (b.id, b.seed)
    assert a.id == c.id and a.seed != c.seed
    assert 0 <= a.seed < 2 ** 63


def test_family_members_do_not_depend_on_family_size(tmp_path, plant):
    body = {"family": {"seed": 4, "members": 3, "draws": [{"path": "plant.A", "perturb": {"relative": 0.02}},
                                                          {"path": "design.far", "loguniform": [1e-4, 1e-1]}]},
            "verify": False}
    small = _sweep_file(tmp_path, plant, "f3", body)
    body["family"]["members"] = 5
    big = _sweep_file(tmp_path, plant, "f5", body)
    p3, p5 = list(grid_points(small)), list(grid_points(big))
    assert p5[:3] == p3 and len(p5) == 5
    A0 = np.array(small.base["plant"]["A"])
    for params in p5:
        assert 1e-4 <= params["design.far"] <= 1e-1
        A = np.array(apply_point(big, params)["plant"]["A"])
        # The perturbation is bounded entrywise by 2 % and moves every nonzero entry.
        assert np.all(np.abs(A - A0) <= 0.02 * np.abs(A0) + 1e-300)
        assert np.all((A != A0) == (A0 != 0))
    assert apply_point(small, p3[1]) == apply_point(big, p5[1])


@pytest.mark.parametrize("body, match", [
    ({"grid": [{"path": "design.far", "values": [0.1], "scale": [2.0]}]},
     r"grid\[0\]: expected exactly one of values, scale, linspace, logspace; found values, scale"),
    ({"grid": [{"path": "design.farr", "values": [0.1]}]}, r"grid\[0\]\.path: expected a path the plant file's schema knows; found 'design.farr' \(unknown key 'farr' at 'design'\)"),
    ({"grid": [{"path": "desgn.far", "values": [0.1]}]}, r"grid\[0\]\.path: .*'desgn.far' \(no key 'desgn' at '<document>'\)"),
    ({"grid": [{"path": "plant.A[7]", "scale": [2.0]}]}, r"grid\[0\]\.path: .*no item \[7\] at 'plant.A'"),
    ({"grid": [{"path": "name", "scale": [2.0]}]}, r"grid\[0\]\.path: expected the path of a number or a matrix"),
    ({"grid": [{"path": "design.far", "values": [0.1]}], "colour": 1}, r"<document>: expected only known keys; found unknown key 'colour'"),
    ({"grid": [{"path": "design.far", "values": [0.1, "x"]}]}, r"grid\[0\]: expected values of one type"),
    ({"search": {"path": "design.far", "value": [0.1, 0.01], "target": {"column": "x", "value": 1}, "tolerance": 0.1}},
     r"search: expected a bracket \[lo, hi\] with lo < hi"),
    ({"verify": False}, r"expected at least one of grid, family, search"),
    ({"unset": ["design.nope"], "grid": [{"path": "design.far", "values": [0.1]}]},
     r"unset\[0\]: expected the path of a key in the base plant file; found 'design.nope' \(no key 'nope' at 'design'\)"),
    ({"grid": [{"path": "design.far", "values": [0.1]}, {"path": "design.far", "values": [0.2]}]},
     r"the labels design.far more than once"),
])
def test_sweep_file_errors_by_yaml_path(tmp_path, plant, body, match):
    with pytest.raises(InputError, match=match):
        _sweep_file(tmp_path, plant, "bad", body)


def test_search_brackets_a_monotone_crossing(tmp_path, plant, clients):
    # gamma_r_y grows with the process noise (noise ratio 0.18728 -> 6.2406, designs/robotino.yaml;
    # the golden bundle). A coarse search: bracket [0.5, 2] of the scale, tolerance 0.2, 2 points a round.
    sw = _sweep_file(tmp_path, plant, "search", {
        "search": {"path": "plant.noise.process_cov", "scale": [0.5, 2.0], "tolerance": 0.2, "points_per_round": 2,
                   "target": {"column": "gamma_r_y.nominal", "value": 6.2406}}, "verify": False})
    res = run_sweep(sw, tmp_path / "out", client=clients[1])
    s = res.search
    assert s.upper - s.lower <= 0.2 and s.lower <= 1.0 <= s.upper
    # 3 sub-intervals a round: 1.5 -> 0.5 -> 0.167 (2 rounds), 2 ends + 2 x 2 interior points.
    assert (s.rounds, res.evaluated) == (2, 6)
    summary = summarize(sw, tmp_path / "out", s)
    assert summary.points == 6 and (tmp_path / "out" / "summary.md").exists()
    with pytest.raises(InputError, match="search: expected a bracket over which gamma_r_y.nominal crosses 6.2406"):
        run_sweep(_sweep_file(tmp_path, plant, "nocross", {
            "search": {"path": "plant.noise.process_cov", "scale": [2.0, 3.0], "tolerance": 0.5, "points_per_round": 1,
                       "target": {"column": "gamma_r_y.nominal", "value": 6.2406}}, "verify": False}),
            tmp_path / "out2", client=clients[1])


def test_cli_sweep(tmp_path, plant, monkeypatch):
    monkeypatch.setattr("cpsdesign.sweep.run.CONNECT_SECONDS", 2)  # the unreachable scheduler below
    f = tmp_path / "cli.yaml"
    f.write_text(yaml.safe_dump({"base": str(plant), "grid": [{"path": "design.far", "values": [0.01, 2.0]}],
                                 "verify": False}))
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(f), "-o", str(tmp_path / "r"), "--workers", "1"])
    assert res.exit_code == EXIT_OK, res.output
    assert "2 points (2 evaluated, 0 already in the table, 1 failed)" in res.output
    assert "1 with exit code 0, 1 with exit code 2" in res.output
    again = runner.invoke(app, ["sweep", str(f), "-o", str(tmp_path / "r"), "--workers", "1", "--resume"])
    assert again.exit_code == EXIT_OK and "0 evaluated, 2 already in the table" in again.output
    exists = runner.invoke(app, ["sweep", str(f), "-o", str(tmp_path / "r"), "--workers", "1"])
    assert exists.exit_code == EXIT_INVALID and "exists; pass --force" in exists.output
    unreachable = runner.invoke(app, ["sweep", str(f), "-o", str(tmp_path / "r3"), "--scheduler", "tcp://127.0.0.1:9"])
    assert unreachable.exit_code == EXIT_INVALID and "--scheduler: <document>: expected the address of a running Dask" \
        in unreachable.output.replace("\n", " ")
    assert not (tmp_path / "r3").exists()
    both = runner.invoke(app, ["sweep", str(f), "-o", str(tmp_path / "r"), "--scheduler", "tcp://x:1", "--workers", "2"])
    assert both.exit_code == EXIT_INVALID
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"base": str(plant), "grid": [{"path": "design.nope", "values": [1]}]}))
    res = runner.invoke(app, ["sweep", str(bad), "-o", str(tmp_path / "r2")])
    assert res.exit_code == EXIT_INVALID and "grid[0].path" in res.output
    assert not (tmp_path / "r2").exists()


def test_cli_sweep_on_an_existing_scheduler(tmp_path, plant):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"base": str(plant), "grid": [{"path": "design.far", "values": [0.01]}],
                                 "verify": False}))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0") as cluster:
        res = CliRunner().invoke(app, ["sweep", str(f), "-o", str(tmp_path / "r"), "--scheduler",
                                       cluster.scheduler_address])
    assert res.exit_code == EXIT_OK, res.output
    assert read_results(tmp_path / "r")["outcome"].to_pylist() == ["ok"]


def test_point_exit_codes():
    from cpsdesign.errors import DesignError, InfeasibleError, SolverError

    assert point_exit_code(None, True) == 0 and point_exit_code(None, None) == 0
    assert point_exit_code(None, False) == 1
    assert [point_exit_code(e, None) for e in (InputError, DesignError, SolverError, InfeasibleError)] == [2, 3, 4, 5]
    assert point_exit_code(ZeroDivisionError, None) == 70


@pytest.mark.slow
def test_robotino_noise_example_recovers_the_ratio(tmp_path, clients):
    # designs/robotino.yaml's ratio 0.18728 was found by hand to reproduce the paper's gamma_ry = 6.2406.
    sw = load_sweep(ROOT / "designs" / "sweeps" / "robotino_noise.yaml")
    res = run_sweep(sw, tmp_path / "noise", client=clients[1])
    s = res.search
    assert s.upper - s.lower <= 1e-4
    assert s.lower <= 0.18728 <= s.upper
    assert math.isclose(s.estimate, 0.18728, abs_tol=1e-4)
