"""Faults and cyber-attacks as signals on the simulator's time grid.

Every fault or attack is a small frozen dataclass. The simulator
(:mod:`cpsdesign.simulation`) asks each one for its :class:`Effects` on a
:class:`SignalContext` (time grid, number of Monte Carlo runs, its own seeded
generator, dimensions):

* **additive** signals, arrays of shape ``(runs, T, dim)``, on the channels
  ``"f"`` (the fault of ``eq2-b``), ``"a_uMC"`` (``u_MC^a = u_MC + a_uMC``,
  ``eq15-38a`` / ``eq14-4b``), ``"a_ryu"`` (``r_yu^a = r_yu + a_ryu``) and ``"a_y"``
  (``y^a = y + a_y``, traditional configuration ``eq14-4b``);
* a **channel** model for the multiplicative attack ``r_yu^a = Pi_a (r_yu - zeta) + zeta``
  (``eq-sa-de``, ``eq-sa-de1``), which acts on the transmitted signal inside the loop.

Time conventions: ``t_k = k dt``; an interval ``[t0, t1)`` covers the samples with
``t0 <= t_k < t1``. Sinusoids are written in the absolute sample index ``k`` as in
``eq-attack1`` (``sin(0.2 pi k)`` has a period of 10 samples = 1 s at 10 Hz).

Notes on the paper (all of them: ``docs/paper-errors.md``):

* ``eq-sa-de1`` sets ``Xi = U Sigma_hat^{1/2} Sigma_Delta^{-1/2}``; then
  ``Xi Sigma_Delta Xi^T = U Sigma_hat U^T``, which equals ``Sigma_hat`` only when ``U``
  commutes with ``Sigma_hat``. Here ``Xi = Sigma_hat^{1/2} U Sigma_Delta^{-1/2}`` (symmetric
  square roots), which preserves the covariance for every orthogonal ``U`` and coincides
  with the paper for ``U = +-I``.
* The attacker's model ``(A_Pi, C_Pi)`` of ``eq-sa-de1`` is not specified by the paper;
  :meth:`KalmanStealthyAttack.from_eavesdrop` fits it from eavesdropped data (a
  first-order vector autoregression, ``A_Pi = Sigma_1 Sigma_0^{-1}``, ``C_Pi = I``), so the
  attacker needs no process model. The covariance recursion is the paper's (no process
  noise term) unless ``W_Pi`` is given.
* ``zeta_hat = (1/N) sum r_yu(k_i)`` (the paper prints ``zeta(k_i)``, the unknown itself).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ..errors import SimulationError
from ..lti.systems import Array, lsim
from ..lti.timegrid import interval_mask, sample_index, sample_range, sample_times
from ..lti.tolerances import ORTHOGONALITY_ATOL

__all__ = [
    "AdditiveAttack", "BiasFault", "CHANNELS", "ChannelModel", "Constant", "Eavesdrop",
    "EavesdropData", "Effects", "Gaussian", "KalmanStealthyAttack", "MultiplicativeAttack",
    "PeriodicAttack", "SignalContext", "Sinusoid", "StealthyAdditiveAttack", "collect_effects",
    "paper_attack1", "sample_index",
]

#: Channel names of additive signals.
CHANNELS = ("f", "a_uMC", "a_ryu", "a_y")

# Times become samples by cpsdesign.lti.timegrid (sample_index is re-exported here).


@dataclass(frozen=True)
class SignalContext:
    """What an attack needs to produce its signals.

    Attributes
    ----------
    dt : float
        Sample time (s).
    n_steps : int
        Number of samples ``T``; ``t_k = k dt``, ``k = 0..T-1``.
    runs : int
        Number of Monte Carlo runs.
    rng : numpy.random.Generator
        The attack's own generator (seeded by the simulator).
    n_u, n_y, n_f : int
        Dimensions of ``u``, ``y`` (and ``r_yu``), ``f``.
    """

    dt: float
    n_steps: int
    runs: int
    rng: np.random.Generator
    n_u: int
    n_y: int
    n_f: int

    @property
    def t(self) -> Array:
        return sample_times(self.n_steps, self.dt)

    def window(self, t0: float, t1: float) -> tuple[int, int]:
        """Sample range ``[k0, k1)`` of the interval ``[t0, t1)``, clipped to the grid (:func:`cpsdesign.lti.timegrid.sample_range`)."""
        return sample_range(t0, t1, self.dt, self.n_steps)

    def dim(self, channel: str) -> int:
        return {"f": self.n_f, "a_uMC": self.n_u, "a_ryu": self.n_y, "a_y": self.n_y}[channel]


@dataclass(frozen=True, eq=False)
class ChannelModel:
    """A multiplicative attack on the transmitted ``r_yu`` over samples ``[k0, k1)``.

    ``r_yu^a = G r_yu + h`` (plus any additive ``a_ryu``). A static attack
    (``eq-sa-de`` with constant ``Pi_a``) has ``Pi`` set and ``offset = (I - Pi) zeta`` of shape
    ``(runs, n_y)``; a dynamic one has ``runtime`` set, an object with
    ``gain(j) -> (G, h)`` (``G`` of shape ``(runs, n_y, n_y)``, ``h`` of shape ``(runs, n_y)``,
    ``j = k - k0``) and ``update(j, r_yu)`` called after ``r_yu(k)`` is known.
    """

    k0: int
    k1: int
    Pi: Array | None = None
    offset: Array | None = None
    runtime: object | None = None


@dataclass(frozen=True, eq=False)
class Effects:
    """What one fault/attack does: additive signals by channel and an optional channel model."""

    additive: Mapping[str, Array] = field(default_factory=dict)
    channel: ChannelModel | None = None


# --------------------------------------------------------------------------- signals


@dataclass(frozen=True, eq=False)
class Sinusoid:
    """``offset + amplitude * sin(omega k + phase)``, ``k`` the absolute sample index.

    ``amplitude``, ``offset`` are vectors (or scalars broadcast to the channel), ``omega`` in
    rad/sample (``eq-attack1``: ``omega = 0.2 pi``).
    """

    amplitude: ArrayLike
    omega: float
    phase: float = 0.0
    offset: ArrayLike = 0.0

    def sample(self, ctx: SignalContext, dim: int, k: Array) -> Array:
        amp = np.broadcast_to(np.asarray(self.amplitude, float), (dim,))
        off = np.broadcast_to(np.asarray(self.offset, float), (dim,))
        s = np.sin(self.omega * k + self.phase)
        return np.broadcast_to(off + s[:, None] * amp, (ctx.runs, k.size, dim))


@dataclass(frozen=True, eq=False)
class Gaussian:
    """Independent samples ``N(mean, var)`` per sample, channel and run (``var`` elementwise)."""

    mean: ArrayLike
    var: ArrayLike

    def sample(self, ctx: SignalContext, dim: int, k: Array) -> Array:
        mean = np.broadcast_to(np.asarray(self.mean, float), (dim,))
        std = np.sqrt(np.broadcast_to(np.asarray(self.var, float), (dim,)))
        if np.any(~np.isfinite(std)):
            raise SimulationError("Gaussian attack/fault: var must be nonnegative")
        return mean + std * ctx.rng.standard_normal((ctx.runs, k.size, dim))


@dataclass(frozen=True, eq=False)
class Constant:
    """A constant vector (or scalar broadcast to the channel)."""

    value: ArrayLike

    def sample(self, ctx: SignalContext, dim: int, k: Array) -> Array:
        return np.broadcast_to(np.asarray(self.value, float), (ctx.runs, k.size, dim))


def _check_channel(channel: str) -> None:
    if channel not in CHANNELS:
        raise SimulationError(f"unknown channel '{channel}'; expected one of {CHANNELS}")


def _on_grid(ctx: SignalContext, signal, dim: int, k0: int, k1: int) -> Array:
    """``signal`` on samples ``[k0, k1)`` and zero elsewhere, shape ``(runs, T, dim)``."""
    out = np.zeros((ctx.runs, ctx.n_steps, dim))
    if k1 > k0:
        out[:, k0:k1] = signal.sample(ctx, dim, np.arange(k0, k1))
    return out


# --------------------------------------------------------------------------- faults


@dataclass(frozen=True, eq=False)
class BiasFault:
    """(Random) bias fault ``f ~ N(mean, var)`` over ``[t0, t1)`` (``eq2-b``, enters by ``E_f``, ``F_f``).

    With ``per_sample=True`` a new value is drawn at every sample (the case study's
    ``f ~ N(0.025, 1e-6)`` on sensor 1); with ``False`` one value per run is held over the
    interval. ``mean`` and ``var`` are vectors of length ``n_f`` (or scalars).
    """

    t0: float
    t1: float
    mean: ArrayLike
    var: ArrayLike = 0.0
    per_sample: bool = True

    def effects(self, ctx: SignalContext) -> Effects:
        if ctx.n_f == 0:
            raise SimulationError("a fault was given but the plant has no fault inputs (E_f, F_f)")
        k0, k1 = ctx.window(self.t0, self.t1)
        f = np.zeros((ctx.runs, ctx.n_steps, ctx.n_f))
        if k1 > k0:
            mean = np.broadcast_to(np.asarray(self.mean, float), (ctx.n_f,))
            std = np.sqrt(np.broadcast_to(np.asarray(self.var, float), (ctx.n_f,)))
            shape = (ctx.runs, k1 - k0 if self.per_sample else 1, ctx.n_f)
            f[:, k0:k1] = mean + std * ctx.rng.standard_normal(shape)
        return Effects(additive={"f": f})


# --------------------------------------------------------------------------- additive attacks


@dataclass(frozen=True, eq=False)
class AdditiveAttack:
    """``signal`` injected additively on ``channel`` over ``[t0, t1)``.

    ``channel`` is ``"a_uMC"`` (control channel), ``"a_ryu"`` (residual channel of the
    modified configuration) or ``"a_y"`` (output channel of the traditional one).
    ``signal`` is a :class:`Sinusoid`, :class:`Gaussian` or :class:`Constant`.
    """

    channel: str
    signal: object
    t0: float
    t1: float

    def __post_init__(self) -> None:
        _check_channel(self.channel)

    def on_channel(self, channel: str) -> "AdditiveAttack":
        """The same attack on another channel (e.g. ``a_ryu`` -> ``a_y`` for the comparison study)."""
        return AdditiveAttack(channel, self.signal, self.t0, self.t1)

    def effects(self, ctx: SignalContext) -> Effects:
        k0, k1 = ctx.window(self.t0, self.t1)
        return Effects(additive={self.channel: _on_grid(ctx, self.signal, ctx.dim(self.channel), k0, k1)})


@dataclass(frozen=True, eq=False)
class PeriodicAttack:
    """An attack switched on and off periodically inside ``[t0, t1)``.

    Starting at ``t0`` the wrapped attack is on for ``period_on`` seconds, then off for
    ``period_off`` seconds, and so on, until ``t1``. The wrapped attack's own interval is
    ignored (it is generated over ``[t0, t1)`` and gated).
    """

    attack: AdditiveAttack
    t0: float
    t1: float
    period_on: float
    period_off: float

    def __post_init__(self) -> None:
        if self.period_on <= 0 or self.period_off < 0:
            raise SimulationError("PeriodicAttack: period_on must be > 0 and period_off >= 0")

    def gate(self, ctx: SignalContext) -> Array:
        """Boolean on/off pattern of shape ``(T,)``."""
        k0, k1 = ctx.window(self.t0, self.t1)
        n_on = max(sample_index(self.period_on, ctx.dt), 1)
        n_off = sample_index(self.period_off, ctx.dt)
        g = np.zeros(ctx.n_steps, bool)
        j = np.arange(k1 - k0)
        g[k0:k1] = (j % (n_on + n_off)) < n_on
        return g

    def on_intervals(self, ctx: SignalContext) -> list[tuple[float, float]]:
        """The ``[start, stop)`` times of the on-phases (for detection-delay claims)."""
        g = np.concatenate([[False], self.gate(ctx), [False]])
        edges = np.flatnonzero(np.diff(g.astype(int)))
        return [(a * ctx.dt, b * ctx.dt) for a, b in zip(edges[::2], edges[1::2])]

    def effects(self, ctx: SignalContext) -> Effects:
        inner = AdditiveAttack(self.attack.channel, self.attack.signal, self.t0, self.t1).effects(ctx)
        g = self.gate(ctx)[None, :, None]
        return Effects(additive={ch: a * g for ch, a in inner.additive.items()})


@dataclass(frozen=True, eq=False)
class StealthyAdditiveAttack:
    """The additive stealthy attack of ``eq-stealthy``: ``a_ryu = -Q_r2 a_uMC``, so ``eta_a = 0``.

    ``a_uMC`` is ``signal`` over ``[t0, t1)``; ``a_ryu`` is the response of the attacker's copy
    of ``Q_r2`` to it from zero state, including its decaying tail after ``t1`` (without the
    tail ``eta_a`` would not vanish after the attack stops). Stealthy as long as ``Q_r2``
    equals the plant-side ``Q_r2`` of the active mode.
    """

    signal: object
    Q_r2: ct.StateSpace
    t0: float
    t1: float

    def effects(self, ctx: SignalContext) -> Effects:
        k0, k1 = ctx.window(self.t0, self.t1)
        a_u = _on_grid(ctx, self.signal, ctx.n_u, k0, k1)
        a_r = np.zeros((ctx.runs, ctx.n_steps, ctx.n_y))
        if k1 > k0:
            a_r[:, k0:] = -lsim(self.Q_r2, a_u[:, k0:])
        return Effects(additive={"a_uMC": a_u, "a_ryu": a_r})


def paper_attack1(t0: float = 50.0, t1: float = 150.0) -> tuple[AdditiveAttack, AdditiveAttack]:
    """The attacks of ``eq-attack1`` over ``[t0, t1)``.

    ``a_uMC = [0.05 sin(0.2 pi k), 0, -0.05 sin(0.2 pi k)]``,
    ``a_ryu = [0, N(-0.025, 1e-10), 0]``.
    """
    return (
        AdditiveAttack("a_uMC", Sinusoid([0.05, 0.0, -0.05], 0.2 * np.pi), t0, t1),
        AdditiveAttack("a_ryu", Gaussian([0.0, -0.025, 0.0], [0.0, 1e-10, 0.0]), t0, t1),
    )


# --------------------------------------------------------------------------- eavesdropping


@dataclass(frozen=True, eq=False)
class EavesdropData:
    """Maximum-likelihood statistics of eavesdropped ``r_yu`` (section "Stealthy attack design ...").

    Attributes
    ----------
    zeta_hat : (runs, n_y) array
        ``(1/N) sum r_yu(k_i)``.
    Sigma_hat : (runs, n_y, n_y) array
        ``(1/N) sum (r_yu(k_i) - zeta_hat)(r_yu(k_i) - zeta_hat)^T``.
    Sigma_lag1 : (runs, n_y, n_y) array
        ``(1/(N-1)) sum (r_yu(k_{i+1}) - zeta_hat)(r_yu(k_i) - zeta_hat)^T``.
    N : int
        Number of samples.
    """

    zeta_hat: Array
    Sigma_hat: Array
    Sigma_lag1: Array
    N: int

    def ar1(self) -> Array:
        """Yule-Walker first-order autoregression ``A = Sigma_lag1 Sigma_hat^{-1}``, shape ``(runs, n_y, n_y)``."""
        return np.swapaxes(np.linalg.solve(self.Sigma_hat, np.swapaxes(self.Sigma_lag1, -1, -2)), -1, -2)


@dataclass(frozen=True)
class Eavesdrop:
    """Eavesdropping alone: the attacker records the transmitted ``r_yu`` over ``[t0, t1)``.

    Passive, so it has no effect on the loop (the simulator accepts it in a scenario and
    ignores it); :meth:`collect` turns a simulated ``r_yu`` into :class:`EavesdropData`.
    Because every attack draws from its own generator, a second simulation with the same
    seed and an attack built from these data reproduces the eavesdropped trajectory up to
    the attack's start, so a two-pass simulation equals an online attacker.
    """

    t0: float
    t1: float

    def effects(self, ctx: SignalContext) -> Effects:
        return Effects()

    def collect(self, t: ArrayLike, r_yu: ArrayLike) -> EavesdropData:
        """Statistics of ``r_yu`` (shape ``(runs, T, n_y)``) on the samples of ``[t0, t1)``.

        ``t`` are the simulation's sample times ``k dt``; the samples are those the simulator
        switches an attack over ``[t0, t1)`` on (:func:`cpsdesign.lti.timegrid.interval_mask`).
        """
        t = np.asarray(t, float)
        r = np.asarray(r_yu, float)
        dt = t[1] - t[0] if t.size > 1 else 1.0
        sel = interval_mask(self.t0, self.t1, dt, t.size)
        data = r[:, sel]
        N = data.shape[1]
        if N < 2:
            raise SimulationError(f"eavesdropping window [{self.t0}, {self.t1}) holds {N} samples; need >= 2")
        zeta = data.mean(axis=1)
        d = data - zeta[:, None]
        S0 = np.einsum("rki,rkj->rij", d, d) / N
        S1 = np.einsum("rki,rkj->rij", d[:, 1:], d[:, :-1]) / (N - 1)
        return EavesdropData(zeta_hat=zeta, Sigma_hat=S0, Sigma_lag1=S1, N=N)


# --------------------------------------------------------------------------- multiplicative attacks


def _per_run(a: ArrayLike, runs: int, tail: tuple[int, ...], name: str) -> Array:
    a = np.asarray(a, float)
    if a.shape == tail:
        return np.broadcast_to(a, (runs, *tail))
    if a.shape == (runs, *tail):
        return a
    raise SimulationError(f"{name} has shape {a.shape}; expected {tail} or {(runs, *tail)}")


@dataclass(frozen=True, eq=False)
class MultiplicativeAttack:
    """``r_yu^a = Pi_a (r_yu - zeta) + zeta`` over ``[t0, t1)`` with a constant ``Pi_a`` (``eq-sa-de``).

    ``Pi = -I`` is the case study's choice. ``zeta`` is a vector ``(n_y,)`` or one per run
    ``(runs, n_y)`` (e.g. :attr:`EavesdropData.zeta_hat`).
    """

    t0: float
    t1: float
    zeta: ArrayLike
    Pi: ArrayLike | None = None

    @classmethod
    def from_eavesdrop(cls, data: EavesdropData, t0: float, t1: float,
                       Pi: ArrayLike | None = None) -> MultiplicativeAttack:
        """The attack with ``zeta = zeta_hat`` of the eavesdropped data."""
        return cls(t0, t1, data.zeta_hat, Pi)

    def effects(self, ctx: SignalContext) -> Effects:
        k0, k1 = ctx.window(self.t0, self.t1)
        Pi = -np.eye(ctx.n_y) if self.Pi is None else np.asarray(self.Pi, float)
        zeta = _per_run(self.zeta, ctx.runs, (ctx.n_y,), "zeta")
        offset = zeta - zeta @ Pi.T
        return Effects(channel=ChannelModel(k0, k1, Pi=Pi, offset=np.array(offset)))


def _sym_pow(S: Array, p: float) -> Array:
    """Symmetric matrix power of (batched) symmetric positive definite matrices."""
    w, V = np.linalg.eigh(0.5 * (S + np.swapaxes(S, -1, -2)))
    if np.any(w <= 0):
        raise SimulationError("a covariance of the attacker's Kalman filter is not positive definite")
    return (V * w[..., None, :] ** p) @ np.swapaxes(V, -1, -2)


class _KalmanRuntime:
    """Online part of :class:`KalmanStealthyAttack` (the filter state ``x_hat_Pi``)."""

    def __init__(self, zeta, C, A, K, Xi):
        self.zeta, self.C, self.A, self.K, self.Xi = zeta, C, A, K, Xi
        self.x = np.zeros(zeta.shape[:1] + (A.shape[-1],))
        self._pred: Array | None = None

    def gain(self, j: int) -> tuple[Array, Array]:
        Xi = self.Xi[j]
        self._pred = self.zeta + np.einsum("rij,rj->ri", self.C, self.x)
        return Xi, self.zeta - np.einsum("rij,rj->ri", Xi, self._pred)

    def update(self, j: int, r_yu: Array) -> None:
        assert self._pred is not None  # gain(j) of this sample ran first
        delta = r_yu - self._pred
        self.x = np.einsum("rij,rj->ri", self.A, self.x) + np.einsum("rij,rj->ri", self.K[j], delta)


@dataclass(frozen=True, eq=False)
class KalmanStealthyAttack:
    """The attacker's Kalman design ``r_yu^a = Xi Pi (r_yu - zeta_hat) + zeta_hat`` of ``eq-sa-de1``.

    ``Pi`` is the time-varying Kalman filter of ``eq-sa-de1`` (started at ``t0`` with
    ``x_hat_Pi = 0``, ``P = P0``)::

        Delta(k) = r_yu(k) - zeta_hat - C_Pi x_hat_Pi(k)
        x_hat_Pi(k+1) = A_Pi x_hat_Pi(k) + K(k) Delta(k)
        Sigma_Delta(k) = C_Pi P(k) C_Pi^T + Sigma_hat,   K(k) = A_Pi P(k) C_Pi^T Sigma_Delta(k)^{-1}
        P(k+1) = A_Pi P(k) A_Pi^T - K(k) Sigma_Delta(k) K(k)^T (+ W_Pi)

    and ``r_yu^a = Xi(k) Delta(k) + zeta_hat`` with ``Xi(k) = Sigma_hat^{1/2} U Sigma_Delta(k)^{-1/2}``
    (module docstring: the paper's factor order is corrected), so ``Xi Sigma_Delta Xi^T =
    Sigma_hat``. Arrays may carry a leading runs axis (one attacker design per run).

    Attributes
    ----------
    t0, t1 : float
        Attack interval.
    zeta_hat, Sigma_hat : arrays
        Eavesdropped mean ``(n_y,)`` / ``(runs, n_y)`` and covariance.
    A_Pi, C_Pi, P0 : arrays
        Attacker's model ``(n, n)``, ``(n_y, n)`` and initial covariance ``(n, n)``.
    U : array, optional
        Orthogonal ``n_y x n_y``; default ``-I`` (the paper's degrading choice).
    W_Pi : array, optional
        Process-noise covariance added to the ``P`` recursion (the paper has none).
    """

    t0: float
    t1: float
    zeta_hat: ArrayLike
    Sigma_hat: ArrayLike
    A_Pi: ArrayLike
    C_Pi: ArrayLike
    P0: ArrayLike
    U: ArrayLike | None = None
    W_Pi: ArrayLike | None = None

    @classmethod
    def from_eavesdrop(
        cls,
        data: EavesdropData,
        t0: float,
        t1: float,
        U: ArrayLike | None = None,
        W_Pi: ArrayLike | None = None,
    ) -> "KalmanStealthyAttack":
        """Design from eavesdropped data only: ``A_Pi`` = AR(1) fit, ``C_Pi = I``, ``P0 = Sigma_hat``."""
        n_y = data.zeta_hat.shape[-1]
        return cls(t0, t1, data.zeta_hat, data.Sigma_hat, data.ar1(), np.eye(n_y), data.Sigma_hat, U, W_Pi)

    def gains(self, runs: int, n_steps: int) -> tuple[Array, Array, Array]:
        """``K(j)``, ``Xi(j)`` and ``Sigma_Delta(j)`` for ``j = 0..n_steps-1``, each ``(n_steps, runs, ., .)``."""
        S = np.asarray(self.Sigma_hat, float)
        n_y = S.shape[-1]
        S = _per_run(S, runs, (n_y, n_y), "Sigma_hat")
        A = np.asarray(self.A_Pi, float)
        n = A.shape[-1]
        A = _per_run(A, runs, (n, n), "A_Pi")
        C = _per_run(self.C_Pi, runs, (n_y, n), "C_Pi")
        P = np.array(_per_run(self.P0, runs, (n, n), "P0"))
        U = -np.eye(n_y) if self.U is None else np.asarray(self.U, float)
        if np.abs(U @ U.T - np.eye(n_y)).max() > ORTHOGONALITY_ATOL:
            raise SimulationError("KalmanStealthyAttack: U must be orthogonal (U U^T = I)")
        W = np.zeros((n, n)) if self.W_Pi is None else np.asarray(self.W_Pi, float)
        S_half_U = _sym_pow(S, 0.5) @ U
        K = np.empty((n_steps, runs, n, n_y))
        Xi = np.empty((n_steps, runs, n_y, n_y))
        SD = np.empty((n_steps, runs, n_y, n_y))
        Ct = np.swapaxes(C, -1, -2)
        At = np.swapaxes(A, -1, -2)
        for j in range(n_steps):
            SD[j] = C @ P @ Ct + S
            K[j] = np.swapaxes(np.linalg.solve(SD[j], np.swapaxes(A @ P @ Ct, -1, -2)), -1, -2)
            Xi[j] = S_half_U @ _sym_pow(SD[j], -0.5)
            P = A @ P @ At - K[j] @ SD[j] @ np.swapaxes(K[j], -1, -2) + W
            P = 0.5 * (P + np.swapaxes(P, -1, -2))
        return K, Xi, SD

    def effects(self, ctx: SignalContext) -> Effects:
        k0, k1 = ctx.window(self.t0, self.t1)
        n_y = ctx.n_y
        zeta = np.array(_per_run(self.zeta_hat, ctx.runs, (n_y,), "zeta_hat"))
        K, Xi, _ = self.gains(ctx.runs, max(k1 - k0, 0))
        n = np.asarray(self.A_Pi).shape[-1]
        A = _per_run(self.A_Pi, ctx.runs, (n, n), "A_Pi")
        C = _per_run(self.C_Pi, ctx.runs, (n_y, n), "C_Pi")
        return Effects(channel=ChannelModel(k0, k1, runtime=_KalmanRuntime(zeta, C, A, K, Xi)))


def collect_effects(items: Sequence[object], ctx_for) -> tuple[dict[str, Array], list[ChannelModel]]:
    """Sum the additive signals of ``items`` by channel and list their channel models.

    ``ctx_for(i)`` returns the :class:`SignalContext` (with its own generator) of item ``i``.
    """
    total: dict[str, Array] = {}
    channels: list[ChannelModel] = []
    for i, item in enumerate(items):
        if not hasattr(item, "effects"):
            raise SimulationError(f"{item!r} is not a fault or attack (it has no effects() method)")
        eff = item.effects(ctx_for(i))
        for ch, a in eff.additive.items():
            _check_channel(ch)
            total[ch] = total[ch] + a if ch in total else np.array(a)
        if eff.channel is not None:
            channels.append(eff.channel)
    return total, channels
