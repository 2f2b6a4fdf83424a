"""The public API of ``cpsdesign``: cheap import, every name resolvable, the ``simulate`` wrapper."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import subprocess
import sys

import numpy as np
import pytest

import cpsdesign
from cpsdesign.errors import SimulationError
from cpsdesign.simulate import ModifiedConfig, Scenario, simulate_modified

from conftest import ROOT

HEAVY = ("numpy", "scipy", "control", "cvxpy", "pydantic", "yaml", "matplotlib", "rich", "typer",
         "dask", "pyarrow")


def _python(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                          cwd=ROOT).stdout.strip()


def test_import_loads_no_numerical_library():
    loaded = _python("import sys, cpsdesign; "
                     f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})))")
    assert loaded == "[]"


def test_reading_and_verifying_a_design_loads_no_cvxpy():
    # cvxpy (about 0.8 s) is imported only where an LMI is solved (issue 14, item 2)
    loaded = _python("import sys, cpsdesign.bundle, cpsdesign.verify, cpsdesign.diff, cpsdesign.export, "
                     "cpsdesign.lmi, cpsdesign.resilient; "
                     "print(sorted({m.split('.')[0] for m in sys.modules} & {'cvxpy', 'rich', 'dask', 'pyarrow'}))")
    assert loaded == "[]"


def test_quiet_synth_loads_no_rich_and_no_dask(tmp_path):
    # synth -q prints nothing, so rich is never imported; dask and pyarrow belong to verify.
    # (matplotlib is loaded: python-control 0.10 imports matplotlib.pyplot when it is imported.)
    code = ("import runpy, sys; "
            f"sys.argv = ['cpsdesign', 'synth', 'designs/robotino.yaml', '-o', {str(tmp_path / 'b')!r}, '-q']\n"
            "try:\n    runpy.run_module('cpsdesign.cli', run_name='__main__')\n"
            "except SystemExit as exc:\n    assert not exc.code, exc.code\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'cvxpy', 'rich', 'dask', 'pyarrow'}))")
    assert _python(code).splitlines()[-1] == "['cvxpy']"
    assert (tmp_path / "b" / "bundle.json").is_file()


def test_every_public_name_resolves():
    missing = [name for name in cpsdesign.__all__ if getattr(cpsdesign, name, None) is None]
    assert missing == []
    assert set(cpsdesign.__all__) <= set(dir(cpsdesign))
    with pytest.raises(AttributeError, match="has no attribute 'nonexistent'"):
        cpsdesign.nonexistent  # noqa: B018


def test_exported_names_are_the_modules_objects():
    from cpsdesign import attacks, bundle, errors, verify

    assert cpsdesign.read_bundle is bundle.read and cpsdesign.write_bundle is bundle.write
    assert cpsdesign.verify_bundle is verify.verify_bundle
    assert cpsdesign.BiasFault is attacks.BiasFault and cpsdesign.InputError is errors.InputError


@pytest.mark.parametrize("name, target", [("design", "cpsdesign.design:design"),
                                          ("verify", "cpsdesign.verify:verify"),
                                          ("simulate", "cpsdesign.api:simulate")])
def test_module_named_like_a_function_is_callable_as_it(monkeypatch, name, target):
    module_name, attr = target.split(":")
    module = importlib.import_module(module_name)
    monkeypatch.setattr(module, attr, lambda *a, **k: ("called", a, k))
    assert getattr(cpsdesign, name)(1, x=2) == ("called", (1,), {"x": 2})
    # The submodule keeps its contents.
    assert getattr(cpsdesign, name).__name__ == f"cpsdesign.{name}"


def test_callable_however_the_module_is_first_imported():
    # cpsdesign.bundle imports cpsdesign.design before anyone asks the package for it.
    out = _python("import cpsdesign.bundle, cpsdesign, inspect; "
                  "print(callable(cpsdesign.design), callable(cpsdesign.verify), "
                  "list(inspect.signature(cpsdesign.design).parameters))")
    assert out == "True True ['pf', 'progress']"


def test_signature_is_the_function_signature():
    from cpsdesign import api
    from cpsdesign.design import design

    assert inspect.signature(cpsdesign.design) == inspect.signature(design)
    assert inspect.signature(cpsdesign.simulate) == inspect.signature(api.simulate)


# --------------------------------------------------------------------------- simulate


def _scenario(**kw) -> Scenario:
    base = dict(duration=20.0, v_bar=[0.1, 0.05, 0.02], mode_events=[(10.0, "reconfigured")])
    return Scenario(**{**base, **kw})


def test_simulate_is_the_configuration_from_the_design(robotino_design):
    d = robotino_design
    scenario = _scenario()
    res = cpsdesign.simulate(d, scenario, runs=3, seed=4, record=["y", "u_MC"])
    ref = simulate_modified(ModifiedConfig.from_design(d), scenario, 3, 4, record=["y", "u_MC"])
    np.testing.assert_array_equal(res.y, ref.y)
    np.testing.assert_array_equal(res.J["nominal"], ref.J["nominal"])
    assert res.u is None and res.mode_names == ("nominal", "reconfigured")


def test_simulate_reads_a_bundle_path():
    path = ROOT / "designs" / "golden" / "robotino"
    scenario = _scenario(noise=False)
    a = cpsdesign.simulate(path, scenario, modes=["nominal", "reconfigured"])
    b = cpsdesign.simulate(cpsdesign.read_bundle(path), scenario)
    np.testing.assert_array_equal(a.y, b.y)


def test_simulate_tracks_the_reference_without_noise(robotino_design):
    # T = N(1)^{-1} (eq-TF-MN) gives unit DC gain from v_bar to y, in either mode.
    v_bar = np.array([0.1, 0.05, 0.02])
    res = cpsdesign.simulate(robotino_design, _scenario(noise=False, v_bar=v_bar))
    np.testing.assert_allclose(res.y[0, -1], v_bar, rtol=1e-9, atol=1e-12)


def test_simulate_errors(robotino_design):
    with pytest.raises(SimulationError, match=r"unknown mode\(s\) \['typo'\]"):
        cpsdesign.simulate(robotino_design, _scenario(), modes=["typo"])
    no_psi = dataclasses.replace(robotino_design, stealthy=None)
    with pytest.raises(SimulationError, match="no stealthy-attack detectors"):
        cpsdesign.simulate(no_psi, _scenario(), stealthy=True)
    with pytest.raises(cpsdesign.BundleError, match="no such file"):
        cpsdesign.simulate(ROOT / "no-such-bundle", _scenario())
