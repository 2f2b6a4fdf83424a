"""`cpsdesign export --format mat`: a design in MATLAB/Octave's .mat format, read back by
scipy.io.loadmat and, where it is installed, by Octave."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess

import control as ct
import numpy as np
import pytest
from conftest import ROOT
from scipy.io import loadmat
from typer.testing import CliRunner

import cpsdesign as cd
from cpsdesign.bundle import export
from cpsdesign.cli.app import EXIT_INVALID, app
from cpsdesign.lti.systems import freqresp, ss

runner = CliRunner()
GOLDEN = ROOT / "designs" / "golden"
IDENTIFIER = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")
Z = np.exp(1j * np.array([0.3, 1.1, 2.5, 3.0]))  # points of the unit circle (z = 1 is a pole of the cart pendulum)


@pytest.fixture(scope="module", params=["robotino", "cart_pendulum", "quadruple_tank"])
def golden(request, tmp_path_factory):
    """(bundle document, design, loadmat of its export) of a golden bundle."""
    path = GOLDEN / request.param
    d = cd.read_bundle(path)
    mat = tmp_path_factory.mktemp("mat") / f"{request.param}.mat"
    variables = export.write_mat(d, mat)
    doc = json.loads((path / "bundle.json").read_text())
    loaded = loadmat(mat, squeeze_me=False, struct_as_record=False, chars_as_strings=True)
    assert variables == [k for k in loaded if not k.startswith("__")]
    return doc, d, {k: _plain(v) for k, v in loaded.items() if not k.startswith("__")}


def _plain(value):
    """loadmat's structs as dicts, cells as lists, 1x1 doubles as floats; matrices stay 2-D arrays."""
    if isinstance(value, np.ndarray) and value.dtype == object:
        items = [_plain(v) for v in value.reshape(-1, order="F")]
        return items[0] if value.shape == (1, 1) and isinstance(items[0], dict) else items
    if hasattr(value, "_fieldnames"):
        return {f: _plain(getattr(value, f)) for f in value._fieldnames}
    if isinstance(value, np.ndarray) and value.dtype.kind == "U":
        return str(value[0]) if value.size else ""
    if isinstance(value, np.ndarray) and value.shape == (1, 1):
        return float(value[0, 0])
    return value


def _systems(tree, path=()):
    """(path, struct) of every system struct in the loaded file."""
    if isinstance(tree, dict):
        if {"A", "B", "C", "D", "Ts"} <= set(tree):
            yield path, tree
        for k, v in tree.items():
            yield from _systems(v, (*path, k))


def _response(s) -> np.ndarray:
    """Frequency response on :data:`Z` of a loaded system struct (sizes from its signal names: a 1x1
    matrix was read as a number)."""
    m, p, n = len(s["InputName"]), len(s["OutputName"]), round(np.size(s["A"]) ** 0.5)
    A, B, C, D = (np.reshape(s[k], shape) for k, shape in zip("ABCD", ((n, n), (n, m), (p, n), (p, m))))
    return freqresp(ss(A, B, C, D, s["Ts"]), Z)


def _field_names(tree, path=()):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield path, k
            yield from _field_names(v, (*path, k))
    elif isinstance(tree, list):
        for v in tree:
            yield from _field_names(v, path)


def test_every_system_has_the_bundles_frequency_response(golden):
    doc, d, mat = golden
    systems = dict(_systems(mat))
    modes = dict(zip(mat["cpsdesign"]["mode_names"], mat["modes"]))
    assert list(modes) == list(doc["modes"])
    stored = 0
    continuous = systems.pop(("plant", "continuous"), None)  # Ts = 0: test_continuous_source_is_a_ct_system
    assert (continuous is None) == ("continuous" not in doc["plant"])
    for path, s in systems.items():
        section = path[0]
        where = (("modes", modes[path[1]], *path[2:]) if section == "modes" else path)
        if path[-1].startswith("objective"):
            owner = d.traditional if section == "traditional" else d.modes[modes[path[1]]]
            want = getattr(owner, path[-1])
        else:
            node = doc
            for part in where:
                node = node[part]
            want = ss(node["A"], node["B"], node["C"], node["D"], node["dt"])
            stored += 1
        got = _response(s)
        assert got.shape == freqresp(want, Z).shape, path
        assert np.allclose(got, freqresp(want, Z), rtol=1e-12, atol=1e-12), path
        assert s["Ts"] == d.plant.dt
        assert len(s["InputName"]) == want.ninputs and len(s["OutputName"]) == want.noutputs, path
    # Stored: the plant, the traditional Q, per mode Q_r1, Q_r2, Q_uMC and the attack detector's R and
    # post-filter, with design.stealthy Psi and per mode Q_Psi, Gamma and their post-filter.
    n_modes, stealthy = len(doc["modes"]), int(doc["stealthy"] is not None)
    assert stored == 2 + n_modes * (5 + 3 * stealthy) + stealthy, sorted(systems)
    assert len(systems) == stored + 2 * n_modes + 1  # and the objective systems


