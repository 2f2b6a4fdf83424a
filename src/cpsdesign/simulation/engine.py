"""Machinery shared by both configurations: filter bank, step-to-matrix probing, time loops, exogenous inputs.

One step of a configuration is a linear map ``[X, U, Cm] -> [X+, Y]`` of the state ``X``,
the per-run exogenous inputs ``U`` (noise, faults, attacks) and the inputs ``Cm`` common to
all runs (reference and the filters driven by it alone), for fixed parameters (mode, ``s``,
channel gain). :class:`Engine` turns it into one matrix per segment of constant parameters
(:meth:`Engine.matrices`) and runs all Monte Carlo runs as one batched matmul per sample
(:meth:`Engine.run`), or evaluates the step sample by sample (:data:`STEP` segments, dynamic
channel attacks).
"""

from __future__ import annotations

from typing import Mapping, Sequence

import control as ct
import numpy as np
from numpy.typing import NDArray

from ..errors import SimulationError
from ..lti import timegrid
from ..lti.systems import Array, psd_sqrt, ss_data
from .attacks import SignalContext, collect_effects
from .config import PlantSide, Scenario

__all__ = [
    "Bank", "CHUNK", "Engine", "FLUSH_EVERY", "STEP", "TINY", "check_call", "check_system",
    "constant_segments", "event_series", "exogenous", "flush_tiny", "gaussian_noise", "name_lookup",
    "quad", "record_columns", "reference", "sample_count", "split_signals", "sumsq",
]

#: Segment runtime marker: evaluate the step equations sample by sample.
STEP = "step"

#: States smaller than this are flushed to zero every ``FLUSH_EVERY`` samples (see :func:`flush_tiny`).
TINY = 1e-200
FLUSH_EVERY = 8

#: Time steps per vectorized block of the fast path (bounds temporary memory).
CHUNK = 256


def _bd(mats: Sequence[Array], rows: Sequence[int], cols: Sequence[int]) -> Array:
    """Block-diagonal matrix of ``mats`` with the given block sizes (blocks may be empty)."""
    out = np.zeros((sum(rows), sum(cols)))
    r = c = 0
    for m, nr, nc in zip(mats, rows, cols):
        out[r:r + nr, c:c + nc] = m
        r, c = r + nr, c + nc
    return out


class Bank:
    """Block-diagonal bank of LTI filters with named inputs and per-block output slices.

    State ``xb`` stacks the blocks' states; ``outputs(xb) = C xb`` is every block's ``C x``
    (its feedthrough ``D[name]`` is applied by the caller, who knows the input), and
    ``update(xb, inputs) = A xb + B sigma`` with ``sigma`` the named inputs in block order.
    """

    def __init__(self, blocks: Sequence[tuple[str, ct.StateSpace]]):
        self.names = [b[0] for b in blocks]
        data = [ss_data(s) for _, s in blocks]
        ns = [d[0].shape[0] for d in data]
        ms = [d[1].shape[1] if d[1].size else d[3].shape[1] for d in data]
        ps = [d[3].shape[0] for d in data]
        self.n = sum(ns)
        self.A = _bd([d[0] for d in data], ns, ns)
        self.B = _bd([d[1].reshape(n, m) for d, n, m in zip(data, ns, ms)], ns, ms)
        self.C = _bd([d[2].reshape(p, n) for d, n, p in zip(data, ns, ps)], ps, ns)
        self.D = {name: d[3] for name, d in zip(self.names, data)}
        self.cslice = {}
        off = 0
        for name, p in zip(self.names, ps):
            self.cslice[name] = slice(off, off + p)
            off += p

    def outputs(self, xb: Array) -> Array:
        return xb @ self.C.T

    def update(self, xb: Array, inputs: Mapping[str, Array]) -> Array:
        sigma = np.concatenate([inputs[n] for n in self.names], axis=-1) if self.names else xb[:, :0]
        return xb @ self.A.T + sigma @ self.B.T


