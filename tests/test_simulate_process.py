"""The simulator with a true process different from the design model (``PlantSide.process``)."""

from __future__ import annotations

from dataclasses import replace

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
from scipy import stats

from cpsdesign.errors import SimulationError
from cpsdesign.lti.systems import ss_data
from cpsdesign.plantfile.read import Plant
from cpsdesign.simulation import (
    Mode, ModifiedConfig, PlantSide, Scenario, TraditionalConfig, TraditionalMode, simulate_modified,
    simulate_traditional,
)

V_BAR = np.array([0.1, 0.05, 0.02])


@pytest.fixture(scope="module")
def model(robotino):
    r = robotino
    return Plant("robotino", r.dt, r.A, r.B, r.C, r.D, r.Sigma_w, r.Sigma_nu, F_f=[[1], [0], [0]])


@pytest.fixture(scope="module")
def nominal(robotino):
    q = robotino.modes["nominal"]
    return Mode("nominal", q["Q_r1"], q["Q_r2"], q["Q_uMC"])


@pytest.fixture(scope="module")
def member(model):
    """A process that differs from the model in A, B, C, the noise and the fault input (same D)."""
    pattern = np.array([[1.0, -0.5, 0.2], [0.3, 1.0, -0.4], [-0.2, 0.6, 1.0]])
    return replace(model, name="member", A=model.A + 0.25 * pattern, B=1.5 * model.B,
                   C=model.C + 0.05 * pattern.T, Sigma_w=2.0 * model.Sigma_w, Sigma_nu=0.5 * model.Sigma_nu,
                   F_f=np.array([[0.5], [0.5], [0.0]]))