def test_continuous_source_is_a_ct_system(golden):
    # A plant given in continuous time (cart pendulum, quadruple tank) exports its source as a system
    # struct with Ts = 0 (MATLAB's continuous time): its response at s = j w equals the bundle's.
    doc, d, mat = golden
    if "continuous" not in doc["plant"]:
        assert "continuous" not in mat["plant"]
        return
    s, c = mat["plant"]["continuous"], doc["plant"]["continuous"]
    assert s["Ts"] == 0.0 and s["method"] == c["method"]
    assert len(s["InputName"]) == d.plant.n_u and len(s["OutputName"]) == d.plant.n_y
    w = 1j * np.array([0.01, 0.3, 2.0])
    got = ct.frequency_response(ct.ss(*(np.reshape(s[k], np.shape(c[k])) for k in "ABCD")), w.imag).complex
    want = ct.frequency_response(ct.ss(c["A"], c["B"], c["C"], c["D"]), w.imag).complex
    assert np.allclose(got, want, rtol=1e-12, atol=0)
    assert np.array_equal(np.reshape(s["process_intensity"], np.shape(c["process_intensity"])), c["process_intensity"])


def test_moving_target_section_is_exported(golden):
    """The moving-target modes (robotino) are a cell of structs: F_i, L_i and th1's filters Q_i, the
    prefilter and V_0i with the bundle's frequency response; the switching rule with its seed source."""
    doc, d, mat = golden
    if doc.get("moving_target") is None:
        assert "moving_target" not in mat
        return
    stored, loaded = doc["moving_target"], mat["moving_target"]
    assert len(loaded["modes"]) == len(stored["modes"]) >= 3
    for want, got in zip(stored["modes"], loaded["modes"]):
        assert np.array_equal(np.reshape(got["F_i"], np.shape(want["F_i"])), want["F_i"])
        assert np.array_equal(np.reshape(got["L_i"], np.shape(want["L_i"])), want["L_i"])
        for key in ("Q_i", "prefilter", "V_0i"):
            w = want[key]
            assert np.allclose(_response(got[key]), freqresp(ss(w["A"], w["B"], w["C"], w["D"], w["dt"]), Z),
                               rtol=1e-12, atol=1e-12), key
    assert loaded["switching"]["rule"] == stored["switching"]["rule"]
    assert loaded["switching"]["seed_source"]["env"] == stored["switching"]["seed_source"]["env"]


def test_signal_names_thresholds_and_levels(golden):
    doc, d, mat = golden
    nominal = mat["modes"]["nominal"]
    assert nominal["Q_r1"]["InputName"] == [f"r_y[{i}]" for i in range(d.plant.n_y)]
    assert nominal["Q_uMC"]["OutputName"] == [f"u_MC[{i}]" for i in range(d.plant.n_u)]
    assert nominal["detectors"]["attack"]["post_filter"]["InputName"][0] == "r_yu[0]"
    assert mat["plant"]["InputName"] == [f"u[{i}]" for i in range(d.plant.n_u)]
    assert mat["traditional"]["Q"]["OutputName"] == [f"u[{i}]" for i in range(d.plant.n_u)]
    for field, name in zip(mat["modes"], doc["modes"]):
        m, stored = mat["modes"][field], doc["modes"][name]
        for key in ("gamma_theta_a", "gamma_r_y", "omega_theta_a", "omega_r_y"):
            assert m[key] == stored[key] and isinstance(m[key], float)
        assert m["detectors"]["attack"]["threshold"] == stored["detectors"]["attack"]["threshold"]
        assert m["detectors"]["switch_off"]["r2_threshold"] == stored["detectors"]["switch_off"]["r2_threshold"]
        assert m["origin"] == stored["origin"]
    assert mat["detectors"]["fault"]["threshold"] == doc["detectors"]["fault"]["threshold"]
    assert mat["traditional"]["gamma"] == doc["traditional"]["gamma"]
    assert mat["cpsdesign"]["format"] == export.MAT_FORMAT and mat["plant_file"]["text"] == doc["plant_file"]["text"]
    for path, name in _field_names(mat):
        assert IDENTIFIER.match(name) and name not in export.MATLAB_KEYWORDS, (path, name)


def test_mode_names_become_identifiers(golden):
    _, d, _ = golden
    nominal, other = list(d.modes.values())[:2]
    renamed = dataclasses.replace(d, modes={"nominal": nominal, "fast-mode": other, "fast_mode": other, "end": other})
    variables = export.mat_document(renamed)
    assert list(variables["modes"]) == ["nominal", "fast_mode", "fast_mode_2", "end_"]
    assert list(variables["cpsdesign"]["mode_names"][:, 0]) == ["nominal", "fast-mode", "fast_mode", "end"]


