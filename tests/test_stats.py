"""Tests of cpsdesign.verification.stats (rate tests, Holm, power) against closed forms and seeded simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats as st

from cpsdesign.verification import stats as cs


def _pb_pmf(p) -> np.ndarray:
    """Exact Poisson-binomial pmf by repeated convolution (independent of the library)."""
    pmf = np.array([1.0])
    for pi in p:
        pmf = np.convolve(pmf, [1 - pi, pi])
    return pmf


# --- rate tests ---------------------------------------------------------------------------

def test_binomial_test_against_closed_form():
    """k = 3, n = 10, p = 0.1: Pr(K >= 3) = 1 - sum_{j<3} C(10, j) 0.1^j 0.9^(10-j)."""
    ref = 1 - sum(math.comb(10, j) * 0.1 ** j * 0.9 ** (10 - j) for j in range(3))
    assert cs.binomial_test(3, 10, 0.1, "greater") == pytest.approx(ref, rel=1e-12)
    at_3 = math.comb(10, 3) * 0.1 ** 3 * 0.9 ** 7
    assert cs.binomial_test(3, 10, 0.1, "less") == pytest.approx(1 - ref + at_3, rel=1e-12)
    # Two-sided: Pr(K=3) is larger than every pmf value from 4 on, so the p-value is the upper tail.
    assert cs.binomial_test(3, 10, 0.1) == pytest.approx(ref, rel=1e-12)
    with pytest.raises(ValueError, match="integer in"):
        cs.binomial_test(11, 10, 0.1)


def _pb_configurations(rng):
    """Hoeffding's extremal trial vectors (values 0, a, 1 only) and random heterogeneous ones."""
    for n in (3, 8, 15):
        for p_bar in (0.03, 0.2, 0.5, 0.85):
            for ones in range(n + 1):
                for zeros in range(n + 1 - ones):
                    rest = n - ones - zeros
                    a = (n * p_bar - ones) / rest if rest else None
                    if rest and 0 <= a <= 1:
                        yield np.array([1.0] * ones + [0.0] * zeros + [a] * rest)
    for _ in range(40):
        yield rng.uniform(0, 1, int(rng.integers(2, 40))) ** rng.choice([1, 4])


def test_poisson_binomial_pvalues_dominate_exact_tails():
    """Validity: p-value(k) >= exact Pr(K >= k) (greater) and >= Pr(K <= k) (less) for all k."""
    rng = np.random.default_rng(8)
    for p in _pb_configurations(rng):
        pmf = _pb_pmf(p)
        upper, lower = np.cumsum(pmf[::-1])[::-1], np.cumsum(pmf)
        for k in range(p.size + 1):
            assert cs.poisson_binomial_test(k, p, alternative="greater") >= upper[k] - 1e-12
            assert cs.poisson_binomial_test(k, p, alternative="less") >= lower[k] - 1e-12
            assert cs.poisson_binomial_test(k, p) >= min(1.0, 2 * min(upper[k], lower[k])) - 1e-12


def test_poisson_binomial_size_by_simulation():
    """Seeded: heterogeneous p_i in [0, 0.02] over 3000 trials; Pr(p <= a) must not exceed a."""
    rng = np.random.default_rng(99)
    p = rng.uniform(0, 0.02, 3000) ** 1.5 / 0.02 ** 0.5
    K = (rng.random((4000, p.size)) < p).sum(axis=1)
    values, counts = np.unique(K, return_counts=True)
    pv = {int(v): cs.poisson_binomial_test(int(v), p) for v in values}
    for a in (0.01, 0.05, 0.2):
        rejections = int(sum(c for v, c in zip(values, counts) if pv[int(v)] <= a))
        assert cs.clopper_pearson(rejections, K.size, 1e-4).lower <= a
    grouped = cs.poisson_binomial_test(40, [0.01, 0.02], counts=[1000, 1000], alternative="greater")
    expanded = cs.poisson_binomial_test(40, [0.01] * 1000 + [0.02] * 1000, alternative="greater")
    assert grouped == pytest.approx(expanded, rel=1e-12)


