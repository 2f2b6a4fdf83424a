"""The switched plant side of the moving-target defense (Theorem ``th1``) and the MC station's reconstruction.

Derivation (``docs/moving-target.md``). Mode ``i`` of ``Gamma`` runs, on the plant side of ``eq15-38``::

    x_hat_i+ = A x_hat_i + B u + L_i r_y_i,   r_y_i = y - C x_hat_i - D u,
    u_i = F_i x_hat_i + Q_i r_y_i + V_0i (v0 + u_MC^a),      V_0i = [X_i Y_i][M; N],
    r_yu_i = Q_r1 R_0i r_y_i + Q_r2 V_0i u_MC^a               (R_0i r_y_i = r_y, Corollary th2)

and transmits ``r_yu_i``; the MC station, which knows the active mode ``i``, reconstructs
``r_yu = r_yu_i^a + Q_r2 (I - V_0i) u_MC`` and runs its ``Q_uMC`` and post-filter on ``r_yu - Q_r2 v``.
Every ``u_i`` equals the nominal ``u = F x_hat + v0 + u_MC^a`` as a map of ``(y, v0 + u_MC^a)`` from zero
state (``th1``: ``u_i - u = -V_0i (X u + Y y - v_bar)``), whatever ``u`` is applied, because each observer is
driven by the applied ``u``. Hence:

* ``banks="parallel"`` (all ``kappa`` plant sides and the station's ``kappa`` filters ``Q_r2 (I - V_0i)`` run
  at all times, only the active one's ``u_i`` and ``r_yu_i`` are used): a switch is exact, the loop is the
  nominal one to rounding and the reconstruction equals the nominal ``r_yu`` attack-free.
* ``banks="reset"`` (only the active mode's filters hold a state; at a switch they restart from zero): the
  new mode's ``u_i`` and ``r_yu_i`` differ by the free response of its filters, a transient that decays with
  their spectral radii (measured by ``verify``'s claim, not assumed).

With an attack, ``r_yu - r_yu,nominal = a_ryu + Q_r2 (V_0i - I) a_uMC``: an ``a_ryu = -Q_r2 a_uMC`` designed on
the nominal loop leaves ``Q_r2 (V_0i - I) a_uMC``. ``station="nominal"`` is the wrong reconstruction (the
station treats ``r_yu_i`` as ``r_yu``), for the test that ``verify`` catches it.

Only what the moving-target claims need is modelled: additive attacks on ``a_uMC`` / ``a_ryu`` and static
multiplicative channels ``Pi_a`` (``eq-sa-de``; the paper's Kalman attack ``eq-sa-de1`` tends to the static
``Pi_a = -I``, :mod:`cpsdesign.verification.montecarlo.channel_law`); no ``Psi``, no faults.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import SimulationError
from ..lti.systems import Array, ss, static_gain
from ..synthesis.moving_target import MovingTargetDesign
from .config import ModifiedConfig, Scenario
from .engine import FLUSH_EVERY, exogenous, flush_tiny, reference, sample_count
from .network import Block, LinearSystem, connect

__all__ = ["MovingTargetResult", "NOMINAL", "moving_target_loop", "simulate_moving_target"]

#: Mode index of the nominal plant side (``F``, ``L``, no ``Q``) in a mode sequence.
NOMINAL = -1
#: Signals of :class:`MovingTargetResult` (``(runs, T, dim)`` each).
SIGNALS = ("y", "u", "u_MC", "r_yu_i", "r_yu", "e", "r")


@dataclass(frozen=True, eq=False)
class MovingTargetResult:
    """Signals of a moving-target run, each ``(runs, T, dim)``: ``y``, ``u``, ``u_MC``, the transmitted
    ``r_yu_i`` (before the network), the station's reconstruction ``r_yu``, ``e = r_yu - Q_r2 v`` and the regular
    detector's ``r`` (post-filter output); ``J = r^T r`` ``(runs, T)``; ``mode_index`` ``(T,)`` (-1: nominal)."""

    t: Array
    mode_index: Array
    y: Array
    u: Array
    u_MC: Array
    r_yu_i: Array
    r_yu: Array
    e: Array
    r: Array
    J: Array


