"""Chi-square quantiles, the fault detector and the attack post-filters (th5, th6)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats as st
from hypothesis import given, settings
from hypothesis import strategies as hst

from cpsdesign.detectors import (
    attack_detector, chi2_statistic, chi2_threshold, fault_detector, innovation_filter, ncx2_quantile, ncx2_tail_mp,
    post_filter, post_filter_error, quantiles, whitened_system, whiteness_check,
)
from cpsdesign.errors import DesignError
from cpsdesign.lti.systems import block_diag, freqresp, siso_tf_to_ss, ss, static_gain, unit_circle

# Binomial acceptance: |rate - p| <= Z sqrt(p (1 - p) / n) fails a correct design with
# probability ~1e-4 per assertion (two-sided).
Z = 3.9


def _within_binomial(hits: int, n: int, p: float) -> bool:
    return abs(hits / n - p) <= Z * np.sqrt(p * (1 - p) / n)


# ----------------------------------------------------------------------------- quantiles


def test_chi2_threshold_matches_the_paper():
    # Paper, "Fault detection and fault-tolerant control" and "Attack detection": FAR 0.01,
    # k_y = 3 gives J_th = 11.3450 (the exact quantile is 11.34487, printed rounded up).
    assert chi2_threshold(3, 0.01) == pytest.approx(11.3450, abs=2e-4)


@settings(max_examples=25, deadline=None)
@given(dof=hst.integers(1, 200), far=hst.floats(1e-9, 0.5))
def test_chi2_threshold_is_the_upper_quantile(dof, far):
    # Quantile identity Pr(chi2(dof) > J_th) = far, checked with the series tail.
    x = chi2_threshold(dof, far)
    assert ncx2_tail_mp(x, dof, 0.0, upper=True) == pytest.approx(far, rel=1e-9)
    assert st.chi2.sf(x, dof) == pytest.approx(far, rel=1e-8)


@settings(max_examples=12, deadline=None)
@given(df=hst.integers(1, 120), nc=hst.floats(0.01, 60.0), p=hst.floats(1e-6, 0.5),
       upper=hst.booleans())
def test_ncx2_quantile_identity(df, nc, p, upper):
    x = ncx2_quantile(p, df, nc, upper=upper)
    assert ncx2_tail_mp(x, df, nc, upper=upper) == pytest.approx(p, rel=1e-8)


@settings(max_examples=15, deadline=None)
@given(df=hst.integers(1, 100), nc=hst.floats(0.0, 80.0), x=hst.floats(0.5, 300.0))
def test_series_tails_are_complementary_and_match_scipy(df, nc, x):
    # The two tails are summed by separate series (P and Q terms); they must add up to 1.
    lo = ncx2_tail_mp(x, df, nc, upper=False)
    hi = ncx2_tail_mp(x, df, nc, upper=True)
    assert lo + hi == pytest.approx(1.0, abs=1e-14)
    ref = st.ncx2.cdf(x, df, nc) if nc > 0 else st.chi2.cdf(x, df)
    assert lo == pytest.approx(ref, rel=1e-7, abs=1e-300)


def test_ncx2_disagreement_is_an_error(monkeypatch):
    isf = st.ncx2.isf
    monkeypatch.setattr(quantiles.st.ncx2, "isf", lambda p, df, nc: isf(p, df, nc) * (1 + 1e-6))
    with pytest.raises(DesignError, match="disagreement"):
        ncx2_quantile(0.01, 93, 1.0474 ** 2, upper=True)


@pytest.mark.parametrize("df, nc, p, upper", [(93, 1.0474 ** 2, 0.01, True), (6, 3.0, 0.2, False),
                                             (40, 25.0, 1e-5, True)])
def test_ncx2_confirmation_is_the_rtol_band(monkeypatch, df, nc, p, upper):
    # The confirmation brackets the series quantile: a scipy value moved by half the tolerance
    # is still accepted (and returned as given), one moved by twice the tolerance is refused.
    rtol = quantiles.QUANTILE_RTOL
    name = "isf" if upper else "ppf"
    exact = getattr(st.ncx2, name)
    for factor, ok in ((1 + 0.5 * rtol, True), (1 - 0.5 * rtol, True), (1 + 2 * rtol, False),
                       (1 - 2 * rtol, False)):
        monkeypatch.setattr(quantiles.st.ncx2, name, lambda q, d, c, f=factor: exact(q, d, c) * f)
        if ok:
            assert ncx2_quantile(p, df, nc, upper=upper) == exact(p, df, nc) * factor
        else:
            with pytest.raises(DesignError, match="disagreement"):
                ncx2_quantile(p, df, nc, upper=upper)


def test_quantile_arguments_are_checked():
    with pytest.raises(ValueError):
        chi2_threshold(0, 0.01)
    with pytest.raises(ValueError):
        ncx2_quantile(1.0, 3, 1.0)
    with pytest.raises(ValueError):
        ncx2_quantile(0.1, 3, -1.0)


# ------------------------------------------------------------------------- fault detector


def test_chi2_statistic_matches_the_quadratic_form():
    rng = np.random.default_rng(3)
    M = rng.standard_normal((3, 3))
    S = M @ M.T + 0.1 * np.eye(3)
    r = rng.standard_normal((4, 7, 3))
    ref = np.einsum("...i,ij,...j->...", r, np.linalg.inv(S), r)
    np.testing.assert_allclose(chi2_statistic(r, S), ref, rtol=1e-12)
    np.testing.assert_allclose(chi2_statistic(r), (r ** 2).sum(-1), rtol=1e-14)


def test_fault_detector_false_alarm_rate(robotino):
    fd = fault_detector(robotino.Sigma_ry, robotino.far)
    assert (fd.dof, fd.far) == (3, 0.01)
    rng = np.random.default_rng(11)
    n = 200_000
    r = rng.multivariate_normal(np.zeros(3), robotino.Sigma_ry, size=n)
    hits = int((fd.statistic(r) > fd.threshold).sum())
    assert _within_binomial(hits, n, fd.far)


def test_fault_detector_rejects_indefinite_covariance():
    with pytest.raises(DesignError, match="positive definite"):
        fault_detector(np.diag([1.0, 0.0]), 0.01)


# ---------------------------------------------------------------- post-filter R (th6)


def test_robotino_post_filter_is_whitening(robotino):
    # Issue 4 acceptance: R Q_r1 r_y white with identity covariance (Lyapunov), errors < 1e-8.
    m = robotino.modes["nominal"]
    det = attack_detector(m["Q_r1"], m["Q_r2"], m["Q_uMC"], robotino.Sigma_ry, robotino.far)
    chk = whiteness_check(m["Q_r1"], det.R, robotino.Sigma_ry, max_lag=10)
    assert chk.lag_errors.shape == (10,)
    assert chk.max_error < 1e-8
    assert det.threshold == chi2_threshold(3, robotino.far)


def test_robotino_post_filter_closed_form(robotino):
    # Q_r1 = I/(z - 0.1), strictly proper: z(k) = x(k) is measured exactly, so the one-step
    # prediction error of x(k+1) = 0.1 x(k) + r_y(k) is r_y(k): P = Sigma_ry (in the
    # realization's coordinates B = C = I), Sigma_r1 = Sigma_ry, L = 0.1 I, A - L C = 0.
    Q = robotino.modes["nominal"]["Q_r1"]
    assert np.allclose(Q.B, np.eye(3)) and np.allclose(Q.C, np.eye(3))
    f = innovation_filter(Q, robotino.Sigma_ry)
    np.testing.assert_allclose(f.Sigma, robotino.Sigma_ry, rtol=1e-10)
    np.testing.assert_allclose(f.L, 0.1 * np.eye(3), atol=1e-12)
    np.testing.assert_allclose(f.W @ f.Sigma @ f.W, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(f.W, f.W.T, atol=0)


def test_post_filter_equals_the_product_on_the_unit_circle(robotino):
    # eq-post-filter; both modes' Q_r2, Q_uMC (the nominal Q_r1 is used for R).
    Q_r1 = robotino.modes["nominal"]["Q_r1"]
    R = innovation_filter(Q_r1, robotino.Sigma_ry).R
    for mode in ("nominal", "reconfigured"):
        Q_r2, Q_uMC = robotino.modes[mode]["Q_r2"], robotino.modes[mode]["Q_uMC"]
        Rb = post_filter(R, Q_r2, Q_uMC)
        assert post_filter_error(Rb, R, Q_r2, Q_uMC) < 1e-12
        # Negative control: R alone is not R_bar.
        assert post_filter_error(R, R, Q_r2, Q_uMC) > 1e-2


def _random_stable(rng, n, p, m, strictly_proper, dt=0.1):
    A = rng.standard_normal((n, n))
    A *= rng.uniform(0.1, 0.9) / max(np.abs(np.linalg.eigvals(A)).max(), 1e-12)
    B, C = rng.standard_normal((n, m)), rng.standard_normal((p, n))
    D = np.zeros((p, m)) if strictly_proper else rng.standard_normal((p, m))
    return ss(A, B, C, D, dt)


@settings(max_examples=30, deadline=None)
@given(seed=hst.integers(0, 2 ** 32 - 1), n=hst.integers(1, 5), p=hst.integers(1, 3),
       extra=hst.integers(0, 2), strictly_proper=hst.booleans())
def test_innovation_filter_whitens_random_systems(seed, n, p, extra, strictly_proper):
    rng = np.random.default_rng(seed)
    if strictly_proper:
        # rank(C P C^T) <= n: a strictly proper G needs n >= p for Sigma_r1 > 0.
        n = max(n, p)
    G = _random_stable(rng, n, p, p + extra, strictly_proper)
    M = rng.standard_normal((p + extra, p + extra))
    S = M @ M.T + 0.5 * np.eye(p + extra)
    f = innovation_filter(G, S)
    # Tolerance 1e-8 (the library's whiteness tolerance) relative to the conditioning of the
    # innovation covariance.
    cond = np.linalg.cond(f.Sigma)
    assert whiteness_check(G, f.R, S).max_error < 1e-8 * max(1.0, cond)
    # Corrected th6 formula (docs/paper-errors.md, item 5): R G = (A - LC, B - LD, W C, W D), W = Sigma^-1/2.
    _, z = unit_circle(0.1, 50)
    np.testing.assert_allclose(freqresp(whitened_system(G, f), z),
                               freqresp(f.R, z) @ freqresp(G, z), atol=1e-9 * max(1.0, cond))


def test_singular_innovation_covariance_fails_clearly():
    # Strictly proper with fewer inputs than outputs: z = [x; 2 x] is exactly predictable
    # in one direction, Sigma_r1 is singular (docs/paper-errors.md, item 6).
    G = ss([[0.5]], [[1.0]], [[1.0], [2.0]], [[0.0], [0.0]], 0.1)
    with pytest.raises(DesignError, match="Sigma_r,1"):
        innovation_filter(G, np.eye(1))
    with pytest.raises(DesignError, match="positive definite"):
        innovation_filter(static_gain([[1.0, 1.0], [1.0, 1.0]], 0.1), np.eye(2))


def test_static_and_unstable_cases():
    D = np.array([[2.0, 0.0], [1.0, 1.0]])
    S = np.diag([0.5, 2.0])
    f = innovation_filter(static_gain(D, 0.1), S)
    np.testing.assert_allclose(f.W @ D @ S @ D.T @ f.W, np.eye(2), atol=1e-14)
    with pytest.raises(DesignError, match="not stable"):
        innovation_filter(ss([[1.2]], [[1.0]], [[1.0]], [[1.0]], 0.1), np.eye(1))


def test_post_filter_of_diagonal_tf_system():
    # A proper (D_r1 != 0) diagonal Q_r1 built like the YAML's {diag: ...} form.
    Q = block_diag([siso_tf_to_ss([1.0, 0.3], [1.0, -0.5], 0.1), siso_tf_to_ss([2.0], [1.0, 0.2], 0.1)])
    S = np.array([[1.0, 0.3], [0.3, 2.0]])
    f = innovation_filter(Q, S)
    assert whiteness_check(Q, f.R, S).max_error < 1e-8