def test_clopper_pearson_solves_its_defining_equations():
    k, n, a = 7, 50, 1e-3
    ci = cs.clopper_pearson(k, n, a)
    assert st.binom.sf(k - 1, n, ci.lower) == pytest.approx(a / 2, rel=1e-9)
    assert st.binom.cdf(k, n, ci.upper) == pytest.approx(a / 2, rel=1e-9)
    assert cs.clopper_pearson(0, n, a).lower == 0.0 and cs.clopper_pearson(n, n, a).upper == 1.0
    # Exact coverage at a few true p: sum of pmf over the k whose interval contains p.
    for p in (0.01, 0.13, 0.5):
        cover = sum(st.binom.pmf(j, n, p) for j in range(n + 1)
                    if cs.clopper_pearson(j, n, 0.05).lower <= p <= cs.clopper_pearson(j, n, 0.05).upper)
        assert cover >= 0.95
    with pytest.raises(ValueError, match="miss probability"):
        cs.clopper_pearson(3, 10, 0.95)


def test_fisher_two_proportion_against_hypergeometric_sum():
    """One-sided p-value = sum_{j >= k1} C(K, j) C(N - K, n1 - j) / C(N, n1) (hand formula)."""
    k1, n1, k2, n2 = 9, 40, 3, 50
    K, N = k1 + k2, n1 + n2
    ref = sum(math.comb(K, j) * math.comb(N - K, n1 - j)
              for j in range(k1, min(K, n1) + 1)) / math.comb(N, n1)
    assert cs.two_proportion_test(k1, n1, k2, n2, "greater") == pytest.approx(ref, rel=1e-10)


@pytest.mark.parametrize("profile", ["binomial", "heterogeneous"])
def test_fisher_size_is_at_most_nominal(profile):
    """Exact size over all (k1, k2): i.i.d. trials (theorem) and a time-varying alarm profile
    repeated over runs (the Monte Carlo situation; under-dispersed counts)."""
    rng = np.random.default_rng(4)
    prof = np.full(12, 0.15) if profile == "binomial" else rng.uniform(0, 1, 12) ** 3
    f1, f2 = _pb_pmf(np.tile(prof, 2)), _pb_pmf(np.tile(prof, 3))
    n1, n2 = f1.size - 1, f2.size - 1
    pv = np.array([[cs.two_proportion_test(i, n1, j, n2) for j in range(n2 + 1)] for i in range(n1 + 1)])
    for a in (0.01, 0.05, 0.2):
        assert float(np.sum(np.outer(f1, f2)[pv <= a])) <= a


# --- Holm ---------------------------------------------------------------------------------

def test_holm_hand_worked_example():
    """p = (0.01, 0.04, 0.03, 0.005), alpha = 0.05. Sorted: 0.005 <= 0.05/4 rejects,
    0.01 <= 0.05/3 rejects, 0.03 > 0.05/2 stops. Adjusted: 0.02, 0.03, max(0.03, 0.06),
    max(0.06, 0.04) in rank order."""
    r = cs.holm([0.01, 0.04, 0.03, 0.005], 0.05)
    assert r.rejected == (True, False, False, True)
    assert r.levels == pytest.approx((0.05 / 3, 0.05, 0.05 / 2, 0.05 / 4))
    assert r.adjusted == pytest.approx((0.03, 0.06, 0.06, 0.02))
    assert r.any_rejected
    # Step-down stops at the first failure even though 0.045 <= 0.05 on its own.
    assert cs.holm([0.02, 0.04, 0.045], 0.05).rejected == (False, False, False)
    assert cs.holm([0.01, 0.01], 0.05).levels == (0.025, 0.05)
    assert cs.holm([], 0.05).rejected == ()
    with pytest.raises(ValueError, match="probabilities in"):
        cs.holm([0.1, 1.5], 0.05)


def test_holm_family_wise_error_by_simulation():
    """Seeded: 6 true nulls with uniform p-values; Pr(any rejection) <= alpha (CP bound)."""
    P = np.random.default_rng(7).random((20_000, 6))
    hits = sum(cs.holm(row, 0.1).any_rejected for row in P)
    assert cs.clopper_pearson(hits, P.shape[0], 1e-4).lower <= 0.1


# --- power and sample size ----------------------------------------------------------------