class Engine:
    """Common machinery: layouts, probing a linear step into matrices, fast and stepwise loops.

    A configuration subclasses it with :meth:`step` (``(X, U, Cm, params) -> (X+, Y)``, rows
    are runs) and calls ``super().__init__`` with its sizes: state ``n_s``, exogenous ``n_e``,
    common ``n_c``, and the output signals ``out_dims`` (name -> width, in the order of ``Y``).
    """

    def __init__(self, n_s: int, n_e: int, n_c: int, out_dims: Mapping[str, int]):
        self.n_s, self.n_e, self.n_c = n_s, n_e, n_c
        self.out_dims = dict(out_dims)
        self.out_slices, off = {}, 0
        for name, d in self.out_dims.items():
            self.out_slices[name] = slice(off, off + d)
            off += d
        self.n_out = off
        self._cache: dict = {}

    def step(self, X: Array, U: Array, Cm: Array, params) -> tuple[Array, Array]:
        raise NotImplementedError

    def cache_key(self, params):
        """A hashable key of ``params`` for the matrix cache."""
        return params

    def step_runtime(self, X: Array, Uk: Array, Cmk: Array, params, runtime, k: int) -> tuple[Array, Array]:
        """Sample ``k`` of a segment run step by step (``runtime``: :data:`STEP` or a channel's runtime)."""
        return self.step(X, Uk, Cmk, params)

    def matrices(self, params) -> Array:
        """``[X, U, Cm] -> [X+, Y]`` as one matrix (rows: state, exo, common; exact for a linear step)."""
        key = self.cache_key(params)
        if key not in self._cache:
            n = self.n_s + self.n_e + self.n_c
            eye = np.eye(n)
            Xn, Y = self.step(eye[:, :self.n_s], eye[:, self.n_s:self.n_s + self.n_e], eye[:, self.n_s + self.n_e:],
                              params)
            self._cache[key] = np.hstack([Xn, Y])
        return self._cache[key]

    def run(self, segments, U: Array, Cm: Array, runs: int, out_cols: NDArray[np.intp]) -> Array:
        """Simulate all segments; ``U`` ``(T, runs, n_e)``, ``Cm`` ``(T, n_c)``; returns ``(T, runs, len(out_cols))``.

        ``segments``: ``(k0, k1, params, runtime)`` covering ``[0, T)`` in order; ``runtime``
        ``None`` runs the segment's matrix, anything else goes through :meth:`step_runtime`.
        """
        T = U.shape[0]
        Y = np.empty((T, runs, out_cols.size))
        X = np.zeros((runs, self.n_s))
        cols = np.concatenate([np.arange(self.n_s), self.n_s + out_cols])
        for k0, k1, params, runtime in segments:
            if runtime is None:
                M = self.matrices(params)[:, cols]
                ns, ne = self.n_s, self.n_e
                Mxx, Mxy = np.ascontiguousarray(M[:ns, :ns]), np.ascontiguousarray(M[:ns, ns:])
                Mu, Mc = M[ns:ns + ne], M[ns + ne:]
                # Only the state recursion is sequential; the outputs of a chunk are one matmul.
                for c0 in range(k0, k1, CHUNK):
                    c1 = min(c0 + CHUNK, k1)
                    E = U[c0:c1] @ Mu
                    E += (Cm[c0:c1] @ Mc)[:, None, :]
                    Ex = np.ascontiguousarray(E[..., :ns])
                    Xh = np.empty((c1 - c0, runs, ns))
                    for j in range(c1 - c0):
                        Xh[j] = X
                        X = X @ Mxx
                        X += Ex[j]
                        if j % FLUSH_EVERY == 0:
                            flush_tiny(X)
                    Y[c0:c1] = Xh @ Mxy + E[..., ns:]
            else:
                for k in range(k0, k1):
                    X, Yk = self.step_runtime(X, U[k], Cm[k][None, :], params, runtime, k)
                    Y[k] = Yk[:, out_cols]
                    if k % FLUSH_EVERY == 0:
                        flush_tiny(X)
        return Y


def flush_tiny(X: Array) -> None:
    """Set entries below ``TINY`` in magnitude to zero, in place.

    Undriven filter states (the plant copy of ``Q_uMC`` after ``Psi`` is switched off, an
    attack's tail) decay geometrically into subnormal numbers, on which BLAS is about a
    hundred times slower; values this small have no effect on any output.
    """
    X[np.abs(X) < TINY] = 0.0


