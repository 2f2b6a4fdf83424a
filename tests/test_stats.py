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