def test_acceptance_region_matches_brute_force():
    for n, p0, a, alt in [(60, 0.1, 0.01, "two-sided"), (200, 0.003, 1e-3, "two-sided"),
                          (45, 0.5, 0.05, "greater"), (80, 0.7, 0.02, "less"), (30, 0.0, 0.01, "two-sided")]:
        r = cs.binomial_acceptance(n, p0, a, alt)
        acc = [k for k in range(n + 1) if st.binomtest(k, n, p0, alternative=alt).pvalue > a]
        assert (r.lower, r.upper) == (min(acc), max(acc)) and len(acc) == r.upper - r.lower + 1


def test_sample_size_against_normal_approximation():
    """n ~ ((z_{1-a/2} sqrt(p0 q0) + z_pow sqrt(p1 q1)) / (p1 - p0))^2 (normal approximation,
    relative error O(1/sqrt(n p0 q0)); here n p0 q0 ~ 1000 and 800, so within 5%)."""
    for p0, p1, a in [(0.05, 0.06, 1e-4), (0.5, 0.53, 1e-3)]:
        n = cs.binomial_sample_size(p0, p1, a, power=0.99)
        z_a, z_b = st.norm.isf(a / 2), st.norm.ppf(0.99)
        approx = ((z_a * math.sqrt(p0 * (1 - p0)) + z_b * math.sqrt(p1 * (1 - p1))) / (p1 - p0)) ** 2
        assert abs(n / approx - 1) < 0.05
        assert cs.binomial_power(n, p0, p1, a) >= 0.99 > cs.binomial_power(n - 1, p0, p1, a)


def test_power_by_seeded_simulation():
    """Rejection frequency of scipy's binomtest on Bin(n, p1) draws vs binomial_power."""
    n, p0, p1, a = 2000, 0.02, 0.03, 1e-3
    power = cs.binomial_power(n, p0, p1, a)
    K = np.random.default_rng(12).binomial(n, p1, 20_000)
    values, counts = np.unique(K, return_counts=True)
    rejected = sum(c for v, c in zip(values, counts) if st.binomtest(int(v), n, p0).pvalue <= a)
    ci = cs.clopper_pearson(int(rejected), K.size, 1e-6)
    assert ci.lower <= power <= ci.upper
    with pytest.raises(ValueError, match="can tell from"):
        cs.binomial_sample_size(0.1, 0.1, 1e-3)


def test_sign_flip_test_exact_for_small_samples():
    # n = 4: all 16 sign patterns of (1, 2, 3, 4); |sum| >= 10 only for the all-plus and all-minus
    # patterns, so the exact p-value is 2/16; the Monte Carlo estimate converges to it.
    p = cs.sign_flip_test([1.0, 2.0, 3.0, 4.0], np.random.default_rng(0), 200_000)
    assert p == pytest.approx(2 / 16, abs=0.005)
    # all-zero differences are no evidence at all
    assert cs.sign_flip_test(np.zeros(10), np.random.default_rng(0), 1000) == 1.0


def test_sign_flip_test_size_under_a_skewed_symmetric_null():
    # Differences of two i.i.d. exponentials are symmetric but heavy-tailed: the randomization test's
    # rejection rate at 0.05 stays within the exact binomial 99.9 % band of 0.05 over 1000 samples.
    rng = np.random.default_rng(1)
    ps = np.array([cs.sign_flip_test(rng.exponential(size=30) - rng.exponential(size=30), rng, 999)
                   for _ in range(1000)])
    lo, hi = st.binom.ppf([0.0005, 0.9995], 1000, 0.05)
    assert lo <= np.count_nonzero(ps <= 0.05) <= hi


def test_sign_flip_test_rejects_a_shift_and_bad_input():
    rng = np.random.default_rng(2)
    assert cs.sign_flip_test(rng.normal(0.6, 1.0, 100), rng) < 1e-4
    with pytest.raises(ValueError, match="differences"):
        cs.sign_flip_test([1.0, np.nan], rng)


# --- degenerate data: zero variance, all-equal outcomes, rates at 0 and 1, one run (issue 24 item 5) -----------

from hypothesis import given, settings, strategies as hs