def _bank(j: int, p, F_j, L_j, Q_j, V_j, R_j, Q_r1, Q_r2) -> list[Block]:
    """Plant side ``j`` driven by the applied ``u``, ``y``, ``v0`` and ``u_MC^a``: outputs ``u{j}`` and ``t{j}``."""
    n_x, n_u, n_y, dt = p.n_x, p.n_u, p.n_y, p.dt
    obs = ss(p.A - L_j @ p.C, np.hstack([p.B - L_j @ p.D, L_j]), np.vstack([np.eye(n_x), -p.C]),
             np.vstack([np.zeros((n_x, n_u + n_y)), np.hstack([-p.D, np.eye(n_y)])]), dt)
    return [
        Block(f"obs{j}", obs, ("u", "y"), ((f"xh{j}", n_x), (f"ry{j}", n_y))),
        Block(f"Q{j}", Q_j, (f"ry{j}",), ((f"rq{j}", n_u),)),
        Block(f"Vv{j}", V_j, ("v0",), ((f"pv{j}", n_u),)),
        Block(f"Vu{j}", V_j, ("uMCa",), ((f"pu{j}", n_u),)),
        Block(f"ub{j}", static_gain(np.hstack([F_j, np.eye(n_u), np.eye(n_u), np.eye(n_u)]), dt),
              (f"xh{j}", f"rq{j}", f"pv{j}", f"pu{j}"), ((f"u{j}", n_u),)),
        Block(f"R0{j}", R_j, (f"ry{j}",), ((f"ryn{j}", n_y),)),
        Block(f"Q1{j}", Q_r1, (f"ryn{j}",), ((f"t1{j}", n_y),)),
        Block(f"Q2{j}", Q_r2, (f"pu{j}",), ((f"t2{j}", n_y),)),
        Block(f"ts{j}", static_gain(np.hstack([np.eye(n_y), np.eye(n_y)]), dt), (f"t1{j}", f"t2{j}"),
              ((f"t{j}", n_y),)),
    ]


def _select(n: int, count: int, k: int | None) -> Array:
    """``[0 .. I .. 0]`` picking signal ``k`` of ``count`` (all zero for ``k = None``)."""
    G = np.zeros((n, n * count))
    if k is not None:
        G[:, k * n:(k + 1) * n] = np.eye(n)
    return G