def test_process_equal_to_the_model_reproduces_the_default(model, nominal, robotino):
    # The same arithmetic on equal arrays: a distinct Plant object with the model's arrays gives the
    # default's numbers bit for bit (modified and traditional configurations).
    r = robotino
    same = replace(model, name="copy")
    base, copy_ = PlantSide(model, r.F, r.L, r.Sigma_ry), PlantSide(model, r.F, r.L, r.Sigma_ry, process=same)
    assert base.process is model and copy_.process is not model
    scen = Scenario(5.0, V_BAR)
    a = simulate_modified(ModifiedConfig(base, (nominal,), r.T), scen, runs=3, seed=4)
    b = simulate_modified(ModifiedConfig(copy_, (nominal,), r.T), scen, runs=3, seed=4)
    for name in ("x", "y", "u", "r_y", "r_yu", "u_MC"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    modes = (TraditionalMode("q", r.modes["nominal"]["Q_r1"]),)
    ta = simulate_traditional(TraditionalConfig(base, modes, r.T), scen, runs=2, seed=1)
    tb = simulate_traditional(TraditionalConfig(copy_, modes, r.T), scen, runs=2, seed=1)
    assert np.array_equal(ta.r_d, tb.r_d) and np.array_equal(ta.y, tb.y)


def _closed_loop(process: Plant, model: Plant, F, L, mode: Mode):
    """The augmented closed loop (process + nominal observer + u = F x_hat + K r_y), built by hand.

    ``K = Q_uMC (I - Q_r2 Q_uMC)^{-1} Q_r1`` is the map ``r_y -> u - F x_hat`` of the modified loop
    without attacks and reference (eq16-20). States ``[x, x_hat, x_K]``, inputs ``[w, nu]``, output ``r_y``
    (``D = 0``: ``r_y = C_p x + nu - C x_hat``).
    """
    K = ct.feedback(mode.Q_uMC, mode.Q_r2, sign=1) * mode.Q_r1
    Ak, Bk, Ck, Dk = ss_data(K)
    Ap, Bp, Cp = process.A, process.B, process.C
    A, B, C = model.A, model.B, model.C
    n, nk, ny = A.shape[0], Ak.shape[0], C.shape[0]
    # r_y = Cr s + nu with s = [x, x_hat, x_K]; d = u - F x_hat = Ck x_K + Dk r_y.
    Cr = np.hstack([Cp, -C, np.zeros((ny, nk))])
    Cd = np.hstack([np.zeros((Ck.shape[0], n)), np.zeros((Ck.shape[0], n)), Ck]) + Dk @ Cr
    Cu = np.hstack([np.zeros((F.shape[0], n)), F, np.zeros((F.shape[0], nk))]) + Cd
    Acl = np.vstack([np.hstack([Ap, np.zeros((n, n + nk))]) + Bp @ Cu,
                     np.hstack([np.zeros((n, n)), A, np.zeros((n, nk))]) + B @ Cu + L @ Cr,
                     np.hstack([np.zeros((nk, 2 * n)), Ak]) + Bk @ Cr])
    # Inputs [w, nu]: w enters x; nu enters r_y (so d, u, x_hat, x_K).
    Bw = np.vstack([np.eye(n), np.zeros((n + nk, n))])
    Bnu = np.vstack([Bp @ Dk, B @ Dk + L, Bk])
    Bcl = np.hstack([Bw, Bnu])
    Sigma = sla.block_diag(process.Sigma_w, process.Sigma_nu)
    P = sla.solve_discrete_lyapunov(Acl, Bcl @ Sigma @ Bcl.T)
    Dr = np.hstack([np.zeros((ny, n)), np.eye(ny)])
    return Acl, Cr @ P @ Cr.T + Dr @ Sigma @ Dr.T


def test_mismatched_process_r_y_covariance_matches_lyapunov(model, member, nominal, robotino):
    # Prediction: the discrete Lyapunov equation of the hand-built augmented loop above (an independent
    # route: no simulator code). Measurement: 200 independent seeded runs; per run the time average of
    # r_y r_y^T after the transient, whose run-to-run spread gives a confidence interval for every entry.
    r = robotino
    Acl, S_pred = _closed_loop(member, model, r.F, r.L, nominal)
    assert max(abs(np.linalg.eigvals(Acl))) < 0.9
    side = PlantSide(model, r.F, r.L, r.Sigma_ry, process=member)
    runs, burn, n = 200, 100, 400
    res = simulate_modified(ModifiedConfig(side, (nominal,), r.T), Scenario((burn + n) * r.dt, np.zeros(3)),
                            runs=runs, seed=7, record=("r_y",))
    ry = res.r_y[:, burn:]
    per_run = np.einsum("rti,rtj->rij", ry, ry) / n
    mean, sem = per_run.mean(0), per_run.std(0, ddof=1) / np.sqrt(runs)
    z = stats.norm.ppf(1 - 1e-4 / 2)          # 9 entries, each two-sided at 1e-4
    assert np.all(np.abs(mean - S_pred) <= z * sem), (mean - S_pred) / sem
    # The mismatch matters: the nominal Sigma_ry lies more than 5 half-widths outside the interval (measured: 6.2).
    assert np.max(np.abs(mean - r.Sigma_ry) / sem) > 5 * z


def test_mismatched_fault_input_uses_the_process(model, member, nominal, robotino):
    # A deterministic fault f = 1 on the process's F_f = [0.5, 0.5, 0]: y moves by exactly F_f f at the
    # onset sample (the loop reacts one sample later), not by the model's [1, 0, 0].
    from cpsdesign.simulation.attacks import BiasFault

    r = robotino
    side = PlantSide(model, r.F, r.L, r.Sigma_ry, process=member)
    cfg = ModifiedConfig(side, (nominal,), r.T)
    scen = Scenario(2.0, V_BAR, noise=False)
    base = simulate_modified(cfg, scen, runs=1, seed=0)
    k = 10
    fault = BiasFault(k * r.dt, 2.0, mean=1.0)
    faulty = simulate_modified(cfg, Scenario(2.0, V_BAR, noise=False, faults=(fault,)), runs=1, seed=0)
    dy = faulty.y[0, k] - base.y[0, k]
    assert np.allclose(dy, [0.5, 0.5, 0.0], atol=1e-12)


def test_process_of_other_dimensions_or_feedthrough_is_rejected(model, robotino):
    r = robotino
    small = Plant("p", r.dt, np.eye(2) * 0.5, np.ones((2, 3)), np.ones((3, 2)), r.D, np.eye(2), np.eye(3))
    with pytest.raises(SimulationError, match=r"process has \(n_x, n_u, n_y\) = \(2, 3, 3\)"):
        PlantSide(model, r.F, r.L, r.Sigma_ry, process=small)
    with pytest.raises(SimulationError, match="process feedthrough D differs"):
        PlantSide(model, r.F, r.L, r.Sigma_ry, process=replace(model, D=np.full((3, 3), 1e-3)))
    with pytest.raises(SimulationError, match="sample time 0.2"):
        PlantSide(model, r.F, r.L, r.Sigma_ry, process=replace(model, dt=0.2))
    with pytest.raises(SimulationError, match="process must be a cpsdesign.plantfile.read.Plant"):
        PlantSide(model, r.F, r.L, r.Sigma_ry, process="plant")