@pytest.mark.parametrize("name, taken, want", [
    ("nominal", set(), "nominal"), ("fast-mode", set(), "fast_mode"), ("|K|_normalized", set(), "K_normalized"),
    ("_x", set(), "x"), ("9a", set(), "x9a"), ("for", set(), "for_"), ("a", {"a", "a_2"}, "a_3"),
    ("", set(), "x"), ("x" * 80, set(), "x" * 63), ("x" * 63, {"x" * 63}, "x" * 61 + "_2"),
])
def test_matlab_identifier(name, taken, want):
    assert export.matlab_identifier(name, taken) == want


# ---------------------------------------------------------------------------------------
# Command line


def test_cli_export_writes_and_refuses_to_overwrite(tmp_path):
    target = tmp_path / "design.mat"
    res = runner.invoke(app, ["export", str(GOLDEN / "robotino"), "--format", "mat", "-o", str(target)])
    assert res.exit_code == 0, res.output
    assert "written to" in res.stdout and loadmat(target)["cpsdesign"] is not None
    before = target.read_bytes()
    again = runner.invoke(app, ["export", str(GOLDEN / "robotino"), "-o", str(target)])
    assert again.exit_code == EXIT_INVALID and "--force" in again.stderr and target.read_bytes() == before
    forced = runner.invoke(app, ["export", str(GOLDEN / "robotino"), "-o", str(target), "--force", "-q"])
    assert forced.exit_code == 0 and forced.output == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design.mat"]


@pytest.mark.parametrize("args, message", [
    (["export", "no-such-bundle", "-o", "x.mat"], "no such file"),
    (["export", str(GOLDEN / "robotino"), "-o", "."], "expected a file name; found a directory"),
    (["export", str(GOLDEN / "robotino"), "--format", "csv"], "'csv' is not one of"),
    (["export", str(GOLDEN / "robotino"), "-q", "-v"], "exclude each other"),
])
def test_cli_export_bad_input_exits_2(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, args)
    assert res.exit_code == EXIT_INVALID and message in " ".join(res.output.split()), res.output
    assert list(tmp_path.iterdir()) == []


def test_cli_export_default_name_and_verbose(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["export", str(GOLDEN / "robotino"), "-v"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "robotino.mat").is_file() and "variables: cpsdesign, modes" in res.stdout


def test_cli_export_help_shows_defaults():
    text = " ".join(runner.invoke(app, ["export", "--help"]).output.translate(
        {ord(c): " " for c in "│╭╮╰╯─"}).split())
    assert "[default: mat]" in text and "[default: <bundle directory name>.mat]" in text and "[required]" in text
    assert all(o in text for o in ("--force", "--quiet", "-q", "--verbose", "-v"))


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    import scipy.io

    target = tmp_path / "design.mat"
    target.write_bytes(b"old")

    def broken(file, *args, **kwargs):
        open(file, "wb").write(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(scipy.io, "savemat", broken)
    with pytest.raises(cd.OutputError, match="cannot write: disk full"):
        export.write_mat(cd.read_bundle(GOLDEN / "robotino"), target, force=True)
    assert target.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["design.mat"]


# ---------------------------------------------------------------------------------------
# Octave


def _octave_control() -> bool:
    if shutil.which("octave-cli") is None:
        return False
    res = subprocess.run(["octave-cli", "--quiet", "--no-init-file", "--eval", "pkg load control"],
                         capture_output=True, text=True, timeout=120)
    return res.returncode == 0  # (Octave 7 prints a harmless "error: ignoring const execution_exception" at exit)


@pytest.mark.skipif(not _octave_control(), reason="octave-cli with its control package is not installed")
@pytest.mark.parametrize("bundle, mode, q", [("robotino", "reconfigured", "Q_r1"), ("cart_pendulum", "nominal", "Q_r2")])
def test_octave_loads_the_file_and_evaluates_a_system(tmp_path, bundle, mode, q):
    d = cd.read_bundle(GOLDEN / bundle)
    target = tmp_path / "design.mat"
    export.write_mat(d, target)
    w = 0.7  # rad/s
    script = (f"pkg load control; s = load('{target}'); q = s.modes.{mode}.{q}; "
              "Q = ss(q.A, q.B, q.C, q.D, q.Ts, 'InputName', q.InputName, 'OutputName', q.OutputName); "
              f"H = freqresp(Q, {w}); printf('%s\\n', Q.InputName{{1}}); printf('%.17g %.17g\\n', [real(H(:)) imag(H(:))]');"
              f"printf('%.17g\\n', s.modes.{mode}.gamma_r_y);")
    res = subprocess.run(["octave-cli", "--quiet", "--no-init-file", "--eval", script], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.split("\n")
    system = getattr(d.modes[mode], q)
    want = freqresp(system, np.exp(1j * w * d.plant.dt)[None])[0].reshape(-1, order="F")  # H(:) is by columns
    got = np.array([complex(*map(float, line.split())) for line in lines[1:1 + want.size]])
    assert lines[0] == system.input_labels[0]
    assert np.allclose(got, want, rtol=1e-10, atol=1e-12)
    assert float(lines[1 + want.size]) == d.modes[mode].gamma_r_y