def moving_target_loop(config: ModifiedConfig, moving: MovingTargetDesign, active: int, Pi: Array | None = None,
                       station: str = "tracking") -> LinearSystem:
    """The closed loop with every bank present and mode ``active`` (``NOMINAL`` or ``0 .. kappa-1``) closing it.

    Exogenous inputs ``[w, nu, v, v0, a_uMC, a_ryu]``; outputs :data:`SIGNALS` then ``u{j}`` of every bank
    (``j = 0``: nominal, ``j = i + 1``: mode ``i``). ``Pi``: a static channel gain on ``r_yu_i`` (``None``: ``I``).
    The state layout is the same for every ``active``, ``Pi`` and ``station``.
    """
    side, mode = config.plant, config.modes[0]
    if config.Psi is not None:
        raise SimulationError("the moving-target simulator has no Psi (stealthy detectors)")
    if station not in ("tracking", "nominal"):
        raise SimulationError(f"station must be 'tracking' or 'nominal'; found {station!r}")
    p, dt = side, side.dt
    n_x, n_u, n_y = p.n_x, p.n_u, p.n_y
    kappa = moving.kappa
    if not NOMINAL <= active < kappa:
        raise SimulationError(f"active mode {active} is not in -1 .. {kappa - 1}")
    I_u, I_y = static_gain(np.eye(n_u), dt), static_gain(np.eye(n_y), dt)
    q = side.true_process  # the true process (the design model unless PlantSide.process says otherwise)
    blocks = [Block("plant", ss(q.A, np.hstack([q.B, np.eye(n_x), np.zeros((n_x, n_y))]), q.C,
                                np.hstack([q.D, np.zeros((n_y, n_x)), np.eye(n_y)]), dt),
                    ("u", "w", "nu"), (("y", n_y),))]
    blocks += _bank(0, p, side.F, side.L, static_gain(np.zeros((n_u, n_y)), dt), I_u, I_y, mode.Q_r1, mode.Q_r2)
    for i, m in enumerate(moving.modes):
        R_0i = ss(p.A - side.L @ p.C, side.L - m.L_i, -p.C, np.eye(n_y), dt)
        blocks += _bank(i + 1, p, m.F_i, m.L_i, m.Q_i, m.V_0i, R_0i, mode.Q_r1, mode.Q_r2)
    for i, m in enumerate(moving.modes):
        blocks.append(Block(f"W{i + 1}", mode.Q_r2 * (I_u - m.V_0i), ("u_MC",), ((f"wr{i + 1}", n_y),)))
    banks = kappa + 1
    a = active + 1
    G = np.eye(n_y) if Pi is None else np.asarray(Pi, float)
    w_pick = None if (station == "nominal" or active == NOMINAL) else active
    blocks += [
        Block("sel_u", static_gain(_select(n_u, banks, a), dt), tuple(f"u{j}" for j in range(banks)), (("u", n_u),)),
        Block("sel_t", static_gain(_select(n_y, banks, a), dt), tuple(f"t{j}" for j in range(banks)),
              (("r_yu_i", n_y),)),
        Block("net_u", static_gain(np.hstack([np.eye(n_u), np.eye(n_u)]), dt), ("u_MC", "a_uMC"), (("uMCa", n_u),)),
        Block("net_r", static_gain(np.hstack([G, np.eye(n_y)]), dt), ("r_yu_i", "a_ryu"), (("r_yu_a", n_y),)),
        Block("sel_w", static_gain(_select(n_y, kappa, w_pick), dt), tuple(f"wr{i + 1}" for i in range(kappa)),
              (("wsel", n_y),)),
        Block("recon", static_gain(np.hstack([np.eye(n_y), np.eye(n_y)]), dt), ("r_yu_a", "wsel"), (("r_yu", n_y),)),
        Block("Q2v", mode.Q_r2, ("v",), (("q2v", n_y),)),
        Block("err", static_gain(np.hstack([np.eye(n_y), -np.eye(n_y)]), dt), ("r_yu", "q2v"), (("e", n_y),)),
        Block("QuMC", mode.Q_uMC, ("e",), (("uq", n_u),)),
        Block("umc", static_gain(np.hstack([np.eye(n_u), np.eye(n_u)]), dt), ("uq", "v"), (("u_MC", n_u),)),
        # A mode without post-filter fails here (AttributeError, kept: a SimulationError would change behaviour).
        Block("post", mode.post_filter, ("e",), (("r", mode.post_filter.noutputs),)),  # type: ignore[union-attr]
    ]
    exo = (("w", n_x), ("nu", n_y), ("v", n_u), ("v0", n_u), ("a_uMC", n_u), ("a_ryu", n_y))
    return connect(blocks, exo, list(SIGNALS) + [f"u{j}" for j in range(banks)])


def _bank_states(sys: LinearSystem, i: int) -> NDArray[np.intp]:
    """State indices of mode ``i``'s plant side and the station's filter of that mode."""
    j = i + 1
    names = [f"{b}{j}" for b in ("obs", "Q", "Vv", "Vu", "R0", "Q1", "Q2", "W")]
    return np.concatenate([np.arange(sys.states[n].start, sys.states[n].stop) for n in names])


