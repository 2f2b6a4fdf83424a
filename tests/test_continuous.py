"""Continuous-time plants (``plant.continuous: true``): sampling, Van Loan's noise integral, the
schema's errors by YAML path, the bundle's continuous source, and a design end to end."""

from __future__ import annotations

import copy
import json

import control as ct
import numpy as np
import pytest
from conftest import ROOT, edited
from scipy.integrate import quad_vec
from scipy.linalg import expm
from typer.testing import CliRunner

from cpsdesign.bundle import io as bundle
from cpsdesign.cli.app import EXIT_INVALID, EXIT_OK, app
from cpsdesign.errors import InputError
from cpsdesign.plantfile import yamlio
from cpsdesign.plantfile.continuous import ContinuousPlant, sample, state_map, van_loan
from cpsdesign.plantfile.read import parse_plant
from cpsdesign.verification.specification import specification_claims

runner = CliRunner()
RNG_SEED = 11

#: A small continuous-time plant: a damped oscillator with two outputs and an actuator-like fault.
PLANT = {
    "name": "ct-oscillator",
    "plant": {
        "continuous": True,
        "A": [[0, 1], [-2, -3]], "B": [[0], [1]], "C": [[1, 0], [0, 1]],
        "noise": {"process_intensity": [[1e-3, 0], [0, 1e-3]], "measurement_cov": [[1e-4, 0], [0, 1e-4]]},
        "faults": {"E_f": [[0], [1]]},
    },
    "design": {
        "sample_time": 0.1,
        "discretization": "zoh",
        "state_feedback": {"lqr": {"Q": [[1, 0], [0, 1]], "R": [[1]]}},
        "modes": {
            "nominal": {"Q_r1": {"diag": [{"num": [1], "den": [1, -0.1]}, {"num": [1], "den": [1, -0.1]}]},
                        "Q_r2": {"gain": [[-0.1], [0.0]]},
                        "Q_uMC": {"ss": {"A": [[0.5]], "B": [[1, 0]], "C": [[0.5]], "D": [[1, 0]]}}},
            "reconfigured": {"Q_r1": "synthesize", "Q_r2": {"gain": [[-1.0], [0.0]]},
                             "Q_uMC": {"synthesize": {"target_gamma": 0.2}}},
        },
    },
}


def _random_plant(method: str, n_x: int = 4, n_u: int = 2, n_y: int = 3, n_f: int = 1) -> ContinuousPlant:
    rng = np.random.default_rng(RNG_SEED)
    G = rng.standard_normal((n_x, n_x))
    return ContinuousPlant(rng.standard_normal((n_x, n_x)) - 2 * np.eye(n_x), rng.standard_normal((n_x, n_u)),
                           rng.standard_normal((n_y, n_x)), rng.standard_normal((n_y, n_u)),
                           rng.standard_normal((n_x, n_f)), rng.standard_normal((n_y, n_f)), G @ G.T, method)


# ---------------------------------------------------------------------------------------
# Van Loan


@pytest.mark.parametrize("a, q, T", [(-0.7, 2.0, 0.3), (1.3, 0.5, 0.02), (-40.0, 1e-3, 1.0)])
def test_van_loan_scalar_closed_form(a, q, T):
    # Closed form: int_0^T e^{2 a tau} q dtau = q (e^{2 a T} - 1) / (2 a).
    want = q * np.expm1(2 * a * T) / (2 * a)
    assert van_loan([[a]], [[q]], T)[0, 0] == pytest.approx(want, rel=1e-12)


