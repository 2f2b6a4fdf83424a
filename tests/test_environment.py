"""The environment ``synth`` ran with, recorded in the bundle (issue 21, item 5)."""

from __future__ import annotations

import json

import pytest
from conftest import edited

from cpsdesign.bundle import io as bundle
from cpsdesign.bundle.diff import diff_designs
from cpsdesign.bundle.environment import current_environment, environment_changes, environment_differences
from cpsdesign.bundle.schema import BundleDoc


def test_current_environment_names_the_numerical_stack():
    env = current_environment()
    for key in ("python", "numpy", "scipy", "control", "cvxpy", "clarabel", "numpy_blas"):
        assert env.get(key), key
    assert all(isinstance(v, str) for v in env.values())


def test_bundle_records_the_environment_and_reads_it_back(robotino_design, tmp_path):
    out = bundle.write(robotino_design, tmp_path / "b")
    doc = json.loads((out / bundle.BUNDLE_FILE).read_text())
    assert doc["environment"] == current_environment()
    back = bundle.read(out)
    assert dict(back.environment) == current_environment()
    assert environment_differences(back) == []
    assert bundle.to_document(back)["environment"] == doc["environment"]  # kept, not replaced, on rewriting


def test_older_bundle_without_environment_still_reads(robotino_design):
    def drop(d):
        d.pop("environment")
    old = edited(robotino_design, drop)
    assert old.environment is None and environment_differences(old) == []


def test_unknown_environment_key_is_refused_by_the_strict_schema(robotino_design):
    from pydantic import ValidationError

    doc = bundle.to_document(robotino_design)
    doc["environment"]["fortran"] = "1.0"
    with pytest.raises(ValidationError):
        BundleDoc.model_validate(doc)


def test_diff_and_verify_name_what_differs_without_failing(robotino_design):
    def other(d):
        d["environment"]["numpy"] = "1.26.0"
        d["environment"].pop("slycot", None)
    a, b = edited(robotino_design, lambda d: None), edited(robotino_design, other)
    report = diff_designs(a, b)
    assert report.agree
    assert report.environments[0] == f"numpy: {current_environment()['numpy']} (a) vs 1.26.0 (b)"
    assert report.to_dict()["environments"] == list(report.environments)
    assert environment_differences(b)[0] == f"numpy: 1.26.0 (bundle) vs {current_environment()['numpy']} (here)"
    assert environment_changes({"slycot": "0.7.1"}, {}) == ["slycot: 0.7.1 (a) vs not installed (b)"]