_unit = hs.floats(0.0, 1.0, allow_nan=False)
_edge = hs.sampled_from([0.0, 1.0, 1 - 1e-12, 1e-12, 0.5])


def _finite_p(p: float) -> bool:
    return isinstance(p, float) and math.isfinite(p) and 0.0 <= p <= 1.0


def test_all_ones_against_a_prediction_of_one_minus_1e_12_passes():
    """Issue 24's unseen plant: every run's rate exactly 1 against the predicted 0.99999999999863 (zero variance of the
    rates; the per-run predictions may differ in the 13th digit). Hoeffding's bound: exp(-n KL(1 || mu)) = mu^n ~ 1."""
    for pred in (np.full(100, 0.99999999999863), 1 - np.linspace(1e-12, 2e-12, 100)):
        assert cs.mean_test(np.ones(100), pred) == 1.0
    # one run (verify --runs 1 on the robotino: 0.925373 measured vs 0.929349 predicted)
    assert cs.mean_test([0.925373], [0.929349]) == 1.0


def test_bounded_mean_test_closed_form_and_impossible_outcomes():
    """exp(-n KL(q || mu)): 10 runs at 0.2 vs 0.5 give 2 * exp(-10 (0.2 ln 0.4 + 0.8 ln 1.6)) two-sided."""
    kl = 0.2 * math.log(0.2 / 0.5) + 0.8 * math.log(0.8 / 0.5)
    assert cs.bounded_mean_test(np.full(10, 0.2), 0.5) == pytest.approx(2 * math.exp(-10 * kl), rel=1e-12)
    assert cs.bounded_mean_test(np.full(10, 0.2), 0.5, alternative="less") == pytest.approx(math.exp(-10 * kl))
    assert cs.bounded_mean_test(np.full(10, 0.2), 0.5, alternative="greater") == 1.0
    # a mean at a bound with a value off it cannot happen under H0; all zeros against 0.9: 2 * 0.1^100
    assert cs.bounded_mean_test([0.5], 1.0) == 0.0 and cs.bounded_mean_test([0.0], 0.0) == 1.0
    assert cs.mean_test(np.zeros(100), 0.9) == pytest.approx(4 * 0.1 ** 100, rel=1e-9)
    # the moving-target scale [-1, 1], one-sided: 50 runs all at -0.3 -> 2 * exp(-50 KL(0.35 || 0.5))
    kl = 0.35 * math.log(0.35 / 0.5) + 0.65 * math.log(0.65 / 0.5)
    assert cs.mean_test(np.full(50, -0.3), 0.0, -1.0, 1.0, "less") == pytest.approx(2 * math.exp(-50 * kl))


def test_mean_test_is_the_doubled_t_test_where_the_rates_vary():
    x = np.array([0.2, 0.4, 0.35, 0.3, 0.25])
    t = st.ttest_1samp(x - 0.3, 0.0).pvalue
    assert cs.mean_test(x, 0.3) == pytest.approx(min(1.0, 2 * t), rel=1e-12)


def test_mean_test_level_on_zero_variance_data_is_controlled():
    """Rates that are exactly 1 with probability 1 - 1e-3 per run (mean 0.999), 20 runs, 20000 seeded repetitions:
    the rejection rate at level 0.01 stays below it (the t-test on these data rejects whenever one run is < 1)."""
    rng = np.random.default_rng(7)
    x = np.where(rng.random((20000, 20)) < 1e-3, 0.0, 1.0)
    p = np.array([cs.mean_test(row, 0.999) for row in x])
    assert np.mean(p <= 0.01) <= 0.01


@settings(max_examples=200, deadline=None)
@given(hs.integers(1, 50), _edge, _edge, hs.sampled_from(["two-sided", "greater", "less"]))
def test_mean_tests_on_all_equal_values_are_finite_and_exact(n, value, mean, alternative):
    for f in (cs.mean_test, cs.bounded_mean_test):
        p = f(np.full(n, value), np.full(n, mean), alternative=alternative)
        assert _finite_p(p)
        if value == mean:
            assert p == 1.0  # all equal to the prediction: never rejected
        elif {value, mean} == {0.0, 1.0} or mean in (0.0, 1.0):
            assert p == 0.0 or (alternative == "greater" and value < mean) or (alternative == "less" and value > mean)