def test_van_loan_against_quadrature():
    # Independent method: adaptive quadrature of the integrand e^{A tau} W e^{A' tau} (scipy quad_vec).
    p = _random_plant("zoh")
    T = 0.37
    want, _ = quad_vec(lambda t: expm(p.A * t) @ p.W @ expm(p.A.T * t), 0.0, T, epsabs=0.0, epsrel=1e-13)
    got = van_loan(p.A, p.W, T)
    assert np.abs(got - want).max() <= 1e-11 * np.abs(want).max()
    assert np.allclose(got, got.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(got).min() > 0


# ---------------------------------------------------------------------------------------
# Sampling


def test_zoh_is_c2d_and_the_block_exponential():
    p = _random_plant("zoh")
    T = 0.05
    s = sample(p, T)
    # python-control's c2d of the plant alone (without the fault input):
    d = ct.c2d(ct.ss(p.A, p.B, p.C, p.D), T, method="zoh")
    assert np.allclose(s.A, d.A, rtol=1e-13, atol=1e-15) and np.allclose(s.B, d.B, rtol=1e-13, atol=1e-15)
    assert np.array_equal(s.C, p.C) and np.array_equal(s.D, p.D) and np.array_equal(s.F_f, p.F_f)
    # Independent: expm([[A, [B E_f]], [0, 0]] T) = [[e^{AT}, int_0^T e^{A tau} dtau [B E_f]], [0, I]].
    n, m = p.A.shape[0], p.B.shape[1] + p.E_f.shape[1]
    E = expm(np.block([[p.A, np.hstack([p.B, p.E_f])], [np.zeros((m, n + m))]]) * T)
    assert np.allclose(s.A, E[:n, :n], rtol=1e-12, atol=1e-14)
    assert np.allclose(np.hstack([s.B, s.E_f]), E[:n, n:], rtol=1e-12, atol=1e-14)
    assert np.array_equal(s.Sigma_w, van_loan(p.A, p.W, T))  # zoh: the sampled state is the state


@pytest.mark.parametrize("method", ["zoh", "foh", "tustin"])
def test_every_method_keeps_the_dc_gain(method):
    # All three map s = 0 to z = 1: G_d(1) = C_d (I - A_d)^-1 B_d + D_d = D - C A^-1 B (plant stable),
    # for the input and for the fault channel alike.
    p = _random_plant(method)
    s = sample(p, 0.2)
    for (B, D), (Bd, Dd) in (((p.B, p.D), (s.B, s.D)), ((p.E_f, p.F_f), (s.E_f, s.F_f))):
        want = D - p.C @ np.linalg.solve(p.A, B)
        got = Dd + s.C @ np.linalg.solve(np.eye(len(s.A)) - s.A, Bd)
        assert np.allclose(got, want, rtol=1e-10, atol=1e-12), method


def test_tustin_and_foh_realizations():
    T = 0.2
    p = _random_plant("tustin")
    s = sample(p, T)
    I = np.eye(len(p.A))
    # Tustin's closed form A_d = (I + A T/2)(I - A T/2)^-1; its state is M x with M = I - A T/2, so
    # C_d M = C and Sigma_w = M Q_d M'.
    M = state_map(p.A, T, "tustin")
    assert np.allclose(s.A, (I + p.A * T / 2) @ np.linalg.inv(I - p.A * T / 2), rtol=1e-12, atol=1e-13)
    assert np.allclose(s.C @ M, p.C, rtol=1e-12, atol=1e-13)
    assert np.allclose(s.Sigma_w, M @ van_loan(p.A, p.W, T) @ M.T, rtol=1e-13, atol=0)
    f = sample(ContinuousPlant(p.A, p.B, p.C, p.D, p.E_f, p.F_f, p.W, "foh"), T)
    # foh keeps A_d = e^{AT} and C, and the sampled state's noise (Sigma_w = Q_d).
    assert np.allclose(f.A, expm(p.A * T), rtol=1e-12, atol=1e-13) and np.array_equal(f.C, p.C)
    assert np.array_equal(f.Sigma_w, van_loan(p.A, p.W, T))


def test_plant_file_is_sampled_with_its_method():
    for method in ("zoh", "foh", "tustin"):
        doc = copy.deepcopy(PLANT)
        doc["design"]["discretization"] = method
        p = parse_plant(doc).plant
        cp = p.continuous
        assert cp.method == method and p.dt == 0.1
        s = sample(cp, 0.1)
        assert all(np.array_equal(getattr(p, k), getattr(s, k)) for k in ("A", "B", "C", "D", "E_f", "F_f", "Sigma_w"))
        assert np.array_equal(p.Sigma_nu, np.array(PLANT["plant"]["noise"]["measurement_cov"]))
    doc = copy.deepcopy(PLANT)
    del doc["design"]["discretization"]
    assert parse_plant(doc).plant.continuous.method == "zoh"  # the default


# ---------------------------------------------------------------------------------------
# Schema: errors by YAML path


def _edit(fn):
    doc = copy.deepcopy(PLANT)
    fn(doc)
    return doc


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["design"].pop("sample_time"),
     r"design: expected key 'sample_time' \(plant.continuous is true"),
    (lambda d: d["plant"].__setitem__("dt", 0.1), r"plant: expected only the keys continuous, A, B, .*unknown key 'dt'"),
    (lambda d: d["plant"]["noise"].__setitem__("process_cov", [[1, 0], [0, 1]]),
     r"plant.noise: expected only the keys process_intensity, measurement_cov; found unknown key 'process_cov'"),
    (lambda d: d["plant"]["noise"].pop("process_intensity"), r"plant.noise: expected key 'process_intensity'"),
    (lambda d: d["plant"].__setitem__("continuous", False), r"plant.continuous: expected one of True"),
    (lambda d: d["design"].__setitem__("discretization", "euler"),
     r"design.discretization: expected one of 'zoh', 'foh' or 'tustin'; found the string 'euler'"),
    (lambda d: d["design"].__setitem__("sample_time", -0.1), r"design.sample_time: expected a value >= 1e-09; found -0.1"),
    (lambda d: d["plant"]["noise"].__setitem__("process_intensity", [[1, 0], [0, -1]]),
     r"plant.noise.process_intensity: expected a positive semidefinite matrix"),
    (lambda d: d["plant"].__setitem__("B", [[0], [1], [2]]), r"plant.B: expected 2 row\(s\) \(rows of plant.A\)"),
    (lambda d: d["design"].__setitem__("sample_time", 1e6),
     r"design.sample_time: expected a sample time whose discrete plant has entries of magnitude at most 1e\+12"),
    (lambda d: d.__setitem__("scenarios", {"fault": {"fault": {"input": {"E_f": [[1], [0]]}}}}),
     r"scenarios.fault.fault.input: expected plant, sensor or actuator for a continuous-time plant"),
])
def test_continuous_schema_errors(edit, message):
    with pytest.raises(InputError, match=message):
        parse_plant(_edit(edit))