def quad(r: Array, W: NDArray[np.floating]) -> Array:
    """``r^T W r`` over the last axis.

    Written with elementwise operations in a fixed order, so a value does not depend on the
    shape of the array it is computed in (the per-sample detection logic of
    :class:`~cpsdesign.simulation.DetectionSwitch` and the recorded ``J_rel`` agree bit for bit).
    """
    n = r.shape[-1]
    out = np.zeros(r.shape[:-1])
    for i in range(n):
        z = r[..., 0] * W[0, i]
        for j in range(1, n):
            z = z + r[..., j] * W[j, i]
        out = out + z * r[..., i]
    return out


def sumsq(z: Array) -> Array:
    """``z^T z`` over the last axis (elementwise, fixed order; see :func:`quad`)."""
    out = np.zeros(z.shape[:-1])
    for i in range(z.shape[-1]):
        out = out + z[..., i] * z[..., i]
    return out


def check_call(runs: int, method: str) -> None:
    """Validate the ``runs`` and ``method`` arguments of a simulation."""
    if runs < 1:
        raise SimulationError(f"runs must be >= 1; found {runs}")
    if method not in ("fast", "step"):
        raise SimulationError("method must be 'fast' or 'step'")


def check_system(sys, n_in: int, n_out: int, dt: float, what: str) -> None:
    """``sys`` must be a ``StateSpace`` with ``n_in`` inputs, ``n_out`` outputs and sample time ``dt``."""
    if not isinstance(sys, ct.StateSpace):
        raise SimulationError(f"{what} must be a control.StateSpace; found {type(sys).__name__}")
    if sys.ninputs != n_in or sys.noutputs != n_out:
        raise SimulationError(f"{what} is {sys.noutputs}x{sys.ninputs}; expected {n_out}x{n_in}")
    if sys.dt is None or sys.dt is True or not np.isclose(float(sys.dt), dt):
        raise SimulationError(f"{what} has sample time {sys.dt}; the plant has {dt}")


def name_lookup(table: Mapping[str, int], what: str):
    """``name -> table[name]``, raising :class:`SimulationError` for an unknown name."""
    def f(name):
        if name not in table:
            raise SimulationError(f"unknown {what} '{name}'; known: {sorted(table)}")
        return table[name]
    return f


def sample_count(duration: float, dt: float) -> int:
    """``round(duration / dt)`` samples (:func:`cpsdesign.lti.timegrid.sample_count`), at least one."""
    n = timegrid.sample_count(duration, dt)
    if n < 1:
        raise SimulationError(f"duration {duration} s is shorter than one sample ({dt} s)")
    return n


def event_series(events, n_steps: int, dt: float, initial, lookup, what: str) -> Array:
    """Per-sample value of ``(time, value)`` events: ``initial`` until the first, each from ``k dt >= t`` on."""
    out = np.empty(n_steps, dtype=type(initial) if not isinstance(initial, bool) else bool)
    out[:] = initial
    for t, val in sorted(events, key=lambda e: e[0]):
        k = timegrid.sample_index(float(t), dt)
        if k < 0:
            raise SimulationError(f"{what} event at negative time {t}")
        out[min(k, n_steps):] = lookup(val)
    return out


def constant_segments(keys: Sequence[Array], n_steps: int) -> list[tuple[int, int]]:
    """``[k0, k1)`` intervals over which every per-sample array of ``keys`` is constant."""
    change = np.zeros(n_steps, bool)
    change[0] = True
    for a in keys:
        change[1:] |= a[1:] != a[:-1]
    starts = np.flatnonzero(change)
    return list(zip(starts, np.append(starts[1:], n_steps)))


def gaussian_noise(rng: np.random.Generator, Sigma: Array, runs: int, T: int) -> Array:
    """``(runs, T, n)`` samples of ``N(0, Sigma)`` (``Sigma`` may be singular)."""
    n = Sigma.shape[0]
    return rng.standard_normal((runs, T, n)) @ psd_sqrt(Sigma).T


