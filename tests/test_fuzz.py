"""Fuzzing through the command line (issue 15, item 6): mutated plant files through ``synth`` and
mutated bundles through ``verify``, ``diff`` and ``export``, in process with typer's runner.

A mutation changes the structure (a key deleted or added, a list grown or cut), the type (a number
replaced by text, a list, a mapping, null or a boolean) or a value (a hostile number, a scaling).
Every exit must be one of the documented codes with a one-line error and no traceback. The oracle
for "an exit 0 means the input was valid": mutations that are invalid by the documented format
(an unknown key, NaN, text where a number is required, a bundle whose manifest does not match)
must never exit 0, and whatever exits 0 must have written a bundle that reads back without a
single non-finite number. The default suite runs 140 examples here (and 100 parse-level ones in
``test_hostile.py``); the ``slow`` tests 3000 (``pytest -m slow --hypothesis-show-statistics``
prints their counts and exit codes in CI). Every example of a bundle runs ``diff`` and ``export``;
one in 20 also ``verify --scenarios none``, whose structural claims take seconds.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass

import pytest
from conftest import ROOT
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from cpsdesign.bundle import io as bundle
from cpsdesign.cli.app import EXIT_CLAIM_FAILED, EXIT_DESIGN, EXIT_INFEASIBLE, EXIT_INVALID, EXIT_OK, EXIT_SOLVER, app
from cpsdesign.plantfile import yamlio

runner = CliRunner()
PLANTS = {p: yamlio.load((ROOT / "designs" / f"{p}.yaml").read_text()) for p in
          ("robotino", "quadruple_tank", "cart_pendulum")}
BUNDLE_DOC = json.loads((ROOT / "designs" / "golden" / "robotino" / "bundle.json").read_text())
SYNTH_EXITS = {EXIT_OK, EXIT_INVALID, EXIT_DESIGN, EXIT_SOLVER, EXIT_INFEASIBLE}
# Derandomized (seeded by each test's source): CI runs the same examples every time, so a finding
# reproduces and a green run stays green; set derandomize=False locally to explore other examples.
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
                derandomize=True)
HOSTILE_NUMBERS = [0, -1, 1e308, -1e308, 5e-324, -5e-324, 1e30, 2 ** 63, 10 ** 6, 0.5, -0.0, 1e-300, 1e12, 1.0001]


@dataclass
class Mutation:
    kind: str
    path: tuple
    invalid: bool  # invalid by the documented format, whatever the rest of the document


def _nodes(x, path=()):
    yield path, x
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _nodes(v, path + (k,))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _nodes(v, path + (i,))


def _is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


@st.composite
def _mutation(draw, doc):
    """Apply one drawn mutation to ``doc`` in place and return it."""
    nodes = list(_nodes(doc))
    path, node = draw(st.sampled_from(nodes))
    numbers = [(p, v) for p, v in nodes if _is_number(v) and p]
    kinds = ["delete", "add_key", "type", "grow", "cut"] + (["value", "value", "scale", "nan", "text"] if numbers else [])
    kind = draw(st.sampled_from(kinds))
    if kind in ("value", "scale", "nan", "text"):
        path, node = draw(st.sampled_from(numbers))
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    where = path[-1] if path else None
    if kind == "add_key":
        target = node if isinstance(node, dict) else None
        if target is None:
            return Mutation("none", path, False)
        target["zz_unknown"] = 1
        return Mutation(kind, path, True)
    if not path:
        return Mutation("none", path, False)
    if kind == "delete":
        if isinstance(parent, dict):
            del parent[where]
        else:
            parent.pop(where)
        return Mutation(kind, path, False)
    if kind == "type":
        parent[where] = draw(st.sampled_from(["text", [], {}, None, True, [[1.0]], {"A": []}]))
        return Mutation(kind, path, False)
    if kind in ("grow", "cut"):
        if not isinstance(node, list) or not node:
            return Mutation("none", path, False)
        if kind == "grow":
            node.append(copy.deepcopy(node[-1]))
        else:
            node.pop()
        return Mutation(kind, path, False)
    if kind == "value":
        parent[where] = draw(st.sampled_from(HOSTILE_NUMBERS))
    elif kind == "scale":
        parent[where] = node * draw(st.sampled_from([-1.0, 0.0, 1e-6, 0.5, 2.0, 10.0, 1e6]))
    elif kind == "nan":
        parent[where] = float("nan")
    else:
        parent[where] = "text"
    return Mutation(kind, path, kind in ("nan", "text"))


def _assert_clean(res, allowed):
    assert res.exit_code in allowed, (res.exit_code, res.output)
    assert "Traceback" not in res.output and "internal error" not in res.output, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)


# ---------------------------------------------------------------------------------------------
# Plant files through synth


def _plant_case(data, tmp_path):
    name = data.draw(st.sampled_from(sorted(PLANTS)))
    doc = copy.deepcopy(PLANTS[name])
    muts = [data.draw(_mutation(doc)) for _ in range(data.draw(st.integers(1, 3)))]
    f = tmp_path / f"{name}.yaml"
    f.write_text(yamlio.dump(doc))
    out = tmp_path / "bundle"
    res = runner.invoke(app, ["synth", str(f), "-o", str(out), "-q", "--force"])
    _assert_clean(res, SYNTH_EXITS)
    event(f"synth exit {res.exit_code}")
    if any(m.invalid for m in muts):
        assert res.exit_code == EXIT_INVALID, (muts, res.output)
    if res.exit_code == EXIT_OK:
        d = bundle.read(out)
        assert bundle.non_finite_paths(bundle.to_document(d)) == []
    return res.exit_code


@settings(max_examples=60, **SETTINGS)
@given(data=st.data())
def test_fuzz_plant_files_through_synth(data, tmp_path_factory):
    _plant_case(data, tmp_path_factory.mktemp("p"))


@pytest.mark.slow
@settings(max_examples=1500, **SETTINGS)
@given(data=st.data())
def test_fuzz_plant_files_through_synth_at_scale(data, tmp_path_factory):
    _plant_case(data, tmp_path_factory.mktemp("p"))


# ---------------------------------------------------------------------------------------------
# Bundles through verify, diff and export


def _write_bundle(d, doc, stale_manifest):
    d.mkdir()
    data = (json.dumps(doc, indent=1) + "\n").encode("utf-8")  # NaN/Infinity as json writes them
    (d / "bundle.json").write_bytes(data)
    digest = hashlib.sha256(b"x" + data if stale_manifest else data).hexdigest()
    (d / "manifest.json").write_text(json.dumps({"files": {"bundle.json": digest}}))


def _has_non_finite(doc):
    return any(isinstance(v, float) and not math.isfinite(v) for _, v in _nodes(doc))


def _bundle_case(data, tmp_path, verify_every):
    doc = copy.deepcopy(BUNDLE_DOC)
    muts = [data.draw(_mutation(doc)) for _ in range(data.draw(st.integers(1, 3)))]
    stale = data.draw(st.integers(0, 9)) == 0
    b = tmp_path / "b"
    _write_bundle(b, doc, stale)
    invalid = any(m.invalid for m in muts) or _has_non_finite(doc)
    res = runner.invoke(app, ["diff", str(b), str(ROOT / "designs" / "golden" / "robotino"), "-q"])
    _assert_clean(res, {EXIT_OK, EXIT_CLAIM_FAILED, EXIT_INVALID})
    event(f"diff exit {res.exit_code}")
    if invalid:
        assert res.exit_code == EXIT_INVALID, (muts, res.output)
    res = runner.invoke(app, ["export", str(b), "-o", str(tmp_path / "d.mat"), "--force"])
    _assert_clean(res, {EXIT_OK, EXIT_INVALID})
    if invalid:
        assert res.exit_code == EXIT_INVALID, (muts, res.output)
    if data.draw(st.integers(0, verify_every - 1)) == 0:
        res = runner.invoke(app, ["verify", str(b), "-q", "--scenarios", "none"])
        _assert_clean(res, {EXIT_OK, EXIT_CLAIM_FAILED, EXIT_INVALID})
        event(f"verify exit {res.exit_code}")
        if invalid or stale:
            assert res.exit_code != EXIT_OK, (muts, stale, res.output)


@settings(max_examples=80, **SETTINGS)
@given(data=st.data())
def test_fuzz_bundles_through_diff_export_and_verify(data, tmp_path_factory):
    _bundle_case(data, tmp_path_factory.mktemp("b"), verify_every=20)


@pytest.mark.slow
@settings(max_examples=1500, **SETTINGS)
@given(data=st.data())
def test_fuzz_bundles_through_diff_export_and_verify_at_scale(data, tmp_path_factory):
    _bundle_case(data, tmp_path_factory.mktemp("b"), verify_every=20)
