"""The public API of ``cpsdesign``: cheap import, every name resolvable, the ``simulate`` wrapper."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

import cpsdesign
from cpsdesign.errors import SimulationError
from cpsdesign.simulation import ModifiedConfig, Scenario, simulate_modified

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
    loaded = _python("import sys, cpsdesign.bundle.io, cpsdesign.verification.pipeline, cpsdesign.bundle.diff, cpsdesign.bundle.export, "
                     "cpsdesign.synthesis.lmi, cpsdesign.synthesis.resilient; "
                     "print(sorted({m.split('.')[0] for m in sys.modules} & {'cvxpy', 'rich', 'dask', 'pyarrow'}))")
    assert loaded == "[]"


def test_quiet_synth_loads_no_rich_and_no_dask(tmp_path):
    # synth -q prints nothing, so rich is never imported; dask and pyarrow belong to verify.
    # (matplotlib is loaded: python-control 0.10 imports matplotlib.pyplot when it is imported.)
    code = ("import runpy, sys; "
            f"sys.argv = ['cpsdesign', 'synth', 'designs/robotino.yaml', '-o', {str(tmp_path / 'b')!r}, '-q']\n"
            "try:\n    runpy.run_module('cpsdesign.cli.app', run_name='__main__')\n"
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
    from cpsdesign import errors
    from cpsdesign.bundle import io as bundle
    from cpsdesign.simulation import attacks
    from cpsdesign.verification import pipeline as verify

    assert cpsdesign.read_bundle is bundle.read and cpsdesign.write_bundle is bundle.write
    assert cpsdesign.verify_bundle is verify.verify_bundle
    assert cpsdesign.BiasFault is attacks.BiasFault and cpsdesign.InputError is errors.InputError


@pytest.mark.parametrize("name, target", [("design", "cpsdesign.synthesis.pipeline:design"),
                                          ("verify", "cpsdesign.verification.pipeline:verify"),
                                          ("simulate", "cpsdesign.simulation.api:simulate")])
def test_api_names_are_the_functions(name, target):
    module_name, attr = target.split(":")
    function = getattr(importlib.import_module(module_name), attr)
    assert getattr(cpsdesign, name) is function and inspect.isfunction(function)
    assert function.__doc__ == getattr(cpsdesign, name).__doc__


def test_api_functions_stay_functions_whatever_is_imported_first():
    # Importing every stage first must not let a submodule replace an API function.
    out = _python("import cpsdesign.bundle.io, cpsdesign.verification.pipeline, cpsdesign.simulation.api, "
                  "cpsdesign, inspect; "
                  "print(inspect.isfunction(cpsdesign.design), inspect.isfunction(cpsdesign.verify), "
                  "inspect.isfunction(cpsdesign.simulate), list(inspect.signature(cpsdesign.design).parameters))")
    assert out == "True True True ['pf', 'progress']"


def test_signature_is_the_function_signature():
    from cpsdesign.simulation import api
    from cpsdesign.synthesis.pipeline import design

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


@pytest.mark.parametrize("name, base", [("InputError", ValueError), ("BundleError", ValueError),
                                        ("InfeasibleError", ValueError), ("SimulationError", ValueError),
                                        ("DesignError", RuntimeError), ("SolverError", RuntimeError),
                                        ("OutputError", OSError), ("OutputExistsError", FileExistsError)])
def test_errors_have_pythons_bases(name, base):
    cls = getattr(cpsdesign, name)
    assert issubclass(cls, base) and issubclass(cls, cpsdesign.CpsDesignError)


def test_an_input_error_is_caught_as_a_value_error():
    with pytest.raises(ValueError, match="plant.A: expected a matrix; found 3"):
        raise cpsdesign.InputError([cpsdesign.Problem("plant.A", "a matrix", "3")])
    e = cpsdesign.OutputError("out: cannot write: disk full")
    assert str(e) == "out: cannot write: disk full" and e.errno is None


def test_an_existing_output_is_not_an_unwritable_one():
    # The command line gives them different exit codes (2 and 74); FileExistsError must not make one the other.
    from cpsdesign.cli.output import exit_code
    assert exit_code(cpsdesign.OutputExistsError("x exists")) == 2
    assert exit_code(cpsdesign.OutputError("x: cannot write")) == 74
