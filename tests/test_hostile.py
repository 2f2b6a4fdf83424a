"""Hostile and broken inputs: every one ends in a one-line error with its exit code (never 70, never a
hang, never a read outside the bundle).

The cases are the reproducers of a fuzzing campaign over mutated plant files and corrupted bundles
(each exit code and message below is what the documented limits in docs/plant-file.md and
docs/bundle-format.md say), followed by a small hypothesis fuzz of the same two inputs.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import os
import shutil
from types import MappingProxyType

import pytest
from conftest import ROBOTINO_YAML, ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hst
from typer.testing import CliRunner

from cpsdesign.bundle import io as bundle
from cpsdesign.bundle.diff import diff_designs
from cpsdesign.cli.app import EXIT_CLAIM_FAILED, EXIT_INVALID, app
from cpsdesign.errors import BundleError, DesignError, InputError
from cpsdesign.plantfile import limits, yamlio
from cpsdesign.plantfile.read import load_plant, parse_plant_text
from cpsdesign.verification.pipeline import verify, verify_bundle

runner = CliRunner()
GOLDEN = ROOT / "designs" / "golden" / "robotino"
PLANT = yamlio.load(ROBOTINO_YAML.read_text())
DOC = json.loads((GOLDEN / "bundle.json").read_text())


def _cli(*args):
    return runner.invoke(app, [str(a) for a in args])


def _plant_file(tmp_path, edit=None, text=None, name="plant.yaml"):
    f = tmp_path / name
    if text is None:
        doc = copy.deepcopy(PLANT)
        edit(doc)
        text = yamlio.dump(doc)
    f.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return f


def _bundle(tmp_path, edit=None, text=None, manifest=None, name="b"):
    """A copy of the golden robotino bundle with ``edit(doc)`` applied and a matching manifest
    (unless ``manifest`` is given)."""
    d = tmp_path / name
    d.mkdir()
    if text is None:
        doc = copy.deepcopy(DOC)
        if edit is not None:
            edit(doc)
        text = json.dumps(doc)
    (d / "bundle.json").write_text(text)
    if manifest is None:
        manifest = {"files": {"bundle.json": hashlib.sha256(text.encode()).hexdigest()}}
    (d / "manifest.json").write_text(json.dumps(manifest))
    return d


def _switch_off(doc, **values):
    doc["modes"]["nominal"]["detectors"]["switch_off"].update(values)


# ---------------------------------------------------------------------------------------------
# The YAML reader


@pytest.mark.parametrize("text, match", [
    ("name: a\nname: b\n", r"the key 'name' a second time \(first at line 1, column 1; keys must be unique\) "
                           r"at line 2, column 1"),
    ("name: x\nplant: " + "[" * 5000 + "]" * 5000 + "\n", r"collections nested deeper than 64 levels at line 2"),
    ("name: x\nplant:\n" + "".join(" " * (i + 1) + f"k{i}:\n" for i in range(3000)),
     r"collections nested deeper than 64 levels at line 65"),
    ("a: &a [x,x,x,x,x,x,x,x,x,x]\n" + "".join(f"{c}: &{c} [" + ",".join([f"*{p}"] * 10) + "]\n"
                                               for p, c in zip("abcdefgh", "bcdefghi")),
     r"aliases that expand to more than 1000000 nodes"),
    ("a: &a [1, *a]\n", r"a recursive alias"),
    ("name: " + "9" * 5000 + "\n", r"an integer of 5000 digits"),
])
def test_yaml_reader_refuses_hostile_documents(text, match):
    with pytest.raises(InputError, match=match):
        parse_plant_text(text, "p.yaml")


def test_yaml_merge_keys_may_override_and_aliases_within_limits_are_read():
    assert yamlio.load("b: &b {x: 1}\nm: {<<: *b, x: 2}\n")["m"] == {"x": 2}
    assert yamlio.load("a: &a [1, 2]\nb: [*a, *a]\n")["b"] == [[1, 2], [1, 2]]


def test_duplicate_key_and_non_utf8_plant_files_exit_2_with_line(tmp_path):
    text = ROBOTINO_YAML.read_text()
    res = _cli("synth", _plant_file(tmp_path, text=text.replace("  dt: 0.1\n", "  dt: 0.1\n  dt: 0.2\n", 1)),
               "-o", tmp_path / "out")
    assert res.exit_code == EXIT_INVALID, res.output
    assert "the key 'dt' a second time (first at line 8, column 3" in res.output
    latin1 = text.replace("robotino-follower", "robotino-f\xe9").encode("latin-1")
    res = _cli("synth", _plant_file(tmp_path, text=latin1, name="l.yaml"), "-o", tmp_path / "out")
    assert res.exit_code == EXIT_INVALID, res.output
    assert "expected UTF-8 text; found byte 0xe9 (not UTF-8) at line 6, column 17" in res.output
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------
# Plant-file limits (checked at the edge, by YAML path, exit 2)

def _so(doc):
    return doc["design"]["switch_off"]


def _den(den):
    return lambda d: d["design"]["modes"]["nominal"]["Q_uMC"]["diag"][0].update(den=den)


@pytest.mark.parametrize("edit, match", [
    (lambda d: _so(d).update(L0=1e300), r"design\.switch_off\.L0: expected a value <= 1e\+12; found 1e\+300"),
    (lambda d: _so(d).update(s=10 ** 7), r"design\.switch_off\.s: expected a value <= 10000"),
    (lambda d: _so(d).update(horizon=10 ** 9), r"design\.switch_off\.horizon: expected a value <= 100000"),
    (lambda d: _so(d).update(s=10_000, horizon=100_000),
     r"design\.switch_off: expected s and horizon whose switch-off stacking H .* needs at most 1 GiB; found "
     r"s = 10000, horizon = 100000, n_y = 3: 156 GiB"),
    (lambda d: d["design"]["stealthy"].update(Psi={"gain": [[1e200] * 6] * 3}),
     r"design\.stealthy\.Psi\.gain\[0\]\[0\]: expected a number of magnitude at most 1e\+12; found 1e\+200"),
    (_den([5e-324, 0.4]), r"Q_uMC\.diag\[0\]\.den: expected coefficients with \|den\[k\] / den\[0\]\| <= 1e\+12 "
                          r"\(larger ones put a pole outside the unit circle\); found den\[1\] = 0\.4 with den\[0\] = "
                          r"4\.94066e-324"),
    (_den([1, 1e308, -1e308]), r"Q_uMC\.diag\[0\]\.den: expected coefficients with \|den\[k\] / den\[0\]\|"),
    (lambda d: d["design"]["modes"]["nominal"]["Q_r2"]["diag"][2].update(num=[5e-324, -0.03]),  # hypothesis found it
     r"Q_r2\.diag\[2\]\.num: expected a leading coefficient zero or with \|num\[k\] / num\[0\]\| <= 1e\+12 .*; "
     r"found num\[0\] = 4\.94066e-324 with max \|num\[k\]\| = 0\.03"),
    (_den([1, 1.5]), r"Q_uMC: expected a stable system in RH_inf .*; found a pole of modulus 1\.5"),
    (_den([1] + [0.0] * 30), r"Q_uMC\.diag\[0\]\.den: expected a denominator of degree at most 20; found degree 30"),
    (lambda d: d["design"]["modes"]["nominal"]["Q_uMC"]["diag"][0].update(num=[1e300, 1]),
     r"Q_uMC\.diag\[0\]\.num: expected coefficients with \|num\[k\] / den\[0\]\| <= 1e\+12"),
    (lambda d: d["design"]["stealthy"].update(window=10 ** 9), r"design\.stealthy\.window: expected a value <= 10000"),
    (lambda d: d["scenarios"].update(runs=10 ** 9), r"scenarios\.runs: expected a value <= 10000"),
    (lambda d: d["plant"].update(dt=5e-324),  # found by the slow fuzz: the derived schedule had no samples
     r"plant\.dt: expected a value >= 1e-09; found 5e-324"),
    (lambda d: d["plant"].update(dt=1e308), r"plant\.dt: expected a value <= 1e\+09; found 1e\+308"),
    (lambda d: d["scenarios"]["fault"].update(duration=2e9),  # robotino dt = 0.1 s: 10^6 samples are 1e5 s
     r"scenarios\.fault\.duration: expected a time of at most 100000 s \(1000000 samples of dt\); found 2e\+09"),
    (lambda d: d["scenarios"]["attack"]["attacks"][1].update(end=1e300),
     r"scenarios\.attack\.attacks\[1\]\.end: expected a time of at most 100000 s"),
    (lambda d: d["design"]["modes"]["reconfigured"].update(Q_r2={"gain": [[1e-300, 0, 0], [0, 1, 0], [0, 0, 1]]}),
     r"design\.modes\.reconfigured\.Q_r2\.gain\[0\]\[0\]: expected 0 or a number of magnitude at least 1e-50; "
     r"found 1e-300"),  # the slow fuzz: an overflow in matmul inside the design
    (lambda d: d["plant"].update(A=[[1e300, 0, 0], [0, 0.4, 0], [0, 0, 0.3]]),
     r"plant\.A\[0\]\[0\]: expected a number of magnitude at most 1e\+12"),
    (lambda d: d["design"]["modes"]["nominal"].update(
        Q_r2={"ss": {"B": [[1, 0, 0]], "C": [[1], [0], [0]], "D": [[0, 0, 0]] * 3}}),
     r"design\.modes\.nominal\.Q_r2\.ss: expected A with B and C \(or D alone for a static gain\); found B and C "
     r"without A"),
    (lambda d: d["design"]["modes"].update({f"m{i}": d["design"]["modes"]["nominal"] for i in range(20)}),
     r"design\.modes: expected at most 16 modes; found 22 modes"),
    (lambda d: d["design"]["modes"].update({"bad [/] name": d["design"]["modes"]["nominal"]}),
     r"design\.modes\.bad \[/\] name: expected a mode name"),
    (lambda d: d.update(name="x\x1b[2J"), r"^p\.yaml: name: expected a name of 1 to 200 printable characters"),
])
def test_plant_limits_are_one_line_errors_by_yaml_path(edit, match):
    doc = copy.deepcopy(PLANT)
    edit(doc)
    with pytest.raises(InputError, match=match):
        parse_plant_text(yamlio.dump(doc), "p.yaml")


def test_plant_limits_through_the_cli(tmp_path):
    res = _cli("synth", _plant_file(tmp_path, lambda d: _so(d).update(L0=1e300)), "-o", tmp_path / "out")
    assert res.exit_code == EXIT_INVALID, res.output
    assert res.output.count("error:") == 1 and "design.switch_off.L0" in res.output


def test_switch_off_guards_name_the_quantity():
    from cpsdesign.detectors import switch_off_matrix, switch_off_threshold
    from cpsdesign.lti.systems import static_gain

    with pytest.raises(DesignError, match=r"L_u\^2 = 1e\+06 .* exceeds 1000"):
        switch_off_threshold(1.0, 1e3, 30, 3, 0.01)
    with pytest.raises(DesignError, match=r"L_u\^2 = inf"):  # no OverflowError from L_u ** 2
        switch_off_threshold(1.0, 1e300, 30, 3, 0.01)
    with pytest.raises(DesignError, match=r"switch-off stacking H: s = 10000 and horizon = 100000 need"):
        switch_off_matrix(static_gain([[1.0, 0], [0, 1]], 0.1), 10_000, 100_000)


def test_switch_off_memory_estimate_bounds_the_example_plants():
    # quadruple tank and cart pendulum: s = 30, horizon 3000; robotino: horizon 500.
    assert limits.switch_off_bytes(30, 3000, 3) < 20 * 2 ** 20


# ---------------------------------------------------------------------------------------------
# Hostile bundles: verify, diff and report


@pytest.mark.parametrize("edit, text, match", [
    (None, (GOLDEN / "bundle.json").read_text()[:5000], r"invalid JSON: .* at line"),
    (lambda d: _switch_off(d, J_th=[1.0, 2.0]), None,
     r"modes\.nominal\.detectors\.switch_off\.J_th: expected at least 3 items; found a list of 2 items"),
    (lambda d: _switch_off(d, J_th=[1.0, 2.0, 3.0, 4.0]), None, r"J_th: expected at most 3 items; found a list of 4"),
    (lambda d: d["detectors"]["schedule"]["phases"][0].__setitem__(0, "bogus"), None,
     r"detectors\.schedule\.phases\[0\]\[0\]: expected one of 'regular', 'additive' or 'multiplicative'"),
    (lambda d: _switch_off(d, L0=0.0), None, r"switch_off\.L0: expected a value > 0"),
    (lambda d: _switch_off(d, s=10 ** 7), None, r"switch_off\.s: expected a value <= 10000"),
    (lambda d: _switch_off(d, s=10_000, horizon=100_000), None, r"need more than 1 GiB for the switch-off stacking"),
    (lambda d: d["modes"].update({f"m{i}": d["modes"]["nominal"] for i in range(500)}), None,
     r"modes: expected only the modes of the embedded plant file \(nominal, reconfigured\); found m0, m1, m2, m3, "
     r"m4, \.\.\. \(500 modes\)"),
    (lambda d: d["plant"].update(A=[[0.0] * 3000 for _ in range(3000)]), None,
     r"plant\.A: states: expected at most 100; found 3000"),
    (lambda d: d["modes"]["nominal"]["detectors"]["attack"]["R"].update(A=[[0.0] * 1001] * 1001), None,
     r"attack\.R\.A: expected at most 1000 states"),
    (lambda d: d.update(format="[/]"), None, r"format: expected 'cpsdesign-bundle/2'; found '\[/\]'"),
    (lambda d: d.update(format=[]), None, r"format: expected 'cpsdesign-bundle/2'; found"),  # slow fuzz: TypeError
    (None, json.dumps(DOC).replace('"far": 0.01', '"far": NaN', 1), r"NaN is not a finite number"),
    (None, json.dumps(DOC).replace('"far": 0.01', '"far": 1e999', 1), r"far: expected a finite number; found inf"),
    (None, "[" * 100_000 + "]" * 100_000, r"invalid JSON"),
])
def test_corrupted_bundles_exit_2(tmp_path, edit, text, match):
    b = _bundle(tmp_path, edit, text)
    with pytest.raises(BundleError, match=match):
        bundle.read(b)
    for args in (("verify", b, "--scenarios", "none"), ("diff", b, GOLDEN)):
        res = _cli(*args)
        assert res.exit_code == EXIT_INVALID, res.output
        assert res.output.count("error:") == 1, res.output


@pytest.mark.parametrize("which", ["Q_Psi", "Sigma_r1", "P"])
@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_numbers_verify_never_reads_are_rejected(tmp_path, which, value):
    doc = copy.deepcopy(DOC)
    det = doc["modes"]["reconfigured"]["detectors"]
    target = det["stealthy_additive"]["Q_Psi"]["D"] if which == "Q_Psi" else det["attack"][which]
    target[0][0] = "@@"
    b = _bundle(tmp_path, text=json.dumps(doc).replace('"@@"', value))
    with pytest.raises(BundleError, match=r"not a finite number|expected a finite number"):
        bundle.read(b)


def _special(tmp_path, make):
    d = tmp_path / "b"
    d.mkdir()
    make(d / "bundle.json")
    shutil.copy(GOLDEN / "manifest.json", d)
    return d


@pytest.mark.parametrize("make, match", [
    (os.mkfifo, r"expected a regular file; found a special file \(FIFO"),
    (lambda f: os.symlink("/dev/zero", f), r"expected a regular file; found a symbolic link"),
    (lambda f: os.symlink(GOLDEN / "bundle.json", f), r"expected a regular file; found a symbolic link"),
    (lambda f: f.mkdir(), r"expected a regular file; found a directory"),
])
def test_special_files_and_links_are_not_read(tmp_path, make, match):
    b = _special(tmp_path, make)
    for args in (("verify", b, "--scenarios", "none"), ("diff", b, GOLDEN), ("report", b, "-o", tmp_path / "r")):
        res = _cli(*args)
        assert res.exit_code == EXIT_INVALID, res.output
        assert res.output.count("error:") == 1, res.output
    with pytest.raises(BundleError, match=match):
        bundle.read(b)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("manifest, found", [
    ({"files": {}}, ["bundle.json (not in manifest.json)"]),
    ({"files": ["bundle.json"]}, ['manifest.json (expected {"files": {name: sha256}})']),
    ({"files": {"bundle.json": "0" * 64}}, ["bundle.json"]),
    ({"files": {"../../../etc/passwd": "0" * 64}}, ["'../../../etc/passwd' (not a file of the bundle)",
                                                    "bundle.json (not in manifest.json)"]),
    ({"files": {"bundle.json": None}, "extra": 1}, ['manifest.json (expected {"files": {name: sha256}})']),
    ([], ['manifest.json (expected {"files": {name: sha256}})']),
])
def test_manifest_lists_exactly_the_bundle_files(tmp_path, manifest, found):
    b = _bundle(tmp_path, manifest=manifest)
    assert bundle.manifest_mismatches(b) == found
    assert bundle.manifest_mismatches(GOLDEN) == []


def test_tampered_content_with_empty_manifest_fails_integrity(tmp_path):
    b = _bundle(tmp_path, lambda d: d["plant"].update(name="tampered"), manifest={"files": {}})
    report = verify_bundle(b, scenarios="none")
    claim = next(c for c in report.claims if c.id == "integrity.manifest")
    assert not claim.passed and "bundle.json (not in manifest.json)" in claim.description


def test_verify_needs_the_bundle_directory(tmp_path):
    res = _cli("verify", GOLDEN / "bundle.json", "--scenarios", "none")
    assert res.exit_code == EXIT_INVALID, res.output
    assert "expected a bundle directory (holding bundle.json and manifest.json); found a file; pass its " \
           "directory" in res.output
    with pytest.raises(BundleError, match="missing: no such file or directory"):
        verify_bundle(tmp_path / "missing")


def test_stored_tau_beyond_the_quantile_range_fails_claims_not_verify(tmp_path):
    b = _bundle(tmp_path, lambda d: _switch_off(d, tau=1e12))
    res = _cli("verify", b, "--scenarios", "none", "-q")
    assert res.exit_code == EXIT_CLAIM_FAILED, res.output
    assert "detectors.nominal" in res.output and "internal error" not in res.output


def _with_J_th(design, J_th):
    m = design.modes["nominal"]
    so = dataclasses.replace(m.switch_off, threshold=dataclasses.replace(m.switch_off.threshold, J_th=J_th))
    modes = dict(design.modes, nominal=dataclasses.replace(m, switch_off=so))
    return dataclasses.replace(design, modes=MappingProxyType(modes))


def test_nan_J_th_fails_its_claim():
    d = bundle.read(GOLDEN)
    J = d.modes["nominal"].switch_off.threshold.J_th
    report = verify(_with_J_th(d, (J[0], math.nan, J[2])), scenarios="none")
    claim = next(c for c in report.claims if c.id == "switch_off.J_th.nominal")
    assert not claim.passed


def test_diff_compares_noise_covariances_and_fault_inputs(tmp_path):
    base = bundle.read(GOLDEN)

    def scaled(*keys):
        def edit(doc):
            for k in keys:
                doc["plant"][k] = [[10 * x for x in row] for row in doc["plant"][k]]
        return bundle.read(_bundle(tmp_path, edit, name="-".join(keys)))

    report = diff_designs(scaled("Sigma_w", "Sigma_nu"), base)
    assert report.plants_differ and {d.path for d in report.moved} == {"plant.Sigma_w", "plant.Sigma_nu"}
    assert {d.path for d in diff_designs(scaled("F_f"), base).moved} == {"plant.F_f"}
    res = _cli("diff", _bundle(tmp_path, lambda d: d["plant"].update(
        Sigma_w=[[10 * x for x in r] for r in d["plant"]["Sigma_w"]]), name="cli"), GOLDEN)
    assert res.exit_code == EXIT_CLAIM_FAILED and "bundles agree" not in res.output


def test_diff_compares_the_scenario_fault_distribution(tmp_path):
    doc = copy.deepcopy(PLANT)
    doc["scenarios"]["fault"]["fault"]["signal"]["gaussian"]["var"] = 1e-5

    def edit(d):
        d["plant_file"]["text"] = yamlio.dump(doc)
    report = diff_designs(bundle.read(_bundle(tmp_path, edit)), bundle.read(GOLDEN))
    assert [d.path for d in report.moved] == ["plant_file.scenarios.fault.fault.signal.gaussian.var"]


def test_report_of_an_unreadable_bundle_leaves_nothing(tmp_path):
    b = _bundle(tmp_path, lambda d: _switch_off(d, L0=0.0))
    out = tmp_path / "report"
    res = _cli("report", b, "-o", out)
    assert res.exit_code == EXIT_INVALID, res.output
    assert not out.exists() and not list(tmp_path.glob("*.png")) and not list(tmp_path.glob(".report*"))


# ---------------------------------------------------------------------------------------------
# A small fuzz of both inputs (in process; the slow campaign is the issue's)

def _leaves(x, path=()):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(x, list) and x:
        for i, v in enumerate(x):
            yield from _leaves(v, path + (i,))
    else:
        yield path


def _set(doc, path, value):
    for k in path[:-1]:
        doc = doc[k]
    doc[path[-1]] = value


HOSTILE = hst.sampled_from([0, -1, 1e308, -1e308, 5e-324, 10 ** 30, 2 ** 63, "[/]", "", None, True, [], {},
                            [[1e308]], {"A": []}, 10 ** 6, 0.5, -0.0])
BUNDLE_LEAVES = [p for p in _leaves(DOC) if p[0] != "plant_file"]
PLANT_LEAVES = list(_leaves(PLANT))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=hst.sampled_from(BUNDLE_LEAVES), value=HOSTILE)
def test_fuzz_bundle_fields_read_or_bundle_error(path, value):
    doc = copy.deepcopy(DOC)
    _set(doc, path, value)
    from pydantic import ValidationError

    from cpsdesign.bundle.schema import BundleDoc

    try:
        d = bundle.from_document(BundleDoc.model_validate(doc))
    except (ValidationError, BundleError):
        return
    diff_designs(d, bundle.read(GOLDEN))  # compares without raising


@settings(max_examples=60, deadline=None)
@given(path=hst.sampled_from(PLANT_LEAVES), value=HOSTILE)
def test_fuzz_plant_fields_load_or_input_error(path, value):
    doc = copy.deepcopy(PLANT)
    _set(doc, path, value)
    try:
        parse_plant_text(yamlio.dump(doc), "p.yaml")
    except InputError:
        pass


def test_load_plant_reads_at_most_the_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(limits, "MAX_PLANT_BYTES", 100)
    with pytest.raises(InputError, match="expected a plant file of at most"):
        load_plant(ROBOTINO_YAML)


# ---------------------------------------------------------------------------------------------
# The error printer and report's exit code


def test_error_printer_escapes_markup_control_characters_and_long_input(tmp_path):
    key = "[bold]\x1b[31m[/]" + "k" * 5000
    res = _cli("synth", _plant_file(tmp_path, lambda d: d["plant"].update({key: 1})), "-o", tmp_path / "out")
    assert res.exit_code == EXIT_INVALID, res.output
    assert "internal error" not in res.output and "Traceback" not in res.output
    assert "found unknown key '[bold]\\x1b[31m[/]kkk" in res.output and "\x1b" not in res.output
    assert "more characters)" in res.output and len(res.output) < 3000


def test_markup_in_names_and_paths_is_printed_literally(tmp_path):
    b = _bundle(tmp_path, lambda d: _switch_off(d, L0=0.0), name="[red]b[bold]")
    res = _cli("diff", b, GOLDEN)
    assert res.exit_code == EXIT_INVALID and "[red]b[bold]" in res.output, res.output


def test_report_exits_1_when_a_claim_failed(tmp_path, monkeypatch):
    from cpsdesign.report.document import ReportFiles

    monkeypatch.setattr("cpsdesign.report.document.make_report",
                        lambda *a, **k: ReportFiles(tmp_path / "report.md", tmp_path / "report.html", ("bezout",)))
    res = _cli("report", GOLDEN, "-o", tmp_path / "r")
    assert res.exit_code == EXIT_CLAIM_FAILED, res.output
    assert "1 claim(s) failed (the report shows them): bezout" in res.output
