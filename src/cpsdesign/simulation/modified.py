"""The modified configuration: its sample step as named steps and :func:`simulate_modified`.

The equations and modelling choices (algebraic loop, ``Psi`` compensation, warm mode
switching, switching at detection) are those of the :mod:`cpsdesign.simulation` docstring.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping, NamedTuple, Sequence

import control as ct
import numpy as np
from numpy.typing import NDArray

from ..errors import SimulationError
from ..lti.systems import Array, lsim
from ..lti.timegrid import sample_index, sample_range
from ..lti.tolerances import COND_MAX
from .config import J_REL, ModifiedConfig, Scenario
from .engine import (
    FLUSH_EVERY, STEP, Bank, Engine, check_call, check_system, constant_segments, event_series, exogenous, flush_tiny,
    name_lookup, quad, record_columns, reference, sample_count, split_signals, sumsq,
)
from .results import SimResult

__all__ = ["ModifiedEngine", "SIGNALS", "simulate_modified"]

#: Signals :func:`simulate_modified` can record (post-filter outputs are always kept).
SIGNALS = ("x", "y", "u", "r_y", "r_u", "r_yu", "r_yu_a", "u_MC", "r_attack_in")


class _Sample:
    """One sample's inputs split by signal, rows are runs, and the filter bank's ``C x_b``."""

    __slots__ = ("x", "xh", "xb", "w", "nu", "f", "a_u", "a_r", "v", "v0", "qv", "qpsi", "c", "cslice")
    x: Array
    xh: Array
    xb: Array
    w: Array
    nu: Array
    f: Array
    a_u: Array
    a_r: Array
    v: Array
    v0: Array
    qv: list[Array]
    qpsi: Array
    c: Array
    cslice: Mapping[str, slice]

    def cb(self, name: str) -> Array:
        """``C x`` of the bank block ``name``."""
        return self.c[:, self.cslice[name]]


class _Armed(NamedTuple):
    """A :class:`~cpsdesign.simulation.DetectionSwitch` in samples: ``stat`` is ``None`` for ``J_rel``."""

    stat: slice | None
    threshold: float
    mode: int
    k0: int
    k1: int
    delay: int


def _apply(G, z):
    """``G z`` per run for a channel gain ``G`` (``None``: identity; ``(n, n)`` or ``(runs, n, n)``)."""
    if G is None:
        return z
    if G.ndim == 2:
        return z @ G.T
    return np.einsum("rij,rj->ri", G, z)


class ModifiedEngine(Engine):
    """The modified configuration as a linear step over (plant, observer, filter bank) states.

    Bank blocks per mode ``i``: ``r1.i`` (``Q_r1,i`` on ``r_y``), ``r2.i`` (``Q_r2,i`` on
    ``r_u``), ``uMC.i`` (the MC station's ``Q_uMC,i``), ``qp.i`` (the plant copy of
    ``Q_uMC,i`` on ``r_PD``); then ``psi`` and the post-filters ``post.<name>``. Common inputs
    ``Cm = [v, v0, Q_r2,i v ..., Q_Psi v]``; exogenous ``U = [w, nu, f, a_uMC, a_ryu]``.
    ``params = (active mode, s, channel gain G or None)``.
    """

    def __init__(self, cfg: ModifiedConfig):
        p = cfg.plant
        self.p, self.cfg = p, cfg
        n_x, n_u, n_y, n_f = p.n_x, p.n_u, p.n_y, p.true_process.n_f
        self.modes = cfg.modes
        self.mode_of = {m.name: i for i, m in enumerate(cfg.modes)}
        self.nm = len(cfg.modes)
        blocks = self._mode_blocks()
        self.posts = self._post_filter_list()
        for name, _, _, sys in self.posts:
            check_system(sys, n_y, sys.noutputs, p.dt, f"post-filter '{name}'")
            blocks.append((f"post.{name}", sys))
        self.bank = Bank(blocks)
        self.S_inv = self._loop_inverses()
        if cfg.Psi is not None:
            Dpsi = self.bank.D["psi"]
            self.Dpsi_u, self.Dpsi_y = Dpsi[:, :n_u], Dpsi[:, n_u:]
        else:
            self.Dpsi_u, self.Dpsi_y = np.zeros((n_y, n_u)), np.zeros((n_y, n_y))
        self.P_u = self.Dpsi_u + self.Dpsi_y @ p.D
        out_dims = dict(x=n_x, y=n_y, u=n_u, r_y=n_y, r_u=n_u, r_yu=n_y, r_yu_a=n_y, u_MC=n_u, r_attack_in=n_y)
        for name, _, _, sys in self.posts:
            out_dims[f"post.{name}"] = sys.noutputs
        super().__init__(n_s=2 * n_x + self.bank.n, n_e=n_x + n_y + n_f + n_u + n_y,
                         n_c=2 * n_u + self.nm * n_y + n_y, out_dims=out_dims)

    def _mode_blocks(self) -> list[tuple[str, ct.StateSpace]]:
        """The bank blocks of every mode and of ``Psi``, each checked against the plant."""
        p, cfg = self.p, self.cfg
        n_u, n_y = p.n_u, p.n_y
        blocks = []
        for i, m in enumerate(cfg.modes):
            check_system(m.Q_r1, n_y, n_y, p.dt, f"mode '{m.name}': Q_r1")
            check_system(m.Q_r2, n_u, n_y, p.dt, f"mode '{m.name}': Q_r2")
            check_system(m.Q_uMC, n_y, n_u, p.dt, f"mode '{m.name}': Q_uMC")
            blocks += [(f"r1.{i}", m.Q_r1), (f"r2.{i}", m.Q_r2), (f"uMC.{i}", m.Q_uMC), (f"qp.{i}", m.Q_uMC)]
        if cfg.Psi is not None:
            check_system(cfg.Psi, n_u + n_y, n_y, p.dt, "Psi")
            blocks.append(("psi", cfg.Psi))
        return blocks

    def _post_filter_list(self) -> list[tuple[str, int, str, ct.StateSpace]]:
        """``(name, mode index, input kind, system)``: each mode's own post-filter, then the extra ones."""
        cfg = self.cfg
        posts = []
        for m in cfg.modes:
            if m.post_filter is not None:
                posts.append((m.name, self.mode_of[m.name], "attack", m.post_filter))
        for pf in cfg.post_filters:
            if pf.mode not in self.mode_of:
                raise SimulationError(f"post-filter '{pf.name}' refers to unknown mode '{pf.mode}'")
            if pf.input == "pdd" and cfg.Psi is None:
                raise SimulationError(f"post-filter '{pf.name}' uses r_PDD but the configuration has no Psi")
            posts.append((pf.name, self.mode_of[pf.mode], pf.input, pf.system))
        names = [q[0] for q in posts]
        if len(set(names)) != len(names):
            raise SimulationError(f"post-filter names must be unique; found {names}")
        return posts

    def _loop_inverses(self) -> list[NDArray[np.floating]]:
        """``(I - D_uMC,i D_r2,i)^{-1}`` per mode: the algebraic loop without channel gain must be well posed."""
        D = self.bank.D
        S_inv = []
        for i, m in enumerate(self.cfg.modes):
            S = np.eye(self.p.n_u) - D[f"uMC.{i}"] @ D[f"r2.{i}"]
            if np.linalg.cond(S) > COND_MAX:
                raise SimulationError(f"mode '{m.name}': the loop through Q_uMC and Q_r2 is not well posed "
                                      "(I - D_uMC D_r2 is singular)")
            S_inv.append(np.linalg.inv(S))
        return S_inv

    def cache_key(self, params):
        a, s, G = params
        return (a, s, None if G is None else G.tobytes())

    def _unpack(self, X: Array, U: Array, Cm: Array) -> _Sample:
        p, nm = self.p, self.nm
        n_x, n_u, n_y, n_f = p.n_x, p.n_u, p.n_y, p.true_process.n_f
        z = _Sample()
        z.x, z.xh, z.xb = X[:, :n_x], X[:, n_x:2 * n_x], X[:, 2 * n_x:]
        o = np.cumsum([0, n_x, n_y, n_f, n_u, n_y])
        z.w, z.nu, z.f, z.a_u, z.a_r = (U[:, o[i]:o[i + 1]] for i in range(5))
        z.v, z.v0 = Cm[:, :n_u], Cm[:, n_u:2 * n_u]
        z.qv = [Cm[:, 2 * n_u + i * n_y: 2 * n_u + (i + 1) * n_y] for i in range(nm)]
        z.qpsi = Cm[:, 2 * n_u + nm * n_y:]
        z.c, z.cslice = self.bank.outputs(z.xb), self.bank.cslice
        return z

    def _open_loop(self, z: _Sample):
        """The signals that do not depend on ``r_u``.

        ``y0 = C x + F_f f + nu`` (``y = y0 + D u``; the process's ``C``, ``F_f``),
        ``r_y = y0 - C x_hat`` (the model's ``C``; ``D u`` cancels: both have the same ``D``),
        ``q1[i] = Q_r1,i r_y``, ``base_u = F x_hat + v0`` (``u = base_u + r_u``) and ``p1``,
        the part of ``Psi [u; y]`` without ``r_u``: ``r_PD = s (p1 + P_u r_u)``.
        """
        p, D, q = self.p, self.bank.D, self.p.true_process
        assert q.F_f is not None  # Plant.__post_init__ fills it in
        y0 = z.x @ q.C.T + z.f @ q.F_f.T + z.nu
        r_y = y0 - z.xh @ p.C.T
        q1 = [z.cb(f"r1.{i}") + r_y @ D[f"r1.{i}"].T for i in range(self.nm)]
        c_psi = z.cb("psi") if self.cfg.Psi is not None else 0.0
        base_u = z.xh @ p.F.T + z.v0
        p1 = c_psi + base_u @ self.P_u.T + y0 @ self.Dpsi_y.T
        return y0, r_y, q1, base_u, p1

    def _loop_solve(self, z: _Sample, a: int, s: float, G, q1_a: Array, p1: Array, c_r2: Array,
                    c_uMC: Array) -> Array:
        """``r_u`` from the loop plant <-> network <-> MC station within one sample (no network delay).

        With ``c_*`` the active mode's filter outputs ``C x`` and ``r_PD = s (p1 + P_u r_u)``:
        ``r_u = u_MC + a_uMC - Q_uMC r_PD`` (plant copy), ``u_MC = c_uMC + D_uMC (G r_yu + a_ryu
        - Q_r2 v) + v``, ``r_yu = q1 + c_r2 + D_r2 r_u + r_PD``, so
        ``(I - D_uMC G D_r2 + s D_uMC (I - G) P_u) r_u = rhs`` (``G = I``: the inverse of
        :meth:`_loop_inverses`).
        """
        D = self.bank.D
        n_u, n_y = self.p.n_u, self.p.n_y
        D_uMC, D_r2 = D[f"uMC.{a}"], D[f"r2.{a}"]
        known = q1_a + c_r2 + s * p1
        rhs = (z.v + z.a_u - z.cb(f"qp.{a}") - s * (p1 @ D_uMC.T) + c_uMC
               + (_apply(G, known) + z.a_r - z.qv[a]) @ D_uMC.T)
        if G is None:
            return rhs @ self.S_inv[a].T
        I_y = np.eye(n_y)
        S = np.eye(n_u) - D_uMC @ G @ D_r2 + s * D_uMC @ (I_y - G) @ self.P_u
        return np.linalg.solve(S, rhs[..., None])[..., 0] if S.ndim == 3 else np.linalg.solve(S, rhs.T).T

    def _mode_inputs(self, z: _Sample, a: int, q1, r_u, r_pd, r_yu, r_yu_a) -> list[Array]:
        """Input of every mode's MC-side ``Q_uMC``: ``r_yu^a - Q_r2,a v`` for the active mode ``a``,
        ``r_yu^a + (r_yu,i - r_yu) - Q_r2,i v`` for an inactive mode ``i`` (warm switching)."""
        D = self.bank.D
        e = []
        for i in range(self.nm):
            if i == a:
                e.append(r_yu_a - z.qv[a])
            else:
                r_yu_i = q1[i] + z.cb(f"r2.{i}") + r_u @ D[f"r2.{i}"].T + r_pd
                e.append(r_yu_a + (r_yu_i - r_yu) - z.qv[i])
        return e

    def _post_filters(self, z: _Sample, e: list[Array], s: float, inputs: dict, outs: dict) -> None:
        """Post-filter inputs (``eq-ad-post-filter``: ``e_i``; ``eq-PFD2``: ``e_i - s Q_Psi v``) and outputs."""
        D = self.bank.D
        for name, i, kind, _ in self.posts:
            inp = e[i] if kind == "attack" else e[i] - s * z.qpsi
            inputs[f"post.{name}"] = inp
            outs[f"post.{name}"] = z.cb(f"post.{name}") + inp @ D[f"post.{name}"].T

    def step(self, X, U, Cm, params):
        """One sample of the modified configuration (``eq15-38a``, ``eq15-38``, ``eq16-32``)."""
        a, s, G = params
        p, D = self.p, self.bank.D
        z = self._unpack(X, U, Cm)
        y0, r_y, q1, base_u, p1 = self._open_loop(z)
        c_r2, c_uMC = z.cb(f"r2.{a}"), z.cb(f"uMC.{a}")
        r_u = self._loop_solve(z, a, s, G, q1[a], p1, c_r2, c_uMC)
        u = base_u + r_u
        y = y0 + u @ p.D.T
        r_pd = s * (p1 + r_u @ self.P_u.T)
        r_yu = q1[a] + c_r2 + r_u @ D[f"r2.{a}"].T + r_pd
        r_yu_a = _apply(G, r_yu) + z.a_r
        u_MC = c_uMC + (r_yu_a - z.qv[a]) @ D[f"uMC.{a}"].T + z.v
        e = self._mode_inputs(z, a, q1, r_u, r_pd, r_yu, r_yu_a)
        inputs = {}
        for i in range(self.nm):
            inputs[f"r1.{i}"], inputs[f"r2.{i}"] = r_y, r_u
            inputs[f"uMC.{i}"], inputs[f"qp.{i}"] = e[i], r_pd
        if self.cfg.Psi is not None:
            inputs["psi"] = np.concatenate([u, y], axis=1)
        outs = dict(x=z.x, y=y, u=u, r_y=r_y, r_u=r_u, r_yu=r_yu, r_yu_a=r_yu_a, u_MC=u_MC, r_attack_in=e[a])
        self._post_filters(z, e, s, inputs, outs)
        xb_n = self.bank.update(z.xb, inputs)
        q = p.true_process
        assert q.E_f is not None  # Plant.__post_init__ fills it in
        x_n = z.x @ q.A.T + u @ q.B.T + z.f @ q.E_f.T + z.w
        xh_n = z.xh @ p.A.T + u @ p.B.T + r_y @ p.L.T
        Y = np.concatenate([outs[k] for k in self.out_dims], axis=1)
        return np.concatenate([x_n, xh_n, xb_n], axis=1), Y

    def _with_channel_offset(self, Uk: Array, h: Array) -> Array:
        """``Uk`` with a dynamic channel's offset ``h`` added to ``a_ryu`` (a copy)."""
        Uk = Uk.copy()
        Uk[:, slice(self.n_e - self.p.n_y, self.n_e)] += h
        return Uk

    def step_runtime(self, X, Uk, Cmk, params, runtime, k):
        if runtime == STEP:
            return self.step(X, Uk, Cmk, params)
        a, s, ch = params
        j = k - ch.k0
        G, h = runtime.gain(j)
        Xn, Y = self.step(X, self._with_channel_offset(Uk, h), Cmk, (a, s, G))
        runtime.update(j, Y[:, self.out_slices["r_yu"]])
        return Xn, Y

    def _step_per_run_mode(self, X, Uk, Cmk, mode: Array, s: float, ch, k: int):
        """Sample ``k`` with run ``r`` in mode ``mode[r]``: :meth:`step` once per present mode, on all runs."""
        G, rt = None if ch is None else ch.Pi, None
        if ch is not None and ch.runtime is not None:
            rt, j = ch.runtime, k - ch.k0
            G, h = rt.gain(j)
            Uk = self._with_channel_offset(Uk, h)
        present = np.unique(mode)
        if present.size == 1:
            X_n, Yk = self.step(X, Uk, Cmk, (int(present[0]), s, G))
        else:
            X_n, Yk = np.empty_like(X), np.empty((X.shape[0], self.n_out))
            for a in present:
                Xa, Ya = self.step(X, Uk, Cmk, (int(a), s, G))
                sel = mode == a
                X_n[sel], Yk[sel] = Xa[sel], Ya[sel]
        if rt is not None:
            rt.update(j, Yk[:, self.out_slices["r_yu"]])
        return X_n, Yk

    def _detect(self, k: int, T: int, Yk: Array, W: NDArray[np.floating], switches: Sequence[_Armed], detect: Array,
                switch: Array) -> None:
        """First alarms at sample ``k`` of the armed switches, in place: ``detect = k``, ``switch = k + delay``."""
        r_y_sl = self.out_slices["r_y"]
        for i, (sl, thr, _, k0, k1, delay) in enumerate(switches):
            if k0 <= k < k1:
                armed = detect[:, i] < 0
                if armed.any():
                    stat = quad(Yk[:, r_y_sl], W) if sl is None else sumsq(Yk[:, sl])
                    new = armed & (stat > thr)
                    detect[new, i] = k
                    if k + delay < T:
                        switch[new, i] = k + delay

    def run_switching(self, U: Array, Cm: Array, runs: int, out_cols: NDArray[np.intp], *, psi: Array, chan_id: Array,
                      chans: Sequence, events: Sequence[tuple[int, int]], switches: Sequence[_Armed]):
        """Per-sample loop with a per-run active mode (detection-triggered switches).

        Every sample evaluates :meth:`step` once per mode that is active in some run, always on
        all runs, and keeps each run's row of its own mode; a row's value does not depend on the
        other rows, so runs that share a mode history get the numbers of the plain ``"step"``
        path bit for bit. ``events``: scheduled ``(sample, mode)`` in order; ``switches``: the
        detection switches in samples.

        Returns ``Y`` ``(T, runs, len(out_cols))``, the active mode ``(runs, T)``, and the
        detection and switch samples ``(runs, n_switches)`` (``-1``: none).
        """
        T = U.shape[0]
        Y = np.empty((T, runs, out_cols.size))
        X = np.zeros((runs, self.n_s))
        mode = np.zeros(runs, dtype=int)
        mode_rec = np.empty((runs, T), dtype=int)
        detect = np.full((runs, len(switches)), -1)
        switch = np.full((runs, len(switches)), -1)
        at = {}
        for k, m in events:
            at[k] = m  # the last scheduled event of a sample wins
        W = np.linalg.inv(self.p.Sigma_ry)
        for k in range(T):
            if k in at:
                mode[:] = at[k]
            for i, sw in enumerate(switches):
                hit = switch[:, i] == k
                if hit.any():
                    mode[hit] = sw.mode
            ch = chans[chan_id[k]] if chan_id[k] >= 0 else None
            X, Yk = self._step_per_run_mode(X, U[k], Cm[k][None, :], mode, float(psi[k]), ch, k)
            Y[k] = Yk[:, out_cols]
            mode_rec[:, k] = mode
            if k % FLUSH_EVERY == 0:
                flush_tiny(X)
            self._detect(k, T, Yk, W, switches, detect, switch)
        return Y, mode_rec, detect, switch


