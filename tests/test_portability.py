"""A design regression that holds on another machine: re-synthesized variants of every example plant agree
with its golden bundle through ``diff`` at the default (per-item) tolerances, and verify.

The variants stand for what changes between machines of one kind: the plant's numbers at rounding level
(every plant matrix and covariance times ``1 + 1e-13 u``, ``u`` uniform in [-1, 1], covariances kept
symmetric), two BLAS threads instead of one, and python-control without slycot (its scipy routes).
Each variant runs the console script in a fresh process, since thread counts and slycot's presence are
fixed when numpy and python-control load.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from cpsdesign.plantfile import yamlio

PLANTS = sorted(p.stem for p in (ROOT / "designs").glob("*.yaml"))
#: Relative size of the rounding-level perturbation of the plant's numbers.
PERTURBATION = 1e-13

# The console script with slycot made unimportable (python-control then takes its scipy routes).
_NO_SLYCOT = ("import sys; sys.modules['slycot'] = None; "
              "from cpsdesign.cli.app import main; sys.argv = ['cpsdesign'] + sys.argv[1:]; main()")


def _perturbed(matrix, rng, symmetric=False):
    M = np.array(matrix, float)
    E = rng.uniform(-1.0, 1.0, M.shape)
    if symmetric:
        E = np.triu(E) + np.triu(E, 1).T
    return (M * (1.0 + PERTURBATION * E)).tolist()


def perturbed_plant_file(name: str, out, seed: int = 0):
    """``designs/NAME.yaml`` with every plant matrix and covariance perturbed at :data:`PERTURBATION`."""
    doc = yamlio.load((ROOT / "designs" / f"{name}.yaml").read_text())
    rng = np.random.default_rng(seed)
    plant = doc["plant"]
    for key in ("A", "B", "C", "D"):
        if key in plant:
            plant[key] = _perturbed(plant[key], rng)
    for key in ("process_cov", "measurement_cov"):
        plant["noise"][key] = _perturbed(plant["noise"][key], rng, symmetric=True)
    path = out / f"{name}.yaml"
    path.write_text(yamlio.dump(doc))
    return path


def _run(args, *, threads="1", slycot=True, timeout=900):
    env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
    cmd = [sys.executable, "-m", "cpsdesign.cli.app"] if slycot else [sys.executable, "-c", _NO_SLYCOT]
    return subprocess.run(cmd + [str(a) for a in args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_perturbed_plant_file_changes_only_the_plants_numbers(tmp_path):
    path = perturbed_plant_file("robotino", tmp_path)
    a = yamlio.load((ROOT / "designs" / "robotino.yaml").read_text())
    b = yamlio.load(path.read_text())
    assert a["design"] == b["design"]
    A, B = np.array(a["plant"]["A"]), np.array(b["plant"]["A"])
    rel = np.abs(B - A) / np.where(A == 0, 1.0, np.abs(A))
    assert 0 < rel.max() <= PERTURBATION
    S = np.array(b["plant"]["noise"]["process_cov"])
    assert np.array_equal(S, S.T)


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["perturbed", "two_blas_threads", "without_slycot"])
@pytest.mark.parametrize("name", PLANTS)
def test_variant_agrees_with_the_golden_and_verifies(tmp_path, name, variant):
    plant = perturbed_plant_file(name, tmp_path) if variant == "perturbed" else ROOT / "designs" / f"{name}.yaml"
    options = {"threads": "2" if variant == "two_blas_threads" else "1", "slycot": variant != "without_slycot"}
    bundle = tmp_path / "b"
    synth = _run(["synth", plant, "-o", bundle, "-q"], **options)
    assert synth.returncode == 0, synth.stderr
    diff = _run(["diff", bundle, ROOT / "designs" / "golden" / name], **options)
    assert diff.returncode == 0, diff.stdout + diff.stderr
    verify = _run(["verify", bundle, "--scenarios", "none", "-q"], **options)
    assert verify.returncode == 0, verify.stdout + verify.stderr
