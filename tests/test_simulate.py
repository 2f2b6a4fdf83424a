"""Property tests of the closed-loop simulator against independent python-control computations.

The references are the paper's transfer-function identities (eq16-20, th4a, eq16-24,
eq-sa-fd, eq-PFD3, eq14-10), realized with python-control algebra and simulated with
``control.forced_response`` -- never with the simulator's own step equations.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy import stats

from cpsdesign.errors import CpsDesignError
from cpsdesign.lti.factorization import youla_controller
from cpsdesign.lti.systems import inv_I_minus, lsim, static_gain
from cpsdesign.plantfile.read import Plant
from cpsdesign.simulation import (
    DetectionSwitch, Mode, ModifiedConfig, PlantSide, PostFilter, Scenario, TraditionalConfig, TraditionalMode,
    simulate_modified, simulate_traditional,
)
from cpsdesign.simulation.attacks import (
    AdditiveAttack, BiasFault, Eavesdrop, Gaussian, KalmanStealthyAttack, MultiplicativeAttack, Sinusoid,
    StealthyAdditiveAttack, paper_attack1,
)

V_BAR = np.array([0.1, 0.05, 0.02])  # m/s, m/s, rad/s: a slow, constant follower velocity


def forced(sys: ct.StateSpace, u: np.ndarray) -> np.ndarray:
    """``control.forced_response`` of ``sys`` to ``u`` of shape (T, m); returns (T, p)."""
    t = np.arange(u.shape[0]) * sys.dt
    return np.atleast_2d(ct.forced_response(sys, T=t, U=u.T).outputs).reshape(sys.noutputs, -1).T


def rel_err(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.fixture(scope="module")
def plant(robotino):
    r = robotino
    plant = Plant("robotino", r.dt, r.A, r.B, r.C, r.D, r.Sigma_w, r.Sigma_nu, F_f=[[1], [0], [0]])
    return PlantSide(plant, r.F, r.L, r.Sigma_ry)


@pytest.fixture(scope="module")
def nominal(robotino):
    q = robotino.modes["nominal"]
    return Mode("nominal", q["Q_r1"], q["Q_r2"], q["Q_uMC"])


@pytest.fixture(scope="module")
def reconfigured(robotino):
    # Q_r1 of this mode is synthesized elsewhere (LMI); any stable Q_r1 exercises the simulator.
    q = robotino.modes["reconfigured"]
    return Mode("reconfigured", robotino.modes["nominal"]["Q_r1"], q["Q_r2"], q["Q_uMC"])


@pytest.fixture(scope="module")
def R(robotino):
    """A stable post-filter R (any R in RH_inf satisfies th4a); not the th6 design."""
    return ct.append(*[ct.ss(ct.tf([1.0, 0.2], [1.0, -0.5], robotino.dt)) for _ in range(3)])


def Rbar(R, mode):
    """eq-post-filter: R_bar = R (I - Q_r2 Q_uMC)."""
    n = mode.Q_r2.noutputs
    return R * (static_gain(np.eye(n), R.dt) - mode.Q_r2 * mode.Q_uMC)


def Qbar_r1(mode):
    """eq16-20: Q_bar_r1 = (I - Q_r2 Q_uMC)^{-1} Q_r1."""
    return inv_I_minus(mode.Q_r2 * mode.Q_uMC) * mode.Q_r1


# --------------------------------------------------------------------------- nominal loop


def test_tracking_equals_image_representation(plant, nominal, robotino):
    # eq16-20 with r_y = 0, theta_a = 0: [u; y] = [M; N] v, and y -> v_bar because T inverts N(1).
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    res = simulate_modified(cfg, Scenario(30.0, V_BAR, noise=False))
    uy = forced(plant.factors.MN, res.v)
    assert rel_err(res.u[0], uy[:, :3]) < 1e-9
    assert rel_err(res.y[0], uy[:, 3:]) < 1e-9
    assert np.allclose(res.y[0, -1], V_BAR, atol=1e-9)
    assert np.max(np.abs(res.r_y)) < 1e-12


def test_closed_loop_eq16_20_with_noise_faults_attacks(plant, nominal, robotino):
    # eq16-20: [u; y] = [M; N](v + (I - Q_uMC Q_r2)^{-1} theta_a) + ([-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1) r_y,
    # theta_a = Q_uMC a_ryu + a_uMC, with r_y and the attacks taken from the simulation.
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    scen = Scenario(40.0, V_BAR, faults=(BiasFault(10, 30, 0.025, 1e-6),), attacks=paper_attack1(5.0, 35.0))
    res = simulate_modified(cfg, scen, runs=2, seed=3)
    fac = plant.factors
    S = inv_I_minus(nominal.Q_uMC * nominal.Q_r2)
    H_ry = fac.T1 + fac.MN * nominal.Q_uMC * Qbar_r1(nominal)
    for i in range(2):
        theta = forced(nominal.Q_uMC, res.a_ryu[i]) + res.a_uMC[i]
        uy = forced(fac.MN, res.v + forced(S, theta)) + forced(H_ry, res.r_y[i])
        assert rel_err(np.hstack([res.u[i], res.y[i]]), uy) < 1e-8


def test_fast_and_step_paths_agree(plant, nominal, reconfigured, robotino, R):
    cfg = ModifiedConfig(plant, (Mode("nominal", *[getattr(nominal, k) for k in ("Q_r1", "Q_r2", "Q_uMC")],
                                      post_filter=Rbar(R, nominal)), reconfigured), robotino.T, Psi=robotino.Psi,
                         post_filters=(PostFilter("pdd", R, "nominal", "pdd"),))
    scen = Scenario(30.0, V_BAR, mode_events=((12.0, "reconfigured"), (20.0, "nominal")),
                    psi_events=((5.0, True), (9.0, False)), attacks=(*paper_attack1(3.0, 25.0),
                    MultiplicativeAttack(14.0, 18.0, zeta=[0.1, 0.2, 0.3])))
    a = simulate_modified(cfg, scen, runs=3, seed=1, method="fast")
    b = simulate_modified(cfg, scen, runs=3, seed=1, method="step")
    for k in ("x", "y", "u", "r_yu", "r_yu_a", "u_MC", "r_attack_in"):
        assert rel_err(getattr(a, k), getattr(b, k)) < 1e-10, k
    for k in a.post:
        assert rel_err(a.post[k], b.post[k]) < 1e-10, k


# --------------------------------------------------------------------------- residuals


def test_r_y_is_independent_of_attacks(plant, nominal, robotino):
    # Corollary of section 3 / th4a: cyber-attacks cause no change in r_y (same noise seed).
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    clean = simulate_modified(cfg, Scenario(30.0, V_BAR), runs=2, seed=11)
    attacks = (*paper_attack1(5.0, 25.0), AdditiveAttack("a_uMC", Sinusoid(5.0, 0.3), 2.0, 8.0),
               MultiplicativeAttack(20.0, 28.0, zeta=np.zeros(3)))
    hit = simulate_modified(cfg, Scenario(30.0, V_BAR, attacks=attacks), runs=2, seed=11)
    assert np.max(np.abs(hit.u - clean.u)) > 1.0  # the attacks do act on the loop
    assert np.max(np.abs(hit.r_y - clean.r_y)) < 1e-12


def test_theorem_th4a_post_filter(plant, nominal, robotino, R):
    # th4a / eq16-10a: R_bar (r_yu^a - Q_r2 v) = R (Q_r1 r_y + eta_a), eta_a = Q_r2 a_uMC + a_ryu.
    mode = Mode("nominal", nominal.Q_r1, nominal.Q_r2, nominal.Q_uMC, post_filter=Rbar(R, nominal))
    cfg = ModifiedConfig(plant, (mode,), robotino.T)
    res = simulate_modified(cfg, Scenario(40.0, V_BAR, attacks=paper_attack1(10.0, 30.0)), runs=2, seed=5)
    for i in range(2):
        eta = forced(nominal.Q_r2, res.a_uMC[i]) + res.a_ryu[i]
        ref = forced(R, forced(nominal.Q_r1, res.r_y[i]) + eta)
        assert rel_err(res.post["nominal"][i], ref) < 1e-8
    assert np.allclose(res.J["nominal"], np.sum(res.post["nominal"] ** 2, axis=-1))


def test_r_y_covariance_under_H0(plant, nominal, robotino):
    # eq-observer-ka: r_y ~ N(0, Sigma_ry), white. Variances: chi2 interval; correlations: Fisher z.
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    res = simulate_modified(cfg, Scenario(60.0, V_BAR), runs=40, seed=21, record=("r_y",))
    r = res.r_y[:, 100:].reshape(-1, 3)  # 10 s transient: P(k) starts at 0 (x_hat(0) = x(0))
    N = r.shape[0]
    S = r.T @ r / N
    Sig = plant.Sigma_ry
    lo, hi = stats.chi2.ppf([1e-4, 1 - 1e-4], N) / N
    d = np.diag(S) / np.diag(Sig)
    assert np.all((lo < d) & (d < hi)), d
    z = stats.norm.ppf(1 - 1e-4) / np.sqrt(N - 3)
    for i, j in [(0, 1), (0, 2), (1, 2)]:
        rho_hat = S[i, j] / np.sqrt(S[i, i] * S[j, j])
        rho = Sig[i, j] / np.sqrt(Sig[i, i] * Sig[j, j])
        assert abs(np.arctanh(rho_hat) - np.arctanh(rho)) < z
    # J_rel = r_y^T Sigma_ry^-1 r_y ~ chi2(3): its mean is 3 (std of the mean sqrt(6/N)).
    assert abs(res.J_rel[:, 100:].mean() - 3.0) < 4.0 * np.sqrt(6.0 / N)


def test_stealthy_additive_attack_is_invisible(plant, nominal, robotino, R):
    # eq-stealthy: a_ryu = -Q_r2 a_uMC gives eta_a = 0, so the post-filter output is unchanged (th4a),
    # while the tracking error is [M; N] a_uMC (eq16-24).
    mode = Mode("nominal", nominal.Q_r1, nominal.Q_r2, nominal.Q_uMC, post_filter=Rbar(R, nominal))
    cfg = ModifiedConfig(plant, (mode,), robotino.T)
    sig = Sinusoid([0.05, 0.0, -0.05], 0.2 * np.pi, offset=1.0)
    clean = simulate_modified(cfg, Scenario(40.0, V_BAR), runs=2, seed=8)
    st = simulate_modified(cfg, Scenario(40.0, V_BAR, attacks=(StealthyAdditiveAttack(sig, nominal.Q_r2, 10, 30),)),
                           runs=2, seed=8)
    naive = simulate_modified(cfg, Scenario(40.0, V_BAR, attacks=(AdditiveAttack("a_uMC", sig, 10, 30),)),
                              runs=2, seed=8)
    scale = np.max(np.abs(clean.post["nominal"]))
    assert np.max(np.abs(st.post["nominal"] - clean.post["nominal"])) < 1e-9 * scale
    assert np.max(np.abs(naive.post["nominal"] - clean.post["nominal"])) > 2 * scale  # visible above noise
    duy = np.concatenate([st.u - clean.u, st.y - clean.y], axis=-1)
    assert rel_err(duy[0], forced(plant.factors.MN, st.a_uMC[0])) < 1e-8


def test_multiplicative_attack_feedback_eq_sa_fd(plant, nominal, robotino):
    # eq-sa-fd with v = 0, zeta = 0, Pi_a = -I: [u; y] = ([-Y_hat; X_hat] + [M; N] Q_uMC Pi_a Q_bar_r1^a) r_y,
    # Q_bar_r1^a = (I - Q_r2 Q_uMC Pi_a)^{-1} Q_r1.
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    Pi = -np.eye(3)
    scen = Scenario(30.0, np.zeros(3), attacks=(MultiplicativeAttack(0.0, 30.0, np.zeros(3), Pi),))
    res = simulate_modified(cfg, scen, runs=1, seed=4)
    Pa = static_gain(Pi, plant.dt)
    H = plant.factors.T1 + plant.factors.MN * nominal.Q_uMC * Pa * inv_I_minus(nominal.Q_r2 * nominal.Q_uMC * Pa) \
        * nominal.Q_r1
    assert rel_err(np.hstack([res.u[0], res.y[0]]), forced(H, res.r_y[0])) < 1e-8
    assert np.allclose(res.r_yu_a, -res.r_yu, atol=1e-12)


def test_multiplicative_attack_channel_equation(plant, nominal, robotino):
    # eq-sa-de: inside [t0, t1) r_yu^a = Pi (r_yu - zeta) + zeta; outside r_yu^a = r_yu.
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    zeta = np.array([0.3, -0.1, 0.2])
    res = simulate_modified(cfg, Scenario(20.0, V_BAR, attacks=(MultiplicativeAttack(5.0, 10.0, zeta),)), runs=2)
    on = (res.t >= 5.0 - 1e-9) & (res.t < 10.0 - 1e-9)
    assert np.allclose(res.r_yu_a[:, on], -(res.r_yu[:, on] - zeta) + zeta, atol=1e-12)
    assert np.allclose(res.r_yu_a[:, ~on], res.r_yu[:, ~on], atol=1e-12)


def test_kalman_stealthy_attack_runs_the_filter(plant, nominal, robotino):
    # eq-sa-de1: r_yu^a = Xi(j) Delta(j) + zeta_hat with the filter of the attack recomputed offline from r_yu.
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    base = Scenario(30.0, V_BAR)
    spy = Eavesdrop(5.0, 15.0)
    first = simulate_modified(cfg, base, runs=2, seed=2)
    data = spy.collect(first.t, first.r_yu)
    att = KalmanStealthyAttack.from_eavesdrop(data, 20.0, 30.0)
    res = simulate_modified(cfg, Scenario(30.0, V_BAR, attacks=(att,)), runs=2, seed=2)
    k0 = 200
    # Two-pass equals online eavesdropping: identical trajectory before the attack.
    assert np.array_equal(res.r_yu[:, :k0], first.r_yu[:, :k0])
    K, Xi, _ = att.gains(2, 100)
    A, x = data.ar1(), np.zeros((2, 3))
    for j in range(100):
        delta = res.r_yu[:, k0 + j] - data.zeta_hat - x
        expect = np.einsum("rij,rj->ri", Xi[j], delta) + data.zeta_hat
        assert np.allclose(res.r_yu_a[:, k0 + j], expect, rtol=1e-9, atol=1e-12)
        x = np.einsum("rij,rj->ri", A, x) + np.einsum("rij,rj->ri", K[j], delta)


# --------------------------------------------------------------------------- Psi and modes


def test_psi_leaves_nominal_loop_unchanged_and_eq_PFD3(plant, nominal, robotino):
    # Remark after eq-PFD3: with the compensation of eq16-32a the closed loop is the nominal one;
    # eq-PFD3 under the stealthy additive attack: r_PDD^a = Q_Psi a_uMC + Gamma r_y,
    # Gamma = Psi ([-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1) + Q_bar_r1, Q_Psi = Psi [M; N].
    I3 = static_gain(np.eye(3), plant.dt)
    cfg = ModifiedConfig(plant, (nominal,), robotino.T, Psi=robotino.Psi,
                         post_filters=(PostFilter("pdd", I3, "nominal", "pdd"),))
    clean = simulate_modified(cfg, Scenario(30.0, V_BAR), runs=2, seed=9)
    with_psi = simulate_modified(cfg, Scenario(30.0, V_BAR, psi_events=((0.0, True), (12.0, False), (18.0, True))),
                                 runs=2, seed=9)
    for k in ("x", "y", "u"):
        assert rel_err(getattr(with_psi, k), getattr(clean, k)) < 1e-9, k
    sig = Sinusoid([0.05, 0.0, -0.05], 0.2 * np.pi, offset=1.0)
    scen = Scenario(30.0, V_BAR, psi_events=((0.0, True),), attacks=(StealthyAdditiveAttack(sig, nominal.Q_r2, 5, 25),))
    res = simulate_modified(cfg, scen, runs=1, seed=9)
    fac, Psi = plant.factors, robotino.Psi
    Gamma = Psi * (fac.T1 + fac.MN * nominal.Q_uMC * Qbar_r1(nominal)) + Qbar_r1(nominal)
    ref = forced(Psi * fac.MN, res.a_uMC[0]) + forced(Gamma, res.r_y[0])
    assert rel_err(res.post["pdd"][0], ref) < 1e-8


def test_signals_satisfy_each_defining_equation(plant, nominal, robotino):
    # Each equation of eq15-38 / eq16-32 / eq16-32a / eq15-38c / eq-sa-de checked separately on the
    # logged signals (filters applied by forced_response), with Psi switched on and off while a
    # multiplicative and additive attacks act: this covers the loop solution for G != I and s = 1.
    cfg = ModifiedConfig(plant, (nominal,), robotino.T, Psi=robotino.Psi)
    Pi = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.5]])
    zeta = np.array([0.2, -0.1, 0.05])
    scen = Scenario(30.0, V_BAR, psi_events=((4.0, True), (12.0, False), (16.0, True)),
                    faults=(BiasFault(2.0, 20.0, 0.025, 1e-6),),
                    attacks=(*paper_attack1(3.0, 25.0), MultiplicativeAttack(8.0, 20.0, zeta, Pi)))
    r = simulate_modified(cfg, scen, runs=1, seed=14)
    i = 0
    fac, q = plant.factors, nominal
    u, y, r_u, r_y = r.u[i], r.y[i], r.r_u[i], r.r_y[i]
    # eq-observera0: u = F x_hat + r_u  =>  [u; y] = [M; N] r_u + [-Y_hat; X_hat] r_y.
    assert rel_err(np.hstack([u, y]), forced(fac.MN, r_u) + forced(fac.T1, r_y)) < 1e-8
    # eq16-32: r_yu = Q_r1 r_y + Q_r2 r_u + r_PD, r_PD = s Psi [u; y].
    r_pd = r.psi_active[:, None] * forced(robotino.Psi, np.hstack([u, y]))
    assert rel_err(r.r_yu[i], forced(q.Q_r1, r_y) + forced(q.Q_r2, r_u) + r_pd) < 1e-8
    # eq16-32a (plant side): r_u = u - F x_hat = u_MC + a_uMC - Q_uMC r_PD.
    assert rel_err(r_u, r.u_MC[i] + r.a_uMC[i] - forced(q.Q_uMC, r_pd)) < 1e-8
    # eq15-38c (MC station): u_MC = Q_uMC (r_yu^a - Q_r2 v) + v.
    assert rel_err(r.u_MC[i], forced(q.Q_uMC, r.r_yu_a[i] - forced(q.Q_r2, r.v)) + r.v) < 1e-8
    # eq-sa-de plus the additive channel attack.
    on = (r.t >= 8.0 - 1e-9) & (r.t < 20.0 - 1e-9)
    expect = np.where(on[:, None], (r.r_yu[i] - zeta) @ Pi.T + zeta, r.r_yu[i]) + r.a_ryu[i]
    assert np.allclose(r.r_yu_a[i], expect, rtol=1e-10, atol=1e-12)


def test_switch_to_identical_mode_is_bumpless(plant, nominal, robotino):
    # Warm switching: switching to a copy of the active mode must not change anything.
    twin = Mode("twin", nominal.Q_r1, nominal.Q_r2, nominal.Q_uMC)
    cfg = ModifiedConfig(plant, (nominal, twin), robotino.T)
    scen = Scenario(30.0, V_BAR, attacks=paper_attack1(5.0, 25.0))
    a = simulate_modified(cfg, scen, runs=2, seed=6)
    b = simulate_modified(cfg, Scenario(30.0, V_BAR, attacks=paper_attack1(5.0, 25.0),
                                        mode_events=((10.0, "twin"), (20.0, "nominal"))), runs=2, seed=6)
    assert np.array_equal(b.mode_index[[0, 100, 200]], [0, 1, 0])
    for k in ("y", "u", "r_yu_a", "u_MC"):
        assert rel_err(b.__getattribute__(k), a.__getattribute__(k)) < 1e-9, k


def test_switched_loop_converges_to_the_new_mode(plant, nominal, reconfigured, robotino):
    # After a switch only the initial mismatch remains, which the stable closed loop of the new
    # mode (eq16-20 in RH_inf) forgets: compare with a run that used the new mode from t = 0.
    cfg = ModifiedConfig(plant, (nominal, reconfigured), robotino.T)
    sw = simulate_modified(cfg, Scenario(40.0, V_BAR, mode_events=((10.0, "reconfigured"),)), runs=1, seed=7)
    new = simulate_modified(cfg, Scenario(40.0, V_BAR, mode_events=((0.0, "reconfigured"),)), runs=1, seed=7)
    d = np.abs(sw.y - new.y)[0].max(axis=1)
    assert d[100] > 1e-6
    assert d[-1] < 1e-8 * d[100:110].max()


# --------------------------------------------------------------------------- traditional


def test_traditional_matches_youla_loop(plant, nominal, robotino):
    # eq15-1a / eq14-4b with K = youla_controller (eq-Youla): u_MC = K y^a + v, u = u_MC + a_uMC,
    # closed with control.feedback around an explicit plant and simulated by forced_response
    # (noise off: the Gaussian a_y attack still makes the input random).
    Q = nominal.Q_r1
    cfg = TraditionalConfig(plant, (TraditionalMode("q", Q),), robotino.T, reference="output")
    a_y = AdditiveAttack("a_y", Gaussian([0.0, -0.025, 0.0], [0.0, 1e-4, 0.0]), 5.0, 25.0)
    scen = Scenario(30.0, V_BAR, attacks=(paper_attack1(5.0, 25.0)[0], a_y), noise=False)
    res = simulate_traditional(cfg, scen, runs=1, seed=12)
    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    # Plant with inputs [u, a_y] and output y^a = C x + D u + a_y.
    P = ct.ss(A, np.hstack([B, np.zeros((3, 3))]), C, np.hstack([D, np.eye(3)]), plant.dt)
    K = youla_controller(A, B, C, D, plant.F, plant.L, Q)
    Kbig = ct.ss(K.A, K.B, np.vstack([K.C, np.zeros((3, K.nstates))]), np.vstack([K.D, np.zeros((3, 3))]), plant.dt)
    cl = ct.feedback(P, Kbig, sign=1)  # y^a = P [u_ext + K y^a; a_y]
    ya = forced(cl, np.hstack([res.v + res.a_uMC[0], res.a_y[0]]))
    assert rel_err(res.y_a[0], ya) < 1e-8
    assert rel_err(res.u[0], forced(K, ya) + res.v + res.a_uMC[0]) < 1e-8
    # The MC-side Kalman detector residual is r_d = -N_hat u_MC + M_hat y^a (eq-observer).
    fac = plant.factors
    rd = forced(fac.M_hat, ya) - forced(fac.N_hat, res.u_MC[0])
    assert rel_err(res.r_d[0], rd) < 1e-8


def test_traditional_equals_modified_nominal_loop(plant, nominal, robotino):
    # With v entering through the observer (reference="observer") and Q = Q_uMC Q_bar_r1, the
    # traditional loop has the same response to v and r_y as the modified one (eq16-20 vs eq14-10):
    # same noise -> same x, y, u; and the MC detector residual equals the plant's r_y.
    Q = nominal.Q_uMC * Qbar_r1(nominal)
    trad = TraditionalConfig(plant, (TraditionalMode("q", Q),), robotino.T, reference="observer")
    mod = ModifiedConfig(plant, (nominal,), robotino.T)
    scen = Scenario(30.0, V_BAR, faults=(BiasFault(10.0, 20.0, 0.025, 1e-6),))
    a = simulate_traditional(trad, scen, runs=2, seed=13)
    b = simulate_modified(mod, scen, runs=2, seed=13)
    for k in ("x", "y", "u"):
        assert rel_err(getattr(a, k), getattr(b, k)) < 1e-8, k
    assert np.max(np.abs(a.r_d - b.r_y)) < 1e-10


def test_traditional_fast_equals_step(plant, nominal, robotino):
    cfg = TraditionalConfig(plant, (TraditionalMode("a", nominal.Q_r1), TraditionalMode("b", static_gain(
        0.1 * np.eye(3), plant.dt))), robotino.T)
    scen = Scenario(20.0, V_BAR, mode_events=((8.0, "b"),), attacks=(paper_attack1(2.0, 15.0)[0],))
    a = simulate_traditional(cfg, scen, runs=2, seed=1)
    b = simulate_traditional(cfg, scen, runs=2, seed=1, method="step")
    assert rel_err(a.u, b.u) < 1e-10 and rel_err(a.r_d, b.r_d) < 1e-10


# --------------------------------------------------------------------------- plumbing


def test_seeding_and_run_independence(plant, nominal, robotino):
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    a = simulate_modified(cfg, Scenario(5.0, V_BAR), runs=3, seed=4)
    b = simulate_modified(cfg, Scenario(5.0, V_BAR), runs=1, seed=4)
    c = simulate_modified(cfg, Scenario(5.0, V_BAR), runs=1, seed=5)
    assert rel_err(a.y[:1], b.y) < 1e-12  # run 0 does not depend on the number of runs (BLAS rounding aside)
    assert not np.allclose(b.y, c.y)


def test_plant_side_with_kalman_gain(robotino):
    # Same Kalman predictor as the fixture (kalman_predictor, eq-observer-ka); default: no fault input.
    r = robotino
    plant = Plant("robotino", r.dt, r.A, r.B, r.C, r.D, r.Sigma_w, r.Sigma_nu)
    side = PlantSide.kalman(plant, r.F)
    assert np.allclose(side.L, r.L) and np.allclose(side.Sigma_ry, r.Sigma_ry) and side.n_f == 0
    assert side.A is plant.A and side.n_u == 3
    with pytest.raises(CpsDesignError, match="shape"):
        PlantSide(plant, r.F[:2], r.L, r.Sigma_ry)


def test_plant_side_from_design(robotino_design):
    side = PlantSide.from_design(robotino_design)
    assert side.plant is robotino_design.plant and side.L is robotino_design.kalman.L


def test_lsim_matches_forced_response(nominal):
    u = np.random.default_rng(0).standard_normal((2, 40, 3))
    y = lsim(nominal.Q_uMC, u)
    assert rel_err(y[1], forced(nominal.Q_uMC, u[1])) < 1e-12


def test_invalid_inputs(plant, nominal, robotino):
    cfg = ModifiedConfig(plant, (nominal,), robotino.T)
    with pytest.raises(CpsDesignError, match="unknown mode"):
        simulate_modified(cfg, Scenario(5.0, V_BAR, mode_events=((1.0, "nope"),)))
    with pytest.raises(CpsDesignError, match="no Psi"):
        simulate_modified(cfg, Scenario(5.0, V_BAR, psi_events=((1.0, True),)))
    with pytest.raises(CpsDesignError, match="a_y"):
        simulate_modified(cfg, Scenario(5.0, V_BAR, attacks=(AdditiveAttack("a_y", Sinusoid(1.0, 0.1), 0, 1),)))
    bad = Mode("bad", nominal.Q_r1, static_gain(np.eye(3), plant.dt), static_gain(np.eye(3), plant.dt))
    with pytest.raises(CpsDesignError, match="well posed"):
        simulate_modified(ModifiedConfig(plant, (bad,), robotino.T), Scenario(1.0, V_BAR))
    with pytest.raises(CpsDesignError, match="shape"):
        simulate_modified(cfg, Scenario(5.0, [1.0, 2.0]))


def test_detector_schedule():
    # Case study: period 25 s = regular 15 s + additive 5 s + multiplicative 5 s; Psi on in [15, 25) + k 25.
    from cpsdesign.detectors import DetectorSchedule
    from cpsdesign.simulation import psi_events

    sch = DetectorSchedule()
    assert sch.period == 25.0
    assert psi_events(sch, 60.0) == ((15.0, True), (25.0, False), (40.0, True), (50.0, False))
    names = sch.active(np.array([0.0, 14.9, 15.0, 20.0, 24.9, 25.0, 45.0]))
    assert list(names) == ["regular", "regular", "additive", "multiplicative", "multiplicative", "regular",
                           "multiplicative"]


def test_false_alarm_rate_of_J_rel_and_traditional_detector(plant, nominal, robotino):
    # eq15-55a: under H0, J_rel ~ chi2(n_y), so P(J_rel > chi2_0.99(3)) = 0.01; the MC-side Kalman
    # detector of the traditional loop has the same residual law. 1.5e5 samples each (after the
    # 5 s transient of P(k)); pass when 0.01 lies in the 99.9% Clopper-Pearson interval.
    th = stats.chi2.ppf(0.99, 3)
    mod = simulate_modified(ModifiedConfig(plant, (nominal,), robotino.T), Scenario(155.0, V_BAR), runs=100,
                            seed=31, record=("r_y",))
    trad = simulate_traditional(TraditionalConfig(plant, (TraditionalMode("q", nominal.Q_r1),), robotino.T),
                                Scenario(155.0, V_BAR), runs=100, seed=32, record=("r_d",))
    for J in (mod.J_rel[:, 50:], trad.J[:, 50:]):
        n, k = J.size, int(np.count_nonzero(J > th))
        ci = stats.binomtest(k, n).proportion_ci(confidence_level=0.999)
        assert ci.low < 0.01 < ci.high, (k / n, ci)


# --------------------------------------------------------------------------- switching at detection

SIGNALS = ("x", "y", "u", "r_y", "r_u", "r_yu", "r_yu_a", "u_MC", "r_attack_in", "J_rel")


def _switch_config(plant, nominal, reconfigured, robotino, R):
    """Two modes with their attack post-filters (eq-post-filter), Psi and an r_PDD post-filter."""
    modes = tuple(Mode(m.name, m.Q_r1, m.Q_r2, m.Q_uMC, post_filter=Rbar(R, m)) for m in (nominal, reconfigured))
    return ModifiedConfig(plant, modes, robotino.T, Psi=robotino.Psi, post_filters=(PostFilter("pdd", R, "nominal",
                                                                                               "pdd"),))


def _assert_rows_equal(a, b, r, sl):
    for k in SIGNALS:
        assert np.array_equal(getattr(a, k)[r, sl], getattr(b, k)[r, sl]), k
    for k in a.post:
        assert np.array_equal(a.post[k][r, sl], b.post[k][r, sl]) and np.array_equal(a.J[k][r, sl], b.J[k][r, sl]), k


def test_detection_switch_that_never_fires_changes_nothing(plant, nominal, reconfigured, robotino, R):
    # Every feature on the per-run path (scheduled modes, Psi, a static channel Pi, the attacker's
    # online Kalman filter eq-sa-de1): with a threshold no statistic reaches, the result equals
    # the plain per-sample simulation bit for bit and the fast path to rounding.
    cfg = _switch_config(plant, nominal, reconfigured, robotino, R)
    first = simulate_modified(cfg, Scenario(12.0, V_BAR), runs=2, seed=2)
    kal = KalmanStealthyAttack.from_eavesdrop(Eavesdrop(2.0, 8.0).collect(first.t, first.r_yu), 17.0, 20.0)
    kw = dict(mode_events=((8.0, "reconfigured"), (12.0, "nominal")), psi_events=((3.0, True), (6.0, False)),
              attacks=(*paper_attack1(2.0, 10.0), MultiplicativeAttack(13.0, 16.0, zeta=[0.1, 0.2, 0.3]), kal))
    never = (DetectionSwitch("J_rel", 1e12, "reconfigured"), DetectionSwitch("nominal", 1e12, "reconfigured"))
    a = simulate_modified(cfg, Scenario(20.0, V_BAR, switch_on_detection=never, **kw), runs=2, seed=5)
    b = simulate_modified(cfg, Scenario(20.0, V_BAR, **kw), runs=2, seed=5, method="step")
    c = simulate_modified(cfg, Scenario(20.0, V_BAR, **kw), runs=2, seed=5, method="fast")
    for r in range(2):
        _assert_rows_equal(a, b, r, slice(None))
    assert a.mode_index.shape == (2, 200) and np.array_equal(a.mode_index, a.active_mode)
    assert np.array_equal(a.mode_index, np.broadcast_to(b.mode_index, (2, 200)))
    assert np.array_equal(a.J_attack, b.J_attack, equal_nan=True)
    assert a.detect_index.shape == a.switch_index.shape == (2, 2) and np.all(a.detect_index == -1)
    assert np.all(a.switch_index == -1) and b.switch_index.shape == (2, 0)
    for k in ("x", "y", "u", "r_yu_a", "u_MC"):
        assert rel_err(a.__getattribute__(k), c.__getattribute__(k)) < 1e-10, k


def test_detection_switch_is_causal_and_equals_a_scheduled_switch(plant, nominal, reconfigured, robotino, R):
    # J_rel (eq15-55a) against chi2_0.95(3) from t0 = 2 s fires on false alarms, so the runs switch at
    # different, random samples. Expected values: (i) the switch sample is the first sample of the
    # window where the *no-switch* run's J_rel exceeds the threshold, plus delay -- the two runs are
    # identical up to that sample by causality; (ii) before it, every signal equals the no-switch run
    # bit for bit (same seed); (iii) from it on, the run equals a simulation with the scheduled
    # mode event at that run's switch time (same seed), to 1e-10 also against the fast path.
    cfg = _switch_config(plant, nominal, reconfigured, robotino, R)
    th, delay, runs = stats.chi2.ppf(0.95, 3), 3, 4
    scen = Scenario(15.0, V_BAR, attacks=paper_attack1(4.0, 12.0), psi_events=((9.0, True),))
    sw = Scenario(15.0, V_BAR, attacks=scen.attacks, psi_events=scen.psi_events,
                  switch_on_detection=(DetectionSwitch("J_rel", th, "reconfigured", t0=2.0, delay=delay),))
    a = simulate_modified(cfg, sw, runs=runs, seed=21)
    plain = simulate_modified(cfg, scen, runs=runs, seed=21, method="step")
    ks = a.switch_index[:, 0]
    assert np.all(ks > 0) and len(set(ks)) > 1  # this seed: every run switches, at different samples
    for r in range(runs):
        first = 20 + np.flatnonzero(plain.J_rel[r, 20:] > th)[0]
        assert a.detect_index[r, 0] == first and ks[r] == first + delay
        _assert_rows_equal(a, plain, r, slice(0, ks[r]))
        assert np.all(a.mode_index[r, :ks[r]] == 0) and np.all(a.mode_index[r, ks[r]:] == 1)
        events = ((ks[r] * plant.dt, "reconfigured"),)
        for method in ("step", "fast"):
            ref = simulate_modified(cfg, Scenario(15.0, V_BAR, attacks=scen.attacks, psi_events=scen.psi_events,
                                                  mode_events=events), runs=runs, seed=21, method=method)
            assert np.array_equal(ref.mode_index[ks[r]:], a.mode_index[r, ks[r]:])
            for k in SIGNALS:
                assert rel_err(getattr(a, k)[r, ks[r]:], getattr(ref, k)[r, ks[r]:]) < 1e-10, (k, method)
            for k in a.post:
                assert rel_err(a.post[k][r, ks[r]:], ref.post[k][r, ks[r]:]) < 1e-10, (k, method)


def test_fault_detection_triggers_ftc_shortly_after_onset(plant, nominal, reconfigured, robotino):
    # Case study (a) with the FTC reconfiguration at detection: f ~ N(0.025, 1e-6) on sensor 1 from
    # 50 s, J_rel against chi2_0.99(3), armed from 50 s. Expected bound: r_y does not depend on the
    # controller, and its mean under the fault is the response of the estimation error
    # (A - LC, -L F_f, C, F_f) to f = 0.025 (eq-observer-ka), here via control.forced_response. The
    # innovations are white, so P(no alarm within n samples) = prod_k (1 - p_k) with
    # p_k = P(chi2'(3, lambda_k) > J_th). Every run must switch within n = 100 samples (10 s),
    # which the n-sample miss probability of all 20 runs makes certain to ~1e-6.
    th, runs, k_f = stats.chi2.ppf(0.99, 3), 20, 500
    err = ct.ss(plant.A - plant.L @ plant.C, -plant.L @ plant.F_f, plant.C, plant.F_f, plant.dt)
    mean = forced(err, np.full((100, 1), 0.025))
    lam = np.einsum("ti,ij,tj->t", mean, np.linalg.inv(plant.Sigma_ry), mean)
    miss = np.prod(stats.ncx2.cdf(th, 3, lam))
    assert runs * miss < 1e-6
    cfg = ModifiedConfig(plant, (nominal, reconfigured), robotino.T)
    scen = Scenario(65.0, V_BAR, faults=(BiasFault(50.0, 125.0, 0.025, 1e-6),),
                    switch_on_detection=(DetectionSwitch("J_rel", th, "reconfigured", t0=50.0),))
    res = simulate_modified(cfg, scen, runs=runs, seed=41, record=("r_y", "y"))
    kd, ks = res.detect_index[:, 0], res.switch_index[:, 0]
    assert np.all(kd >= k_f) and np.all(kd < k_f + 100) and np.array_equal(ks, kd + 1)
    assert np.all(res.J_rel[np.arange(runs), kd] > th)
    for r in range(runs):
        assert np.all(res.J_rel[r, k_f:kd[r]] <= th)
        assert np.all(res.mode_index[r, :ks[r]] == 0) and np.all(res.mode_index[r, ks[r]:] == 1)


def test_detection_switch_on_post_filter_with_scheduled_return(plant, nominal, reconfigured, robotino, R):
    # Algorithm 1's J = r^T r of the nominal mode's post-filter triggers the resilient mode; a
    # scheduled event at 12 s returns every run to nominal (latest event wins) and the switch,
    # having fired, does not fire again. The threshold is 2x the largest attack-free value (first
    # 4 s) of the no-switch run (R is not normalized here); the expected alarm is that run's first
    # exceedance in the window (causality, as above), so it lies after the attack starts at 4 s.
    cfg = _switch_config(plant, nominal, reconfigured, robotino, R)
    att = paper_attack1(4.0, 15.0)
    plain = simulate_modified(cfg, Scenario(15.0, V_BAR, attacks=att), runs=3, seed=8, method="step")
    th = 2 * plain.J["nominal"][:, :40].max()
    sw = DetectionSwitch("nominal", th, "reconfigured", t0=1.0, t1=14.0, delay=2)
    res = simulate_modified(cfg, Scenario(15.0, V_BAR, attacks=att, mode_events=((12.0, "nominal"),),
                                          switch_on_detection=(sw,)), runs=3, seed=8)
    for r in range(3):
        first = 10 + np.flatnonzero(plain.J["nominal"][r, 10:] > th)[0]
        assert 40 <= first < 120 and res.detect_index[r, 0] == first and res.switch_index[r, 0] == first + 2
        assert np.all(res.mode_index[r, first + 2:120] == 1) and np.all(res.mode_index[r, 120:] == 0)
    # J_attack follows each run's active mode.
    assert np.array_equal(res.J_attack[:, 120:], res.J["nominal"][:, 120:])
    assert np.array_equal(res.J_attack[0, 110], res.J["reconfigured"][0, 110])


def test_detection_switch_invalid_inputs(plant, nominal, reconfigured, robotino):
    cfg = ModifiedConfig(plant, (nominal, reconfigured), robotino.T)
    with pytest.raises(CpsDesignError, match="unknown statistic"):
        simulate_modified(cfg, Scenario(2.0, V_BAR, switch_on_detection=(DetectionSwitch("nope", 1.0, "nominal"),)))
    with pytest.raises(CpsDesignError, match="unknown mode"):
        simulate_modified(cfg, Scenario(2.0, V_BAR, switch_on_detection=(DetectionSwitch("J_rel", 1.0, "nope"),)))
    with pytest.raises(CpsDesignError, match="delay"):
        DetectionSwitch("J_rel", 1.0, "nominal", delay=0)
    with pytest.raises(CpsDesignError, match="t0"):
        DetectionSwitch("J_rel", 1.0, "nominal", t0=5.0, t1=1.0)
    with pytest.raises(CpsDesignError, match="DetectionSwitch"):
        Scenario(2.0, V_BAR, switch_on_detection=(("J_rel", 1.0, "nominal"),))
    trad = TraditionalConfig(plant, (TraditionalMode("q", nominal.Q_r1),), robotino.T)
    with pytest.raises(CpsDesignError, match="modified configuration only"):
        simulate_traditional(trad, Scenario(2.0, V_BAR, switch_on_detection=(DetectionSwitch("J_rel", 1.0, "q"),)))