def _channel_ids(chans: Sequence, n_steps: int) -> Array:
    """Per sample, the index of the multiplicative channel attack acting (``-1``: none)."""
    chan_id = np.full(n_steps, -1)
    for i, ch in enumerate(chans):
        if np.any(chan_id[ch.k0:ch.k1] >= 0):
            raise SimulationError("two multiplicative attacks overlap in time")
        chan_id[ch.k0:ch.k1] = i
    return chan_id


def _exogenous_inputs(w: Array, nu: Array, add: dict, chans: Sequence) -> Array:
    """``U = [w, nu, f, a_uMC, a_ryu]``, ``(T, runs, n_e)``; a constant-gain channel adds ``(I - Pi_a) zeta``."""
    a_r_eff = add["a_ryu"].copy()
    for ch in chans:
        if ch.runtime is None:
            a_r_eff[:, ch.k0:ch.k1] += ch.offset[:, None, :]
    return np.concatenate([w, nu, add["f"], add["a_uMC"], a_r_eff], axis=2).transpose(1, 0, 2).copy()


def _common_inputs(config: ModifiedConfig, v: Array, v0: Array, n_steps: int) -> Array:
    """``Cm = [v, v0, Q_r2,i v ..., Q_Psi v]``: the MC-side filters driven by ``v`` alone, ``Q_Psi = Psi [M; N]``."""
    p = config.plant
    qv = [lsim(m.Q_r2, v) for m in config.modes]
    if config.Psi is not None:
        qpsi = lsim(config.Psi * p.factors.MN, v)
    else:
        qpsi = np.zeros((n_steps, p.n_y))
    return np.concatenate([v, v0, *qv, qpsi], axis=1)


