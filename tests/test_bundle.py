"""The bundle: a lossless round trip of the typed design model, and a strict schema.

Expected values come from the design itself (``read(write(d))`` must reproduce ``d``); systems are
compared by their frequency responses on a unit-circle grid, independently of ``cpsdesign.bundle.diff``.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT

from cpsdesign.bundle import io as bundle
from cpsdesign.errors import BundleError
from cpsdesign.lti.systems import freqresp, unit_circle
from cpsdesign.plantfile.read import load_plant
from cpsdesign.synthesis.pipeline import design

PLANTS = sorted((ROOT / "designs").glob("*.yaml"))


@pytest.fixture(scope="module", params=PLANTS, ids=lambda p: p.stem)
def fresh(request):
    return design(load_plant(request.param))


def _systems(d):
    """Every system of a design, by a name."""
    out = {"traditional.Q": d.traditional.Q, "traditional.objective": d.traditional.objective}
    if d.stealthy is not None:
        out["Psi"] = d.stealthy.Psi
    for name, m in d.modes.items():
        out.update({f"{name}.{q}": getattr(m, q) for q in ("Q_r1", "Q_r2", "Q_uMC", "objective_theta_a",
                                                            "objective_r_y")})
        out[f"{name}.R"], out[f"{name}.post_filter"] = m.attack.R, m.attack.post_filter
        if m.stealthy_additive is not None:
            pdd = m.stealthy_additive.pdd
            out.update({f"{name}.Q_Psi": pdd.Q_Psi, f"{name}.Gamma": pdd.Gamma,
                        f"{name}.R_PDD": pdd.innovation.R})
    return out


def _numbers(d):
    """Every scalar and matrix of a design that the bundle stores or derives."""
    out = {"F": d.F, "L": d.kalman.L, "P": d.kalman.P, "Sigma_ry": d.kalman.Sigma_ry,
           "fault": (d.fault_detector.threshold, d.fault_detector.dof, d.fault_detector.far),
           "traditional": (d.traditional.gamma, d.traditional.omega, d.traditional.gamma_zero),
           "checks": tuple(d.checks.values()), "schedule": d.schedule.phases}
    for name, m in d.modes.items():
        so = m.switch_off
        out[name] = (m.gamma_theta_a, m.omega_theta_a, m.gamma_r_y, m.omega_r_y, m.attack.threshold,
                     m.attack.innovation.dare_residual, so.bounds.sigma_min, so.bounds.sigma_max,
                     so.threshold.r2_threshold, *so.threshold.J_th, tuple(m.origin.items()))
        out[f"{name}.Sigma_r1"] = m.attack.innovation.Sigma
        if m.stealthy_multiplicative is not None:
            out[f"{name}.glr"] = m.stealthy_multiplicative.calibration
    return out


def test_round_trip_is_lossless(fresh, tmp_path):
    back = bundle.read(bundle.write(fresh, tmp_path / "b"))
    # The document is reproduced exactly ...
    assert json.dumps(bundle.to_document(back)) == json.dumps(bundle.to_document(fresh))
    # ... every system has the same frequency response ...
    sa, sb = _systems(fresh), _systems(back)
    assert sa.keys() == sb.keys()
    _, z = unit_circle(fresh.plant.dt, 64)
    for key in sa:
        ga, gb = freqresp(sa[key], z), freqresp(sb[key], z)
        assert np.abs(ga - gb).max() <= 1e-12 * max(1.0, np.abs(ga).max()), key
        assert sb[key].input_labels == sa[key].input_labels, key
    # ... and every number is equal.
    na, nb = _numbers(fresh), _numbers(back)
    for key in na:
        assert np.array_equal(np.asarray(na[key], dtype=object), np.asarray(nb[key], dtype=object)), key
    assert back.plant_file.text == fresh.plant_file.text
    assert back.plant_file.raw == fresh.plant_file.raw
    from cpsdesign.bundle.diff import diff_designs

    assert diff_designs(fresh, back, rtol=0.0).agree


def test_systems_carry_signal_names(fresh):
    m = next(iter(fresh.modes.values()))
    n_y = fresh.plant.n_y
    assert m.Q_r1.input_labels == [f"r_y[{i}]" for i in range(n_y)]
    assert m.Q_r1.output_labels == m.Q_r2.output_labels == [f"r_yu[{i}]" for i in range(n_y)]
    assert m.Q_uMC.output_labels == [f"u_MC[{i}]" for i in range(fresh.plant.n_u)]
    assert m.objective_r_y.output_labels[:fresh.plant.n_u] == [f"u[{i}]" for i in range(fresh.plant.n_u)]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("b") / "robotino"
    return bundle.write(design(load_plant(ROOT / "designs" / "robotino.yaml")), out)


def _rewrite(written, tmp_path, edit):
    doc = json.loads((written / "bundle.json").read_text())
    edit(doc)
    f = tmp_path / "bundle.json"
    f.write_text(json.dumps(doc))
    return f


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["modes"]["nominal"]["detectors"]["attack"].update(extra=1),
     r"modes\.nominal\.detectors\.attack: expected only known keys; found unknown key 'extra'"),
    (lambda d: d["gains"].pop("P"), r"gains: expected key 'P'"),
    (lambda d: d["modes"]["nominal"]["origin"].update(Q_r1="guessed"), r"modes\.nominal\.origin\.Q_r1"),
    (lambda d: d["plant"].update(B=[[1.0]]), r"plant\.B: expected a 3x3 matrix"),
    (lambda d: d["modes"]["nominal"]["Q_r2"].update(dt=0.2), r"Q_r2\.dt: expected the plant's sample time"),
    (lambda d: d["plant_file"].update(text="name: [unclosed\n"), r"embedded plant file is invalid"),
    (lambda d: d["modes"]["nominal"]["detectors"]["attack"].update(threshold="11"),
     r"threshold: expected a number"),
])
def test_strict_schema_names_the_path(written, tmp_path, edit, match):
    with pytest.raises(BundleError, match=match):
        bundle.read(_rewrite(written, tmp_path, edit))


def test_non_finite_numbers_and_special_files_are_rejected(written, tmp_path):
    text = (written / "bundle.json").read_text().replace('"far": 0.01', '"far": NaN', 1)
    f = tmp_path / "nan.json"
    f.write_text(text)
    with pytest.raises(BundleError, match="NaN is not a finite number"):
        bundle.read(f)
    with pytest.raises(BundleError, match="expected a regular file"):
        bundle.read("/dev/null")
