"""Rank decisions by a gap far above rounding (:mod:`cpsdesign.lti.reduction`) and the balanced reduction on them."""

from __future__ import annotations

import numpy as np
import pytest

from cpsdesign.errors import DesignError
from cpsdesign.lti.norms import hinf_norm
from cpsdesign.lti.reduction import gap_rank, gramian_factor
from cpsdesign.lti.systems import balanced_minimal, block_diag, freqresp, ss, ss_data, unit_circle
from cpsdesign.lti.tolerances import HSV_RTOL, RANK_GAP_MIN


def test_a_clear_gap_is_found_with_its_margin():
    sv = [3.0, 1.0, 0.2, 1e-15, 3e-17, 0.0]
    dec = gap_rank(sv, 1e-12)
    assert dec.rank == 3 and dec.size == 6
    assert dec.gap == pytest.approx(0.2 / 1e-15)
    # margin: min(log10(gap / 1e3), log10(thr / s3), log10(s2 / noise)) with noise = 100 eps 6
    noise = 600 * np.finfo(float).eps
    s = np.asarray(sv) / 3.0
    expect = min(np.log10(dec.gap / RANK_GAP_MIN), np.log10(1e-12 / s[3]), np.log10(s[2] / noise))
    assert dec.margin == pytest.approx(expect)
    assert "rank 3 of 6" in dec.describe()


def test_a_cut_at_rounding_level_does_not_change_the_decision():
    # values at the noise floor, relative perturbations at 1e-12 and whole values at rounding level
    base = np.array([1.0, 0.5, 1e-3, 2e-15, 1e-16, 3e-17])
    ranks = set()
    rng = np.random.default_rng(0)
    for _ in range(50):
        sv = base * (1 + 1e-12 * rng.uniform(-1, 1, base.size))
        sv[3:] = np.abs(rng.standard_normal(3)) * 1e-15  # the dropped ones are rounding only
        ranks.add(gap_rank(np.sort(sv)[::-1], HSV_RTOL).rank)
    assert ranks == {3}
    # a value straddling the caller's threshold does move the cut (2 or 4 kept), and the margin says so
    for v in (0.99e-12, 1.01e-12):
        assert gap_rank([1.0, 0.5, v, 0.9e-12], HSV_RTOL).margin < 0.01


def test_no_admissible_gap_keeps_all():
    sv = np.logspace(0, -15, 16)  # one decade apart everywhere: no gap of 1e3
    dec = gap_rank(sv, 1e-12)
    assert dec.rank == 16 and np.isnan(dec.gap)
    assert dec.ambiguous  # values below the noise level are kept: balanced_minimal does not balance them


def test_degenerate_inputs():
    assert gap_rank([], 1e-12).rank == 0
    assert gap_rank([0.0, 0.0], 1e-12).rank == 0
    assert gap_rank([2.0], 1e-12).rank == 1
    assert gap_rank([1.0, 0.0], 1e-12).rank == 1  # an exact zero after a value: infinite gap


def test_the_largest_gap_wins():
    # admissible after 1 (gap 1e5), 2 (1e8) and 3 (1e4): the largest gap wins, the margin is the
    # ratio to the runner-up (3 decades), the smallest of the terms
    dec = gap_rank([1.0, 1e-5, 1e-13, 1e-17], 1e-4)
    assert dec.rank == 2
    assert dec.margin == pytest.approx(min(np.log10(1e8 / 1e3), np.log10(1e-4 / 1e-13), np.log10(1e-5 / (400 * np.finfo(float).eps)), 3.0))


def test_gramian_factor_resolves_small_hankel_values():
    rng = np.random.default_rng(1)
    A = np.diag([0.9, 0.5, -0.3, 0.1])
    B = rng.standard_normal((4, 2))
    F = gramian_factor(A, B)
    import scipy.linalg as sla

    W = sla.solve_discrete_lyapunov(A, B @ B.T)
    assert np.abs(F @ F.T - W).max() <= 1e-13 * np.abs(W).max()
    with pytest.raises(DesignError):
        gramian_factor(np.diag([1.1, 0.2]), np.ones((2, 1)))


def _with_hidden_states(seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((5, 5))
    A *= 0.9 / max(abs(np.linalg.eigvals(A)))
    G = ss(A, rng.standard_normal((5, 2)), rng.standard_normal((2, 5)), rng.standard_normal((2, 2)), 0.1)
    # a parallel copy fed by the same input, whose output is subtracted: 5 hidden states, gap at rounding
    Ah = ss_data(block_diag([G, G]))[0]
    return G, ss(Ah, np.vstack([ss_data(G)[1]] * 2), np.hstack([2 * ss_data(G)[2], -ss_data(G)[2]]), ss_data(G)[3], 0.1)


@pytest.mark.parametrize("seed", range(3))
def test_balanced_minimal_cuts_exactly_non_minimal_states_stably(seed):
    G, H = _with_hidden_states(seed)
    ranks = set()
    rng = np.random.default_rng(10 + seed)
    _, z = unit_circle(0.1, 64)
    for k in range(5):
        A, B, C, D = ss_data(H)
        if k:  # a similarity transform at rounding level
            T = np.eye(A.shape[0]) + 1e-13 * rng.standard_normal(A.shape)
            Ti = np.linalg.inv(T)
            A, B, C = Ti @ A @ T, Ti @ B, C @ T
        red, _, dec = balanced_minimal(ss(A, B, C, D, 0.1), decision=True)
        ranks.add(dec.rank)
        assert dec.margin > 1.0
        assert np.abs(freqresp(red, z) - freqresp(G, z)).max() <= 1e-10 * hinf_norm(G).gamma
    assert ranks == {5}