def _segments(mode_index: Array, psi: Array, chan_id: Array, chans: Sequence, method: str, n_steps: int):
    """``(k0, k1, params, runtime)`` of the segments of constant mode, ``s`` and channel."""
    segments = []
    for k0, k1 in constant_segments([mode_index, psi, chan_id], n_steps):
        a, s, cid = int(mode_index[k0]), float(psi[k0]), int(chan_id[k0])
        ch = chans[cid] if cid >= 0 else None
        if ch is not None and ch.runtime is not None:
            segments.append((k0, k1, (a, s, ch), ch.runtime))
        elif method == "step":
            segments.append((k0, k1, (a, s, None if ch is None else ch.Pi), STEP))
        else:
            segments.append((k0, k1, (a, s, None if ch is None else ch.Pi), None))
    return segments


def _detection_plan(eng: ModifiedEngine, scenario: Scenario, n_steps: int):
    """The scheduled mode events and the detection switches of ``scenario`` in samples."""
    dt = eng.p.dt
    lookup = name_lookup(eng.mode_of, "mode")
    events = [(sample_index(float(t), dt), lookup(m)) for t, m in sorted(scenario.mode_events, key=lambda e: e[0])]
    post_names = {name for name, _, _, _ in eng.posts}
    switches = []
    for sw in scenario.switch_on_detection:
        if sw.statistic == J_REL:
            sl = None
        elif sw.statistic in post_names:
            sl = eng.out_slices[f"post.{sw.statistic}"]
        else:
            raise SimulationError(f"DetectionSwitch: unknown statistic '{sw.statistic}'; known: "
                                  f"{sorted({J_REL} | post_names)}")
        k0, k1 = sample_range(sw.t0, sw.t1, dt, n_steps)
        switches.append(_Armed(sl, sw.threshold, lookup(sw.mode), k0, k1, sw.delay))
    return events, switches


