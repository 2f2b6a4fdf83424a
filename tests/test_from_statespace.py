"""`cpsdesign.plant_from_statespace`: a plant file from a python-control system."""

from __future__ import annotations

import doctest

import control as ct
import numpy as np
import pytest
from conftest import ROBOTINO_YAML

import cpsdesign as cd
from cpsdesign.lti.systems import freqresp
from cpsdesign.plantfile import from_statespace, yamlio

Z = np.exp(1j * np.array([0.3, 1.1, 2.5, 3.0]))  # points of the unit circle


def test_plant_from_statespace_reproduces_robotino():
    pf = cd.load_plant(ROBOTINO_YAML)
    p, raw = pf.plant, pf.raw
    sys = ct.ss(p.A, p.B, p.C, p.D, p.dt, name="G")
    built = cd.plant_from_statespace(sys, {"process_cov": p.Sigma_w, "measurement_cov": p.Sigma_nu},
                                     faults={"F_f": p.F_f}, name=p.name, design=raw["design"],
                                     scenarios=raw["scenarios"], report=raw["report"])
    q = built.plant
    assert (q.name, q.dt) == (p.name, p.dt)
    for key in ("A", "B", "C", "D", "Sigma_w", "Sigma_nu", "E_f", "F_f"):
        assert np.array_equal(getattr(q, key), getattr(p, key)), key
    assert list(built.design.modes) == list(pf.design.modes) and built.design.switch_off == pf.design.switch_off
    assert np.allclose(freqresp(built.design.modes["nominal"].Q_r2, Z), freqresp(pf.design.modes["nominal"].Q_r2, Z))
    # Its text is a plant file that reads back to the same plant.
    again = cd.load_plant(_write(built.text))
    assert all(np.array_equal(getattr(again.plant, k), getattr(q, k)) for k in ("A", "B", "Sigma_w", "F_f"))
    assert yamlio.load(built.text)["plant"]["dt"] == 0.1


def _write(text: str):
    import tempfile
    from pathlib import Path

    path = Path(tempfile.mkdtemp()) / "plant.cps.yaml"
    path.write_text(text, encoding="utf-8")
    return path


_DESIGN = {"state_feedback": {"gain": np.array([[-0.2]])},
           "modes": {"nominal": {"Q_r1": {"gain": [[1.0]]}, "Q_r2": {"gain": [[0.0]]}, "Q_uMC": {"gain": [[0.0]]}}}}


@pytest.mark.parametrize("sys, noise, where, found", [
    (ct.ss([[-0.5]], [[1.0]], [[1.0]], [[0.0]]), {"process_intensity": [[1e-4]], "measurement_cov": [[1e-3]]},
     "design", "missing"),                                       # continuous: design.sample_time needed
    (ct.ss([[-0.5]], [[1.0]], [[1.0]], [[0.0]]), {"process_cov": [[1e-4]], "measurement_cov": [[1e-3]]},
     "plant.noise", "unknown key 'process_cov'"),
    (ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], True), {"process_cov": [[1e-4]], "measurement_cov": [[1e-3]]},
     "plant.dt", "unspecified sample time"),
    (ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), {"process_cov": np.eye(2), "measurement_cov": [[1e-3]]},
     "plant.noise.process_cov", "2 row(s)"),
    (ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), {"process_cov": [[1e-4]]}, "plant.noise", "missing"),
    (ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), {"process_cov": [[1e-4]], "measurement_cov": [[-1.0]]},
     "plant.noise.measurement_cov", "smallest eigenvalue"),
    (ct.tf([1], [1, 0.5], 0.1), {}, "plant", "a TransferFunction"),
])
def test_plant_from_statespace_errors_by_path(sys, noise, where, found):
    with pytest.raises(cd.InputError) as info:
        cd.plant_from_statespace(sys, noise, design=_DESIGN, name="p")
    assert any(pr.path == where and found in pr.found for pr in info.value.problems), info.value.problems


def test_plant_from_statespace_continuous_time():
    # A continuous-time system gives a continuous plant section, sampled as a plant file's:
    # the scalar zoh a_d = e^{aT}, b_d = (e^{aT} - 1) / a b, Sigma_w = q (e^{2aT} - 1) / (2a).
    a, b, q, T = -0.5, 2.0, 1e-3, 0.1
    design = {**_DESIGN, "sample_time": T}
    pf = cd.plant_from_statespace(ct.ss([[a]], [[b]], [[1.0]], [[0.0]]),
                                  {"process_intensity": [[q]], "measurement_cov": [[1e-3]]}, design=design, name="c")
    assert yamlio.load(pf.text)["plant"]["continuous"] is True
    p = pf.plant
    assert p.dt == T and p.continuous is not None and p.continuous.A[0, 0] == a
    assert p.A[0, 0] == pytest.approx(np.exp(a * T), rel=1e-14)
    assert p.B[0, 0] == pytest.approx(np.expm1(a * T) / a * b, rel=1e-12)
    assert p.Sigma_w[0, 0] == pytest.approx(q * np.expm1(2 * a * T) / (2 * a), rel=1e-12)


def test_plant_from_statespace_docstring_example():
    assert doctest.testmod(from_statespace, raise_on_error=False).failed == 0
    assert "plant_from_statespace" in cd.__all__
