"""Tests of cpsdesign.verification.quadform against closed forms, independent methods and seeded simulation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.stats as st
from scipy import integrate

from cpsdesign.errors import DesignError
from cpsdesign.verification import quadform as qf
from cpsdesign.verification.stats import clopper_pearson

TOL = 1e-10


def _two_term_sf(x, w1, d1, w2, d2) -> float:
    """``Pr(w1 X1 + w2 X2 > x)``, ``X_i ~ chi2_1(d_i)`` and ``w1 > 0``, by conditioning on X2:
    ``int Pr(X1 > (x - w2 t) / w1) f_X2(t) dt`` with scipy's ncx2 (an independent route)."""
    f2 = (lambda t: st.ncx2.pdf(t, 1, d2)) if d2 > 0 else (lambda t: st.chi2.pdf(t, 1))
    sf1 = (lambda s: st.ncx2.sf(s, 1, d1)) if d1 > 0 else (lambda s: st.chi2.sf(s, 1))
    val = 0.0
    edges = [0.0, 1e-6, 1.0, 10.0, 100.0, 1000.0, np.inf]
    for a, b in itertools.pairwise(edges):
        val += integrate.quad(lambda t: sf1((x - w2 * t) / w1) * f2(t), a, b,
                              epsabs=1e-13, epsrel=1e-12, limit=400)[0]
    return val


def _ruben_recursion_sf(x: float, w: np.ndarray, tol: float = 1e-13) -> float:
    """``Pr(sum_j w_j z_j^2 > x)``, ``w > 0``, by Ruben's (1962) series with the coefficients by
    their direct recursion (``beta = min w``; the library's Ruben route uses an FFT instead)::

        c_0 = prod (beta / w_j)^{1/2},  c_k = (1/k) sum_{r<k} g_{k-r} c_r,  g_m = 1/2 sum_j (1 - beta / w_j)^m.
    """
    beta = float(w.min())
    q = 1.0 - beta / w
    c, g = [float(np.prod(np.sqrt(beta / w)))], []
    while 1.0 - sum(c) > tol:
        k = len(c)
        g.append(0.5 * float(np.sum(q ** k)))
        c.append(sum(g[k - 1 - r] * c[r] for r in range(k)) / k)
    return float(np.dot(c, st.chi2.sf(x / beta, w.size + 2 * np.arange(len(c)))))


# --- generalized chi-square tails -------------------------------------------------------

@pytest.mark.parametrize("method", ["imhof", "ruben"])
def test_equal_weights_match_scipy_ncx2(method):
    """Equal weights: Q = chi2(n, sum delta) exactly; reference scipy.stats.ncx2 (Boost)."""
    worst = 0.0
    for n in (1, 3, 10):
        for delta in (0.0, 2.0, 60.0, 3000.0):
            for q in (1e-9, 1e-3, 0.5, 0.999):
                x = st.ncx2.isf(q, n, delta) if delta else st.chi2.isf(q, n)
                ref = st.ncx2.sf(x, n, delta) if delta else st.chi2.sf(x, n)
                got = qf.generalized_chi2_sf(x, np.ones(n), np.full(n, delta / n), method=method)
                worst = max(worst, abs(got - ref))
    assert worst <= TOL


def test_central_forms_match_ruben_recursion():
    """Zero noncentrality: compare with Ruben's series by its direct recursion (above)."""
    rng = np.random.default_rng(11)
    for _ in range(12):
        w = np.exp(rng.uniform(-2.5, 2.5, int(rng.integers(2, 9))))
        x = float(np.sum(w) * rng.uniform(0.2, 4.0))
        ref = _ruben_recursion_sf(x, w)
        for method in ("ruben", "imhof"):
            assert abs(qf.generalized_chi2_sf(x, w, np.zeros(w.size), method=method) - ref) <= TOL


def test_three_central_terms_against_direct_integration():
    """Independent route: ``Pr(Q <= x)`` as the integral over the half-normal ``|z1|, |z2|`` inside
    the ellipse ``w1 z1^2 + w2 z2^2 <= x`` of the chi2(1) CDF of the remaining term."""
    w, x = (0.5, 2.0, 3.0), 5.0

    def f(z2, z1):
        rest = max(x - w[0] * z1 ** 2 - w[1] * z2 ** 2, 0.0)
        return 4 * st.norm.pdf(z1) * st.norm.pdf(z2) * st.chi2.cdf(rest / w[2], 1)

    cdf, _ = integrate.dblquad(f, 0, np.sqrt(x / w[0]), 0,
                               lambda z1: np.sqrt(max(x - w[0] * z1 ** 2, 0.0) / w[1]),
                               epsabs=1e-12, epsrel=1e-12)
    for method in ("ruben", "imhof"):
        assert abs(qf.generalized_chi2_sf(x, w, np.zeros(3), method=method) - (1 - cdf)) <= 1e-9


@pytest.mark.parametrize("w2,d1,d2", [(0.3, 4.0, 0.0), (0.05, 0.0, 9.0), (-0.7, 2.0, 5.0),
                                      (-2.0, 30.0, 0.5)])
def test_two_terms_match_conditioning_integral(w2, d1, d2):
    """Unequal (and mixed-sign) weights with noncentrality against 1-D conditioning."""
    law = qf.GeneralizedChi2((1.0, w2), (d1, d2))
    for z in (-1.5, 0.0, 2.0, 5.0):
        x = law.mean + z * math.sqrt(law.variance)
        ref = _two_term_sf(x, 1.0, d1, w2, d2)
        assert abs(law.sf(x, method="imhof") - ref) <= TOL
        assert abs(law.sf(x) - ref) <= TOL