def simulate_modified(
    config: ModifiedConfig,
    scenario: Scenario,
    runs: int = 1,
    seed: int | np.random.SeedSequence | None = 0,
    *,
    record: Sequence[str] | None = None,
    method: str = "fast",
) -> SimResult:
    """Monte Carlo simulation of the modified configuration (equations: :mod:`cpsdesign.simulation`).

    Parameters
    ----------
    config : ModifiedConfig
    scenario : Scenario
    runs : int
        Independent Monte Carlo runs, simulated in parallel.
    seed : int or SeedSequence
        Seed of ``numpy.random.default_rng``-style streams: noise ``w``, ``nu``, each fault
        and each attack draw from their own child streams, so adding an attack changes no
        noise sample and run ``i`` does not depend on ``runs``.
    record : sequence of str, optional
        Signals to keep among ``x, y, u, r_y, r_u, r_yu, r_yu_a, u_MC, r_attack_in`` (all
        by default); post-filter outputs are always kept. ``J_rel`` needs ``r_y``.
    method : {"fast", "step"}
        ``"fast"`` turns each segment into one matrix (exact for the linear step);
        ``"step"`` evaluates the step equations sample by sample (reference path). With
        ``scenario.switch_on_detection`` the mode depends on the simulated data of each run,
        which the segment matrices cannot express, so the simulation always runs sample by
        sample (the ``"step"`` path with a per-run active mode, :meth:`ModifiedEngine.run_switching`):
        its numbers equal those of ``method="step"`` without the switches for every run and
        sample before that run's first switch, bit for bit.

    Returns
    -------
    SimResult
    """
    check_call(runs, method)
    eng = ModifiedEngine(config)
    p = config.plant
    n_steps = sample_count(scenario.duration, p.dt)
    t = np.arange(n_steps) * p.dt
    v, v0 = reference(config.T, scenario, n_steps, p.n_u)
    mode_index = event_series(scenario.mode_events, n_steps, p.dt, 0, name_lookup(eng.mode_of, "mode"), "mode")
    psi = event_series(scenario.psi_events, n_steps, p.dt, False, bool, "psi")
    if psi.any() and config.Psi is None:
        raise SimulationError("psi_events switch Psi on but the configuration has no Psi")
    w, nu, add, chans = exogenous(p, scenario, runs, seed, n_steps, {"f", "a_uMC", "a_ryu"})
    chan_id = _channel_ids(chans, n_steps)
    U = _exogenous_inputs(w, nu, add, chans)
    Cm = _common_inputs(config, v, v0, n_steps)
    keep, out_cols = record_columns(eng, SIGNALS, record, [k for k in eng.out_dims if k.startswith("post.")])
    if scenario.switch_on_detection:
        events, switches = _detection_plan(eng, scenario, n_steps)
        Y, mode_index, detect, switch = eng.run_switching(U, Cm, runs, out_cols, psi=psi, chan_id=chan_id,
                                                          chans=chans, events=events, switches=switches)
    else:
        Y = eng.run(_segments(mode_index, psi, chan_id, chans, method, n_steps), U, Cm, runs, out_cols)
        detect = switch = np.full((runs, 0), -1)
    sig = split_signals(Y, keep, eng.out_dims)
    J_rel = quad(sig["r_y"], np.linalg.inv(p.Sigma_ry)) if "r_y" in sig else None
    post = {k[5:]: sig[k] for k in sig if k.startswith("post.")}
    J = {k: sumsq(z) for k, z in post.items()}
    return SimResult(
        t=t, dt=p.dt, v=v, mode_names=tuple(m.name for m in config.modes), mode_index=mode_index,
        psi_active=psi, f=add["f"], a_uMC=add["a_uMC"], a_ryu=add["a_ryu"],
        **{k: sig.get(k) for k in SIGNALS}, J_rel=J_rel,
        post=MappingProxyType(post), J=MappingProxyType(J),
        switches=scenario.switch_on_detection, detect_index=detect, switch_index=switch,
    )