@settings(max_examples=200, deadline=None)
@given(hs.lists(_unit, min_size=1, max_size=30), _unit, hs.sampled_from(["two-sided", "greater", "less"]))
def test_mean_test_is_finite_for_any_rates(values, mean, alternative):
    assert _finite_p(cs.mean_test(values, mean, alternative=alternative))


@settings(max_examples=200, deadline=None)
@given(hs.integers(1, 200), hs.data())
def test_count_tests_at_rates_zero_and_one(n, data):
    """Binomial, Poisson-binomial, Fisher, Clopper-Pearson at k in {0, n} and p in {0, 1}: finite, exact verdicts."""
    k = data.draw(hs.sampled_from([0, n, data.draw(hs.integers(0, n))]))
    p = data.draw(_edge)
    for alt in ("two-sided", "greater", "less"):
        pb = cs.binomial_test(k, n, p, alt)
        pp = cs.poisson_binomial_test(k, [p], [n], alt)
        assert _finite_p(pb) and _finite_p(pp)
        if p in (0.0, 1.0):  # a deterministic count: p-value 1 at k = n p, 0 elsewhere (both tests)
            assert pb == pp == (1.0 if k == n * p else 0.0) or alt != "two-sided"
    k2 = data.draw(hs.sampled_from([0, n]))
    assert _finite_p(cs.two_proportion_test(k, n, k2, n))
    assert cs.two_proportion_test(k, n, k, n) == 1.0
    ci = cs.clopper_pearson(k, n, 1e-3)
    assert 0.0 <= ci.lower <= k / n <= ci.upper <= 1.0


@settings(max_examples=50, deadline=None)
@given(hs.integers(1, 30), hs.sampled_from([0.0, 0.25, -1.0]))
def test_sign_flip_on_all_equal_differences(n, d):
    """All-zero differences (both rates 1 in every run): p = 1; equal nonzero ones: about 2^(1 - n); one run: 1."""
    p = cs.sign_flip_test(np.full(n, d), np.random.default_rng(0), n_flips=4000)
    assert _finite_p(p)
    if d == 0.0 or n == 1:
        assert p == 1.0
    elif n >= 12:
        assert p < 0.01


def test_robust_measured_rate_with_no_alarm_or_one_run_is_decided():
    """robust.far_measured: no alarm in any of 5 runs (se 0) against a member's predicted 1e-6, and one run (se
    infinite) at 0.012 against 0.01, pass with finite p-values (before: p = 0, and NaN from t with 0 dof)."""
    from cpsdesign.verification.robust import DetectorRate, _rate_claims

    for measured, predicted, runs, se in ((0.0, 1e-6, 5, 0.0), (0.012, 0.01, 1, math.inf), (0.0, 0.0, 3, 0.0)):
        r = DetectorRate("attack", "nominal", 9.2, 0.01, (0.009, 0.011), predicted, measured, (measured, measured),
                         0, 1000 * runs, runs)
        claim = _rate_claims(r, se)[-1]
        assert _finite_p(claim.p_value) and claim.p_value == 1.0


@pytest.mark.parametrize("q, hits, expected", [(1.0, 10, 1.0), (1.0, 9, 0.0), (1 - 1e-16, 10, 1.0), (0.0, 0, 1.0),
                                               (1e-16, 1, 5e-15)])
def test_delay_claim_at_rounding_level_probabilities(q, hits, expected):
    """A predicted first-alarm probability within 1e-15 of 0 or 1: the exact one-sided binomial tail toward the
    unlikely side (10 runs, 5 samples of 1e-16 each: q = 5e-16 and one hit, Pr(H >= 1) = 1 - (1 - q)^10 = 5e-15 up to
    the rounding of 1 - 1e-16)."""
    from cpsdesign.verification.montecarlo.detection import delay_claim

    p = np.full(5, q)
    alarms = np.zeros((10, 5), bool)
    alarms[:hits, 0] = True
    claim = delay_claim("x", "scenario", "x", alarms, p, 0, 5, 0.1)
    assert _finite_p(claim.p_value) and claim.p_value == pytest.approx(expected, rel=0.2, abs=1e-300)
