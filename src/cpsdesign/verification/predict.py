"""Predictions of a design's closed-loop behaviour from the paper's theorems.

Every function here evaluates the closed-loop theory in residual coordinates on the design's
own systems (python-control algebra and ``control.forced_response``), a route independent
of the simulator's step equations, so that ``verify`` can compare the two. The signals are
*deviations* caused by a fault ``f`` and attacks: the response to the fault and attack
inputs alone, which is what a simulation with them minus the same simulation without them
gives (the responses to the reference ``v`` and to the noise cancel by linearity).

Modified configuration, one mode, ``Psi`` off. The Kalman residual is that of the kernel
representation (``eq14-0a``, ``eq-observer-ka``)::

    r_y = r_y^0 + r_y^f,   r_y^f = M_hat G_f f,   G_f = (A, E_f, C, F_f),

independent of the control loop; ``r_y^0 ~ N(0, Sigma_ry)`` white in steady state. With
``theta_a = Q_uMC a_ryu + a_uMC`` and ``eta_a = Q_r2 a_uMC + a_ryu`` (Theorem ``th4a``) the
loop gives (``eq16-20``)::

    r_u    = (I - Q_uMC Q_r2)^{-1} (theta_a + Q_uMC Q_r1 r_y),
    [u; y] = [M; N] (I - Q_uMC Q_r2)^{-1} theta_a + ([-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1) r_y,
    r_bar  = R_bar (r_yu^a - Q_r2 v) = R (Q_r1 r_y + eta_a),

with ``Q_bar_r1 = (I - Q_r2 Q_uMC)^{-1} Q_r1``, ``R_bar = R (I - Q_r2 Q_uMC)`` the mode's
attack post-filter, and ``R Q_r1 r_y^0 ~ N(0, I)`` white (Theorem ``th6``). ``y`` is the
measured output (it contains ``F_f f``); ``y_true = y - F_f f``. The fault detector's
``J_rel = r_y^T Sigma_ry^{-1} r_y`` has the whitened signature ``z_rel = Sigma_ry^{-1/2} r_y^f``
(symmetric inverse square root).

Stealthy additive attack (``eq-stealthy``, ``a_ryu = -Q_r2 a_uMC``, so ``eta_a = 0``) with
``Psi`` on: ``r_PDD^a = Q_Psi a_uMC + Gamma r_y`` (``eq-PFD3``), whitened by the mode's
``R_PDD``.

Traditional configuration (Theorem ``th3``, ``eq14-10``; Youla parameter ``Q``, ``y`` sent
over the network as ``y^a = y + a_y``, ``u = u_MC + a_uMC``)::

    [u; y] = [M; N] d_a + ([-Y_hat; X_hat] + [M; N] Q) r_y^f,
    d_a    = (X + Q N_hat) a_uMC - (Y - Q M_hat) a_y,
    r_d    = M_hat y^a - N_hat u_MC = r_y^f + M_hat a_y + N_hat a_uMC,

the last being the MC station's Kalman detector residual (its observer is driven by ``y^a``
and ``u_MC``). The deviation is the same for either way of injecting the reference.

What holds exactly and what after a transient:

* For one mode throughout, all signals start from zero state at ``k = 0`` and every
  identity above is an identity of proper rational matrices, so the predicted sequences
  equal the simulated deviations at every sample (up to rounding).
* After a mode switch at ``k_s`` the loop is the new mode's loop started from the state the
  old one left. The difference to the new mode's response to the *whole* input history is
  then a free response of the new loop, whose poles are those of :func:`loop_systems`; it
  has decayed by ``decay`` after about :func:`cpsdesign.lti.systems.settle_samples` samples (a spectral-radius
  estimate: cascaded and non-normal modes add a polynomial factor). ``r_y`` and ``z_rel``
  do not depend on the loop and stay exact through switches.
* The per-sample law of a whitened detector residual is ``N(signature_k, I + C)``, where
  ``C`` is :func:`signature_covariance` of the random (white Gaussian) part of the fault or
  attack. This is the exact marginal in steady state: the Kalman residual ``r_y^0`` and the
  filters start from zero state, so both covariances approach their stationary values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ..errors import DesignError
from ..lti.systems import Array, named, ss, ss_data, static_gain, stationary_autocovariances
from ..synthesis.resilient import objective_traditional

__all__ = [
    "ModifiedDeviation", "SignatureMaps", "TraditionalDeviation", "fault_residual",
    "fault_residual_system", "loop_systems", "modified_deviation", "modified_maps", "pdd_maps",
    "pdd_signature", "signature_covariance", "traditional_deviation",
    "traditional_maps",
]

if TYPE_CHECKING:  # types only
    from ..synthesis.pipeline import Design, ModeDesign

# ---------------------------------------------------------------------------------------
# Linear maps from fault and attack channels to deviation signals


@dataclass(frozen=True, eq=False)
class SignatureMaps:
    """Linear maps from stacked fault/attack channels to the deviation signals.

    Attributes
    ----------
    channels : tuple of (str, int)
        Input channels in stacking order with their dimensions, e.g.
        ``(("f", 1), ("a_uMC", 3), ("a_ryu", 3))``.
    outputs : mapping of str to control.StateSpace
        For each deviation signal a system from the stacked channels (inputs named
        ``<channel>[i]``) to that signal (outputs named ``<signal>[i]``).
    """

    channels: tuple[tuple[str, int], ...]
    outputs: Mapping[str, ct.StateSpace]

    def response(self, signals: Mapping[str, ArrayLike | None], n_steps: int | None = None) -> dict[str, Array]:
        """Zero-state responses ``(T, dim)`` of every output to the channel signals ``(T, dim)``.

        Channels absent from ``signals`` (or ``None``) are zero; ``n_steps`` is needed only
        when no signal is given.

        Raises
        ------
        ValueError
            For an unknown channel, a wrong shape, unequal lengths or no length at all.
        """
        U = _stacked_input(self.channels, signals, n_steps)
        return {name: _forced(sys, U) for name, sys in self.outputs.items()}


def _bad(name: str, expected: str, found: str) -> ValueError:
    return ValueError(f"{name}: expected {expected}; found {found}")


def _stacked_input(channels: Sequence[tuple[str, int]], signals: Mapping[str, ArrayLike | None],
                   n_steps: int | None) -> Array:
    known = {name for name, _ in channels}
    unknown = sorted(k for k, v in signals.items() if v is not None and k not in known)
    if unknown:
        raise _bad("signals", f"channels among {sorted(known)}", f"{unknown}")
    arrays = {k: np.asarray(v, dtype=float) for k, v in signals.items() if v is not None}
    lengths = {a.shape[0] for a in arrays.values() if a.ndim >= 1}
    if n_steps is not None:
        lengths.add(int(n_steps))
    if len(lengths) != 1:
        raise _bad("signals", "(T, dim) arrays of one length T (n_steps when no signal is given)",
                   f"lengths {sorted(lengths)}")
    T = lengths.pop()
    if T < 1:
        raise _bad("signals", "at least one sample", f"T = {T}")
    blocks = []
    for name, dim in channels:
        a = arrays.get(name)
        if a is None:
            blocks.append(np.zeros((T, dim)))
        elif a.shape != (T, dim):
            raise _bad(name, f"shape ({T}, {dim})", f"{a.shape}")
        else:
            blocks.append(a)
    return np.concatenate(blocks, axis=1)


def _forced(sys: ct.StateSpace, U: Array) -> Array:
    """``control.forced_response`` of ``sys`` from zero state to ``U`` ``(T, m)``; returns ``(T, p)``."""
    t = np.arange(U.shape[0]) * sys.dt
    out = ct.forced_response(sys, t, U.T, squeeze=False).outputs
    return np.array(out, dtype=float).reshape(sys.noutputs, -1).T


def _row(blocks: Sequence[ct.StateSpace]) -> ct.StateSpace:
    """``[G_1 G_2 ...]`` acting on the stacked inputs (states of every block)."""
    if len(blocks) == 1:
        return blocks[0]
    p, dt = blocks[0].noutputs, blocks[0].dt
    return ct.series(ct.append(*blocks), static_gain(np.hstack([np.eye(p)] * len(blocks)), dt))


def _maps(channels: Sequence[tuple[str, int]], rows: Mapping[str, Mapping[str, ct.StateSpace]],
          dims: Mapping[str, int], dt: float) -> SignatureMaps:
    """Assemble :class:`SignatureMaps`; a channel missing from a row maps to that signal by zero."""
    in_labels = [f"{c}[{i}]" for c, d in channels for i in range(d)]
    outs = {}
    for name, row in rows.items():
        blocks = [row[c] if c in row else static_gain(np.zeros((dims[name], d)), dt) for c, d in channels]
        outs[name] = named(_row(blocks), in_labels, name, name)
    return SignatureMaps(tuple(channels), MappingProxyType(outs))


def _plant_rows(uy: Mapping[str, ct.StateSpace], F_f: Array, n_u: int, dt: float) -> dict:
    """Rows ``u``, ``y`` and ``y_true = y - F_f f`` from the rows of ``[u; y]``."""
    n = next(iter(uy.values())).noutputs
    sel_u, sel_y = static_gain(np.eye(n)[:n_u], dt), static_gain(np.eye(n)[n_u:], dt)
    rows = {"u": {c: ct.series(s, sel_u) for c, s in uy.items()},
            "y": {c: ct.series(s, sel_y) for c, s in uy.items()},
            "y_true": {c: ct.series(s, sel_y) for c, s in uy.items()}}
    if "f" in uy:
        rows["y_true"]["f"] = ct.parallel(rows["y_true"]["f"], static_gain(-F_f, dt))
    return rows


def _inv_sqrt(S: Array) -> Array:
    """Symmetric ``S^{-1/2}`` of a symmetric positive definite ``S``."""
    lam, V = np.linalg.eigh(0.5 * (S + S.T))
    if lam[0] <= 0.0:
        raise DesignError(f"Sigma_ry is not positive definite (smallest eigenvalue {lam[0]:.3e})")
    return (V / np.sqrt(lam)) @ V.T


def _mode(design: Design, mode: str) -> ModeDesign:
    if mode not in design.modes:
        raise _bad("mode", f"one of {list(design.modes)}", repr(mode))
    md = design.modes[mode]
    if md.objective_theta_a is None or md.objective_r_y is None:
        raise DesignError(f"mode '{mode}': (I - Q_uMC Q_r2)^{{-1}} or a parameter is unstable or not "
                          "proper, so the closed loop has no prediction")
    return md


# ---------------------------------------------------------------------------------------
# The fault residual (eq14-0a)


def _fault_matrices(design: Design, E_f: ArrayLike | None, F_f: ArrayLike | None) -> tuple[Array, Array]:
    p = design.plant
    assert p.E_f is not None and p.F_f is not None  # Plant.__post_init__ fills them in
    E = p.E_f if E_f is None else np.atleast_2d(np.asarray(E_f, dtype=float))
    F = p.F_f if F_f is None else np.atleast_2d(np.asarray(F_f, dtype=float))
    if E.shape[0] != p.n_x or F.shape[0] != p.n_y or E.shape[1] != F.shape[1]:
        raise _bad("E_f, F_f", f"shapes ({p.n_x}, n_f) and ({p.n_y}, n_f)", f"{E.shape} and {F.shape}")
    return E, F


def fault_residual_system(design: Design, E_f: ArrayLike | None = None,
                          F_f: ArrayLike | None = None) -> ct.StateSpace:
    """``M_hat G_f``, the map ``f -> r_y^f`` of the kernel representation (``eq14-0a``).

    With ``M_hat = (A - L C, -L, W C, W)`` and ``G_f = (A, E_f, C, F_f)``, the series
    connection in the coordinates ``(x_f, s = z + x_f)`` has ``x_f`` unobservable and
    ``s+ = (A - L C) s + (E_f - L F_f) f``, ``r_y^f = W C s + W F_f f``. That realization is
    returned: it carries no hidden copy of the plant's modes (unstable for an unstable
    plant, where the series realization would amplify rounding errors).

    Parameters
    ----------
    design : Design
    E_f, F_f : array_like, optional
        ``(n_x, n_f)`` and ``(n_y, n_f)``; the plant's by default.
    """
    E, F = _fault_matrices(design, E_f, F_f)
    if E.shape[1] == 0:
        raise _bad("E_f, F_f", "fault inputs (the plant has none; give E_f and F_f)", "n_f = 0")
    A_L, B_m, C_m, D_m = ss_data(design.factors.M_hat)
    C = design.plant.C
    if not (np.allclose(A_L, design.plant.A + B_m @ C) and np.allclose(C_m, D_m @ C)):
        raise DesignError("M_hat is not of the observer form (A - L C, -L, W C, W)")
    sys = ss(A_L, E + B_m @ F, C_m, D_m @ F, design.plant.dt)
    return named(sys, "f", "r_y", "fault_residual")


def fault_residual(design: Design, E_f: ArrayLike | None, F_f: ArrayLike | None, f: ArrayLike) -> Array:
    """``r_y^f = M_hat G_f f`` from zero state, ``(T, n_y)`` (``eq14-0a``; see :func:`fault_residual_system`).

    ``f`` is ``(T, n_f)``; ``E_f``, ``F_f`` ``None`` select the plant's.
    """
    sys = fault_residual_system(design, E_f, F_f)
    return _forced(sys, _stacked_input((("f", sys.ninputs),), {"f": f}, None))


def _channels(design: Design, n_f: int, second: str) -> list[tuple[str, int]]:
    p = design.plant
    return ([("f", n_f)] if n_f else []) + [("a_uMC", p.n_u), (second, p.n_y)]


# ---------------------------------------------------------------------------------------
# Modified configuration


def modified_maps(design: Design, mode: str, *, E_f: ArrayLike | None = None,
                  F_f: ArrayLike | None = None) -> SignatureMaps:
    """Maps ``(f, a_uMC, a_ryu) -> u, y, y_true, r_u, r_y, r_bar, z_rel`` of one mode (``eq16-20``, ``th4a``).

    The formulas are those of the module docstring; ``r_bar`` is the mode's attack
    post-filter output ``R (Q_r1 r_y + eta_a)`` and ``z_rel = Sigma_ry^{-1/2} r_y^f``. The
    channel ``f`` is present when the plant (or ``E_f``, ``F_f``) has fault inputs.
    """
    md = _mode(design, mode)
    p, fac = design.plant, design.factors
    dt, n_u, n_y = p.dt, p.n_u, p.n_y
    W = md.objective_theta_a
    R = md.attack.R
    MNW = ct.series(W, fac.MN)
    rows: dict[str, dict[str, ct.StateSpace]] = {
        "uy": {"a_uMC": MNW, "a_ryu": ct.series(md.Q_uMC, MNW)},
        "r_u": {"a_uMC": W, "a_ryu": ct.series(md.Q_uMC, W)},
        "r_bar": {"a_uMC": ct.series(md.Q_r2, R), "a_ryu": R},
        "r_y": {}, "z_rel": {},
    }
    E, F = _fault_matrices(design, E_f, F_f)
    n_f = E.shape[1]
    if n_f:
        Rf = fault_residual_system(design, E, F)
        rows["uy"]["f"] = ct.series(Rf, md.objective_r_y)
        rows["r_u"]["f"] = ct.series(Rf, md.Q_r1, md.Q_uMC, W)
        rows["r_bar"]["f"] = ct.series(Rf, md.Q_r1, R)
        rows["r_y"]["f"] = Rf
        rows["z_rel"]["f"] = ct.series(Rf, static_gain(_inv_sqrt(design.kalman.Sigma_ry), dt))
    rows = {**_plant_rows(rows.pop("uy"), F, n_u, dt), **rows}
    dims = {"u": n_u, "y": n_y, "y_true": n_y, "r_u": n_u, "r_y": n_y, "r_bar": n_y, "z_rel": n_y}
    return _maps(_channels(design, n_f, "a_ryu"), rows, dims, dt)


@dataclass(frozen=True, eq=False)
class ModifiedDeviation:
    """Deviations of the modified configuration caused by a fault and attacks, each ``(T, dim)``.

    Attributes
    ----------
    mode : str
    u, y, y_true : arrays
        Plant input, measured output (with ``F_f f``) and ``y - F_f f``.
    r_u : array
        Deviation of ``r_u = u - F x_hat - v0`` (attack- and fault-free, ``r_u`` is ``v`` plus
        the response to the noise).
    r_y : array
        ``r_y^f`` (``eq14-0a``).
    r_bar : array
        The mode's attack post-filter output (Algorithm 1), ``R (Q_r1 r_y^f + eta_a)``.
    z_rel : array
        ``Sigma_ry^{-1/2} r_y^f``, the whitened signature of ``J_rel`` (``eq15-55a``).
    """

    mode: str
    u: Array
    y: Array
    y_true: Array
    r_u: Array
    r_y: Array
    r_bar: Array
    z_rel: Array


def modified_deviation(design: Design, mode: str, *, f: ArrayLike | None = None,
                       E_f: ArrayLike | None = None, F_f: ArrayLike | None = None,
                       a_uMC: ArrayLike | None = None, a_ryu: ArrayLike | None = None,
                       n_steps: int | None = None) -> ModifiedDeviation:
    """The deviation of the loop of ``mode`` caused by ``f``, ``a_uMC``, ``a_ryu`` (``(T, dim)`` each).

    Exact at every sample for one mode from zero state (module docstring); ``n_steps`` is
    needed only when no signal is given.
    """
    maps = modified_maps(design, mode, E_f=E_f, F_f=F_f)
    if f is not None and not any(c == "f" for c, _ in maps.channels):
        raise _bad("f", "no fault signal (the plant has no fault inputs E_f, F_f)", "a fault signal")
    out = maps.response({"f": f, "a_uMC": a_uMC, "a_ryu": a_ryu}, n_steps)
    return ModifiedDeviation(mode=mode, **out)


# ---------------------------------------------------------------------------------------
# Stealthy additive attack and its detector (eq-PFD3)


def _pdd(design: Design, mode: str):
    md = _mode(design, mode)
    if md.stealthy_additive is None:
        raise _bad("mode", "a mode with a stealthy-attack detector (design.stealthy)", repr(mode))
    return md.stealthy_additive.pdd


def pdd_maps(design: Design, mode: str, *, E_f: ArrayLike | None = None,
             F_f: ArrayLike | None = None) -> SignatureMaps:
    """Maps ``(f, a_uMC) -> r_bar_pdd``: ``R_PDD (Q_Psi a_uMC + Gamma M_hat G_f f)`` (``eq-PFD3``).

    For the additive stealthy attack ``a_ryu = -Q_r2 a_uMC`` (``eq-stealthy``) with ``Psi`` on.
    """
    pdd = _pdd(design, mode)
    dt, n_y = design.plant.dt, design.plant.n_y
    R = pdd.post_filter
    row = {"a_uMC": ct.series(pdd.Q_Psi, R)}
    E, F = _fault_matrices(design, E_f, F_f)
    if E.shape[1]:
        row["f"] = ct.series(fault_residual_system(design, E, F), pdd.Gamma, R)
    channels = ([("f", E.shape[1])] if E.shape[1] else []) + [("a_uMC", design.plant.n_u)]
    return _maps(channels, {"r_bar_pdd": row}, {"r_bar_pdd": n_y}, dt)


def pdd_signature(design: Design, mode: str, a_uMC: ArrayLike, *, r_y_f: ArrayLike | None = None) -> Array:
    """Whitened ``r_PDD`` signature ``R_PDD (Q_Psi a_uMC + Gamma r_y^f)``, ``(T, n_y)`` (``eq-PFD3``).

    ``a_uMC`` ``(T, n_u)`` is the control-channel part of an additive stealthy attack
    (``a_ryu = -Q_r2 a_uMC``), ``r_y_f`` ``(T, n_y)`` an optional fault residual (e.g.
    :func:`fault_residual`); ``Psi`` is on throughout.
    """
    pdd = _pdd(design, mode)
    p = design.plant
    R = pdd.post_filter
    maps = _maps([("a_uMC", p.n_u), ("r_y", p.n_y)],
                 {"r_bar_pdd": {"a_uMC": ct.series(pdd.Q_Psi, R), "r_y": ct.series(pdd.Gamma, R)}},
                 {"r_bar_pdd": p.n_y}, p.dt)
    return maps.response({"a_uMC": a_uMC, "r_y": r_y_f})["r_bar_pdd"]


# ---------------------------------------------------------------------------------------
# Traditional configuration (th3, eq14-10)


def traditional_maps(design: Design, Q: ct.StateSpace, *, E_f: ArrayLike | None = None,
                     F_f: ArrayLike | None = None) -> SignatureMaps:
    """Maps ``(f, a_uMC, a_y) -> u, y, y_true, r_d, z_d`` of the traditional configuration with ``Q``.

    Formulas of the module docstring (``th3``, ``eq14-10``); ``r_d`` is the MC station's
    Kalman residual and ``z_d = Sigma_ry^{-1/2} r_d``.
    """
    p, fac = design.plant, design.factors
    dt, n_u, n_y = p.dt, p.n_u, p.n_y
    if not isinstance(Q, ct.StateSpace) or (Q.noutputs, Q.ninputs) != (n_u, n_y):
        raise _bad("Q", f"a {n_u} x {n_y} control.StateSpace (r_y -> u)",
                   f"{Q.noutputs} x {Q.ninputs}" if isinstance(Q, ct.StateSpace) else type(Q).__name__)
    if Q.dt is None or Q.dt is True or not math.isclose(float(Q.dt), dt):
        raise _bad("Q", f"sample time {dt} (the plant's)", f"{Q.dt}")
    X_Q = ct.parallel(fac.X, ct.series(fac.N_hat, Q))
    Y_Q = ct.parallel(fac.Y, -ct.series(fac.M_hat, Q))
    uy = {"a_uMC": ct.series(X_Q, fac.MN), "a_y": -ct.series(Y_Q, fac.MN)}
    r_d = {"a_uMC": fac.N_hat, "a_y": fac.M_hat}
    E, F = _fault_matrices(design, E_f, F_f)
    n_f = E.shape[1]
    if n_f:
        Rf = fault_residual_system(design, E, F)
        uy["f"] = ct.series(Rf, objective_traditional(fac, Q))
        r_d["f"] = Rf
    W = static_gain(_inv_sqrt(design.kalman.Sigma_ry), dt)
    rows = {**_plant_rows(uy, F, n_u, dt), "r_d": r_d, "z_d": {c: ct.series(s, W) for c, s in r_d.items()}}
    dims = {"u": n_u, "y": n_y, "y_true": n_y, "r_d": n_y, "z_d": n_y}
    return _maps(_channels(design, n_f, "a_y"), rows, dims, dt)


@dataclass(frozen=True, eq=False)
class TraditionalDeviation:
    """Deviations of the traditional configuration, each ``(T, dim)``.

    Attributes
    ----------
    u, y, y_true : arrays
        Plant input, measured output (with ``F_f f``, without ``a_y``) and ``y - F_f f``.
    r_d : array
        The MC station's Kalman detector residual ``r_y^f + M_hat a_y + N_hat a_uMC``.
    z_d : array
        ``Sigma_ry^{-1/2} r_d``, the whitened signature of its chi-square statistic.
    """

    u: Array
    y: Array
    y_true: Array
    r_d: Array
    z_d: Array


def traditional_deviation(design: Design, Q: ct.StateSpace, *, f: ArrayLike | None = None,
                          E_f: ArrayLike | None = None, F_f: ArrayLike | None = None,
                          a_uMC: ArrayLike | None = None, a_y: ArrayLike | None = None,
                          n_steps: int | None = None) -> TraditionalDeviation:
    """The deviation of the traditional loop with Youla parameter ``Q`` (``th3``, ``eq14-10``).

    Exact at every sample for one ``Q`` from zero state.
    """
    maps = traditional_maps(design, Q, E_f=E_f, F_f=F_f)
    if f is not None and not any(c == "f" for c, _ in maps.channels):
        raise _bad("f", "no fault signal (the plant has no fault inputs E_f, F_f)", "a fault signal")
    return TraditionalDeviation(**maps.response({"f": f, "a_uMC": a_uMC, "a_y": a_y}, n_steps))


# ---------------------------------------------------------------------------------------
# Random parts, transients


def signature_covariance(maps: SignatureMaps, output: str, variance: Mapping[str, ArrayLike]) -> Array:
    """Stationary covariance of ``output`` caused by white Gaussian channel signals.

    ``variance`` maps channel names to elementwise variances (scalar or one per component)
    of independent white signals on those channels; the covariance of the output of
    ``maps.outputs[output]`` driven by them solves a Lyapunov equation
    (:func:`cpsdesign.lti.systems.stationary_autocovariances`). For a whitened detector residual
    (``r_bar``, ``z_rel``, ``z_d``, ``r_bar_pdd``) the sample at ``k`` is then distributed as
    ``N(signature_k, I + covariance)`` in steady state, ``signature_k`` the response to the
    channels' means.

    Raises
    ------
    ValueError
        For an unknown output or channel, a negative variance or one of the wrong length.
    """
    if output not in maps.outputs:
        raise _bad("output", f"one of {sorted(maps.outputs)}", repr(output))
    known = dict(maps.channels)
    unknown = sorted(set(variance) - set(known))
    if unknown:
        raise _bad("variance", f"channels among {sorted(known)}", f"{unknown}")
    diag = []
    for name, dim in maps.channels:
        v = np.asarray(variance.get(name, 0.0), dtype=float)
        try:
            v = np.broadcast_to(v, (dim,))
        except ValueError:
            raise _bad(f"variance.{name}", f"a scalar or {dim} entries", f"shape {v.shape}") from None
        if np.any(~(v >= 0.0)):
            raise _bad(f"variance.{name}", "nonnegative entries", f"{v.tolist()}")
        diag.append(v)
    S = np.diag(np.concatenate(diag))
    return stationary_autocovariances(maps.outputs[output], S, 0)[0]


def loop_systems(design: Design, mode: str, *, stealthy: bool = False) -> tuple[ct.StateSpace, ...]:
    """The systems whose poles govern a switching transient of the modified loop of ``mode``.

    ``M`` (``A + B F``), ``M_hat`` (``A - L C``), the mode's ``Q_r1, Q_r2, Q_uMC``, the MC
    loop ``(I - Q_uMC Q_r2)^{-1}`` and the attack post-filter ``R_bar``; with ``stealthy``
    also the stealthy-attack post-filter ``R_PDD``.
    """
    md = _mode(design, mode)
    systems: tuple[ct.StateSpace, ...] = (design.factors.M, design.factors.M_hat, md.Q_r1, md.Q_r2, md.Q_uMC,
               md.objective_theta_a, md.attack.post_filter)
    if stealthy:
        systems += (_pdd(design, mode).post_filter,)
    return systems