@pytest.mark.parametrize("key, value", [("sample_time", 0.1), ("discretization", "zoh")])
def test_discrete_plant_refuses_sample_time_and_discretization(key, value):
    doc = yamlio.load((ROOT / "designs" / "robotino.yaml").read_text(encoding="utf-8"))
    doc["design"][key] = value
    with pytest.raises(InputError, match=rf"design.{key}: expected no such key for a discrete-time plant"):
        parse_plant(doc)
    doc["design"].pop(key)
    doc["plant"]["noise"]["process_intensity"] = doc["plant"]["noise"].pop("process_cov")
    with pytest.raises(InputError, match=r"plant.noise: expected only the keys process_cov, measurement_cov"):
        parse_plant(doc)


# ---------------------------------------------------------------------------------------
# Bundle and CLI, end to end


@pytest.fixture(scope="module")
def ct_bundle(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ct")
    (tmp / "ct.yaml").write_text(yamlio.dump(PLANT), encoding="utf-8")
    result = runner.invoke(app, ["synth", str(tmp / "ct.yaml"), "-o", str(tmp / "b")], terminal_width=200)
    assert result.exit_code == EXIT_OK, result.output
    assert "0.1 (sampled: zoh)" in result.output  # the summary's dt row
    return tmp


def test_bundle_stores_the_continuous_source_and_the_discrete_plant(ct_bundle):
    doc = json.loads((ct_bundle / "b" / "bundle.json").read_text())
    c = doc["plant"]["continuous"]
    assert c["method"] == "zoh" and c["A"] == PLANT["plant"]["A"] and c["B"] == PLANT["plant"]["B"]
    assert c["process_intensity"] == PLANT["plant"]["noise"]["process_intensity"] and c["E_f"] == [[0.0], [1.0]]
    assert doc["plant"]["dt"] == 0.1
    assert np.allclose(doc["plant"]["A"], expm(np.array(PLANT["plant"]["A"], float) * 0.1), rtol=1e-12, atol=0)
    d = bundle.read(ct_bundle / "b")
    assert np.array_equal(d.plant.continuous.W, np.array(c["process_intensity"]))
    assert all(c.passed for c in specification_claims(d) if c.id == "spec.plant")


def test_tampered_continuous_source_fails_the_plant_claim(ct_bundle):
    d = bundle.read(ct_bundle / "b")
    bad = edited(d, lambda doc: doc["plant"]["continuous"]["A"][1].__setitem__(0, -2.5))
    (claim,) = [c for c in specification_claims(bad) if c.id == "spec.plant"]
    assert not claim.passed and claim.value == pytest.approx(0.5 / 3)  # |(-2.5) - (-2)| / max |A| = 3
    gone = edited(d, lambda doc: doc["plant"].pop("continuous"))
    (claim,) = [c for c in specification_claims(gone) if c.id == "spec.plant"]
    assert not claim.passed and claim.value == float("inf")


def test_cli_verify_diff_and_export_of_a_continuous_plant(ct_bundle, tmp_path):
    b = ct_bundle / "b"
    result = runner.invoke(app, ["verify", str(b), "-q", "--runs", "10"])
    assert result.exit_code == EXIT_OK, result.output
    result = runner.invoke(app, ["diff", str(b), str(b)])
    assert result.exit_code == EXIT_OK and "agree" in result.output, result.output
    other = _edit(lambda d: d["design"].__setitem__("discretization", "tustin"))
    (tmp_path / "t.yaml").write_text(yamlio.dump(other), encoding="utf-8")
    assert runner.invoke(app, ["synth", str(tmp_path / "t.yaml"), "-o", str(tmp_path / "t"), "-q"]).exit_code == 0
    result = runner.invoke(app, ["diff", str(b), str(tmp_path / "t")], terminal_width=200)
    assert result.exit_code == 1 and "the plants differ" in result.output, result.output
    assert "plant.continuous.method" in result.output
    from scipy.io import loadmat

    assert runner.invoke(app, ["export", str(b), "--format", "mat", "-o", str(tmp_path / "d.mat")]).exit_code == 0
    mat = loadmat(tmp_path / "d.mat", squeeze_me=True, struct_as_record=False)
    c = mat["plant"].continuous
    assert c.Ts == 0.0 and c.method == "zoh" and np.array_equal(c.A, np.array(PLANT["plant"]["A"], float))


def test_cli_synth_reports_a_missing_sample_time_by_path(tmp_path):
    (tmp_path / "bad.yaml").write_text(yamlio.dump(_edit(lambda d: d["design"].pop("sample_time"))), encoding="utf-8")
    result = runner.invoke(app, ["synth", str(tmp_path / "bad.yaml"), "-o", str(tmp_path / "b")], terminal_width=200)
    assert result.exit_code == EXIT_INVALID
    assert "design: expected key 'sample_time'" in " ".join(result.output.split())
    assert not (tmp_path / "b").exists()