def test_large_weight_spread_and_noncentrality_fall_back_to_imhof():
    """Spread 1e4 with delta 2e4 needs > RUBEN_MAX_TERMS mixture terms; auto uses Imhof."""
    w, d = np.array([1.0, 1e-4]), np.array([2e4, 5.0])
    x = 2e4 + 150.0
    with pytest.raises(DesignError, match="more than .* terms"):
        qf.generalized_chi2_sf(x, w, d, method="ruben")
    assert abs(qf.generalized_chi2_sf(x, w, d) - _two_term_sf(x, 1.0, 2e4, 1e-4, 5.0)) <= TOL


def test_negative_weights_and_offset():
    """Q = -2 chi2(3, 4) + 10: Pr(Q > x) = ncx2.cdf((10 - x) / 2, 3, 4) in closed form."""
    x = np.array([-20.0, 0.0, 5.0, 9.9])
    ref = st.ncx2.cdf((10 - x) / 2, 3, 4.0)
    for method in ("auto", "ruben", "imhof"):
        got = qf.generalized_chi2_sf(x, [-2, -2, -2], [1.0, 3.0, 0.0], offset=10.0, method=method)
        assert got.shape == x.shape and np.max(np.abs(got - ref)) <= TOL
    # Mixed-sign Ruben and deterministic laws:
    with pytest.raises(ValueError, match="one sign"):
        qf.generalized_chi2_sf(1.0, [1.0, -1.0], [0.0, 0.0], method="ruben")
    assert qf.generalized_chi2_sf([0.5, 1.5], [0.0], [3.0], offset=1.0).tolist() == [1.0, 0.0]


# --- Gaussian quadratic forms -----------------------------------------------------------

def test_isotropic_cov_is_scaled_ncx2():
    mean = np.array([1.0, -2.0, 0.5])
    x = np.array([1.0, 10.0, 40.0])
    got = qf.gaussian_quadratic_sf(x, mean, 2.5 * np.eye(3))
    np.testing.assert_allclose(got, st.ncx2.sf(x / 2.5, 3, mean @ mean / 2.5), rtol=1e-14, atol=0)


def test_singular_cov_adds_null_mean_deterministically():
    """cov = diag(1, 1, 0): ||z||^2 = chi2_2(a^2 + b^2) + c^2 exactly; rotated the same."""
    a, b, c = 1.2, -0.7, 1.5
    x = np.array([0.5, 3.0, 8.0, 20.0])
    ref = st.ncx2.sf(x - c * c, 2, a * a + b * b)
    Rq, _ = np.linalg.qr(np.random.default_rng(3).standard_normal((3, 3)))
    cov = Rq @ np.diag([1.0, 1.0, 0.0]) @ Rq.T
    law = qf.gaussian_quadratic_law(Rq @ [a, b, c], cov)
    assert len(law.weights) == 2 and law.offset == pytest.approx(c * c, rel=1e-12)
    np.testing.assert_allclose(qf.gaussian_quadratic_sf(x, Rq @ [a, b, c], cov), ref, atol=TOL, rtol=0)


def test_monte_carlo_agrees_within_clopper_pearson_interval():
    """Seeded 400k draws of z ~ N(mean, cov), a rank-3 cov in R^4; 1e-6-level CP interval."""
    rng = np.random.default_rng(2024)
    L = rng.standard_normal((4, 3))
    cov, mean = L @ L.T, np.array([0.8, -1.0, 0.3, 2.0])
    z = mean + rng.standard_normal((400_000, 3)) @ L.T
    J = np.einsum("ij,ij->i", z, z)
    law = qf.gaussian_quadratic_law(mean, cov)
    assert law.mean == pytest.approx(np.trace(cov) + mean @ mean, rel=1e-12)
    for x in np.quantile(J, [0.05, 0.5, 0.95, 0.999]):
        k = int(np.sum(J > x))
        ci = clopper_pearson(k, J.size, 1e-6)
        assert ci.lower <= qf.gaussian_quadratic_sf(x, mean, cov) <= ci.upper


def test_batch_of_means_matches_single_calls():
    rng = np.random.default_rng(5)
    A = rng.standard_normal((3, 3))
    cov = A @ A.T + 0.1 * np.eye(3)
    means = rng.standard_normal((7, 3)) * np.array([[0.0], [0.5], [1], [2], [4], [8], [30]])
    x = np.array([2.0, 11.0, 25.0])
    batch = qf.gaussian_quadratic_sf(x, means, cov)
    assert batch.shape == (7, 3)
    single = np.array([[qf.gaussian_quadratic_sf(xi, m, cov, method="imhof") for xi in x] for m in means])
    assert np.max(np.abs(batch - single)) <= TOL


def test_quadratic_form_input_errors():
    with pytest.raises(ValueError, match="positive semidefinite"):
        qf.gaussian_quadratic_sf(1.0, [0, 0], [[1, 0], [0, -1]])
    with pytest.raises(ValueError, match="symmetric"):
        qf.gaussian_quadratic_sf(1.0, [0, 0], [[1, 0.5], [0, 1]])
    with pytest.raises(ValueError, match="shape"):
        qf.gaussian_quadratic_sf(1.0, [0, 0, 0], np.eye(2))
    with pytest.raises(ValueError, match="noncentralities >= 0"):
        qf.generalized_chi2_sf(1.0, [1.0], [-1.0])
    with pytest.raises(ValueError, match="one of 'auto'"):
        qf.generalized_chi2_sf(1.0, [1.0], [0.0], method="davies")
