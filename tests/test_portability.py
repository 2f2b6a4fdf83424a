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
    for key in plant["noise"]:   # process_cov or (continuous time) process_intensity, measurement_cov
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


# Measured exceptions, kept as strict expected failures until they are solved: on the quadruple tank the
# synthesized Q_r1 (reconfigured) moves in its response by 7.0e-3 with the plant perturbed at 1e-13 and by
# 5.7e-3 without slycot (diff's SDP tolerance 1e-4), while its level gamma_r_y agrees to 1.1e-5: problem (56)
# has no unique optimum there, and the SDP returns another point of the optimal face from a realization
# that differs at rounding level.
NOT_YET_PORTABLE = {("quadruple_tank", "perturbed"), ("quadruple_tank", "without_slycot")}


def _cases():
    for name in PLANTS:
        for variant in ("perturbed", "two_blas_threads", "without_slycot"):
            marks = [pytest.mark.xfail(strict=True, reason="problem (56)'s optimum is not unique here: the "
                                       "synthesized Q_r1 depends on the realization route")] \
                if (name, variant) in NOT_YET_PORTABLE else []
            yield pytest.param(name, variant, marks=marks, id=f"{name}-{variant}")


@pytest.mark.slow
@pytest.mark.parametrize("name, variant", list(_cases()))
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
