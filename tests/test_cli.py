"""The command line: exit codes, error lines, atomic bundles, help text."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import ROBOTINO_YAML
from typer.testing import CliRunner

from cpsdesign.cli.app import EXIT_CLAIM_FAILED, EXIT_DESIGN, EXIT_INVALID, app

runner = CliRunner()


def _nominal_only(tmp_path):
    """The robotino plant with only its given (nominal) mode."""
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    del doc["design"]["modes"]["reconfigured"]
    del doc["scenarios"]  # its reconfigurations name the deleted mode
    f = tmp_path / "nominal.yaml"
    f.write_text(yaml.safe_dump(doc))
    return f, doc


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("b")
    res = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp / "bundle")])
    assert res.exit_code == 0, res.output
    return tmp / "bundle"


def test_synth_writes_bundle(bundle):
    doc = json.loads((bundle / "bundle.json").read_text())
    assert doc["format"] == "cpsdesign-bundle/2"
    assert doc["plant_file"]["text"] == ROBOTINO_YAML.read_text()  # the plant file, verbatim
    assert set(doc["gains"]) >= {"F", "L", "Sigma_ry"}
    assert set(doc["modes"]["nominal"]) >= {"Q_r1", "Q_r2", "Q_uMC", "gamma_theta_a", "gamma_r_y"}
    assert doc["modes"]["reconfigured"]["certificates"]["Q_r1"]["status"] == "optimal"
    assert doc["detectors"]["fault"]["dof"] == 3
    # Bundle's F reproduces the paper's printed feedforward T (section "An experimental study"),
    # within 1e-3 absolute: T is printed to 4 decimals.
    A, B, C = (np.array(doc["plant"][k]) for k in "ABC")
    F = np.array(doc["gains"]["F"])
    T = np.linalg.inv(C @ np.linalg.solve(np.eye(3) - A - B @ F, B))
    T_paper = np.array([[-4257.4943, 2463.2315, 662.2074], [10.9463, -4940.2157, 664.6608],
                        [4284.4037, 2462.1782, 663.4313]])
    assert np.abs(T - T_paper).max() < 1e-3


def test_verify_fresh_bundle_passes(bundle):
    res = runner.invoke(app, ["verify", str(bundle)])
    assert res.exit_code == 0, res.output
    assert " passed, 0 failed in " in res.stdout.splitlines()[-1]  # plain lines: stdout is not a terminal


def test_verify_json(bundle, tmp_path):
    out = tmp_path / "claims.json"
    res = runner.invoke(app, ["verify", str(bundle), "--json", str(out), "--scenarios", "none"])
    assert res.exit_code == 0
    report = json.loads(out.read_text())
    ids = {c["id"] for c in report["claims"]}
    assert report["passed"] and {"bezout", "kalman.dare_residual", "stability.A_plus_BF"} <= ids


def test_verify_junit(bundle, tmp_path):
    from xml.etree import ElementTree as ET

    out = tmp_path / "claims.xml"
    res = runner.invoke(app, ["verify", str(bundle), "--junit", str(out), "--scenarios", "none"])
    assert res.exit_code == 0
    suite = ET.parse(out).getroot()
    assert suite.tag == "testsuite" and suite.get("failures") == "0"
    assert int(suite.get("tests")) == len(suite.findall("testcase")) > 5


def _tamper(bundle, tmp_path, edit):
    copy = tmp_path / "tampered"
    shutil.copytree(bundle, copy)
    doc = json.loads((copy / "bundle.json").read_text())
    edit(doc)
    (copy / "bundle.json").write_text(json.dumps(doc))
    return copy


@pytest.mark.parametrize("edit, claim", [
    (lambda d: d["gains"]["L"][0].__setitem__(0, d["gains"]["L"][0][0] * 1.01), "kalman.L"),
    # Any stabilizing F satisfies the Bezout identity of its own factors; the edit is caught as a
    # gain other than the plant file's.
    (lambda d: d["gains"]["F"][0].__setitem__(0, d["gains"]["F"][0][0] + 1.0), "spec.state_feedback"),
    (lambda d: d["detectors"]["fault"].__setitem__("threshold", 5.0), "threshold.fault"),
    (lambda d: d["gains"]["P"][1].__setitem__(1, d["gains"]["P"][1][1] * 2), "kalman.dare_residual"),
    (lambda d: d["modes"]["reconfigured"].__setitem__(
        "gamma_r_y", 0.9 * d["modes"]["reconfigured"]["gamma_r_y"]), "gamma_r_y.reconfigured"),
    (lambda d: d["modes"]["nominal"].__setitem__(
        "gamma_theta_a", 0.9 * d["modes"]["nominal"]["gamma_theta_a"]), "gamma_theta_a.nominal"),
    (lambda d: d["traditional"].__setitem__("gamma", 0.9 * d["traditional"]["gamma"]),
     "gamma.traditional"),
    (lambda d: d["modes"]["nominal"]["Q_uMC"]["A"][0].__setitem__(0, 1.2), "stability.nominal.Q_uMC"),
    # Issue 5's tampering list: a threshold halved, an entry of Q_r1 changed.
    (lambda d: d["modes"]["nominal"]["detectors"]["attack"].__setitem__(
        "threshold", 0.5 * d["modes"]["nominal"]["detectors"]["attack"]["threshold"]),
     "threshold.attack.nominal"),
    (lambda d: d["modes"]["reconfigured"]["Q_r1"]["B"][0].__setitem__(
        0, 1.1 * d["modes"]["reconfigured"]["Q_r1"]["B"][0][0]), "whiteness.attack.reconfigured"),
    (lambda d: d["modes"]["nominal"]["detectors"]["switch_off"].__setitem__("L_u", 1.0474),
     "switch_off.L_u.nominal"),
    (lambda d: d["modes"]["nominal"]["detectors"]["stealthy_multiplicative"].__setitem__(
        "threshold", 180.0), "threshold.stealthy_multiplicative.nominal"),
])
def test_tampered_bundle_fails_named_claim(bundle, tmp_path, edit, claim):
    # The deterministic claims catch every edit; the Monte Carlo ones are tested elsewhere.
    res = runner.invoke(app, ["verify", str(_tamper(bundle, tmp_path, edit)), "--scenarios", "none"])
    assert res.exit_code == EXIT_CLAIM_FAILED, res.output
    failed = {line.split()[1] for line in res.output.splitlines() if line.startswith("FAILED ")}
    assert {claim, "integrity.manifest"} <= failed, res.output


def test_corrupted_json_exit_2(bundle, tmp_path):
    copy = tmp_path / "corrupt"
    shutil.copytree(bundle, copy)
    (copy / "bundle.json").write_text('{"format": "cpsdesign-bundle/2", ')
    res = runner.invoke(app, ["verify", str(copy)])
    assert res.exit_code == EXIT_INVALID
    assert "invalid JSON" in res.output and "Traceback" not in res.output


def test_bundle_of_the_retired_format_is_a_clear_error(tmp_path):
    """Format 1 carries no plant file: read with a clear error naming the format and the fix."""
    from conftest import ROOT

    old = tmp_path / "old"
    old.mkdir()
    (old / "bundle.json").write_text(json.dumps({"format": "cpsdesign-bundle/1", "modes": {}}))
    res = runner.invoke(app, ["verify", str(old)])
    assert res.exit_code == EXIT_INVALID and "Traceback" not in res.output
    assert "'cpsdesign-bundle/1' is no longer read" in res.output and "re-run 'cpsdesign synth" in res.output
    (old / "bundle.json").write_text(json.dumps({"format": "cpsdesign-bundle/9"}))
    res = runner.invoke(app, ["verify", str(old)])
    assert res.exit_code == EXIT_INVALID and "expected 'cpsdesign-bundle/2'; found 'cpsdesign-bundle/9'" in res.output
    assert ROOT.exists()


def test_bundle_with_unknown_key_exit_2(bundle, tmp_path):
    copy = _tamper(bundle, tmp_path, lambda d: d["modes"]["nominal"].update(note="hand-edited"))
    res = runner.invoke(app, ["verify", str(copy)])
    assert res.exit_code == EXIT_INVALID and "modes.nominal: expected only known keys; found unknown key 'note'" \
        in res.output


def test_verify_missing_bundle(tmp_path):
    res = runner.invoke(app, ["verify", str(tmp_path / "none")])
    assert res.exit_code == EXIT_INVALID and "no such file" in res.output


def test_bundle_with_missing_key_exit_2(bundle, tmp_path):
    copy = _tamper(bundle, tmp_path, lambda d: d["gains"].pop("L"))
    res = runner.invoke(app, ["verify", str(copy)])
    assert res.exit_code == EXIT_INVALID and "gains: expected key 'L'" in res.output


def test_refuses_to_overwrite_without_force(bundle, tmp_path):
    plant = ROBOTINO_YAML
    before = (bundle / "bundle.json").read_bytes()
    res = runner.invoke(app, ["synth", str(plant), "-o", str(bundle)])
    assert res.exit_code == EXIT_INVALID and "--force" in res.output
    assert (bundle / "bundle.json").read_bytes() == before


def test_force_replaces_a_bundle_and_nothing_else(bundle, tmp_path):
    plant, _ = _nominal_only(tmp_path)
    out = tmp_path / "b"
    shutil.copytree(bundle, out)
    res = runner.invoke(app, ["synth", str(plant), "-o", str(out), "--force", "-q"])
    assert res.exit_code == 0, res.output
    assert set(json.loads((out / "bundle.json").read_text())["modes"]) == {"nominal"}
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    (out / "thesis.tex").write_text("mine")
    res = runner.invoke(app, ["synth", str(plant), "-o", str(out), "--force", "-q"])
    assert res.exit_code == EXIT_INVALID and "'thesis.tex', which is not a bundle file" in res.output
    assert (out / "thesis.tex").read_text() == "mine" and (out / "bundle.json").exists()


def _set(d, keys, value):
    for k in keys[:-1]:
        d = d[k]
    d[keys[-1]] = value


NOMINAL = ("design", "modes", "nominal")
LQR = {"lqr": {"Q": np.eye(3).tolist(), "R": np.eye(3).tolist()}}


# Malformed plant files: exit code 2, one line per problem with its YAML path.
@pytest.mark.parametrize("edit, path", [
    (lambda d: _set(d, ("plant", "B"), [[1.0]]), "plant.B"),                       # dimensions
    (lambda d: _set(d, ("plant", "A"), [[1, 0, 0], [0, 1, 0]]), "plant.A"),        # non-square A
    (lambda d: _set(d, ("plant", "C", 0, 0), "one"), "plant.C[0][0]"),             # non-numeric
    (lambda d: _set(d, ("plant", "A", 0, 0), float("inf")), "plant.A[0][0]"),      # non-finite
    (lambda d: _set(d, ("plant", "dt"), 0), "plant.dt"),                            # dt <= 0
    (lambda d: _set(d, ("plant", "noise", "typo"), 1), "plant.noise"),              # unknown key
    (lambda d: d["plant"].pop("C"), "plant"),                                       # missing key
    (lambda d: _set(d, ("plant", "noise", "process_cov", 0, 1), 1e-6),
     "plant.noise.process_cov"),                                                    # not symmetric
    (lambda d: _set(d, ("plant", "noise", "measurement_cov", 1, 1), 0.0),
     "plant.noise.measurement_cov"),                                                # Sigma_nu not > 0
    (lambda d: _set(d, ("plant", "noise", "process_cov", 1, 1), -1.0),
     "plant.noise.process_cov"),                                                    # Sigma_w not >= 0
    (lambda d: _set(d, NOMINAL + ("Q_r1", "diag", 0), {"num": [1, 0, 0], "den": [1, 0.5]}),
     "design.modes.nominal.Q_r1.diag[0]"),                                          # improper
    (lambda d: _set(d, NOMINAL + ("Q_r2", "diag", 1, "den"), [0, 1]),
     "design.modes.nominal.Q_r2.diag[1].den"),                                      # zero leading den
    (lambda d: _set(d, NOMINAL + ("Q_uMC", "diag", 2, "den"), [1, 1.5]),
     "design.modes.nominal.Q_uMC"),                                                 # Q not in RH_inf
    (lambda d: (_set(d, ("plant", "A"), [[1.2, 0, 0], [0, 0.5, 0], [0, 0, 0.1]]),
                _set(d, ("plant", "C"), [[0, 1, 0], [0, 0, 1], [0, 1, 1]]),
                _set(d, ("design", "state_feedback"), LQR)), "plant"),              # not detectable
    (lambda d: (_set(d, ("plant", "A"), [[1.5, 0, 0], [0, 0.5, 0], [0, 0, 0.1]]),
                _set(d, ("plant", "B"), [[0, 0, 0], [1, 0, 0], [0, 1, 1]]),
                _set(d, ("design", "state_feedback"), LQR)), "plant"),              # not stabilizable
    (lambda d: _set(d, ("design", "state_feedback"), {"gain": (1e5 * np.eye(3)).tolist()}),
     "design.state_feedback.gain"),                                                 # A + B F not Schur
    (lambda d: _set(d, ("design", "far"), 1.0), "design.far"),                      # far outside (0, 1)
    (lambda d: _set(d, NOMINAL + ("Q_r2",), {"gain": [[1.0, 0.0]]}),
     "design.modes.nominal.Q_r2"),                                                  # Q of wrong size
])
def test_invalid_plant_exit_2_no_bundle_no_traceback(tmp_path, edit, path):
    plant, doc = _nominal_only(tmp_path)
    edit(doc)
    plant.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    res = runner.invoke(app, ["synth", str(plant), "-o", str(out)])
    assert res.exit_code == EXIT_INVALID
    assert not out.exists() and not list(tmp_path.glob(".out*"))
    assert "Traceback" not in res.output
    lines = [line for line in res.output.splitlines() if line.startswith("error:")]
    assert lines and all(str(plant) in line for line in lines)
    assert any(f": {path}: expected" in line for line in lines), lines


@pytest.mark.parametrize("edit", [
    # Structural problems (schema) ...
    lambda d: (d["plant"].update(dt=-1), d["design"].update(far=0), d.update(extra=1)),
    # ... and semantic ones (checked once the structure is valid) are all reported.
    lambda d: (d["plant"].update(B=[[1.0]]),
               d["design"]["modes"]["nominal"]["Q_r1"]["diag"][0].update(den=[1, -2]),
               d["plant"]["noise"].update(measurement_cov=np.zeros((3, 3)).tolist())),
])
def test_several_problems_one_line_each(tmp_path, edit):
    plant, doc = _nominal_only(tmp_path)
    edit(doc)
    plant.write_text(yaml.safe_dump(doc))
    res = runner.invoke(app, ["synth", str(plant), "-o", str(tmp_path / "o")])
    lines = [line for line in res.output.splitlines() if line.startswith("error:")]
    assert res.exit_code == EXIT_INVALID and len(lines) == 3, res.output


def test_missing_plant_file(tmp_path):
    res = runner.invoke(app, ["synth", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "o")])
    assert res.exit_code == EXIT_INVALID and "no such file" in res.output


def test_yaml_syntax_error(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("name: [unclosed\n")
    res = runner.invoke(app, ["synth", str(f), "-o", str(tmp_path / "o")])
    assert res.exit_code == EXIT_INVALID and "line 2, column 1" in res.output


def test_design_error_exit_code(tmp_path):
    """Exit 3 for a design step that cannot be carried out; no bundle is written."""
    plant, doc = _nominal_only(tmp_path)
    # A mode on the unit circle that the process noise does not excite: the DARE has no
    # stabilizing solution although (A, C) is detectable.
    doc["plant"]["A"] = [[1.0, 0, 0], [0, 0.4, 0], [0, 0, 0.3]]
    doc["plant"]["noise"]["process_cov"] = [[0, 0, 0], [0, 1e-5, 0], [0, 0, 1e-5]]
    doc["design"]["state_feedback"] = {"lqr": {"Q": np.eye(3).tolist(), "R": np.eye(3).tolist()}}
    plant.write_text(yaml.safe_dump(doc))
    res = runner.invoke(app, ["synth", str(plant), "-o", str(tmp_path / "o")])
    assert res.exit_code == EXIT_DESIGN, res.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("cmd", [[], ["synth"], ["verify"]])
def test_help_explains_options(cmd):
    res = runner.invoke(app, [*cmd, "--help"])
    assert res.exit_code == 0
    text = res.output
    if cmd == ["synth"]:
        assert all(o in text for o in ("--output", "--force", "--quiet", "PLANT"))
    if cmd == ["verify"]:
        assert all(o in text for o in ("--json", "--junit", "--quiet", "BUNDLE"))
    if not cmd:
        assert "Exit codes" in text and "synth" in text and "verify" in text


# --------------------------------------------------------------------------- verify: Monte Carlo options


def test_verify_scenarios_none_is_structural_only(bundle, tmp_path):
    out = tmp_path / "claims.json"
    res = runner.invoke(app, ["verify", str(bundle), "--scenarios", "none", "--json", str(out)])
    assert res.exit_code == 0, res.output
    kinds = {c["kind"] for c in json.loads(out.read_text())["claims"]}
    assert "scenario" in kinds  # only the scenarios.run record
    ids = {c["id"] for c in json.loads(out.read_text())["claims"]}
    assert not any(i.startswith(("far.", "scenario.")) for i in ids) and "scenarios.run" in ids


def test_verify_runs_seed_scenarios_options(bundle, tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for out, seed in ((a, "1"), (b, "2")):
        res = runner.invoke(app, ["verify", str(bundle), "--runs", "10", "--seed", seed,
                                  "--scenarios", "far", "--scenarios", "attack", "--json", str(out)])
        assert res.exit_code == 0, res.output
    ca = {c["id"]: c for c in json.loads(a.read_text())["claims"]}
    cb = {c["id"]: c for c in json.loads(b.read_text())["claims"]}
    assert {"far.fault", "far.attack.nominal", "attack.detection.rate", "attack.ratio"} <= set(ca)
    assert "fault.detection.rate" not in ca
    assert ca["far.fault"]["value"] != cb["far.fault"]["value"]  # the seed matters
    top = json.loads(a.read_text())
    assert (top["seed"], top["runs"], top["family_level"]) == (1, 10, 1e-3) and top["version"]
    # Issue 5 acceptance: every chi-square FAR in [0.006, 0.014] at alpha = 0.01.
    for i in ("far.fault", "far.attack.nominal", "far.attack.reconfigured",
              "far.stealthy_additive.nominal", "far.stealthy_additive.reconfigured"):
        assert 0.006 <= ca[i]["value"] <= 0.014 and ca[i]["passed"]


@pytest.mark.parametrize("command", ["verify", "report"])
@pytest.mark.parametrize("args", [["--scenarios", "bogus"], ["--runs", "0"], ["--runs", "10001"]])
def test_bad_monte_carlo_options_exit_2(bundle, tmp_path, command, args):
    if command == "report":
        if args[0] == "--scenarios":
            pytest.skip("report has no --scenarios")
        args = args + ["-o", str(tmp_path / "r")]
    res = runner.invoke(app, [command, str(bundle), *args])
    assert res.exit_code == EXIT_INVALID, res.output
    assert "Traceback" not in res.output and "Invalid value for" in res.output


def test_verify_halved_threshold_fails_statistically_too(bundle, tmp_path):
    def halve(d):
        a = d["modes"]["nominal"]["detectors"]["attack"]
        a["threshold"] *= 0.5
    res = runner.invoke(app, ["verify", str(_tamper(bundle, tmp_path, halve)), "--scenarios", "far",
                              "--runs", "20"])
    assert res.exit_code == EXIT_CLAIM_FAILED
    assert "far.attack.nominal" in res.output and "threshold.attack.nominal" in res.output


def test_verify_help_lists_monte_carlo_options():
    res = runner.invoke(app, ["verify", "--help"])
    assert all(o in res.output for o in ("--runs", "--seed", "--scenarios"))


def test_internal_error_is_one_line_exit_70(tmp_path, monkeypatch):
    """A bug (an unexpected exception) gives one line and exit 70, the traceback only on request."""
    import cpsdesign.synthesis.pipeline

    def boom(*_a, **_k):
        raise ZeroDivisionError("simulated bug")

    monkeypatch.setattr(cpsdesign.synthesis.pipeline, "design", boom)
    monkeypatch.delenv("CPSDESIGN_DEBUG", raising=False)
    res = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "o")])
    assert res.exit_code == 70 and "internal error: ZeroDivisionError: simulated bug" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "o").exists()
    monkeypatch.setenv("CPSDESIGN_DEBUG", "1")
    res = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "o")])
    assert isinstance(res.exception, ZeroDivisionError)


def test_infeasible_target_exit_5_states_best(tmp_path):
    """(55) with a strictly proper Q_r2: I + Q Q_r2 = I at z = inf, so gamma_theta_a >= 1 and a
    target of 0.5 is infeasible (its own exit code, the best achievable level stated)."""
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    rec = doc["design"]["modes"]["reconfigured"]
    rec["Q_r2"] = {"diag": [{"num": [1.0], "den": [1.0, 0.1]}] * 3}
    rec["Q_uMC"] = {"synthesize": {"target_gamma": 0.5}}
    plant = tmp_path / "p.yaml"
    plant.write_text(yaml.safe_dump(doc))
    res = runner.invoke(app, ["synth", str(plant), "-o", str(tmp_path / "o")])
    assert res.exit_code == 5, res.output
    assert "target gamma 0.5 is infeasible; the best achievable gamma is" in res.output
    best = float(res.output.split("the best achievable gamma is")[1].split()[0])
    assert best >= 1.0 - 1e-9
    assert not (tmp_path / "o").exists()


def test_solver_failure_exit_4(tmp_path, monkeypatch):
    import cpsdesign.synthesis.resilient
    from cpsdesign.errors import SolverError

    def fail(*_a, **_k):
        raise SolverError("problem (56)", "CLARABEL", "max_iterations", "try relaxing tol_feas")

    monkeypatch.setattr(cpsdesign.synthesis.resilient, "synthesize_Q_r1", fail)
    res = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "o")])
    assert res.exit_code == 4
    assert "solver CLARABEL returned status 'max_iterations'. try relaxing tol_feas" in res.output
    assert not (tmp_path / "o").exists()


def test_plant_without_stealthy_section(tmp_path):
    """design.stealthy is optional: no stealthy detectors, and verify skips their claims."""
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    del doc["design"]["stealthy"]
    plant = tmp_path / "p.yaml"
    plant.write_text(yaml.safe_dump(doc))
    out = tmp_path / "b"
    assert runner.invoke(app, ["synth", str(plant), "-o", str(out), "-q"]).exit_code == 0
    bundle = json.loads((out / "bundle.json").read_text())
    assert bundle["stealthy"] is None
    assert "stealthy_additive" not in bundle["modes"]["nominal"]["detectors"]
    report = tmp_path / "claims.json"
    res = runner.invoke(app, ["verify", str(out), "-q", "--json", str(report), "--runs", "10"])
    assert res.exit_code == 0, res.output
    ids = [c["id"] for c in json.loads(report.read_text())["claims"]]
    # No stealthy detector claims; the stealthy attacks still run against the regular detector.
    assert not any(i.startswith(("far.stealthy", "stealthy.additive.detection", "stealthy.multiplicative.glr"))
                   for i in ids)
    assert {"far.fault", "spec.stealthy", "stealthy.additive.regular", "stealthy.multiplicative.regular"} <= set(ids)


# --------------------------------------------------------------------------- conventions (issue 11, item 6)


def _flat(text: str) -> str:
    """Rendered help without box drawing and line breaks: wrapped text joined again."""
    return " ".join(text.translate({ord(c): " " for c in "│╭╮╰╯─"}).split())


def test_version():
    import cpsdesign

    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout == f"cpsdesign {cpsdesign.__version__}\n"


def test_default_bundle_path_stays_in_the_current_directory(tmp_path, monkeypatch):
    """A plant name is text: ``../../evil`` wrote the bundle two directories up (issue 15)."""
    from cpsdesign.cli.app import default_bundle_path

    assert default_bundle_path("robotino") == Path("bundle-robotino")
    for name in ("../../evil", "a/b", "..", "/etc", "x\\y", "süd"):
        p = default_bundle_path(name)
        assert p.parent == Path(".") and ".." not in p.name and "/" not in p.name, (name, p)
    assert default_bundle_path("../../evil") == Path("bundle-______evil")  # each of ../../ is one _


@pytest.mark.parametrize("cmd, defaults", [
    ("synth", ["[default: bundle-<plant name> in the current directory"]),
    ("verify", ["[default: the plant file's scenarios.runs, else 100]", "[default: 0]", "[default: all]",
                "[default: none]", "[default: table on a terminal, plain otherwise]"]),
    ("diff", ["[default: each item's tolerance", "[default: none]", "[default: table on a terminal, plain otherwise]"]),
    ("report", ["[default: the plant file's scenarios.runs, else 100]", "[default: 0]"]),
])
def test_help_shows_every_default(cmd, defaults):
    """Every option that takes a value shows its default (or that it is required) in the rendered help."""
    from typer.main import get_command

    res = runner.invoke(app, [cmd, "--help"])
    assert res.exit_code == 0
    text = _flat(res.output)
    assert all(d in text for d in defaults), text
    params = get_command(app).commands[cmd].params
    valued = [p for p in params if not getattr(p, "is_flag", False)]
    assert text.count("[default: ") + text.count("[required]") == len(valued), text


def test_readme_exit_codes_are_the_cli_table():
    from conftest import ROOT

    from cpsdesign.cli.app import EXIT_MEANINGS

    rows = [line.split("|")[1:3] for line in (ROOT / "README.md").read_text().splitlines()
            if line.startswith("| ") and line.split("|")[1].strip().isdigit()]
    assert {int(c): m.strip().replace("`", "") for c, m in rows} == EXIT_MEANINGS
    help_text = _flat(runner.invoke(app, ["--help"]).output)
    assert all(f"{c} {m}" in help_text for c, m in EXIT_MEANINGS.items())


def test_verify_json_to_stdout(bundle):
    import hashlib

    import cpsdesign

    res = runner.invoke(app, ["verify", str(bundle), "--json", "-", "--scenarios", "none", "--seed", "3"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)  # only the JSON on stdout; the table went to stderr
    assert doc["version"] == cpsdesign.__version__
    assert doc["bundle_sha256"] == hashlib.sha256((bundle / "bundle.json").read_bytes()).hexdigest()
    assert (doc["seed"], doc["runs"], doc["family_level"]) == (3, 100, 1e-3)
    assert all(c["seconds"] >= 0.0 for c in doc["claims"])
    assert " passed, 0 failed in " in res.stderr and not (bundle.parent / "-").exists()


def test_verify_junit_to_stdout(bundle):
    from xml.etree import ElementTree as ET

    res = runner.invoke(app, ["verify", str(bundle), "--junit", "-", "--scenarios", "none"])
    assert res.exit_code == 0, res.output
    suite = ET.fromstring(res.stdout)
    cases = suite.findall("testcase")
    assert suite.tag == "testsuite" and int(suite.get("tests")) == len(cases) > 5
    assert float(suite.get("time")) == pytest.approx(sum(float(c.get("time")) for c in cases), abs=1e-3)
    top = {p.get("name"): p.get("value") for p in suite.find("properties")}
    assert {"version", "bundle_sha256", "seed", "runs", "family_level"} <= set(top)
    for case in cases:
        props = {p.get("name") for p in case.find("properties")}
        assert {"value", "relation", "passed"} <= props and float(case.get("time")) >= 0.0


def test_junit_failure_carries_the_comparison(bundle, tmp_path):
    from xml.etree import ElementTree as ET

    bad = _tamper(bundle, tmp_path, lambda d: d["detectors"]["fault"].__setitem__("threshold", 5.0))
    out = tmp_path / "claims.xml"
    res = runner.invoke(app, ["verify", str(bad), "--junit", str(out), "--scenarios", "none", "-q"])
    assert res.exit_code == EXIT_CLAIM_FAILED
    suite = ET.parse(out).getroot()
    case = next(c for c in suite.findall("testcase") if c.get("name") == "threshold.fault")
    failure = case.find("failure")
    assert failure is not None and failure.get("message").startswith("threshold.fault: ")
    props = {p.get("name"): p.get("value") for p in case.find("properties")}
    assert {"value", "bound", "relation"} <= set(props) and props["passed"] == "False"
    comparison = f"{float(props['value']):.6g} {props['relation']} {float(props['bound']):.6g}"
    assert comparison in failure.get("message") and "chi2 quantile" in failure.get("message")
    assert f"value = {props['value']}" in failure.text and "unit =" not in failure.text
    assert int(suite.get("failures")) == len(suite.findall("testcase/failure")) >= 1


def test_json_and_junit_cannot_both_take_stdout(bundle):
    res = runner.invoke(app, ["verify", str(bundle), "--json", "-", "--junit", "-"])
    assert res.exit_code == EXIT_INVALID and "standard output" in res.output


@pytest.mark.parametrize("cmd", ["synth", "verify", "diff", "report"])
def test_quiet_and_verbose_everywhere_and_exclusive(cmd, bundle):
    helptext = runner.invoke(app, [cmd, "--help"]).output
    assert all(o in helptext for o in ("--quiet", "-q", "--verbose", "-v"))
    args = {"synth": [str(ROBOTINO_YAML)], "verify": [str(bundle)], "diff": [str(bundle), str(bundle)],
            "report": [str(bundle), "-o", "unused"]}[cmd]
    res = runner.invoke(app, [cmd, *args, "-q", "-v"])
    assert res.exit_code == EXIT_INVALID and "exclude each other" in res.output


def test_synth_summary_one_column_per_mode(tmp_path):
    res = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "b"), "-v"])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()  # plain lines (stdout is not a terminal): "label: mode value; mode value"
    assert sum("gamma_r_y (56)" in line for line in lines) == 1 and "nominal:" not in res.stdout
    cells = _mode_cells(next(line for line in lines if line.startswith("gamma_theta_a (55): ")))
    assert float(cells["nominal"]) == pytest.approx(0.4) and float(cells["reconfigured"]) < 0.01
    # The residuals are lines of their own (only with --verbose), not cells among the modes'.
    assert any(line.startswith("numerical check bezout_residual: ") for line in lines)
    quiet = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "b"), "--force", "-q"])
    assert quiet.exit_code == 0 and quiet.stdout == ""
    plain = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "b"), "--force"])
    assert "bezout_residual" not in plain.stdout and "gamma_r_y (56)" in plain.stdout


def _mode_cells(line: str) -> dict[str, str]:
    """``{mode: value}`` of a plain per-mode line of synth (``label: nominal 0.4; reconfigured 0.0011``)."""
    return dict(cell.split(" ", 1) for cell in line.split(": ", 1)[1].split("; "))


def test_synth_summary_table_on_a_terminal(tmp_path, monkeypatch):
    import cpsdesign.cli.synth as cli

    monkeypatch.setattr(cli, "is_terminal", lambda stream=None: True)
    res = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(tmp_path / "b")])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert any("nominal" in line and "reconfigured" in line for line in lines)  # the header
    cells = [c.strip() for c in next(line for line in lines if "gamma_theta_a (55)" in line).split("│")]
    assert float(cells[2]) == pytest.approx(0.4) and float(cells[3]) < 0.01  # nominal, reconfigured


def test_verify_quiet_and_verbose(bundle):
    quiet = runner.invoke(app, ["verify", str(bundle), "--scenarios", "none", "-q"])
    assert quiet.exit_code == 0 and quiet.output == ""
    verbose = runner.invoke(app, ["verify", str(bundle), "--scenarios", "none", "-v"])
    assert verbose.exit_code == 0 and "sha256" in verbose.stdout  # descriptions are shown


def test_diff_says_first_that_the_plants_differ(bundle, tmp_path):
    plant, doc = _nominal_only(tmp_path)
    doc["plant"]["A"][0][0] = 0.43
    plant.write_text(yaml.safe_dump(doc))
    other = tmp_path / "other"
    assert runner.invoke(app, ["synth", str(plant), "-o", str(other), "-q"]).exit_code == 0
    res = runner.invoke(app, ["diff", str(bundle), str(other)])
    assert res.exit_code == EXIT_CLAIM_FAILED
    first = res.output.splitlines()[0]
    assert first.startswith("the plants differ") and "plant.A" in res.stdout
    assert res.output.index("the plants differ") < res.output.index("plant.A")
    quiet = runner.invoke(app, ["diff", str(bundle), str(other), "-q"])
    assert quiet.exit_code == EXIT_CLAIM_FAILED and quiet.stdout == "" and "plants differ" in quiet.stderr
    same = runner.invoke(app, ["diff", str(bundle), str(bundle), "-q"])
    assert same.exit_code == 0 and same.output == ""


# --------------------------------------------------------------------------- switch-off horizon (item 3)


def _robotino_with_horizon(tmp_path, horizon):
    doc = yaml.safe_load(ROBOTINO_YAML.read_text())
    if horizon is None:
        del doc["design"]["switch_off"]["horizon"]
    else:
        doc["design"]["switch_off"]["horizon"] = horizon
    plant = tmp_path / "p.yaml"
    plant.write_text(yaml.safe_dump(doc))
    return plant


def test_omitted_horizon_is_chosen_per_mode_and_reported(tmp_path):
    from cpsdesign.bundle.io import read
    from cpsdesign.detectors import HORIZON_TOL, smallest_horizon

    out = tmp_path / "b"
    res = runner.invoke(app, ["synth", str(_robotino_with_horizon(tmp_path, None)), "-o", str(out)])
    assert res.exit_code == 0, res.output
    chosen = {}
    for name, m in read(out).modes.items():
        h, A = m.switch_off.bounds.horizon, m.attack.R.A
        assert h == smallest_horizon(A)
        assert np.linalg.norm(np.linalg.matrix_power(A, h), 2) <= HORIZON_TOL
        assert h == 1 or np.linalg.norm(np.linalg.matrix_power(A, h - 1), 2) > HORIZON_TOL
        chosen[name] = h
    assert chosen == {"nominal": 1, "reconfigured": 21}  # A_R nilpotent; spectral radius 0.4
    row = next(line for line in res.stdout.splitlines() if line.startswith("switch-off horizon (chosen): "))
    assert _mode_cells(row) == {"nominal": "1", "reconfigured": "21"}
    ver = runner.invoke(app, ["verify", str(out), "--scenarios", "none", "-q"])
    assert ver.exit_code == 0, ver.output  # the specification claim re-derives the chosen horizon


def test_too_short_horizon_names_mode_radius_and_the_smallest_that_works(tmp_path):
    res = runner.invoke(app, ["synth", str(_robotino_with_horizon(tmp_path, 5)), "-o", str(tmp_path / "b")])
    assert res.exit_code == EXIT_DESIGN, res.output
    line = " ".join(res.stderr.split())
    assert "design.modes.reconfigured: design.switch_off.horizon = 5 is too small" in line
    assert "spectral radius is 0.4)" in line and line.endswith("the smallest horizon that works is 21")
    assert not (tmp_path / "b").exists()


def test_command_help_paragraphs_are_unwrapped():
    # The docstring's own line breaks must not show in the rendered help: on a wide terminal a sentence
    # that spans two docstring lines is printed on one line.
    result = runner.invoke(app, ["synth", "--help"], env={"COLUMNS": "200", "TERM": "dumb"})
    assert result.exit_code == 0
    assert ("a failed or interrupted run leaves nothing behind, and an existing bundle is replaced only with "
            "--force") in result.output


def test_main_runs_one_blas_thread_unless_the_environment_says_otherwise(monkeypatch):
    import cpsdesign.cli.app as cli
    from cpsdesign.threads import BLAS_THREAD_VARS

    monkeypatch.setattr(cli, "app", lambda prog_name: None)
    for var in BLAS_THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "4")
    cli.main()
    assert [os.environ[v] for v in BLAS_THREAD_VARS] == ["1", "1", "4"]
