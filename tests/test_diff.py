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
    assert res.exit_code == 0 and " items agree, 0 differ in " in res.output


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


# ------------------------------------------------------------------ per-item tolerances (issue 21, item 3)

def _perturbed_plant_text(text: str, seed: int, rel: float = 1e-13) -> str:
    """The plant file with every plant matrix multiplied entrywise by ``1 + rel * u``, ``u`` uniform in
    ``[-1, 1]`` (the noise covariances symmetrically)."""
    doc = yamlio.load(text)
    rng = np.random.default_rng(seed)
    p = doc["plant"]

    def scaled(M, symmetric=False):
        M = np.array(M, float)
        E = rng.uniform(-1, 1, M.shape)
        return (M * (1 + rel * ((E + E.T) / 2 if symmetric else E))).tolist()
    for k in "ABCD":
        p[k] = scaled(p[k])
    p["faults"]["F_f"] = scaled(p["faults"]["F_f"])
    for k in ("process_cov", "measurement_cov"):
        p["noise"][k] = scaled(p["noise"][k], symmetric=True)
    return yamlio.dump(doc)


@pytest.fixture(scope="module")
def perturbed_design():
    """A fresh robotino design from its plant file with every plant matrix perturbed at 1e-13 relative."""
    from cpsdesign.plantfile.read import parse_plant_text
    from cpsdesign.synthesis.pipeline import design

    return design(parse_plant_text(_perturbed_plant_text(ROBOTINO_YAML.read_text(), seed=1), "perturbed.yaml"))


def _through_bundle(design):
    from conftest import edited

    return edited(design, lambda doc: None)


def test_fresh_design_of_a_perturbed_plant_agrees(robotino_design, perturbed_design):
    """Rounding-level changes of the data move SDP outputs and their detectors within their certificates
    (measured: Q_r1 2e-6 .. 9e-6, its post-filter up to 7e-5, sigma_max up to 1.3e-4) and realization sizes:
    per-item tolerances accept them; one rtol of 1e-9 does not."""
    report = diff_designs(robotino_design, _through_bundle(perturbed_design))
    assert report.agree, [(d.path, d.change, d.tolerance, d.basis) for d in report.moved]
    assert not report.plants_differ and len(report.items) > 400
    by_path = {d.path: d for d in report.items}
    assert by_path["modes.reconfigured.Q_r1"].basis.startswith("SDP certificate")
    assert 1e-5 < by_path["modes.reconfigured.Q_r1"].tolerance < 1e-3
    assert by_path["plant.A"].basis.startswith("closed form") and 0 < by_path["plant.A"].change < 1e-12
    assert by_path["moving_target.modes[1].error"].basis.startswith("residual")
    assert all(d.tolerance >= 0 and d.basis for d in report.items)
    strict = diff_designs(robotino_design, _through_bundle(perturbed_design), rtol=1e-9)
    assert strict.rtol == 1e-9 and not strict.agree
    assert {d.basis for d in strict.items if d.kind != "text"} == {"rtol 1e-09"}
    assert "modes.reconfigured.Q_r1" in {d.path for d in strict.moved}


