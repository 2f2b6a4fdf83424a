"""Every public function of cpsdesign has an ``Examples`` section, and its examples run (as doctests)."""

from __future__ import annotations

import doctest
import inspect

import pytest
from conftest import ROOT

import cpsdesign

FUNCTIONS = sorted(n for n in cpsdesign.__all__ if inspect.isfunction(getattr(cpsdesign, n)))


def test_the_public_functions_are_known():
    assert {"design", "verify", "verify_bundle", "simulate", "load_plant", "read_bundle", "write_bundle",
            "diff_designs", "plant_from_statespace", "evaluate_on_member"} <= set(FUNCTIONS)


@pytest.mark.parametrize("name", FUNCTIONS)
def test_examples_run(name, monkeypatch):
    monkeypatch.chdir(ROOT)   # the examples name the repository's designs/ by relative paths
    function = getattr(cpsdesign, name)
    assert "\nExamples\n" in inspect.getdoc(function), f"{name} has no Examples section"
    tests = doctest.DocTestFinder(recurse=False).find(function, name, globs={})
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in tests:
        runner.run(test)
    assert runner.tries > 0 and runner.failures == 0, f"{runner.failures} of {runner.tries} examples of {name} fail"
