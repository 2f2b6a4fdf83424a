"""Rate tests behind ``cpsdesign verify``: binomial and Fisher tests, Holm, power and sample size.

Counts are tested by exact binomial tests (for known heterogeneous trial probabilities, by
a conservative binomial test after Hoeffding 1956), two rates by Fisher's exact test, a
family of claims by Holm's (1979) step-down procedure; sample sizes come from the exact
power of the binomial test. The trial probabilities themselves (alarm rates of chi-square
detectors) come from :mod:`cpsdesign.verification.quadform`. Deterministic; uses only numpy and scipy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.stats as st


__all__ = [
    "AcceptanceRegion", "HolmResult", "ConfidenceInterval", "binomial_acceptance", "binomial_power",
    "binomial_sample_size", "binomial_test", "bounded_mean_test", "clopper_pearson", "holm", "mean_test",
    "poisson_binomial_test", "sign_flip_test", "two_proportion_test",
]

_ALTERNATIVES = ("two-sided", "greater", "less")


def _bad(name: str, expected: str, found) -> ValueError:
    return ValueError(f"{name}: expected {expected}; found {found!r}")


# --- Rate tests ---

def _check_count(k, n, name: str = "k") -> tuple[int, int]:
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise _bad("n", "an integer >= 1", n)
    if not (isinstance(k, (int, np.integer)) and 0 <= k <= n):
        raise _bad(name, f"an integer in [0, {n}]", k)
    return int(k), int(n)


def _check_prob(p, name: str, *, open_: bool = False) -> float:
    ok = isinstance(p, (int, float, np.floating, np.integer)) and (0 < p < 1 if open_ else 0 <= p <= 1)
    if not ok:
        raise _bad(name, "a probability in " + ("(0, 1)" if open_ else "[0, 1]"), p)
    return float(p)


def _check_alternative(alternative: str) -> None:
    if alternative not in _ALTERNATIVES:
        raise _bad("alternative", f"one of {_ALTERNATIVES}", alternative)


def binomial_test(k: int, n: int, p: float, alternative: str = "two-sided") -> float:
    """Exact p-value of ``H0: K ~ Binomial(n, p)`` for the observed count ``k``.

    ``"greater"``: ``Pr(K >= k)``; ``"less"``: ``Pr(K <= k)``; ``"two-sided"``: the total
    probability of the counts no more likely than ``k`` (``scipy.stats.binomtest``).
    """
    k, n = _check_count(k, n)
    _check_alternative(alternative)
    return float(st.binomtest(k, n, _check_prob(p, "p"), alternative=alternative).pvalue)


def poisson_binomial_test(k: int, probabilities, counts=None, alternative: str = "two-sided") -> float:
    """Conservative p-value for ``K = sum_i B_i``, independent ``B_i ~ Bernoulli(p_i)``, known ``p_i``.

    With ``n`` trials of mean ``m = sum_i p_i`` and ``p_bar = m / n``, Hoeffding (1956,
    Theorem 4) shows that the binomial law with the same mean is the least concentrated:
    ``Pr(K >= k) <= Pr(Bin(n, p_bar) >= k)`` for ``k >= m + 1`` and
    ``Pr(K <= k) <= Pr(Bin(n, p_bar) <= k)`` for ``k <= m - 1``. Closer to the mean, Markov's
    inequality bounds the tails instead: ``Pr(K >= k) <= m / k`` and
    ``Pr(K <= k) <= (n - m) / (n - k)``. Each one-sided p-value is therefore a valid upper
    bound of the exact tail probability, so ``Pr(pvalue <= a) <= a`` under ``H0`` for every
    ``a``; the two-sided p-value is twice the smaller one (union bound), capped at 1.

    ``probabilities[i]`` is the success probability of ``counts[i]`` trials (default one
    each); ``k`` is the observed number of successes.
    """
    p = np.asarray(probabilities, float).ravel()
    c = np.ones(p.size, dtype=np.int64) if counts is None else np.asarray(counts).ravel()
    if p.size == 0 or c.shape != p.shape or np.any((p < 0) | (p > 1)) or not np.all(np.isfinite(p)):
        raise _bad("probabilities", "a nonempty array of probabilities, one per count", p.shape)
    if not (np.issubdtype(c.dtype, np.integer) and np.all(c >= 0) and c.sum() >= 1):
        raise _bad("counts", "nonnegative integers with a positive sum", c)
    n = int(c.sum())
    k, n = _check_count(k, n)
    _check_alternative(alternative)
    m = float(np.dot(c, p))
    p_bar = min(1.0, m / n)
    upper = 1.0 if k == 0 else float(st.binom.sf(k - 1, n, p_bar)) if k >= m + 1 else min(1.0, m / k)
    lower = (1.0 if k == n else float(st.binom.cdf(k, n, p_bar)) if k <= m - 1
             else min(1.0, (n - m) / (n - k)))
    return {"greater": upper, "less": lower}.get(alternative, min(1.0, 2 * min(upper, lower)))


@dataclass(frozen=True)
class ConfidenceInterval:
    """A confidence interval ``[lower, upper]`` of coverage ``1 - level``."""

    lower: float
    upper: float
    level: float


def clopper_pearson(k: int, n: int, level: float) -> ConfidenceInterval:
    """Clopper-Pearson (1934) interval for a binomial proportion, coverage ``>= 1 - level``.

    ``lower`` solves ``Pr(Bin(n, lower) >= k) = level / 2`` (``0`` for ``k = 0``) and
    ``upper`` solves ``Pr(Bin(n, upper) <= k) = level / 2`` (``1`` for ``k = n``), through
    the beta quantiles ``Beta_{level/2}(k, n - k + 1)`` and ``Beta_{1 - level/2}(k + 1, n - k)``.
    ``level`` is the miss probability (e.g. ``1e-3``), not the coverage.
    """
    k, n = _check_count(k, n)
    a = _check_prob(level, "level", open_=True)
    if a > 0.5:
        raise _bad("level", "a miss probability <= 0.5 (the coverage is 1 - level)", level)
    lo = 0.0 if k == 0 else float(st.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(st.beta.isf(a / 2, k + 1, n - k))
    return ConfidenceInterval(lo, hi, a)


def two_proportion_test(k1: int, n1: int, k2: int, n2: int, alternative: str = "two-sided") -> float:
    """Fisher's exact conditional p-value of ``H0: p1 = p2`` for ``k1 / n1`` against ``k2 / n2``.

    Conditional on the total ``k1 + k2`` the first count is hypergeometric under ``H0``, so
    the test has level at most the nominal one for every common ``p`` (two independent
    binomial samples, e.g. a measured rate and a model Monte Carlo rate with its own
    sampling error). ``"greater"`` tests ``p1 > p2``. The exactness assumes i.i.d. trials
    within each sample; Monte Carlo counts over time-varying alarm probabilities are less
    dispersed than binomial, which makes the test conservative in practice but is not
    covered by the exact argument.
    """
    k1, n1 = _check_count(k1, n1, "k1")
    k2, n2 = _check_count(k2, n2, "k2")
    _check_alternative(alternative)
    table = [[k1, n1 - k1], [k2, n2 - k2]]
    return float(st.fisher_exact(table, alternative=alternative).pvalue)


def sign_flip_test(differences, rng: np.random.Generator, n_flips: int = 200_000) -> float:
    """Two-sided randomization p-value of ``H0``: the ``differences`` are independent and each symmetric about 0.

    The statistic is ``|sum d_i|``; under ``H0`` every sign pattern is equally likely given the
    ``|d_i|``, so ``p = (1 + #{|sum s_i d_i| >= |sum d_i|}) / (n_flips + 1)`` over ``n_flips`` random
    sign patterns ``s`` is a valid p-value (level at most the nominal one for every sample size and
    every symmetric law; Monte Carlo resolution ``1 / (n_flips + 1)``). Paired differences of two
    samples that are identically distributed under ``H0`` (a measured per-run rate and a model's
    simulation of the same run) are symmetric, so the test is exact for them, unlike a t-test, whose
    tails are only asymptotically right for skewed per-run rates.
    """
    d = np.asarray(differences, dtype=float).ravel()
    if d.size == 0 or not np.all(np.isfinite(d)):
        raise _bad("differences", "a non-empty array of finite numbers", d)
    n_flips = int(n_flips)
    if n_flips < 1:
        raise _bad("n_flips", "a positive integer", n_flips)
    observed = abs(float(d.sum()))
    tol = 1e-12 * max(float(np.abs(d).sum()), 1e-300)
    count, chunk = 0, max(1, min(n_flips, 2_000_000 // max(d.size, 1)))
    done = 0
    while done < n_flips:
        m = min(chunk, n_flips - done)
        signs = rng.integers(0, 2, size=(m, d.size), dtype=np.int8) * 2 - 1
        count += int(np.count_nonzero(np.abs(signs @ d) >= observed - tol))
        done += m
    return (1.0 + count) / (n_flips + 1.0)


def _kl_bernoulli(q: float, p: float) -> float:
    """``KL(q || p) = q ln(q / p) + (1 - q) ln((1 - q) / (1 - p))`` with ``0 ln 0 = 0`` (``inf`` off the support)."""
    def term(a: float, b: float) -> float:
        if a <= 0.0:
            return 0.0
        return math.inf if b <= 0.0 else a * math.log(a / b)
    return term(q, p) + term(1.0 - q, 1.0 - p)


def _mean_sample(values, means, lower: float, upper: float) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(values, dtype=float).ravel()
    mu = np.broadcast_to(np.asarray(means, dtype=float), x.shape) if x.size else np.asarray(means, float)
    if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
        raise _bad("lower, upper", "finite bounds with lower < upper", (lower, upper))
    if x.size == 0 or not np.all(np.isfinite(x)) or np.any((x < lower) | (x > upper)):
        raise _bad("values", f"a non-empty array of numbers in [{lower:g}, {upper:g}]", x)
    if not np.all(np.isfinite(mu)) or np.any((mu < lower) | (mu > upper)):
        raise _bad("means", f"numbers in [{lower:g}, {upper:g}], one or one per value", means)
    return x, np.array(mu, dtype=float)


def bounded_mean_test(values, means, lower: float = 0.0, upper: float = 1.0,
                      alternative: str = "two-sided") -> float:
    """Exact (conservative) p-value of ``H0``: independent ``X_i`` in ``[lower, upper]`` with ``E X_i = means[i]``.

    On the unit scale (``(x - lower) / (upper - lower)``), with ``n`` values of mean ``q`` and
    ``mu`` the mean of the ``means``, Hoeffding (1963, Theorem 1, in its relative-entropy form)
    bounds ``Pr(mean >= q) <= exp(-n KL(q || mu))`` for ``q >= mu`` and ``Pr(mean <= q) <=
    exp(-n KL(q || mu))`` for ``q <= mu``, for any laws on the interval (not identically
    distributed, any variance, also degenerate). ``"greater"`` / ``"less"`` return that bound on
    the upper / lower tail (1 on the other side; a one-sided ``H0`` ``E >= means`` or ``E <= means``
    has its largest tail at the boundary, so the bound holds for it too); ``"two-sided"``
    twice the smaller one, capped at 1. Defined for one value, all-equal values and means at the
    bounds (a mean at a bound with a value off it has p-value 0: impossible under ``H0``).
    """
    _check_alternative(alternative)
    x, mu = _mean_sample(values, means, lower, upper)
    w = upper - lower
    q = min(1.0, max(0.0, float((x.mean() - lower) / w)))
    m = min(1.0, max(0.0, float((mu.mean() - lower) / w)))
    bound = 1.0 if q == m else min(1.0, math.exp(-x.size * _kl_bernoulli(q, m)))
    upper_tail = bound if q > m else 1.0
    lower_tail = bound if q < m else 1.0
    return {"greater": upper_tail, "less": lower_tail}.get(alternative, min(1.0, 2 * min(upper_tail, lower_tail)))


def mean_test(values, means, lower: float = 0.0, upper: float = 1.0, alternative: str = "two-sided") -> float:
    """p-value of ``H0``: independent per-run ``values`` in ``[lower, upper]`` with ``E values[i] = means[i]``.

    Two branches, chosen by the data: with at least two values that are not all equal and
    differences ``values - means`` of positive sample variance, the one-sample t-test of the
    differences (asymptotic in the number of values); otherwise (one value, or all values equal:
    every rate 0 or 1, say, where the t statistic divides by a zero or meaningless variance) the
    exact bound :func:`bounded_mean_test`. The returned p-value is twice the branch's, capped at
    1 (a union bound over the two branches), so ``Pr(p <= a) <= a`` under ``H0`` whichever branch
    the data choose (with the t-test's level as accurate as its asymptotics). Always finite in
    ``[0, 1]``.
    """
    _check_alternative(alternative)
    x, mu = _mean_sample(values, means, lower, upper)
    d = x - mu
    if x.size >= 2 and np.ptp(x) > 0 and float(np.var(d, ddof=1)) > 0:
        p = float(st.ttest_1samp(d, 0.0, alternative=alternative).pvalue)
        if not math.isfinite(p):  # a variance below floating-point resolution of the mean
            p = bounded_mean_test(x, mu, lower, upper, alternative)
    else:
        p = bounded_mean_test(x, mu, lower, upper, alternative)
    return min(1.0, 2.0 * p)


# --- Family-wise error control ---

@dataclass(frozen=True)
class HolmResult:
    """Outcome of Holm's step-down procedure, every tuple in the order of the input claims.

    ``levels[i] = family_level / (m - r + 1)`` for the claim of rank ``r`` (ascending
    p-value, ties in input order) is the level it is compared with; ``adjusted`` holds the
    Holm-adjusted p-values ``max_{s <= r} min(1, (m - s + 1) p_(s))``; equivalently, a claim
    is rejected when its adjusted p-value is at most ``family_level``.
    """

    pvalues: tuple[float, ...]
    family_level: float
    levels: tuple[float, ...]
    adjusted: tuple[float, ...]
    rejected: tuple[bool, ...]

    @property
    def any_rejected(self) -> bool:
        return any(self.rejected)


def holm(pvalues, family_level: float) -> HolmResult:
    """Holm's (1979) step-down procedure at family-wise error rate ``family_level``.

    Sort ``p_(1) <= ... <= p_(m)``; reject ``H_(1), ..., H_(r-1)`` where ``r`` is the first
    rank with ``p_(r) > family_level / (m - r + 1)``, and keep all hypotheses from ``r`` on.
    The probability of rejecting at least one true hypothesis is at most ``family_level``
    for any dependence between the tests. A claim rejected by Bonferroni
    (``p <= family_level / m``) is rejected by Holm, so sample sizes planned for power at
    ``family_level / m`` keep that power here.
    """
    p = np.asarray(pvalues, float).ravel()
    a = _check_prob(family_level, "family_level", open_=True)
    if np.any(~np.isfinite(p)) or np.any((p < 0) | (p > 1)):
        raise _bad("pvalues", "probabilities in [0, 1]", p)
    m = p.size
    order = np.argsort(p, kind="stable")
    divisors = m - np.arange(m)
    levels, adjusted, rejected = np.empty(m), np.empty(m), np.zeros(m, dtype=bool)
    levels[order] = a / divisors
    adjusted[order] = np.maximum.accumulate(np.minimum(1.0, divisors * p[order])) if m else []
    fails = np.flatnonzero(p[order] > a / divisors)
    rejected[order[: fails[0] if fails.size else m]] = True
    return HolmResult(tuple(map(float, p)), a, tuple(map(float, levels)),
                      tuple(map(float, adjusted)), tuple(map(bool, rejected)))


# --- Power and sample size ---

@dataclass(frozen=True)
class AcceptanceRegion:
    """Counts ``lower <= k <= upper`` that the exact binomial test at ``level`` accepts."""

    n: int
    p0: float
    level: float
    alternative: str
    lower: int
    upper: int


def _first(pred, lo: int, hi: int) -> int:
    """Smallest integer in ``[lo, hi]`` where the monotone ``pred`` holds (``hi + 1`` if none)."""
    if lo > hi or not pred(hi):
        return hi + 1
    while lo < hi:
        mid = (lo + hi) // 2
        if pred(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


def binomial_acceptance(n: int, p0: float, level: float, alternative: str = "two-sided") -> AcceptanceRegion:
    """Acceptance region of :func:`binomial_test` (``p <= level`` rejects) for ``n`` trials.

    Each one-sided p-value is monotone in ``k`` and the two-sided one decreases away from
    ``n p0`` on either side, so the rejections are ``k < lower`` and ``k > upper``; both ends
    are found by bisection on scipy's p-value, so the region is exactly that of the test.
    """
    _, n = _check_count(0, n)
    p0 = _check_prob(p0, "p0")
    a = _check_prob(level, "level", open_=True)
    _check_alternative(alternative)
    pv = lambda k: st.binomtest(int(k), n, p0, alternative=alternative).pvalue
    two = alternative == "two-sided"
    upper, lower = n, 0
    if alternative != "less":
        start = math.floor(n * p0) + 1 if two else 0
        upper = _first(lambda k: pv(k) <= a, start, n) - 1
    if alternative != "greater":
        stop = math.ceil(n * p0) - 1 if two else n
        lower = _first(lambda k: pv(k) > a, 0, stop)
    return AcceptanceRegion(n, p0, a, alternative, int(lower), int(upper))


def binomial_power(n: int, p0: float, p1: float, level: float, alternative: str = "two-sided") -> float:
    """``Pr_{p1}(reject H0: p = p0)`` for the exact binomial test at ``level`` with ``n`` trials."""
    region = binomial_acceptance(n, p0, level, alternative)
    p1 = _check_prob(p1, "p1")
    return float(st.binom.cdf(region.lower - 1, n, p1) + st.binom.sf(region.upper, n, p1))


def binomial_sample_size(p0: float, p1: float, level: float, power: float = 0.99,
                         alternative: str = "two-sided", n_max: int = 10**9) -> int:
    """Number of trials ``n`` with ``binomial_power(n, p0, p1, level) >= power``.

    The exact power is not monotone in ``n`` (the discreteness of the rejection region gives
    it a saw-tooth shape), so the search brackets the crossing around the normal
    approximation ``n ~ ((z_{1-a/2} sqrt(p0 q0) + z_power sqrt(p1 q1)) / (p1 - p0))^2`` by
    doubling and halving and bisects it: the result has the requested power and ``n - 1``
    has not. A caller that uses more trials than returned (e.g. rounded up to whole Monte
    Carlo runs) should recheck with :func:`binomial_power`. Raises ValueError for
    ``p0 == p1`` (or ``p1`` on the wrong side of a one-sided test) and when ``n_max`` trials
    do not reach ``power``.
    """
    p0, p1 = _check_prob(p0, "p0"), _check_prob(p1, "p1")
    a = _check_prob(level, "level", open_=True)
    target = _check_prob(power, "power", open_=True)
    _check_alternative(alternative)
    wrong_side = (alternative == "greater" and p1 <= p0) or (alternative == "less" and p1 >= p0)
    if p0 == p1 or wrong_side:
        raise _bad("p1", f"a rate the {alternative} test can tell from p0 = {p0}", p1)
    z_a = st.norm.isf(a / 2 if alternative == "two-sided" else a)
    z_b = st.norm.ppf(target)
    guess = ((z_a * math.sqrt(p0 * (1 - p0)) + z_b * math.sqrt(p1 * (1 - p1))) / (p1 - p0)) ** 2
    ok = lambda m: binomial_power(m, p0, p1, a, alternative) >= target
    hi = int(min(n_max, max(1, math.ceil(guess))))
    while not ok(hi):
        if hi >= n_max:
            raise _bad("n_max", f"enough trials for power {target} (p0 {p0}, p1 {p1}, level {a})", n_max)
        hi = min(n_max, 2 * hi)
    lo = hi // 2
    while lo >= 1 and ok(lo):
        hi, lo = lo, lo // 2
    return _first(ok, lo + 1, hi)
