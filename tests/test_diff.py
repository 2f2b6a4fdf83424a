"""``cpsdesign diff``: designs compared field by field and by frequency responses."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from conftest import ROBOTINO_YAML
from typer.testing import CliRunner

from cpsdesign.bundle.diff import diff_designs
from cpsdesign.bundle.io import read
from cpsdesign.cli.app import EXIT_CLAIM_FAILED, EXIT_INVALID, app
from cpsdesign.plantfile import yamlio

runner = CliRunner()


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    out = tmp_path_factory.mktemp("d") / "bundle"
    res = runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    return out


def _edited(bundle, tmp_path, edit, name="edited"):
    copy = tmp_path / name
    shutil.copytree(bundle, copy)
    doc = json.loads((copy / "bundle.json").read_text())
    edit(doc)
    (copy / "bundle.json").write_text(json.dumps(doc))
    return copy


def test_bundle_agrees_with_itself(bundle):
    res = runner.invoke(app, ["diff", str(bundle), str(bundle)])
    assert res.exit_code == 0 and "bundles agree" in res.output


def test_gamma_changed_by_5_percent(bundle, tmp_path):
    def edit(d):
        d["modes"]["reconfigured"]["gamma_r_y"] *= 1.05
    res = runner.invoke(app, ["diff", str(bundle), str(_edited(bundle, tmp_path, edit))])
    assert res.exit_code == EXIT_CLAIM_FAILED
    assert "modes.reconfigured.gamma_r_y" in res.output
    # A tolerance above the 5 % change accepts it (|1.05 - 1| / 1.05 = 0.0476).
    res = runner.invoke(app, ["diff", str(bundle), str(tmp_path / "edited"), "--rtol", "0.05"])
    assert res.exit_code == 0


def test_systems_compared_by_frequency_response_not_realization(bundle, tmp_path):
    """A similarity transform of a stored system changes its matrices but not the design."""
    def edit(d):
        q = d["modes"]["reconfigured"]["Q_r1"]
        A, B, C = (np.array(q[k]) for k in "ABC")
        T = np.eye(A.shape[0]) + 0.3 * np.triu(np.ones_like(A), 1)
        Ti = np.linalg.inv(T)
        q["A"], q["B"], q["C"] = (Ti @ A @ T).tolist(), (Ti @ B).tolist(), (C @ T).tolist()
    a, b = read(bundle), read(_edited(bundle, tmp_path, edit))
    assert diff_designs(a, b, rtol=1e-9).agree


def test_changed_system_is_reported(bundle, tmp_path):
    def edit(d):
        d["modes"]["nominal"]["Q_uMC"]["D"][0][0] *= 1.01
    report = diff_designs(read(bundle), read(_edited(bundle, tmp_path, edit)))
    moved = [m.path for m in report.moved]
    # The stored post-filters of the mode did not change with Q_uMC: only the parameter moved.
    assert moved == ["modes.nominal.Q_uMC"]
    assert report.moved[0].kind == "system" and report.moved[0].change > 1e-3


def test_missing_mode_is_a_structural_difference(bundle, tmp_path):
    def drop(d):  # from the design and from its plant file (a bundle holds exactly the plant file's modes)
        d["modes"].pop("reconfigured")
        plant_file = yamlio.load(d["plant_file"]["text"])
        del plant_file["design"]["modes"]["reconfigured"], plant_file["scenarios"]
        d["plant_file"]["text"] = yamlio.dump(plant_file)
    report = diff_designs(read(bundle), read(_edited(bundle, tmp_path, drop)))
    assert any(m.path == "modes.reconfigured" and m.kind == "structure" for m in report.moved)


def test_certificates_are_not_compared(bundle, tmp_path):
    def edit(d):
        d["modes"]["reconfigured"]["certificates"]["Q_r1"]["solve_time"] = 99.0
    assert diff_designs(read(bundle), read(_edited(bundle, tmp_path, edit))).agree


def test_plant_file_compared_by_content_not_text(bundle, tmp_path):
    def comment(d):
        d["plant_file"]["text"] = "# a new comment\n" + d["plant_file"]["text"]

    def far(d):
        d["plant_file"]["text"] = d["plant_file"]["text"].replace("far: 0.01", "far: 0.02")
    assert diff_designs(read(bundle), read(_edited(bundle, tmp_path, comment))).agree
    report = diff_designs(read(bundle), read(_edited(bundle, tmp_path, far, "far")))
    assert [m.path for m in report.moved] == ["plant_file.design.far"]


def test_different_plants_are_reported_as_such(bundle, tmp_path):
    """Two designs of different plants: only the plant is compared, and the CLI says so."""
    def edit(d):
        d["plant"]["A"][0][0] *= 1.5
    other = _edited(bundle, tmp_path, edit)
    report = diff_designs(read(bundle), read(other))
    assert report.plants_differ and report.moved and all(m.path.startswith("plant.") for m in report.items)
    res = runner.invoke(app, ["diff", str(bundle), str(other)])
    assert res.exit_code == EXIT_CLAIM_FAILED and "the plants differ" in res.output


def test_unreadable_bundle_exit_2(bundle, tmp_path):
    res = runner.invoke(app, ["diff", str(bundle), str(tmp_path / "nothing")])
    assert res.exit_code == EXIT_INVALID and "no such file" in res.output


def test_plant_with_poles_on_the_unit_circle():
    """The cart-pendulum plant has a double integrator (z = 1): compared by matrices, no crash."""
    from conftest import ROOT

    golden = ROOT / "designs" / "golden" / "cart_pendulum"
    doc = read(golden)
    report = diff_designs(doc, doc)
    assert report.agree
    kinds = {d.kind for d in report.items if d.path.startswith("plant.")}
    assert "matrix" in kinds and "system" not in kinds
    res = runner.invoke(app, ["diff", str(golden), str(golden)])
    assert res.exit_code == 0, res.output
