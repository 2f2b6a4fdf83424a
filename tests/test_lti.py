"""Shared LTI helpers: the unit-circle grid and the reduction that is accepted only when exact."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from cpsdesign.lti import tolerances
from cpsdesign.lti.systems import circle_grid, freqresp, reduced_if_exact, ss, unit_circle


def test_circle_grid_is_the_upper_half_circle_and_unit_circle_scales_it():
    theta, z = circle_grid(5)
    assert np.array_equal(theta, np.linspace(0.0, np.pi, 5))
    assert np.array_equal(z, np.exp(1j * np.linspace(0.0, np.pi, 5)))
    assert np.array_equal(circle_grid(4, include_nyquist=False)[0], np.linspace(0.0, np.pi, 4, endpoint=False))
    omega, z2 = unit_circle(0.1, 5)
    assert np.array_equal(z2, z) and np.allclose(omega, theta / 0.1, rtol=0, atol=0)


@pytest.mark.parametrize("method", ["balanced", "minreal"])
def test_reduced_if_exact_drops_a_cancelled_state_and_keeps_an_inexact_reduction(method):
    # G = 1 / (z - 0.5) in a 2-state realization with a hidden mode at 0.2: the reduction is exact.
    G = ss([[0.5, 0.0], [0.0, 0.2]], [[1.0], [0.0]], [[1.0, 1.0]], [[0.0]], 0.1)
    red = reduced_if_exact(G, method=method)
    assert red.nstates == 1
    _, z = circle_grid(50)
    assert np.abs(freqresp(red, z) - freqresp(G, z)).max() <= tolerances.REDUCE_MATCH_RTOL
    # A tiny but not negligible second mode (Hankel value above the balanced threshold): kept.
    H = ss([[0.5, 0.0], [0.0, 0.2]], [[1.0], [1e-3]], [[1.0, 1.0]], [[0.0]], 0.1)
    assert reduced_if_exact(H, method=method).nstates == 2


def test_reduced_if_exact_rejects_an_unknown_method():
    with pytest.raises(ValueError, match="method"):
        reduced_if_exact(ct.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), method="hankel")


def test_tolerances_are_listed_by_name():
    assert tolerances.defaults["VERIFY_RTOL"] == tolerances.VERIFY_RTOL == 1e-6
    assert set(tolerances.defaults) == set(tolerances.__all__) - {"defaults"}
    with pytest.raises(TypeError):
        tolerances.defaults["VERIFY_RTOL"] = 1.0      # read-only: a verdict must not depend on hidden state
