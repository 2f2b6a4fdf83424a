"""The traditional configuration: its sample step and :func:`simulate_traditional`.

The equations (``eq15-1a``, ``eq14-4b``, ``eq-Youla`` in observer form, and the MC-side
Kalman chi-square detector) are those of the :mod:`cpsdesign.simulation` docstring.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import SimulationError
from .config import Scenario, TraditionalConfig
from .engine import (
    STEP, Bank, Engine, check_call, check_system, constant_segments, event_series, exogenous, name_lookup, quad,
    record_columns, reference, sample_count, split_signals,
)
from .results import TraditionalResult

__all__ = ["TraditionalEngine", "simulate_traditional"]


class TraditionalEngine(Engine):
    """The traditional configuration as a linear step over (plant, ``x_K``, ``Q`` bank, ``x_d``) states.

    Bank blocks ``Q.i`` (every mode's Youla parameter on ``r_K``, all warm); common inputs
    ``Cm = v``; exogenous ``U = [w, nu, f, a_uMC, a_y]``; ``params = (active mode,)``.
    """

    def __init__(self, cfg: TraditionalConfig):
        p = cfg.plant
        self.p, self.cfg = p, cfg
        n_x, n_u, n_y, n_f = p.n_x, p.n_u, p.n_y, p.true_process.n_f
        self.mode_of = {m.name: i for i, m in enumerate(cfg.modes)}
        for m in cfg.modes:
            check_system(m.Q, n_y, n_u, p.dt, f"mode '{m.name}': Q")
        self.bank = Bank([(f"Q.{i}", m.Q) for i, m in enumerate(cfg.modes)])
        self.nm = len(cfg.modes)
        super().__init__(n_s=3 * n_x + self.bank.n, n_e=n_x + n_y + n_f + n_u + n_y, n_c=n_u,
                         out_dims=dict(x=n_x, y=n_y, y_a=n_y, u=n_u, u_MC=n_u, r_K=n_y, r_d=n_y))

    def step(self, X, U, Cm, params):
        """One sample of the traditional configuration (``eq15-1a``, ``eq14-4b``)."""
        (a,) = params
        p, bank, q = self.p, self.bank, self.p.true_process
        assert q.E_f is not None and q.F_f is not None  # Plant.__post_init__ fills them in
        n_x, n_u, n_y, n_f = p.n_x, p.n_u, p.n_y, q.n_f
        nb = bank.n
        x, xK, xb, xd = X[:, :n_x], X[:, n_x:2 * n_x], X[:, 2 * n_x:2 * n_x + nb], X[:, 2 * n_x + nb:]
        o = np.cumsum([0, n_x, n_y, n_f, n_u, n_y])
        w, nu, f, a_u, a_y = (U[:, o[i]:o[i + 1]] for i in range(5))
        v = Cm
        c = bank.outputs(xb)
        y0 = x @ q.C.T + f @ q.F_f.T + nu  # the true process (its D is the model's)
        # r_K = y^a - C x_K - D u_o with y^a = y0 + D (u_K + v + a_uMC) + a_y: no algebraic loop.
        if self.cfg.reference == "output":
            r_K = y0 + (v + a_u) @ p.D.T + a_y - xK @ p.C.T
        else:
            r_K = y0 + a_u @ p.D.T + a_y - xK @ p.C.T
        u_K = xK @ p.F.T + c[:, bank.cslice[f"Q.{a}"]] + r_K @ bank.D[f"Q.{a}"].T
        u_MC = u_K + v
        u = u_MC + a_u
        y = y0 + u @ p.D.T
        y_a = y + a_y
        r_d = y_a - xd @ p.C.T - u_MC @ p.D.T
        u_o = u_K if self.cfg.reference == "output" else u_MC
        xb_n = bank.update(xb, {f"Q.{i}": r_K for i in range(self.nm)})
        x_n = x @ q.A.T + u @ q.B.T + f @ q.E_f.T + w
        xK_n = xK @ p.A.T + u_o @ p.B.T + r_K @ p.L.T
        xd_n = xd @ p.A.T + u_MC @ p.B.T + r_d @ p.L.T
        Y = np.concatenate([x, y, y_a, u, u_MC, r_K, r_d], axis=1)
        return np.concatenate([x_n, xK_n, xb_n, xd_n], axis=1), Y


def _check_scenario(scenario: Scenario) -> None:
    """Reject what only the modified configuration has."""
    if scenario.psi_events:
        raise SimulationError("the traditional configuration has no Psi term")
    if scenario.switch_on_detection:
        raise SimulationError("detection-triggered mode switches are implemented for the modified configuration only")


def simulate_traditional(
    config: TraditionalConfig,
    scenario: Scenario,
    runs: int = 1,
    seed: int | np.random.SeedSequence | None = 0,
    *,
    record: Sequence[str] | None = None,
    method: str = "fast",
) -> TraditionalResult:
    """Monte Carlo simulation of the traditional configuration (``eq15-1a``, ``eq14-4b``).

    Same conventions as :func:`~cpsdesign.simulation.simulate_modified`; attacks may use the
    channels ``a_uMC`` and ``a_y`` (``eq14-4b``); ``psi_events`` and multiplicative attacks
    are not defined here. ``record`` selects among ``x, y, y_a, u, u_MC, r_K, r_d`` (``J``
    needs ``r_d``).
    """
    check_call(runs, method)
    _check_scenario(scenario)
    eng = TraditionalEngine(config)
    p = config.plant
    n_steps = sample_count(scenario.duration, p.dt)
    t = np.arange(n_steps) * p.dt
    v, v0 = reference(config.T, scenario, n_steps, p.n_u)
    if np.any(v0):
        raise SimulationError("v_bar0 (plant-side reference baseline) exists only in the modified configuration")
    mode_index = event_series(scenario.mode_events, n_steps, p.dt, 0, name_lookup(eng.mode_of, "mode"), "mode")
    w, nu, add, chans = exogenous(p, scenario, runs, seed, n_steps, {"f", "a_uMC", "a_y"})
    if chans:
        raise SimulationError("multiplicative attacks act on r_yu, which the traditional configuration does not send")
    U = np.concatenate([w, nu, add["f"], add["a_uMC"], add["a_y"]], axis=2).transpose(1, 0, 2).copy()
    runtime = STEP if method == "step" else None
    segments = [(k0, k1, (int(mode_index[k0]),), runtime) for k0, k1 in constant_segments([mode_index], n_steps)]
    basic = tuple(eng.out_dims)
    keep, out_cols = record_columns(eng, basic, record)
    sig = split_signals(eng.run(segments, U, v, runs, out_cols), keep, eng.out_dims)
    J = quad(sig["r_d"], np.linalg.inv(p.Sigma_ry)) if "r_d" in sig else None
    return TraditionalResult(
        t=t, dt=p.dt, v=v, mode_names=tuple(m.name for m in config.modes), mode_index=mode_index,
        f=add["f"], a_uMC=add["a_uMC"], a_y=add["a_y"], **{k: sig.get(k) for k in basic}, J=J,
    )