@pytest.mark.slow  # a synth in a new process (about 12 s)
def test_fresh_design_with_two_blas_threads_agrees(robotino_design, tmp_path):
    """A synth in a process with two BLAS threads agrees with the suite's one-thread design."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "OPENBLAS_NUM_THREADS": "2", "OMP_NUM_THREADS": "2", "MKL_NUM_THREADS": "2"}
    code = ("import sys; from cpsdesign.cli.app import main; sys.argv = ['cpsdesign', 'synth', sys.argv[1], '-o', "
            "sys.argv[2], '-q']; sys.exit(main())")
    subprocess.run([sys.executable, "-c", code, str(ROBOTINO_YAML), str(tmp_path / "b")], check=True, env=env,
                   capture_output=True, text=True, timeout=300)
    report = diff_designs(robotino_design, read(tmp_path / "b"))
    assert report.agree, [(d.path, d.change, d.tolerance, d.basis) for d in report.moved]


def _scaled_output(doc, at, factor):
    q = doc
    for key in at.split("."):
        q = q[key]
    q["C"] = (np.array(q["C"]) * factor).tolist()
    q["D"] = (np.array(q["D"]) * factor).tolist()


def test_synthesized_parameter_moved_by_1e_3_differs(robotino_design):
    from conftest import edited

    moved = edited(robotino_design, lambda d: _scaled_output(d, "modes.reconfigured.Q_r1", 1 + 1e-3))
    report = diff_designs(robotino_design, moved)
    assert [d.path for d in report.moved] == ["modes.reconfigured.Q_r1"]
    d = report.moved[0]
    assert d.basis.startswith("SDP certificate") and d.change > 9e-4 > d.tolerance
    # Inside the certificate (2e-5 < sqrt(1e-8) + back-off): the same design.
    near = edited(robotino_design, lambda d: _scaled_output(d, "modes.reconfigured.Q_r1", 1 + 2e-5))
    assert diff_designs(robotino_design, near).agree


def test_threshold_changed_by_1e_6_differs(robotino_design):
    """Closed-form chi-square thresholds and the GLR threshold of the same Monte Carlo draw agree to rounding."""
    from conftest import edited

    def attack(d):
        d["modes"]["nominal"]["detectors"]["attack"]["threshold"] *= 1 + 1e-6

    def glr(d):
        d["modes"]["reconfigured"]["detectors"]["stealthy_multiplicative"]["threshold"] *= 1 + 1e-6
    for edit, path, basis in ((attack, "modes.nominal.attack.test.threshold", "closed form"),
                              (glr, "modes.reconfigured.stealthy_multiplicative.calibration.threshold", "MC same draw")):
        report = diff_designs(robotino_design, edited(robotino_design, edit))
        assert [d.path for d in report.moved] == [path]
        assert report.moved[0].basis.startswith(basis)


def test_glr_threshold_of_another_draw_compared_by_its_interval(robotino_design):
    from conftest import edited

    glr0 = robotino_design.modes["reconfigured"].stealthy_multiplicative.calibration
    half = (glr0.ci95[1] - glr0.ci95[0]) / 2

    def other_draw(shift):
        def edit(d):
            for m in d["modes"].values():
                g = m["detectors"].get("stealthy_multiplicative")
                if g is not None:
                    g["seed"] += 1
                    g["threshold"] += shift
                    g["ci95"] = [c + shift for c in g["ci95"]]
        return edit
    within = diff_designs(robotino_design, edited(robotino_design, other_draw(0.5 * half)))
    assert {d.path for d in within.moved} == {f"modes.{m}.stealthy_multiplicative.calibration.seed"
                                               for m in ("nominal", "reconfigured")}
    item = next(d for d in within.items if d.path.endswith("reconfigured.stealthy_multiplicative.calibration.threshold"))
    assert item.within and item.basis.startswith("MC interval")
    beyond = diff_designs(robotino_design, edited(robotino_design, other_draw(2 * half)))
    assert "modes.reconfigured.stealthy_multiplicative.calibration.threshold" in {d.path for d in beyond.moved}


def test_residual_zero_up_to_rounding_has_an_absolute_floor(robotino_design):
    from conftest import edited

    def error(value):
        def edit(d):
            d["moving_target"]["modes"][1]["error"] = value
        return edit
    base = robotino_design.moving_target.modes[1].error
    assert base < 1e-12
    assert diff_designs(robotino_design, edited(robotino_design, error(1.17 * base + 1e-15))).agree
    report = diff_designs(robotino_design, edited(robotino_design, error(5e-9)))
    assert [d.path for d in report.moved] == ["moving_target.modes[1].error"]


def test_innovation_filter_of_another_order_agrees(robotino_design):
    """The PDD post-filter realized with an extra uncontrollable state (its state covariance P one larger): the
    same filter, the same design."""
    from conftest import edited

    def grow(d):  # Gamma and its post-filter R = (A - L C, -L, W C, W) share the realization and P
        sa = d["modes"]["nominal"]["detectors"]["stealthy_additive"]
        for G in (sa["Gamma"], sa["post_filter"]):
            n = len(G["A"])
            A = np.zeros((n + 1, n + 1))
            A[:n, :n], A[n, n] = G["A"], 0.3
            G["A"] = A.tolist()
            G["B"] = np.vstack([G["B"], np.zeros((1, len(G["B"][0])))]).tolist()
            G["C"] = np.hstack([G["C"], np.zeros((len(G["C"]), 1))]).tolist()
        P = np.zeros((n + 1, n + 1))
        P[:n, :n] = sa["P"]
        sa["P"] = P.tolist()
    report = diff_designs(robotino_design, edited(robotino_design, grow))
    assert report.agree
    assert not any(d.path.endswith("innovation.P") and "stealthy" in d.path for d in report.items)


def test_report_to_dict_is_json(robotino_design):
    report = diff_designs(robotino_design, robotino_design)
    doc = json.loads(json.dumps(report.to_dict()))
    assert doc["agree"] and doc["rtol"] is None and doc["n_items"] == len(report.items)
    assert set(doc["items"][0]) == {"path", "kind", "a", "b", "change", "tolerance", "basis", "within"}