def exogenous(plant: PlantSide, scen: Scenario, runs: int, seed, n_steps: int, allowed: set[str]):
    """Noise, faults and attacks: ``(w, nu, additive-by-channel, channel models)``.

    The noise covariances and the fault dimension are those of the true process (``plant.process``).

    Noise ``w``, ``nu``, each fault and each attack draw from their own child streams of
    ``SeedSequence(seed)``, so adding an attack changes no noise sample.
    """
    q = plant.true_process
    ss_root = np.random.SeedSequence(seed)
    s_noise, s_faults, s_attacks = ss_root.spawn(3)
    s_w, s_nu = s_noise.spawn(2)
    if scen.noise:
        w = gaussian_noise(np.random.default_rng(s_w), q.Sigma_w, runs, n_steps)
        nu = gaussian_noise(np.random.default_rng(s_nu), q.Sigma_nu, runs, n_steps)
    else:
        w = np.zeros((runs, n_steps, plant.n_x))
        nu = np.zeros((runs, n_steps, plant.n_y))

    def ctx(seq):
        def make(i):
            return SignalContext(plant.dt, n_steps, runs, np.random.default_rng(seq[i]), plant.n_u, plant.n_y,
                                 q.n_f)
        return make

    fa, fch = collect_effects(scen.faults, ctx(s_faults.spawn(len(scen.faults))))
    aa, ach = collect_effects(scen.attacks, ctx(s_attacks.spawn(len(scen.attacks))))
    if fch:
        raise SimulationError("a fault cannot act on the network channel; put it in Scenario.attacks")
    if set(aa) & {"f"} or set(fa) - {"f"}:
        raise SimulationError("faults act on 'f' only and attacks on network channels only")
    add = {**fa, **aa}
    bad = set(add) - allowed
    if bad:
        raise SimulationError(f"channel(s) {sorted(bad)} do not exist in this configuration "
                              f"(allowed: {sorted(allowed)})")
    dims = {"f": q.n_f, "a_uMC": plant.n_u, "a_ryu": plant.n_y, "a_y": plant.n_y}
    for ch in allowed:
        add.setdefault(ch, np.zeros((runs, n_steps, dims[ch])))
    return w, nu, add, ach


def reference(cfg_T: Array, scen: Scenario, n_steps: int, n_u: int) -> tuple[Array, Array]:
    """``v = T (v_bar - v_bar0)`` and ``v0 = T v_bar0``, each ``(n_steps, n_u)``."""
    n_ref = cfg_T.shape[1]
    if cfg_T.shape[0] != n_u:
        raise SimulationError(f"T has {cfg_T.shape[0]} rows; the plant has {n_u} inputs")

    def expand(a, name):
        a = np.asarray(a, float)
        if a.shape == (n_ref,):
            return np.broadcast_to(a, (n_steps, n_ref))
        if a.shape == (n_steps, n_ref):
            return a
        raise SimulationError(f"{name} has shape {a.shape}; expected ({n_ref},) or ({n_steps}, {n_ref})")

    vb = expand(scen.v_bar, "v_bar")
    vb0 = np.zeros((n_steps, n_ref)) if scen.v_bar0 is None else expand(scen.v_bar0, "v_bar0")
    return (vb - vb0) @ cfg_T.T, vb0 @ cfg_T.T


def record_columns(engine: Engine, basic: Sequence[str], record: Sequence[str] | None,
                   always: Sequence[str] = ()) -> tuple[list[str], NDArray[np.intp]]:
    """The signals to keep (``record`` among ``basic``, default all, then ``always``) and their columns of ``Y``."""
    keep = list(basic) if record is None else [r for r in basic if r in set(record)]
    unknown = set(record or ()) - set(basic)
    if unknown:
        raise SimulationError(f"unknown signal(s) to record: {sorted(unknown)}")
    keep += list(always)
    out_cols = np.concatenate([np.arange(engine.n_out)[engine.out_slices[k]] for k in keep]).astype(int)
    return keep, out_cols


def split_signals(Y: Array, keep: Sequence[str], out_dims: Mapping[str, int]) -> dict[str, Array]:
    """The kept signals of ``Y`` ``(T, runs, .)`` (columns in ``keep`` order), each ``(runs, T, dim)``."""
    sig, off = {}, 0
    for k in keep:
        d = out_dims[k]
        sig[k] = np.moveaxis(Y[:, :, off:off + d], 0, 1)
        off += d
    return sig
