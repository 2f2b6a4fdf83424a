"""Predictions of :mod:`cpsdesign.verification.predict` against the closed-loop simulator and closed forms.

Where the expected numbers come from:

* The simulated deviation: :func:`cpsdesign.simulation.simulate_modified` /
  :func:`~cpsdesign.simulation.simulate_traditional` with ``noise=False``, once with the
  deterministic fault/attack and once without, subtracted. The simulator solves the step
  equations of ``eq15-38a`` ... ``eq-ad-post-filter`` (and ``eq15-1a``, ``eq14-4b``) sample by
  sample; the predictions use the transfer-function identities ``eq16-20``, ``th4a``,
  ``eq-PFD3``, ``th3`` / ``eq14-10`` on the design's systems, so agreement checks both.
* Each difference of two simulations carries their rounding, which is relative to the
  full signals (the reference response included), not to the deviation; the tolerance is
  therefore ``RTOL * peak(deviation) + FLOOR_ULPS * eps * peak(signal)``.
* The covariance of ``r_bar`` caused by white ``a_ryu`` in the case study: the closed form
  ``R(z) = Sigma_ry^{-1/2} (1 - 0.1 z^{-1})`` of Theorem ``th6`` for ``Q_r1 = I/(z - 0.1)``,
  and a seeded Monte Carlo run of the simulator with confidence intervals.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from scipy import stats

from cpsdesign.errors import DesignError
from cpsdesign.lti.systems import named, settle_samples, ss, static_gain
from cpsdesign.plantfile.read import load_plant
from cpsdesign.simulation import (
    ModifiedConfig, PostFilter, Scenario, TraditionalConfig, simulate_modified, simulate_traditional,
)
from cpsdesign.simulation.attacks import AdditiveAttack, BiasFault, Constant, Gaussian, Sinusoid, StealthyAdditiveAttack
from cpsdesign.synthesis.pipeline import design
from cpsdesign.verification import predict as pr

DESIGNS = Path(__file__).resolve().parents[1] / "designs"
RTOL = 1e-9
FLOOR_ULPS = 100
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def designs(robotino_design):
    """Robotino (square, fast), cart-pendulum (n_u < n_y, D != 0, no faults), quadruple tank (slow)."""
    return {"robotino": robotino_design,
            "cart_pendulum": design(load_plant(DESIGNS / "cart_pendulum.yaml")),
            "quadruple_tank": design(load_plant(DESIGNS / "quadruple_tank.yaml"))}


#: Samples simulated per plant (robotino 60 s, cart-pendulum 30 s, tank 25 min).
N_STEPS = {"robotino": 600, "cart_pendulum": 1500, "quadruple_tank": 1500}


def assert_agrees(pred, with_, without, what):
    dev = with_ - without
    floor = FLOOR_ULPS * EPS * max(np.abs(with_).max(), np.abs(without).max())
    err = np.abs(pred - dev).max()
    assert dev.shape == pred.shape, what
    assert np.abs(dev).max() > 0.0, f"{what}: the scenario does not excite this signal"
    assert err <= RTOL * np.abs(dev).max() + floor, f"{what}: error {err:.3e}, peak {np.abs(dev).max():.3e}"


def inv_sqrt(S):
    """Independent symmetric inverse square root (scipy.linalg.sqrtm)."""
    return np.linalg.inv(np.real(sla.sqrtm(S)))


def v_bar(cfg):
    return np.full(cfg.T.shape[1], 0.1)


def run_pair(sim, cfg, d, n_steps, *, faults=(), attacks=(), **kw):
    dur = n_steps * d.plant.dt
    vb = v_bar(cfg)
    with_ = sim(cfg, Scenario(dur, vb, faults=faults, attacks=attacks, noise=False, **kw))
    without = sim(cfg, Scenario(dur, vb, noise=False, **kw))
    return with_, without


def attack_set(kind, d, n_steps, second="a_ryu"):
    """Deterministic faults and attacks on ``[t0, t1)`` windows inside the run."""
    dur = n_steps * d.plant.dt

    def w(a, b):
        return a * dur, b * dur

    if kind == "bias_" + second:
        return (), (AdditiveAttack(second, Constant(-0.025), *w(0.2, 0.6)),)
    if kind == "bias_a_uMC":
        return (), (AdditiveAttack("a_uMC", Constant(0.02), *w(0.2, 0.6)),)
    faults = (BiasFault(*w(0.1, 0.5), 0.025, 0.0),) if d.plant.n_f else ()
    return faults, (AdditiveAttack("a_uMC", Sinusoid(0.05, 0.2 * np.pi), *w(0.2, 0.6)),
                    AdditiveAttack(second, Constant(-0.025), *w(0.15, 0.55)))


# ------------------------------------------------------------------------ modified, one mode


@pytest.mark.parametrize("plant", list(N_STEPS))
@pytest.mark.parametrize("mode", ["nominal", "reconfigured"])
@pytest.mark.parametrize("kind", ["fault_and_attacks", "bias_a_ryu", "bias_a_uMC"])
def test_modified_deviation_equals_simulated(designs, plant, mode, kind):
    d = designs[plant]
    n = N_STEPS[plant]
    cfg = ModifiedConfig.from_design(d, (mode,))
    faults, attacks = attack_set(kind, d, n)
    w, wo = run_pair(simulate_modified, cfg, d, n, faults=faults, attacks=attacks)
    p = pr.modified_deviation(d, mode, f=w.f[0] if d.plant.n_f else None, a_uMC=w.a_uMC[0], a_ryu=w.a_ryu[0])
    F_f = d.plant.F_f
    for name, sim_w, sim_wo in [("u", w.u, wo.u), ("y", w.y, wo.y), ("r_u", w.r_u, wo.r_u),
                                ("r_bar", w.post[mode], wo.post[mode]),
                                ("y_true", w.y - w.f @ F_f.T, wo.y - wo.f @ F_f.T)]:
        assert_agrees(getattr(p, name), sim_w[0], sim_wo[0], f"{plant}/{mode}/{kind}: {name}")
    if faults:
        Wi = inv_sqrt(d.kalman.Sigma_ry)
        assert_agrees(p.r_y, w.r_y[0], wo.r_y[0], "r_y")
        assert_agrees(p.z_rel, w.r_y[0] @ Wi.T, wo.r_y[0] @ Wi.T, "z_rel")
    else:
        # The Kalman residual does not see attacks (eq14-0a): no signature in J_rel, up to the
        # rounding of r_y = y - C x_hat - D u.
        assert np.abs(w.r_y[0] - wo.r_y[0]).max() <= FLOOR_ULPS * EPS * np.abs(w.y).max()
        assert not p.z_rel.any()


def test_fault_residual_equals_series_realization(designs):
    """r_y^f by the observer-form realization and by the series connection M_hat G_f (stable plant)."""
    d = designs["robotino"]
    p = d.plant
    f = np.zeros((300, 1))
    f[50:200] = 0.025
    G_f = ss(p.A, p.E_f, p.C, p.F_f, p.dt)
    ref = ct.forced_response(ct.series(G_f, d.factors.M_hat), np.arange(300) * p.dt, f.T).outputs.T
    got = pr.fault_residual(d, None, None, f)
    assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()
    # E_f acts through the plant's state: given explicitly, it changes the residual.
    got_E = pr.fault_residual(d, [[0.0], [1e-3], [0.0]], p.F_f, f)
    assert np.abs(got_E - got).max() > 1e-6


def test_named_systems_wire_the_received_residual(designs):
    """The design's signal names wire r_yu^a = Q_r1 r_y + Q_r2 r_u + a_ryu with control.interconnect.

    Q_r1 (r_y -> r_yu) and Q_r2 (r_u -> r_yu) share the output name r_yu, which interconnect
    sums into the channel's input. Driven by the simulated r_y and r_u (the loop opened at the
    plant side), the post-filter output equals the simulated one and th4a's R (Q_r1 r_y + eta_a).
    The closed MC loop cannot be wired this way: Q_uMC and Q_r2 have feedthrough, an algebraic
    loop that interconnect refuses; eq16-20 closes it as (I - Q_uMC Q_r2)^{-1}.
    """
    d = designs["robotino"]
    mode, n = "reconfigured", N_STEPS["robotino"]
    md = d.modes[mode]
    cfg = ModifiedConfig.from_design(d, (mode,))
    faults, attacks = attack_set("fault_and_attacks", d, n)
    # Zero reference: the run is its own deviation, so the inputs carry no cancellation error
    # (R_bar of this mode amplifies r_u by ~4e5).
    w = simulate_modified(cfg, Scenario(n * d.plant.dt, np.zeros(3), faults=faults, attacks=attacks, noise=False))
    channel = ct.summing_junction(["r_yu", "a_ryu"], "r_yu_a", dimension=3, name="channel")
    post = named(md.attack.post_filter, "r_yu_a", "r_bar", "post")
    station = ct.interconnect([md.Q_r1, md.Q_r2, channel, post], inputs=["r_y", "r_u", "a_ryu"], outputs="r_bar")
    assert station.input_labels[:4] == ["r_y[0]", "r_y[1]", "r_y[2]", "r_u[0]"]
    t = np.arange(n) * d.plant.dt
    U = np.concatenate([w.r_y[0], w.r_u[0], w.a_ryu[0]], axis=1)
    wired = np.asarray(ct.forced_response(station, t, U.T).outputs).T
    assert_agrees(wired, w.post[mode][0], np.zeros_like(wired), "interconnected post-filter")
    p = pr.modified_deviation(d, mode, f=w.f[0], a_uMC=w.a_uMC[0], a_ryu=w.a_ryu[0])
    assert np.abs(wired - p.r_bar).max() <= 1e-9 * np.abs(p.r_bar).max()


# ------------------------------------------------------------------------ traditional


@pytest.mark.parametrize("plant, q_name, reference", [
    ("robotino", "default", "output"), ("robotino", "resilient", "output"),
    ("robotino", "resilient", "observer"), ("cart_pendulum", "resilient", "output"),
    ("quadruple_tank", "default", "output"), ("quadruple_tank", "resilient", "output"),
])
@pytest.mark.parametrize("kind", ["fault_and_attacks", "bias_a_y", "bias_a_uMC"])
def test_traditional_deviation_equals_simulated(designs, plant, q_name, reference, kind):
    d = designs[plant]
    n = N_STEPS[plant]
    Q = {"default": d.modes["nominal"].Q_r1, "resilient": d.traditional.Q}[q_name]
    cfg = TraditionalConfig.from_design(d, {q_name: Q}, reference=reference)
    faults, attacks = attack_set(kind, d, n, second="a_y")
    w, wo = run_pair(simulate_traditional, cfg, d, n, faults=faults, attacks=attacks)
    p = pr.traditional_deviation(d, Q, f=w.f[0] if d.plant.n_f else None, a_uMC=w.a_uMC[0], a_y=w.a_y[0])
    Wi = inv_sqrt(d.kalman.Sigma_ry)
    F_f = d.plant.F_f
    for name, sim_w, sim_wo in [("u", w.u, wo.u), ("y", w.y, wo.y), ("r_d", w.r_d, wo.r_d),
                                ("z_d", w.r_d @ Wi.T, wo.r_d @ Wi.T),
                                ("y_true", w.y - w.f @ F_f.T, wo.y - wo.f @ F_f.T)]:
        assert_agrees(getattr(p, name), sim_w[0], sim_wo[0], f"{plant}/{q_name}/{reference}/{kind}: {name}")


# ------------------------------------------------------------------------ stealthy additive attack


@pytest.mark.parametrize("plant", list(N_STEPS))
@pytest.mark.parametrize("mode", ["nominal", "reconfigured"])
def test_pdd_signature_equals_simulated(designs, plant, mode):
    d = designs[plant]
    n = N_STEPS[plant]
    md = d.modes[mode]
    cfg = ModifiedConfig.from_design(d, (mode,), stealthy=True, post_filters=(
        PostFilter("pdd", md.stealthy_additive.post_filter, mode, "pdd"),))
    dur = n * d.plant.dt
    faults = (BiasFault(0.1 * dur, 0.5 * dur, 0.025, 0.0),) if d.plant.n_f else ()
    attacks = (StealthyAdditiveAttack(Sinusoid(0.05, 0.2 * np.pi), md.Q_r2, 0.2 * dur, 0.6 * dur),)
    w, wo = run_pair(simulate_modified, cfg, d, n, faults=faults, attacks=attacks, psi_events=((0.0, True),))
    f = w.f[0] if d.plant.n_f else None
    r_y_f = pr.fault_residual(d, None, None, f) if faults else None
    sig = pr.pdd_signature(d, mode, w.a_uMC[0], r_y_f=r_y_f)
    assert_agrees(sig, w.post["pdd"][0], wo.post["pdd"][0], f"{plant}/{mode}: r_bar_pdd")
    via_maps = pr.pdd_maps(d, mode).response({"f": f, "a_uMC": w.a_uMC[0]})["r_bar_pdd"]
    assert_agrees(via_maps, w.post["pdd"][0], wo.post["pdd"][0], f"{plant}/{mode}: pdd_maps")
    # Psi on is compensated on the plant side (eq16-32a): u, y, r_u follow eq16-20 unchanged.
    p = pr.modified_deviation(d, mode, f=f, a_uMC=w.a_uMC[0], a_ryu=w.a_ryu[0])
    for name in ("u", "y", "r_u"):
        assert_agrees(getattr(p, name), getattr(w, name)[0], getattr(wo, name)[0], f"{plant}/{mode}: {name}")


# ------------------------------------------------------------------------ mode switch


@pytest.mark.parametrize("plant, n_steps, k_switch", [("robotino", 800, 200), ("quadruple_tank", 2000, 300)])
def test_switched_loop_follows_new_mode_after_settling(designs, plant, n_steps, k_switch):
    d = designs[plant]
    dt, dur = d.plant.dt, n_steps * d.plant.dt
    cfg = ModifiedConfig.from_design(d, ("nominal", "reconfigured"))
    faults = (BiasFault(0.1 * dur, 0.9 * dur, 0.025, 0.0),) if d.plant.n_f else ()
    attacks = (AdditiveAttack("a_uMC", Sinusoid(0.05, 0.2 * np.pi, offset=0.02), 0.05 * dur, dur),
               AdditiveAttack("a_ryu", Constant(-0.025), 0.08 * dur, dur))
    w, wo = run_pair(simulate_modified, cfg, d, n_steps, faults=faults, attacks=attacks,
                     mode_events=((k_switch * dt, "reconfigured"),))
    assert w.mode_index[k_switch - 1] == 0 and w.mode_index[k_switch] == 1
    args = {"f": w.f[0] if d.plant.n_f else None, "a_uMC": w.a_uMC[0], "a_ryu": w.a_ryu[0]}
    before, after = pr.modified_deviation(d, "nominal", **args), pr.modified_deviation(d, "reconfigured", **args)
    k_settled = k_switch + settle_samples(pr.loop_systems(d, "reconfigured"), decay=1e-9)
    assert k_settled < n_steps
    signals = [("u", w.u, wo.u), ("y", w.y, wo.y), ("r_u", w.r_u, wo.r_u)]
    for name, sim_w, sim_wo in signals + [("r_bar", w.post["nominal"], wo.post["nominal"])]:
        assert_agrees(getattr(before, name)[:k_switch], sim_w[0, :k_switch], sim_wo[0, :k_switch], f"{name} before")
    for name, sim_w, sim_wo in signals + [("r_bar", w.post["reconfigured"], wo.post["reconfigured"])]:
        assert_agrees(getattr(after, name)[k_settled:], sim_w[0, k_settled:], sim_wo[0, k_settled:], f"{name} after")
    # The transient is real: right after the switch the loop is not yet the new mode's.
    dev_u = w.u[0] - wo.u[0]
    assert np.abs(after.u[k_switch:k_switch + 5] - dev_u[k_switch:k_switch + 5]).max() > 1e-4 * np.abs(dev_u).max()
    # r_y does not depend on the loop: exact through the switch.
    if faults:
        assert_agrees(after.r_y, w.r_y[0], wo.r_y[0], "r_y")


def test_settle_samples_from_spectral_radius():
    dt = 0.1
    # Pole 0.5: 0.5^20 < 1e-6 <= 0.5^19.
    assert settle_samples([ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt)], decay=1e-6) == 20
    # A nilpotent shift of order 3 vanishes after 3 steps; a static gain needs none.
    shift = ss(np.eye(3, k=1), np.ones((3, 1)), np.ones((1, 3)), [[0.0]], dt)
    assert settle_samples([shift, static_gain([[2.0]], dt)]) == 3
    # The slowest system decides: 0.9^263 < 1e-12 <= 0.9^262.
    slow = ss([[0.9]], [[1.0]], [[1.0]], [[0.0]], dt)
    assert settle_samples([shift, slow], decay=1e-12) == 263
    with pytest.raises(DesignError, match="never settles"):
        settle_samples([ss([[1.0]], [[1.0]], [[1.0]], [[0.0]], dt)])
    with pytest.raises(ValueError, match=r"decay: expected a number in \(0, 1\); found 1.0"):
        settle_samples([slow], decay=1.0)


def test_loop_systems_of_a_mode(designs):
    d = designs["robotino"]
    md = d.modes["reconfigured"]
    systems = pr.loop_systems(d, "reconfigured", stealthy=True)
    assert systems[2] is md.Q_r1 and systems[5] is md.objective_theta_a
    assert systems[6] is md.attack.post_filter and systems[7] is md.stealthy_additive.post_filter
    with pytest.raises(ValueError, match="mode: expected one of .*; found 'repaired'"):
        pr.loop_systems(d, "repaired")


# ------------------------------------------------------------------------ random parts


def test_signature_covariance_closed_form_case_study(designs):
    """White a_ryu ~ N(0, s2 I) gives r_bar = W (a(k) - 0.1 a(k-1)), W W^T = Sigma_ry^{-1} (th6)."""
    d = designs["robotino"]
    s2 = 3e-5
    C = pr.signature_covariance(pr.modified_maps(d, "nominal"), "r_bar", {"a_ryu": s2})
    expected = 1.01 * s2 * np.linalg.inv(d.kalman.Sigma_ry)
    assert np.abs(C - expected).max() <= 1e-10 * np.abs(expected).max()


def test_signature_covariance_equals_impulse_sum(designs):
    """Lyapunov covariance of the traditional z_d equals sum_k h_k S h_k^T (impulse response, cart-pendulum)."""
    d = designs["cart_pendulum"]
    maps = pr.traditional_maps(d, d.traditional.Q)
    var = {"a_uMC": 0.2, "a_y": [1e-4, 2e-4, 5e-3]}
    C = pr.signature_covariance(maps, "z_d", var)
    S = np.diag([0.2, 1e-4, 2e-4, 5e-3])
    h = ct.impulse_response(maps.outputs["z_d"], np.arange(4000) * d.plant.dt, squeeze=False).outputs
    # impulse_response applies the unit-area impulse 1/dt at k = 0 of a discrete system.
    h = np.asarray(h) * d.plant.dt * np.sqrt(np.diag(S))[None, :, None]  # (outputs, inputs, time)
    ref = np.einsum("imk,jmk->ij", h, h)
    assert np.abs(C - ref).max() <= 1e-9 * np.abs(ref).max()


def test_detector_residual_law_monte_carlo(designs):
    """Per-sample law N(signature, I + C) of r_bar and z_rel with a random fault and attack (simulator, seeded)."""
    d = designs["robotino"]
    runs, n, k0, k = 1000, 300, 100, 299
    dur = n * d.plant.dt
    f_mean, f_var = 0.025, 1e-4
    a_mean, a_var = np.array([0.0, -0.025, 0.0]), np.array([0.0, 1e-4, 0.0])
    scen = Scenario(dur, np.array([0.1, 0.05, 0.02]), faults=(BiasFault(k0 * 0.1, dur, f_mean, f_var),),
                    attacks=(AdditiveAttack("a_ryu", Gaussian(a_mean, a_var), k0 * 0.1, dur),))
    cfg = ModifiedConfig.from_design(d, ("nominal",))
    res = simulate_modified(cfg, scen, runs=runs, seed=7, record=("r_y",))
    base = simulate_modified(cfg, Scenario(dur, np.array([0.1, 0.05, 0.02]), noise=False), record=("r_y",))
    f = np.zeros((n, 1))
    f[k0:] = f_mean
    a = np.zeros((n, 3))
    a[k0:] = a_mean
    sig = pr.modified_deviation(d, "nominal", f=f, a_ryu=a)
    maps = pr.modified_maps(d, "nominal")
    var = {"f": f_var, "a_ryu": a_var}
    Wi = inv_sqrt(d.kalman.Sigma_ry)
    for name, samples, ref in [("r_bar", res.post["nominal"][:, k] - base.post["nominal"][0, k], sig.r_bar[k]),
                               ("z_rel", (res.r_y[:, k] - base.r_y[0, k]) @ Wi.T, sig.z_rel[k])]:
        cov = np.eye(3) + pr.signature_covariance(maps, name, var)
        assert np.abs(cov - np.eye(3)).max() > 0.3, name  # the random part is not negligible
        sd = np.sqrt(np.diag(cov))
        z = (samples.mean(axis=0) - ref) / (sd / np.sqrt(runs))
        assert np.all(np.abs(z) < stats.norm.ppf(1 - 1e-4 / 2)), (name, z)
        q = (runs - 1) * samples.var(axis=0, ddof=1) / np.diag(cov)
        lo, hi = stats.chi2.ppf([1e-4 / 2, 1 - 1e-4 / 2], runs - 1)
        assert np.all((q > lo) & (q < hi)), (name, q / (runs - 1))


# ------------------------------------------------------------------------ errors


def test_input_errors(designs):
    d = designs["robotino"]
    with pytest.raises(ValueError, match=r"a_uMC: expected shape \(10, 3\); found \(10, 2\)"):
        pr.modified_deviation(d, "nominal", a_uMC=np.zeros((10, 2)))
    with pytest.raises(ValueError, match=r"one length T.*; found lengths \[10, 12\]"):
        pr.modified_deviation(d, "nominal", a_uMC=np.zeros((10, 3)), a_ryu=np.zeros((12, 3)))
    with pytest.raises(ValueError, match=r"n_steps when no signal is given\); found lengths \[\]"):
        pr.modified_deviation(d, "nominal")
    assert pr.modified_deviation(d, "nominal", n_steps=5).u.shape == (5, 3)
    with pytest.raises(ValueError, match="mode: expected one of .*; found 'repaired'"):
        pr.modified_deviation(d, "repaired", n_steps=5)
    with pytest.raises(ValueError, match="f: expected no fault signal"):
        pr.modified_deviation(designs["cart_pendulum"], "nominal", f=np.zeros((5, 1)))
    with pytest.raises(ValueError, match=r"E_f, F_f: expected shapes \(3, n_f\) and \(3, n_f\); found \(2, 1\)"):
        pr.fault_residual(d, np.zeros((2, 1)), None, np.zeros((5, 1)))
    with pytest.raises(ValueError, match="Q: expected a 3 x 3 control.StateSpace .*; found 3 x 2"):
        pr.traditional_deviation(d, static_gain(np.zeros((3, 2)), d.plant.dt), n_steps=5)
    with pytest.raises(ValueError, match=r"Q: expected sample time 0.1 .*; found 1.0"):
        pr.traditional_deviation(d, static_gain(np.zeros((3, 3)), 1.0), n_steps=5)
    maps = pr.modified_maps(d, "nominal")
    with pytest.raises(ValueError, match=r"variance: expected channels among .*; found \['a_y'\]"):
        pr.signature_covariance(maps, "r_bar", {"a_y": 1.0})
    with pytest.raises(ValueError, match="output: expected one of .*; found 'J'"):
        pr.signature_covariance(maps, "J", {"f": 1.0})
    with pytest.raises(ValueError, match=r"variance.f: expected nonnegative entries; found \[-1.0\]"):
        pr.signature_covariance(maps, "r_bar", {"f": -1.0})
    with pytest.raises(ValueError, match=r"variance.a_ryu: expected a scalar or 3 entries; found shape \(2,\)"):
        pr.signature_covariance(maps, "r_bar", {"a_ryu": [1.0, 2.0]})
    nominal = d.modes["nominal"]
    no_pdd = replace(d, modes={"nominal": replace(nominal, stealthy_additive=None)})
    with pytest.raises(ValueError, match="mode: expected a mode with a stealthy-attack detector"):
        pr.pdd_signature(no_pdd, "nominal", np.zeros((5, 3)))
    unstable = replace(d, modes={"nominal": replace(nominal, objective_theta_a=None)})
    with pytest.raises(DesignError, match="mode 'nominal'.*has no prediction"):
        pr.modified_maps(unstable, "nominal")
