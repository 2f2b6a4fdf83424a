"""Numerical guards (issue 15, item 4): a step whose result is not finite raises a DesignError that
names the quantity, never a numpy exception, and no NaN reaches a bundle."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla
from conftest import ROOT

from cpsdesign.bundle import io as bundle
from cpsdesign.detectors import switch_off_matrix
from cpsdesign.detectors.postfilter import innovation_filter
from cpsdesign.errors import DesignError, SimulationError
from cpsdesign.lti.systems import require_finite, ss, stationary_autocovariances
from cpsdesign.synthesis.kalman import kalman_predictor

GOLDEN = ROOT / "designs" / "golden" / "robotino"


def test_require_finite_names_the_quantity_and_counts():
    require_finite("x", np.eye(2), np.zeros((0, 3)))
    with pytest.raises(DesignError, match=r"^P has 2 non-finite entries \(an overflow"):
        require_finite("P", np.eye(2), np.array([[np.nan, np.inf]]))
    with pytest.raises(SimulationError, match="^K has 1 non-finite entry"):
        require_finite("K", [np.inf], error=SimulationError)


def _nan_solver(*args, **kwargs):
    n = np.shape(args[0])[0]
    return np.full((n, n), np.nan)


def test_kalman_dare_returning_nan_is_a_design_error(monkeypatch):
    """scipy's solvers may return NaN on overflow instead of raising (simulated here)."""
    monkeypatch.setattr(sla, "solve_discrete_are", _nan_solver)
    with pytest.raises(DesignError, match="the filtering DARE's solution P has 4 non-finite entries"):
        kalman_predictor(np.diag([0.5, 0.2]), np.eye(2), np.eye(2), np.eye(2))


def test_post_filter_dare_returning_nan_is_a_design_error(monkeypatch):
    G = ss([[0.5]], [[1.0]], [[1.0]], [[1.0]], 0.1)
    monkeypatch.setattr(sla, "solve_discrete_are", _nan_solver)
    with pytest.raises(DesignError, match="the post-filter DARE's solution P for G has 1 non-finite entry"):
        innovation_filter(G, np.eye(1), what="G")


def test_lyapunov_returning_nan_is_a_design_error(monkeypatch):
    monkeypatch.setattr(sla, "solve_discrete_lyapunov", _nan_solver)
    with pytest.raises(DesignError, match=r"stationary state covariance \(Lyapunov equation\) has 1 non-finite"):
        stationary_autocovariances(ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), np.eye(1), 2)


def test_switch_off_stacking_of_an_overflowing_filter_is_a_design_error():
    """Markov parameters of a (hostile, unstable) filter with a huge pole overflow within 100 samples."""
    R = ss([[1e10]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    with np.errstate(over="ignore", invalid="ignore"):
        with pytest.raises(DesignError, match="Markov parameters of the switch-off stacking H has"):
            switch_off_matrix(R, 5, 100)


def test_a_design_holding_nan_is_not_written(tmp_path):
    d = bundle.read(GOLDEN)
    kp = dataclasses.replace(d.kalman, P=np.full_like(d.kalman.P, np.nan))
    with pytest.raises(DesignError, match=r"non-finite numbers .* at gains\.P\[0\]\[0\], gains\.P\[0\]\[1\], .* and "
                                          r"4 more; nothing was written"):
        bundle.write(dataclasses.replace(d, kalman=kp), tmp_path / "b")
    assert list(tmp_path.iterdir()) == []


def test_non_finite_paths_walks_the_document():
    doc = {"a": [1.0, [2.0, float("nan")]], "b": {"c": float("-inf"), "d": "text", "e": 3}}
    assert bundle.non_finite_paths(doc) == ["a[1][1]", "b.c"]
