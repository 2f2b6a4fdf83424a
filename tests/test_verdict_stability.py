"""Verdicts that rounding cannot flip (issue 21, item 4a).

Every stored float of a freshly synthesized bundle is multiplied by ``1 + 1e-12 u``, ``u`` uniform in
``[-1, 1]`` (every ``dt`` and ``far`` kept: sample times must agree exactly and the false-alarm rates are
the plant file's), the manifest is rewritten as :func:`cpsdesign.bundle.io.write` does, and every
verdict of ``verify --scenarios none`` must be the unperturbed bundle's. ``1e-12`` is the rounding of the
upstream computations on another machine (:data:`cpsdesign.verification.specification.DATA_RTOL`): a
verdict this flips could not survive a change of machine.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from cpsdesign.bundle import io as bundle
from cpsdesign.verification.pipeline import verify_bundle

ROOT = Path(__file__).resolve().parents[1]
EPS = 1e-12
SEEDS = (1, 2, 3)
KEPT = frozenset({"dt", "far"})


def _perturb(x, rng: np.random.Generator, key: str | None = None):
    if isinstance(x, dict):
        return {k: (v if k in KEPT else _perturb(v, rng, k)) for k, v in x.items()}
    if isinstance(x, list):
        return [_perturb(v, rng, key) for v in x]
    if isinstance(x, float):
        return x * (1.0 + EPS * rng.uniform(-1.0, 1.0))
    return x  # int, str, bool, None


def _write_perturbed(src: Path, dst: Path, seed: int) -> int:
    """A copy of the bundle ``src`` at ``dst`` with every stored float perturbed; returns how many were."""
    doc = json.loads((src / bundle.BUNDLE_FILE).read_text("utf-8"))
    new = _perturb(doc, np.random.default_rng(seed))
    dst.mkdir(parents=True)
    data = (json.dumps(new, indent=1, allow_nan=False) + "\n").encode("utf-8")
    (dst / bundle.BUNDLE_FILE).write_bytes(data)
    manifest = {"files": {bundle.BUNDLE_FILE: hashlib.sha256(data).hexdigest()}}
    (dst / bundle.MANIFEST_FILE).write_bytes((json.dumps(manifest, indent=1) + "\n").encode("utf-8"))
    return sum(1 for a, b in zip(_floats(doc), _floats(new)) if a != b)


def _floats(x):
    if isinstance(x, dict):
        for v in x.values():
            yield from _floats(v)
    elif isinstance(x, list):
        for v in x:
            yield from _floats(v)
    elif isinstance(x, float):
        yield x


def _verdicts(path: Path) -> dict[str, bool]:
    return {c.id: c.passed for c in verify_bundle(path, scenarios="none").claims}


def _check(design, tmp_path: Path) -> None:
    src = bundle.write(design, tmp_path / "fresh")
    want = _verdicts(src)
    assert all(want.values()), [k for k, ok in want.items() if not ok]
    for seed in SEEDS:
        dst = tmp_path / f"perturbed_{seed}"
        assert _write_perturbed(src, dst, seed) > 100
        got = _verdicts(dst)
        assert got.keys() == want.keys()
        flipped = sorted(k for k in want if got[k] != want[k])
        assert not flipped, f"seed {seed}: verdicts flipped by a 1e-12 perturbation: {flipped}"


def test_robotino_verdicts_survive_rounding(robotino_design, tmp_path):
    _check(robotino_design, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["quadruple_tank", "cart_pendulum"])
def test_example_plant_verdicts_survive_rounding(plant, tmp_path):
    from cpsdesign.plantfile.read import load_plant
    from cpsdesign.synthesis.pipeline import design

    _check(design(load_plant(ROOT / "designs" / f"{plant}.yaml")), tmp_path)
