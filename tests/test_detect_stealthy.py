"""Stealthy-attack detectors (eq16-32, eq-PFD2, eq-PFD3) and the detector schedule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from cpsdesign.detectors import (
    DetectorSchedule, calibrate_glr, chi2_statistic, chi2_threshold, glr_bartlett_threshold, glr_null_mean,
    glr_null_samples_direct, glr_null_samples_wishart, glr_statistic, pdd_filter, pdd_model, quantile_with_ci,
    sliding_glr, stealthy_additive_detector, stealthy_multiplicative_detector, whiteness_check,
)
from cpsdesign.errors import DesignError
from cpsdesign.lti.systems import freqresp, lsim, unit_circle

Z = 3.9  # two-sided ~1e-4 per assertion


@pytest.fixture(scope="module")
def nominal(robotino):
    m = robotino.modes["nominal"]
    return m["Q_r1"], m["Q_r2"], m["Q_uMC"]


@pytest.fixture(scope="module")
def pdd(robotino, nominal):
    return pdd_filter(robotino.factors, *nominal, robotino.Psi, robotino.Sigma_ry)


def _loop_responses(f, Q_r1, Q_r2, Q_uMC, Psi, z):
    """Transfer matrices of r_PDD^a from (r_y, v, a_uMC with a_ryu = -Q_r2 a_uMC), by solving the
    configuration equations eq15-38 / eq16-32 / eq16-32a at each z (no use of Gamma's formula).

    Unknown w = [u; y]; r_u = [X Y] w, r_PD = Psi w, r_y = [-N_hat M_hat] w,
    r_u = u_MC^a - Q_uMC r_PD,  u_MC = Q_uMC (r_yu^a - Q_r2 v) + v,
    r_yu = Q_r1 r_y + Q_r2 r_u + r_PD,  r_yu^a = r_yu + a_ryu,  r_PDD^a = r_yu^a - (Q_r2 + Q_Psi) v.
    """
    F = {n: freqresp(getattr(f, n), z) for n in ("X", "Y", "M_hat", "N_hat", "M", "N")}
    q1, q2, qu, ps = (freqresp(G, z) for G in (Q_r1, Q_r2, Q_uMC, Psi))
    XY = np.concatenate([F["X"], F["Y"]], axis=2)
    NM = np.concatenate([-F["N_hat"], F["M_hat"]], axis=2)
    MN = np.concatenate([F["M"], F["N"]], axis=1)
    ku, ky = F["X"].shape[1], q1.shape[1]
    I_u = np.eye(ku)
    # eq1: (I - Q_uMC Q_r2) r_u = Q_uMC Q_r1 r_y + Q_uMC a_ryu + (I - Q_uMC Q_r2) v + a_uMC;  eq2: NM w = r_y.
    S = I_u - qu @ q2
    lhs = np.concatenate([S @ XY, NM], axis=1)
    a_ryu = -q2  # per unit a_uMC (eq-stealthy)
    rhs_ry = np.concatenate([qu @ q1, np.broadcast_to(np.eye(ky), q1.shape)], axis=1)
    rhs_v = np.concatenate([S, np.zeros((len(z), ky, ku))], axis=1)
    rhs_a = np.concatenate([qu @ a_ryu + I_u, np.zeros((len(z), ky, ku))], axis=1)
    out = []
    for rhs, direct, v_term in ((rhs_ry, q1, 0), (rhs_v, 0, 1), (rhs_a, a_ryu, 0)):
        w = np.linalg.solve(lhs, rhs)
        r = q2 @ XY @ w + ps @ w + direct - v_term * (q2 + ps @ MN)
        out.append(r)
    return out


def test_pdd_model_from_the_configuration_equations(robotino, nominal, pdd):
    # Gamma (r_PDD = Gamma r_y under H0), the exact removal of v by (Q_r2 + Q_Psi) v, and
    # r_PDD^a = Q_Psi a_uMC + Gamma r_y for additive stealthy attacks (eq-PFD3).
    _, z = unit_circle(robotino.dt, 60)
    G_ry, G_v, G_a = _loop_responses(robotino.factors, *nominal, robotino.Psi, z)
    scale = np.abs(G_ry).max()
    assert np.abs(freqresp(pdd_model(robotino.factors, *nominal, robotino.Psi), z) - G_ry).max() < 1e-10 * scale
    assert np.abs(freqresp(pdd.Gamma, z) - G_ry).max() < 1e-9 * scale
    assert np.abs(G_v).max() < 1e-10 * scale
    assert np.abs(freqresp(pdd.Q_Psi, z) - G_a).max() < 1e-10 * max(1.0, np.abs(G_a).max())


def test_pdd_post_filter_whitens(robotino, nominal, pdd):
    # Lyapunov check on the full (unreduced) Gamma, independent of the reduction used for R.
    full = pdd_model(robotino.factors, *nominal, robotino.Psi)
    assert whiteness_check(full, pdd.post_filter, robotino.Sigma_ry).max_error < 1e-8


def test_additive_stealthy_threshold(robotino, pdd):
    # Paper, "Detection of additive and multiplicative stealthy attacks": J_th = 11.3450.
    d = stealthy_additive_detector(pdd, robotino.far)
    assert d.dof == 3
    assert d.threshold == chi2_threshold(3, 0.01)
    assert d.threshold == pytest.approx(11.3450, abs=2e-4)


def test_pdd_chain_false_alarm_rates(robotino, nominal, pdd):
    # Time domain: r_y ~ N(0, Sigma_ry) through Gamma and R_PDD; the chi-square test per
    # sample and the GLR test on disjoint windows keep their false-alarm rates.
    rng = np.random.default_rng(7)
    runs, T, burn, N = 8, 6000, 200, 50
    Lc = np.linalg.cholesky(robotino.Sigma_ry)
    r_y = rng.standard_normal((runs, T, 3)) @ Lc.T
    full = pdd_model(robotino.factors, *nominal, robotino.Psi)
    rbar = lsim(pdd.post_filter, lsim(full, r_y))[:, burn:]
    J = chi2_statistic(rbar)
    hits, n = int((J > chi2_threshold(3, 0.01)).sum()), J.size
    assert abs(hits / n - 0.01) <= Z * math.sqrt(0.0099 / n)
    Jg = sliding_glr(rbar, N)[:, ::N]
    thr = glr_bartlett_threshold(3, N, 0.01)
    hits, n = int((Jg > thr).sum()), Jg.size
    assert abs(hits / n - 0.01) <= Z * math.sqrt(0.0099 / n)


# ---------------------------------------------------------------------------- GLR test


@settings(max_examples=20, deadline=None)
@given(seed=hst.integers(0, 2 ** 32 - 1), N=hst.integers(4, 60), k=hst.integers(1, 4))
def test_glr_statistic_equals_the_papers_form(seed, N, k):
    # Paper: J = N/2 ln(det Sigma / det Sigma_hat) + 1/2 sum r^T (Sigma^-1 - Sigma_hat^-1) r, Sigma = I.
    rng = np.random.default_rng(seed)
    r = rng.standard_normal((N, k)) * rng.uniform(0.3, 3.0)
    S = r.T @ r / N
    paper = 0.5 * N * np.log(1.0 / np.linalg.det(S)) + 0.5 * np.einsum(
        "ni,ij,nj->", r, np.eye(k) - np.linalg.inv(S), r)
    assert glr_statistic(r) == pytest.approx(paper, rel=1e-9, abs=1e-9)
    Q, _ = np.linalg.qr(rng.standard_normal((k, k)))
    assert glr_statistic(r @ Q.T) == pytest.approx(glr_statistic(r), rel=1e-9, abs=1e-9)


def test_sliding_glr_matches_windows():
    rng = np.random.default_rng(4)
    r = rng.standard_normal((2, 80, 3))
    N = 12
    ref = np.array([[glr_statistic(r[i, j:j + N]) for j in range(80 - N + 1)] for i in range(2)])
    np.testing.assert_allclose(sliding_glr(r, N), ref, rtol=1e-10)
    assert np.isinf(glr_statistic(r[0, :2]))


def test_glr_null_mean_and_bartlett_factor():
    rng = np.random.default_rng(17)
    for N in (10, 50):
        x = 2 * glr_null_samples_wishart(3, N, 200_000, rng)
        m = glr_null_mean(3, N)
        assert abs(x.mean() - m) <= Z * x.std() / math.sqrt(x.size)
    # Classical Bartlett factor 1 + (2k^2 + 3k - 1) / (6 N (k + 1)) agrees to O(N^-2).
    for N in (20, 50, 200):
        b = glr_null_mean(3, N) / 6
        assert abs(b - (1 + 26 / (24 * N))) < 5.0 / N ** 2


def test_glr_threshold_agrees_with_an_independent_simulation():
    # Issue 4 acceptance: calibrated threshold within 5 % of an independent simulation of the
    # statistic under H0 (direct simulation of N(0, I) windows, another seed; the calibration
    # draws by the Bartlett decomposition of the Wishart law); also
    # statistically consistent with it and with the Bartlett-adjusted asymptotic.
    cal = calibrate_glr(3, 50, 0.01, n_samples=100_000, seed=0)
    x = glr_null_samples_direct(3, 50, 200_000, np.random.default_rng(12345))
    q, _, se = quantile_with_ci(x, 0.99)
    assert abs(cal.threshold - q) <= 0.05 * q
    assert abs(cal.threshold - q) <= Z * math.hypot(cal.standard_error, se)
    assert abs(cal.threshold - cal.bartlett_threshold) <= Z * cal.standard_error
    assert cal.ci95[0] < cal.threshold < cal.ci95[1]
    assert cal.wilks_threshold == pytest.approx(0.5 * chi2_threshold(6, 0.01), rel=1e-15)
    assert cal.wilks_threshold < cal.bartlett_threshold


def test_quantile_interval_coverage():
    # The order-statistic interval covers the true quantile of a known law at about 95 %.
    rng = np.random.default_rng(21)
    true_q = -math.log(0.01)  # Exp(1), p = 0.99
    hits = 0
    trials = 400
    for _ in range(trials):
        _, (lo, hi), _ = quantile_with_ci(rng.exponential(size=5000), 0.99)
        hits += lo <= true_q <= hi
    assert abs(hits / trials - 0.95) <= Z * math.sqrt(0.95 * 0.05 / trials)


def test_calibration_rejects_bad_arguments():
    with pytest.raises(DesignError, match="window"):
        calibrate_glr(3, 3)
    with pytest.raises(DesignError, match="exceedances"):
        calibrate_glr(3, 50, 0.01, n_samples=5000)


def test_multiplicative_detector(robotino, pdd):
    d = stealthy_multiplicative_detector(pdd, robotino.far, 50, n_samples=20_000, seed=3)
    assert d.window == 50 and d.calibration.seed == 3
    assert d.threshold == calibrate_glr(3, 50, 0.01, n_samples=20_000, seed=3).threshold


@pytest.mark.slow
def test_glr_calibration_large():
    cal = calibrate_glr(3, 50, 0.01, n_samples=2_000_000, seed=1)
    x = glr_null_samples_direct(3, 50, 2_000_000, np.random.default_rng(2))
    q, _, se = quantile_with_ci(x, 0.99)
    assert abs(cal.threshold - q) <= Z * math.hypot(cal.standard_error, se)
    assert abs(cal.threshold - cal.bartlett_threshold) <= 0.01 * cal.bartlett_threshold


# ---------------------------------------------------------------------------- schedule


def test_paper_schedule():
    # Paper: 25 s period; regular 15 s, additive 5 s, multiplicative 5 s.
    s = DetectorSchedule()
    assert s.period == 25.0
    k = np.arange(0, 2500)  # 250 s at dt = 0.1 (sample times with rounding error)
    names = s.active(k * 0.1)
    for name, seconds in (("regular", 15), ("additive", 5), ("multiplicative", 5)):
        assert int((names == name).sum()) == 10 * 10 * seconds
    assert s.active(150 * 0.1) == "additive"
    assert s.active(199 * 0.1) == "additive"
    assert s.active(200 * 0.1) == "multiplicative"
    assert s.active(250 * 0.1) == "regular"
    assert s.switch_times(50.0) == [(0.0, "regular"), (15.0, "additive"), (20.0, "multiplicative"),
                                    (25.0, "regular"), (40.0, "additive"), (45.0, "multiplicative")]


def test_schedule_offset_and_validation():
    s = DetectorSchedule(phases=(("regular", 2.0), ("multiplicative", 1.0)), start=0.5)
    assert s.active(0.0) == "multiplicative"
    assert s.active(0.5) == "regular"
    assert s.switch_times(4.0) == [(0.0, "multiplicative"), (0.5, "regular"),
                                   (2.5, "multiplicative"), (3.5, "regular")]
    with pytest.raises(ValueError):
        DetectorSchedule(phases=(("regular", 0.0),))
