"""Tests of the fault/attack library: grid conventions, statistics and the attacker's designs."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy import stats

from cpsdesign.errors import CpsDesignError
from cpsdesign.simulation.attacks import (
    AdditiveAttack, BiasFault, Constant, Eavesdrop, Gaussian, KalmanStealthyAttack, MultiplicativeAttack,
    PeriodicAttack, SignalContext, Sinusoid, StealthyAdditiveAttack, collect_effects, paper_attack1, sample_index,
)


def ctx(runs=2, n_steps=2000, seed=0, n_f=1, dt=0.1):
    return SignalContext(dt, n_steps, runs, np.random.default_rng(seed), 3, 3, n_f)


def forced(sys, u):
    t = np.arange(u.shape[0]) * sys.dt
    return np.atleast_2d(ct.forced_response(sys, T=t, U=u.T).outputs).reshape(sys.noutputs, -1).T


def test_sample_index_is_robust_to_round_off():
    # 50 / 0.1 = 499.99999999999994 in floating point; the interval [50 s, ...) starts at sample 500.
    assert sample_index(50.0, 0.1) == 500
    assert sample_index(50.05, 0.1) == 501
    assert ctx().window(50.0, 150.0) == (500, 1500)
    assert ctx(n_steps=1000).window(50.0, 150.0) == (500, 1000)


def test_paper_attack1_values_and_window():
    # eq-attack1 over [50, 150) s at 10 Hz: a_uMC = [0.05 sin(0.2 pi k), 0, -0.05 sin(0.2 pi k)],
    # a_ryu = [0, N(-0.025, 1e-10), 0].
    c = ctx(runs=3)
    add, ch = collect_effects(paper_attack1(50.0, 150.0), lambda i: ctx(runs=3, seed=i))
    assert not ch
    k = np.arange(2000)
    on = (k >= 500) & (k < 1500)
    s = 0.05 * np.sin(0.2 * np.pi * k)
    assert np.allclose(add["a_uMC"][:, on, 0], s[on]) and np.allclose(add["a_uMC"][:, on, 2], -s[on])
    assert np.all(add["a_uMC"][:, ~on] == 0) and np.all(add["a_uMC"][:, :, 1] == 0)
    a2 = add["a_ryu"][:, on, 1].ravel()
    assert np.all(add["a_ryu"][:, ~on] == 0) and np.all(add["a_ryu"][:, :, [0, 2]] == 0)
    n = a2.size
    # Mean within 5 standard errors; variance inside a chi2 interval at 1e-6.
    assert abs(a2.mean() + 0.025) < 5 * np.sqrt(1e-10 / n)
    lo, hi = stats.chi2.ppf([1e-6, 1 - 1e-6], n - 1) / (n - 1)
    assert lo < a2.var(ddof=1) / 1e-10 < hi
    assert c.t[500] == pytest.approx(50.0)


def test_bias_fault_per_sample_and_per_run():
    c = ctx(runs=400, n_steps=300)
    f = BiasFault(10.0, 20.0, 0.025, 1e-6).effects(c).additive["f"]
    on = f[:, 100:200, 0]
    assert np.all(f[:, :100] == 0) and np.all(f[:, 200:] == 0)
    n = on.size
    assert abs(on.mean() - 0.025) < 5e-3 / np.sqrt(n) * 5
    held = BiasFault(10.0, 20.0, 0.025, 1e-6, per_sample=False).effects(ctx(runs=400, n_steps=300)).additive["f"]
    assert np.all(held[:, 100:200] == held[:, 100:101])  # one value per run over the interval
    lo, hi = stats.chi2.ppf([1e-6, 1 - 1e-6], 399) / 399
    assert lo < held[:, 100, 0].var(ddof=1) / 1e-6 < hi
    with pytest.raises(CpsDesignError, match="fault inputs"):
        BiasFault(0, 1, 0.1).effects(ctx(n_f=0))


def test_periodic_attack_gate():
    # On 5 s, off 3 s from t0 = 20 s until t1 = 60 s.
    att = PeriodicAttack(AdditiveAttack("a_uMC", Constant([1.0, 0.0, 0.0]), 0, 0), 20.0, 60.0, 5.0, 3.0)
    c = ctx(n_steps=700)
    a = att.effects(c).additive["a_uMC"][0, :, 0]
    iv = att.on_intervals(c)
    assert iv[0] == pytest.approx((20.0, 25.0)) and iv[1] == pytest.approx((28.0, 33.0))
    assert iv[-1] == pytest.approx((52.0, 57.0))  # phases start every 8 s; the one at 60 s is outside [t0, t1)
    on = np.zeros(700, bool)
    for t0, t1 in iv:
        on[sample_index(t0, 0.1):sample_index(t1, 0.1)] = True
    assert np.array_equal(a == 1.0, on)
    assert len(iv) == 5


def test_stealthy_additive_attack_cancels_eta():
    # eq-stealthy: eta_a = Q_r2 a_uMC + a_ryu = 0, including the tail after t1.
    Q_r2 = ct.append(*[ct.ss(ct.tf([-0.15, -0.06], [1, 0.1], 0.1)) for _ in range(3)])
    sig = Sinusoid([0.05, 0.0, -0.05], 0.2 * np.pi, offset=1.0)
    eff = StealthyAdditiveAttack(sig, Q_r2, 10.0, 30.0).effects(ctx(runs=1, n_steps=500))
    a_u, a_r = eff.additive["a_uMC"][0], eff.additive["a_ryu"][0]
    eta = forced(Q_r2, a_u) + a_r
    assert np.max(np.abs(eta)) < 1e-12
    assert np.max(np.abs(a_r[300:])) > 0  # the attacker keeps emitting Q_r2's decaying tail


def test_eavesdrop_statistics():
    rng = np.random.default_rng(3)
    r = rng.standard_normal((2, 200, 3)) + [1.0, 2.0, 3.0]
    t = np.arange(200) * 0.1
    d = Eavesdrop(5.0, 15.0).collect(t, r)
    w = r[:, 50:150]
    assert d.N == 100
    assert np.allclose(d.zeta_hat, w.mean(axis=1))
    assert np.allclose(d.Sigma_hat[1], np.cov(w[1].T, bias=True))
    with pytest.raises(CpsDesignError, match="samples"):
        Eavesdrop(5.0, 5.05).collect(t, r)


def test_eavesdrop_ar1_recovers_a_var1_model():
    # Yule-Walker on a simulated VAR(1): A_hat -> A (asymptotically, error O(1/sqrt(N))).
    A = np.array([[0.5, 0.1, 0.0], [0.0, -0.3, 0.2], [0.0, 0.0, 0.1]])
    rng = np.random.default_rng(1)
    x = np.zeros((1, 20000, 3))
    e = rng.standard_normal((20000, 3))
    for k in range(1, 20000):
        x[0, k] = A @ x[0, k - 1] + e[k]
    d = Eavesdrop(0.0, 1e9).collect(np.arange(20000) * 1.0, x)
    assert np.max(np.abs(d.ar1()[0] - A)) < 0.05


def test_kalman_attack_is_covariance_stealthy_by_construction():
    # eq-sa-de1 with the corrected factor order: Xi Sigma_Delta Xi^T = Sigma_hat for any orthogonal U.
    rng = np.random.default_rng(7)
    M = rng.standard_normal((3, 3))
    S = M @ M.T + 0.5 * np.eye(3)
    U, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    A = np.diag([0.6, -0.2, 0.3])
    att = KalmanStealthyAttack(0.0, 1.0, np.zeros(3), S, A, np.eye(3), S, U=U)
    K, Xi, SD = att.gains(1, 40)
    for j in (0, 5, 39):
        assert np.allclose(Xi[j, 0] @ SD[j, 0] @ Xi[j, 0].T, S, atol=1e-12)
    # The paper's order U S^1/2 S_D^-1/2 gives U S U^T instead, which differs for this U.
    w, V = np.linalg.eigh(S)
    wd, Vd = np.linalg.eigh(SD[0, 0])
    Xi_paper = U @ (V * np.sqrt(w)) @ V.T @ (Vd / np.sqrt(wd)) @ Vd.T
    assert not np.allclose(Xi_paper @ SD[0, 0] @ Xi_paper.T, S, atol=1e-3)
    # Without process noise P decays, so Sigma_Delta -> Sigma_hat and Xi -> S^1/2 U S^-1/2.
    assert np.linalg.norm(SD[-1, 0] - S) < np.linalg.norm(SD[0, 0] - S)


def test_kalman_attack_output_statistics_on_its_own_model():
    # When r_yu follows the attacker's model (x+ = A x, r = zeta + C x + e, x(0) ~ N(0, P0), e ~ N(0, S)),
    # Delta(j) is the innovation with covariance Sigma_Delta(j), so r^a - zeta_hat has covariance
    # S at every j (proof of eq-sa-de1). Checked across 4000 runs at j = 3.
    runs, S = 4000, np.diag([1.0, 2.0, 0.5])
    A = np.array([[0.7, 0.2, 0.0], [0.0, 0.5, 0.0], [0.1, 0.0, -0.4]])
    zeta = np.array([1.0, -1.0, 0.5])
    att = KalmanStealthyAttack(0.0, 1.0, zeta, S, A, np.eye(3), 3.0 * np.eye(3))
    eff = att.effects(ctx(runs=runs, n_steps=10, dt=0.1, seed=1))
    rt = eff.channel.runtime
    rng = np.random.default_rng(2)
    x = rng.standard_normal((runs, 3)) * np.sqrt(3.0)
    out = []
    for j in range(eff.channel.k1 - eff.channel.k0):
        r = zeta + x + rng.standard_normal((runs, 3)) * np.sqrt(np.diag(S))
        G, h = rt.gain(j)
        out.append(np.einsum("rij,rj->ri", G, r) + h)
        rt.update(j, r)
        x = x @ A.T
    ra = out[3] - zeta
    C = ra.T @ ra / runs
    # Each entry of the sample covariance has std <= sqrt(2/runs) * max variance.
    assert np.max(np.abs(C - S)) < 5 * np.sqrt(2.0 / runs) * 2.0
    assert np.max(np.abs(ra.mean(axis=0))) < 5 * np.sqrt(2.0 / runs)


def test_multiplicative_attack_model():
    c = ctx(runs=2, n_steps=100)
    eff = MultiplicativeAttack(1.0, 5.0, [1.0, 2.0, 3.0]).effects(c)
    ch = eff.channel
    assert (ch.k0, ch.k1) == (10, 50)
    assert np.allclose(ch.Pi, -np.eye(3)) and np.allclose(ch.offset, [[2.0, 4.0, 6.0]] * 2)
    with pytest.raises(CpsDesignError, match="shape"):
        MultiplicativeAttack(1.0, 5.0, np.zeros((3, 3))).effects(c)


def test_channels_and_seeding():
    with pytest.raises(CpsDesignError, match="unknown channel"):
        AdditiveAttack("y", Constant(1.0), 0, 1)
    g = Gaussian(0.0, 1.0)
    a = AdditiveAttack("a_ryu", g, 0.0, 10.0)
    x1 = a.effects(ctx(seed=4)).additive["a_ryu"]
    x2 = a.effects(ctx(seed=4)).additive["a_ryu"]
    assert np.array_equal(x1, x2)
    assert a.on_channel("a_y").channel == "a_y"