def simulate_moving_target(config: ModifiedConfig, moving: MovingTargetDesign, scenario: Scenario, runs: int = 1,
                           seed=0, *, modes: Array | None = None, station: str = "tracking",
                           banks: str = "parallel") -> MovingTargetResult:
    """Monte Carlo runs of the moving-target loop (module docstring); noise and attacks as :func:`simulate_modified`.

    ``modes``: the active mode of every sample (``NOMINAL`` = -1 or ``0 .. kappa-1``; ``None``: nominal
    throughout). ``scenario``'s noise, reference and attacks are drawn exactly as :func:`simulate_modified`
    draws them for the same ``seed``, so ``modes=None`` reproduces its nominal mode (checked by the tests).
    """
    if banks not in ("parallel", "reset"):
        raise SimulationError(f"banks must be 'parallel' or 'reset'; found {banks!r}")
    p = config.plant
    n_steps = sample_count(scenario.duration, p.dt)
    mode_index = np.full(n_steps, NOMINAL) if modes is None else np.asarray(modes, int)
    if mode_index.shape != (n_steps,):
        raise SimulationError(f"modes has shape {mode_index.shape}; expected ({n_steps},)")
    if scenario.faults or scenario.mode_events or scenario.psi_events or scenario.switch_on_detection:
        raise SimulationError("the moving-target simulator takes noise, reference and attacks only")
    w, nu, add, chans = exogenous(p, scenario, runs, seed, n_steps, {"a_uMC", "a_ryu"})
    a_r = add["a_ryu"].copy()
    Pi_k = np.zeros(n_steps, dtype=int)
    Pis = [None]
    for ch in chans:
        if ch.runtime is not None or np.ndim(ch.Pi) != 2:
            raise SimulationError("the moving-target simulator takes static channel gains shared by all runs")
        Pis.append(ch.Pi)
        Pi_k[ch.k0:ch.k1] = len(Pis) - 1
        a_r[:, ch.k0:ch.k1] += ch.offset[:, None, :]
    v, v0 = reference(config.T, scenario, n_steps, p.n_u)
    Ex = np.concatenate([w, nu, np.broadcast_to(v, (runs,) + v.shape), np.broadcast_to(v0, (runs,) + v0.shape),
                         add["a_uMC"], a_r], axis=2).transpose(1, 0, 2).copy()
    cache: dict = {}

    def system(k: int) -> tuple[LinearSystem, Array]:
        """The loop of sample ``k`` and its one-step matrix ``[x; e] -> [x+, z]`` (transposed)."""
        key = (int(mode_index[k]), int(Pi_k[k]))
        if key not in cache:
            sk = moving_target_loop(config, moving, key[0], Pis[key[1]], station)
            cache[key] = (sk, np.ascontiguousarray(np.block([[sk.A.T, sk.C.T], [sk.B.T, sk.D.T]])))
        return cache[key]

    s0, _ = system(0)
    n_s = s0.A.shape[0]
    XE = np.zeros((runs, n_s + Ex.shape[2]))
    Z = np.empty((n_steps, runs, s0.C.shape[0]))
    for k in range(n_steps):
        sk, M = system(k)
        if banks == "reset" and (k == 0 or mode_index[k] != mode_index[k - 1]):
            for i in range(moving.kappa):
                if i != mode_index[k]:
                    XE[:, _bank_states(sk, i)] = 0.0  # only the active mode's filters hold a state
            if k > 0 and mode_index[k] != NOMINAL:
                XE[:, _bank_states(sk, int(mode_index[k]))] = 0.0
        XE[:, n_s:] = Ex[k]
        out = XE @ M
        Z[k] = out[:, n_s:]
        XE[:, :n_s] = out[:, :n_s]
        if k % FLUSH_EVERY == 0:
            flush_tiny(XE[:, :n_s])
    Z = Z.transpose(1, 0, 2)
    signals = {name: Z[:, :, sl] for name, sl in s0.outputs.items() if name in SIGNALS}
    return MovingTargetResult(t=np.arange(n_steps) * p.dt, mode_index=mode_index, **signals,
                              J=np.einsum("rti,rti->rt", signals["r"], signals["r"]))
