"""Switch-off detector: stacking (docs/paper-errors.md items 11-12), LLR branches (item 13), thresholds (item 14)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats as st
from hypothesis import given, settings
from hypothesis import strategies as hst

from cpsdesign.detectors import (
    innovation_filter, llr_branches, ncx2_tail_mp, switch_off_bounds, switch_off_detector, switch_off_error_rates,
    switch_off_llr, switch_off_matrix, switch_off_rho2, switch_off_threshold, switched_off,
)
from cpsdesign.errors import DesignError
from cpsdesign.lti.systems import lsim, ss

# The case study's values (section "Detection of attack switching-on and switching-off").
PAPER = dict(L_l=0.1433, L_u=1.0474, s=30, k_y=3, far=0.01)


# ------------------------------------------------- thresholds (docs/paper-errors.md, item 14)


def test_paper_convention_reproduces_the_case_study():
    # Paper: ||r_bar_s||^2 = 129.15 "gives the FAR as 0.01"; the exact upper 0.01-quantile of
    # ncx2(93, 1.0474^2) is 129.135 (scipy.stats.ncx2.isf), and J_th of the three branches at it
    # are 53.214, -9.736, -62.950 (closed forms; the paper's 53.2207, -9.7366, -62.9573 use 129.15).
    thr = switch_off_threshold(**PAPER, convention="paper")
    assert thr.dof == 93
    assert thr.r2_threshold == pytest.approx(129.135, abs=5e-4)
    assert thr.J_th == pytest.approx((53.214, -9.736, -62.950), abs=5e-4)


def test_branch_formulas_reproduce_the_papers_printed_J_th():
    # The paper prints J_th = 53.2207, -9.7366, -62.9573 with rho^2 = 129.15, L_l = 0.1433,
    # L_u = 1.0474, all rounded. Our branch formulas at those inputs must agree within the
    # first-order effect of that rounding (rho^2 +- 0.005, L +- 5e-5, J +- 5e-5).
    printed = np.array([53.2207, -9.7366, -62.9573])
    x0 = np.array([129.15, PAPER["L_l"], PAPER["L_u"]])
    half_ulp = np.array([0.005, 5e-5, 5e-5])

    def J(x):
        return np.array(llr_branches(math.sqrt(x[0]), x[1], x[2]))

    grad = np.array([(J(x0 + h * e) - J(x0 - h * e)) / (2 * h)
                     for h, e in zip(half_ulp, np.eye(3))]).T
    bound = np.abs(grad) @ half_ulp + 5e-5
    assert np.all(np.abs(J(x0) - printed) <= bound)


def test_stated_convention():
    # Issue 4: the lower 0.01-quantile (FAR as the paper's text defines it) is 64.997.
    thr = switch_off_threshold(**PAPER)
    assert thr.convention == "stated"
    assert thr.r2_threshold == pytest.approx(64.997, abs=5e-4)


def test_threshold_definitions_by_monte_carlo():
    # rho^2 = ||eps + eta_bar||^2 with ||eta_bar||^2 = L_u^2 (worst case of H0): the test
    # "rho^2 < c" fires with probability alpha ("stated") and 1 - alpha ("paper").
    rng = np.random.default_rng(2024)
    n, dof = 100_000, 93
    mu = np.zeros(dof)
    mu[0] = PAPER["L_u"]
    rho2 = ((rng.standard_normal((n, dof)) + mu) ** 2).sum(1)
    for conv, p in (("stated", 0.01), ("paper", 0.99)):
        c = switch_off_threshold(**PAPER, convention=conv).r2_threshold
        hits = int((rho2 < c).sum())
        assert abs(hits / n - p) <= 3.9 * math.sqrt(p * (1 - p) / n)


def test_error_rates():
    for conv, p in (("stated", 0.01), ("paper", 0.99)):
        thr = switch_off_threshold(**PAPER, convention=conv)
        rates = switch_off_error_rates(thr)
        assert rates["false_switch_off"] == pytest.approx(p, rel=1e-9)
        assert rates["missed_switch_off_free"] == pytest.approx(
            st.chi2.sf(thr.r2_threshold, thr.dof), rel=1e-8)
        # A weak attack (||eta_bar|| = L_l) is harder to tell from "off" than none at all.
        assert rates["missed_switch_off_weak"] > rates["missed_switch_off_free"]


def test_unknown_convention_is_rejected():
    with pytest.raises(ValueError, match="convention"):
        switch_off_threshold(**PAPER, convention="upper")


# ------------------------------------------------------- LLR (docs/paper-errors.md, item 13)


@settings(max_examples=50, deadline=None)
@given(L_l=hst.floats(0.01, 5.0), gap=hst.floats(0.01, 5.0), a=hst.floats(0.0, 15.0),
       b=hst.floats(0.0, 15.0))
def test_llr_is_strictly_decreasing(L_l, gap, a, b):
    L_u = L_l + gap
    lo, hi = sorted((a, b))
    if hi - lo < 1e-6:
        return
    J = switch_off_llr([lo, hi], L_l, L_u)
    assert J[0] > J[1]


@settings(max_examples=30, deadline=None)
@given(seed=hst.integers(0, 2 ** 32 - 1), dim=hst.integers(1, 10), scale=hst.floats(0.01, 4.0))
def test_llr_solves_the_two_sup_problems(seed, dim, scale):
    # eq16-16: J = 1/2 min_{||e|| >= L_u} ||r - e||^2 - 1/2 min_{||e|| <= L_l} ||r - e||^2; the
    # minimizers are the projections r L / ||r|| (proof of the theorem after eq16-16) or r itself.
    rng = np.random.default_rng(seed)
    r = scale * rng.standard_normal(dim)
    L_l, L_u = 0.7, 1.9
    rho = np.linalg.norm(r)
    e_l = r if rho <= L_l else r * L_l / rho
    e_u = r if rho >= L_u else r * L_u / rho
    J = 0.5 * np.sum((r - e_u) ** 2) - 0.5 * np.sum((r - e_l) ** 2)
    assert switch_off_llr(rho, L_l, L_u) == pytest.approx(J, abs=1e-12)


def test_llr_continuity_and_effective_threshold():
    L_l, L_u = PAPER["L_l"], PAPER["L_u"]
    for x in (L_l, L_u):
        left, right = switch_off_llr([x - 1e-9, x + 1e-9], L_l, L_u)
        assert left == pytest.approx(right, abs=1e-8)
    thr = switch_off_threshold(**PAPER, convention="paper")
    # sqrt(c) > L_u, so the effective threshold is the third branch.
    assert thr.J_th_effective == thr.J_th[2]


# -------------------------------------------------------------------- H and the bounds


def _random_R(seed, n=2, k=2):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 0.6 / np.abs(np.linalg.eigvals(A)).max()
    return ss(A, rng.standard_normal((n, k)), rng.standard_normal((k, n)),
              rng.standard_normal((k, k)) + 2 * np.eye(k), 0.1)


def test_H_matches_the_spec_stacking():
    # docs/paper-errors.md item 11: H_1 = H_o,s [A^{g-1} B ... A B  B], H_2 block Toeplitz of D,
    # CB, ..., C A^{s-1} B.
    R = _random_R(0)
    A, B, C, D = (np.asarray(M) for M in (R.A, R.B, R.C, R.D))
    s, g = 3, 5
    k = D.shape[0]
    Ho = np.vstack([C @ np.linalg.matrix_power(A, i) for i in range(s + 1)])
    Ctrl = np.hstack([np.linalg.matrix_power(A, g - 1 - j) @ B for j in range(g)])
    H2 = np.zeros((k * (s + 1), k * (s + 1)))
    for i in range(s + 1):
        for j in range(i + 1):
            blk = D if i == j else C @ np.linalg.matrix_power(A, i - j - 1) @ B
            H2[i * k:(i + 1) * k, j * k:(j + 1) * k] = blk
    np.testing.assert_allclose(switch_off_matrix(R, s, g), np.hstack([Ho @ Ctrl, H2]), atol=1e-13)


def test_H_maps_the_input_window_to_the_output_window():
    # Run R from zero state at k0 - g on a random input; its outputs at k0..k0+s equal H eta.
    R = _random_R(1)
    s, g = 4, 60
    rng = np.random.default_rng(5)
    eta = rng.standard_normal((g + s + 1, 2))
    y = lsim(R, eta)
    np.testing.assert_allclose(switch_off_matrix(R, s, g) @ eta.ravel(), y[g:].ravel(), atol=1e-12)


def test_robotino_bounds_closed_form(robotino):
    # R = W (I - 0.1 z^-1), W = Sigma_ry^{-1/2} (test_detectors), so H = T (x) W with T the
    # (s+1) x (s+2) bidiagonal [-0.1, 1] band: H H^T = T T^T (x) Sigma_ry^{-1}, T T^T
    # tridiagonal Toeplitz (1.01, -0.1), eigenvalues 1.01 - 0.2 cos(j pi/(s+2)), j = 1..s+1.
    so = robotino.switch_off
    s, g, L0 = so["s"], so["horizon"], so["L0"]
    R = innovation_filter(robotino.modes["nominal"]["Q_r1"], robotino.Sigma_ry).R
    lam_T = 1.01 - 0.2 * np.cos(np.arange(1, s + 2) * np.pi / (s + 2))
    lam_S = np.linalg.eigvalsh(robotino.Sigma_ry)
    for tau, tau_expected in ((None, g + s + 1), (g + s, g + s)):
        b = switch_off_bounds(R, s, g, L0, tau)
        assert b.tau == tau_expected
        assert b.sigma_min == pytest.approx(lam_T.min() / lam_S.max(), rel=1e-10)
        assert b.sigma_max == pytest.approx(lam_T.max() / lam_S.min(), rel=1e-10)
        assert b.L_l == pytest.approx(math.sqrt(tau_expected * b.sigma_min) * L0, rel=1e-14)
        assert b.L_u == pytest.approx(math.sqrt(tau_expected * b.sigma_max) * L0, rel=1e-14)


def test_detector_assembles_bounds_and_threshold(robotino):
    R = innovation_filter(robotino.modes["nominal"]["Q_r1"], robotino.Sigma_ry).R
    d = switch_off_detector(R, 30, 500, 1e-4, 0.01, convention="paper", tau=530)
    ref = switch_off_threshold(d.bounds.L_l, d.bounds.L_u, 30, 3, 0.01, "paper")
    assert d.threshold == ref


def test_short_horizon_is_an_error():
    R = ss([[0.9]], [[1.0]], [[1.0]], [[1.0]], 0.1)
    with pytest.raises(DesignError, match="horizon"):
        switch_off_bounds(R, 5, 10, 1e-3)


# ------------------------------------------------------------------- window evaluation


def test_rho2_windows():
    rng = np.random.default_rng(8)
    r = rng.standard_normal((3, 40, 2))
    s = 6
    ref = np.array([[np.sum(r[i, j:j + s + 1] ** 2) for j in range(40 - s)] for i in range(3)])
    np.testing.assert_allclose(switch_off_rho2(r, s), ref, rtol=1e-13)
    np.testing.assert_array_equal(switched_off(r, s, 10.0), ref < 10.0)
    with pytest.raises(ValueError):
        switch_off_rho2(r[:, :5], s)


def test_attack_free_windows_are_central_chi2():
    # Without attack rho^2 ~ chi2((s+1) k_y): the rate of "switched off" is Pr(chi2 < c).
    rng = np.random.default_rng(99)
    s, c = 30, 100.0
    r = rng.standard_normal((4000, s + 1, 3))
    hits = int(switched_off(r, s, c).sum())
    p = ncx2_tail_mp(c, 93, 0.0)
    assert abs(hits / 4000 - p) <= 3.9 * math.sqrt(p * (1 - p) / 4000)


# ------------------------------------------------------------------- the horizon (issue 11, item 3)


def test_smallest_horizon():
    from cpsdesign.detectors import HORIZON_TOL, smallest_horizon

    h = smallest_horizon([[0.945]])
    assert h == math.ceil(math.log(HORIZON_TOL) / math.log(0.945)) == 326
    assert 0.945 ** h <= HORIZON_TOL < 0.945 ** (h - 1)
    A = np.array([[0.5, 10.0], [0.0, 0.5]])  # non-normal: ||A^h|| ~ 20 h 0.5^(h-1) decays late
    h = smallest_horizon(A)
    assert np.linalg.norm(np.linalg.matrix_power(A, h), 2) <= HORIZON_TOL
    assert np.linalg.norm(np.linalg.matrix_power(A, h - 1), 2) > HORIZON_TOL
    assert smallest_horizon(np.zeros((0, 0))) == 1 and smallest_horizon([[1.0]]) is None


def test_short_horizon_error_names_spectral_radius_and_smallest_horizon():
    R = ss([[0.9]], [[1.0]], [[1.0]], [[1.0]], 0.1)
    need = math.ceil(math.log(1e-8) / math.log(0.9))
    with pytest.raises(DesignError, match=rf"horizon = 10 is too small: .*spectral radius is 0\.9\b.*"
                                          rf"smallest horizon that works is {need}$"):
        switch_off_bounds(R, 5, 10, 1e-3)
    switch_off_bounds(R, 5, need, 1e-3)  # and that one does work
