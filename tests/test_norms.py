"""H-infinity norm by the level-set method (cpsdesign.lti.norms), checked against independent methods."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from cpsdesign.errors import DesignError
from cpsdesign.lti.norms import grid_norm, hinf_norm
from cpsdesign.lti.systems import freqresp, ss, static_gain


def _random_stable(rng, n, m, p, rho, with_d=True):
    A = rng.standard_normal((n, n))
    A *= rho / max(abs(np.linalg.eigvals(A)))
    D = rng.standard_normal((p, m)) if with_d else np.zeros((p, m))
    return ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), D, 0.1)


@pytest.mark.parametrize("seed", range(12))
def test_random_against_ab13dd_and_grid(seed):
    # Expected value: slycot AB13DD (control.linfnorm), an independent algorithm; and a dense
    # grid, which is a lower bound.
    rng = np.random.default_rng(seed)
    n, m, p = int(rng.integers(1, 12)), int(rng.integers(1, 4)), int(rng.integers(1, 4))
    G = _random_stable(rng, n, m, p, rng.uniform(0.3, 0.995), with_d=bool(seed % 2))
    h = hinf_norm(G)
    ref, _ = ct.linfnorm(G, tol=1e-12)
    assert h.gamma == pytest.approx(ref, rel=1e-9)
    assert grid_norm(G, 20000) <= h.gamma * (1 + 1e-10)
    # the reported peak frequency attains the norm
    z = np.exp(1j * h.theta)
    assert np.linalg.norm(freqresp(G, z)[0], 2) == pytest.approx(h.gamma, rel=1e-12)


@pytest.mark.parametrize("a", [0.0, 0.5, -0.9, 0.999, 0.99999])
def test_first_order_closed_form(a):
    # Closed form: ||1/(z - a)||_inf = 1/(1 - |a|), attained at z = sign(a) (z = 1 for a = 0).
    h = hinf_norm(ss([[a]], [[1.0]], [[1.0]], [[0.0]], 1.0))
    assert h.gamma == pytest.approx(1.0 / (1.0 - abs(a)), rel=1e-10)


def test_lightly_damped_resonance():
    # Two-pole resonance near the unit circle: a narrow peak that a coarse grid misses.
    # Expected value: AB13DD.
    r, w = 0.9995, 0.7
    A = np.array([[2 * r * np.cos(w), -r * r], [1.0, 0.0]])
    G = ss(A, [[1.0], [0.0]], [[0.0, 1.0]], [[0.0]], 1.0)
    ref, _ = ct.linfnorm(G, tol=1e-12)
    h = hinf_norm(G)
    assert h.gamma == pytest.approx(ref, rel=1e-9)
    assert grid_norm(G, 200) < 0.5 * h.gamma          # the grid alone would be badly wrong
    assert h.theta == pytest.approx(w, abs=1e-3)


def test_static_gain_and_d_dominated():
    # Closed form: a static gain's norm is its largest singular value.
    K = np.array([[3.0, 1.0], [0.0, -2.0]])
    assert hinf_norm(static_gain(K, 0.1)).gamma == pytest.approx(np.linalg.norm(K, 2), rel=1e-14)
    # Peak barely above sigma_max(D): the pencil is never formed with (g^2 I - D'D)^{-1}.
    G = ss([[0.5]], [[1e-4]], [[1e-4]], [[2.0]], 1.0)
    # closed form: G(1) = 2 + 1e-8/0.5 is the maximum (positive real part peak at z = 1)
    assert hinf_norm(G).gamma == pytest.approx(2.0 + 2e-8, rel=1e-13)


def test_unstable_raises():
    with pytest.raises(DesignError, match="unstable"):
        hinf_norm(ss([[1.2]], [[1.0]], [[1.0]], [[0.0]], 1.0))
    with pytest.raises(DesignError):
        hinf_norm(ss([[1.0]], [[1.0]], [[1.0]], [[0.0]], 1.0))


def _resonance():
    r, w = 0.9995, 0.7
    A = np.array([[2 * r * np.cos(w), -r * r], [1.0, 0.0]])
    return ss(A, [[1.0], [0.0]], [[0.0, 1.0]], [[0.0]], 1.0)


def _random_seed9():
    # seed 9 of test_random_against_ab13dd_and_grid: three level tests to converge
    rng = np.random.default_rng(9)
    n, m, p = int(rng.integers(1, 12)), int(rng.integers(1, 4)), int(rng.integers(1, 4))
    return _random_stable(rng, n, m, p, rng.uniform(0.3, 0.995), with_d=True)


@pytest.mark.parametrize("make", [_resonance, _random_seed9])
def test_iteration_limit_raises_instead_of_returning_an_unguaranteed_level(make):
    # The iteration is deterministic: if it stops after k level tests, the first k - 1 did
    # not stop, so a limit of k - 1 must raise and a limit of k must give the same result.
    G = make()
    h = hinf_norm(G)
    k = h.iterations
    assert k >= 2
    with pytest.raises(DesignError, match=f"did not converge in {k - 1} level tests"):
        hinf_norm(G, max_iter=k - 1)
    assert hinf_norm(G, max_iter=k).gamma == h.gamma


def _lightly_damped(rng, n):
    r = 1 - 10 ** rng.uniform(-4, -1, n // 2)
    th = rng.uniform(0, np.pi, n // 2)
    A = np.zeros((2 * (n // 2),) * 2)
    for i, (ri, ti) in enumerate(zip(r, th)):
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[ri * np.cos(ti), -ri * np.sin(ti)], [ri * np.sin(ti), ri * np.cos(ti)]]
    T = rng.standard_normal(A.shape)
    A = np.linalg.solve(T, A @ T)
    G = ss(A, rng.standard_normal((A.shape[0], 3)), rng.standard_normal((4, A.shape[0])),
           rng.standard_normal((4, 3)), 1.0)
    return G, th


def test_no_peak_missed_on_lightly_damped_high_order_systems():
    """Near a sharp peak the pencil's crossing eigenvalues are ill-conditioned and can leave the strict
    circle tolerance; the confirmation step must still find the peak. Reference: a 20001-point grid plus the
    pole angles, polished (a lower bound of the norm, independent of the pencil). Before the confirmation
    step the worst case of these 8 systems (the 8th draw of seed 1: 50 states) was 1.5e-6 too low."""
    from scipy.optimize import minimize_scalar

    rng = np.random.default_rng(1)
    for _ in range(8):
        G, th = _lightly_damped(rng, int(rng.integers(20, 60)))
        cand = np.concatenate([np.linspace(0, np.pi, 20001), th])
        sv = np.linalg.svd(freqresp(G, np.exp(1j * cand)), compute_uv=False)[:, 0]
        t0 = cand[sv.argmax()]
        res = minimize_scalar(lambda t: -np.linalg.svd(freqresp(G, np.exp(1j * np.array([t])))[0],
                                                        compute_uv=False)[0],
                              bounds=(max(0, t0 - 1e-3), min(np.pi, t0 + 1e-3)), method="bounded",
                              options={"xatol": 1e-14})
        ref = max(sv.max(), -res.fun)
        assert hinf_norm(G).gamma >= ref * (1 - 1e-8)
