"""Faults and attacks of a scenario as simulator objects, and their deterministic parts as arrays.

An :class:`~cpsdesign.plantfile.scenarios.Injection` becomes an :class:`~cpsdesign.simulation.attacks.AdditiveAttack`
(channel ``f``, ``a_uMC``, ``a_ryu`` or ``a_y``) whose signal is :class:`SpecSignal`. The same
injection gives, by :func:`deterministic`, the array its deterministic part adds on the sample
grid: what the predictions of :mod:`cpsdesign.verification.predict` take. Noise-free arms use
``random=False``: the random part of a Gaussian signal is left out, so the arm is exactly the
deterministic response.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ...lti.timegrid import sample_index, sample_range
from ...plantfile.scenarios import Injection, SignalSpec
from ...simulation.attacks import AdditiveAttack, PeriodicAttack, SignalContext


@dataclass(frozen=True, eq=False)
class SpecSignal:
    """A :class:`SignalSpec` as the simulator's signal protocol (``sample(ctx, dim, k)``).

    ``k0`` is the first sample of the injection (ramps start there); with ``random=False`` only
    the deterministic part is produced.
    """

    spec: SignalSpec
    k0: int
    random: bool = True

    def sample(self, ctx: SignalContext, dim: int, k) -> np.ndarray:
        k = np.asarray(k)
        mean = self.spec.mean(k, self.k0, ctx.dt)
        out = np.broadcast_to(mean, (ctx.runs, k.size, dim)).copy()
        if self.random and self.spec.random:
            out += np.sqrt(self.spec.var) * ctx.rng.standard_normal((ctx.runs, k.size, dim))
        return out


def on_grid(t0: float, t1: float, dt: float, n_steps: int) -> tuple[int, int]:
    """Samples ``[k0, k1)`` of ``[t0, t1)`` (``t1 = inf``: to the end), clipped to ``n_steps`` (:func:`cpsdesign.lti.timegrid.sample_range`)."""
    return sample_range(t0, t1, dt, n_steps)


def attack_object(inj: Injection, dt: float, *, random: bool = True, channel: str | None = None):
    """The simulator object of ``inj`` (on ``channel`` if given, e.g. ``a_ryu`` sent to ``a_y``)."""
    k0 = sample_index(inj.start, dt)
    t1 = inj.end if math.isfinite(inj.end) else 1e300
    return AdditiveAttack(channel or inj.channel, SpecSignal(inj.signal, k0, random), inj.start, t1)


def periodic_object(inj: Injection, pattern: tuple[float, float, float, float], dt: float, *,
                    random: bool = True) -> PeriodicAttack:
    """``inj`` switched on and off by ``pattern = (start, end, on, off)`` (seconds)."""
    start, end, on, off = pattern
    inner = AdditiveAttack(inj.channel, SpecSignal(inj.signal, sample_index(start, dt), random), start, end)
    return PeriodicAttack(inner, start, end, on, off)


def deterministic(inj: Injection, dt: float, n_steps: int) -> np.ndarray:
    """The deterministic part of ``inj`` on samples ``0 .. n_steps - 1``, shape ``(n_steps, dim)``."""
    out = np.zeros((n_steps, inj.signal.dim))
    k0, k1 = on_grid(inj.start, inj.end, dt, n_steps)
    if k1 > k0:
        out[k0:k1] = inj.signal.mean(np.arange(k0, k1), k0, dt)
    return out


def variance(inj: Injection, dt: float, n_steps: int) -> np.ndarray:
    """The per-sample variance of ``inj``'s random part, shape ``(n_steps, dim)``."""
    out = np.zeros((n_steps, inj.signal.dim))
    k0, k1 = on_grid(inj.start, inj.end, dt, n_steps)
    out[k0:k1] = inj.signal.var
    return out


def gate(pattern: tuple[float, float, float, float], dt: float, n_steps: int) -> np.ndarray:
    """The on/off pattern of a periodic attack on the grid, ``(n_steps,)`` bool (as the simulator gates it)."""
    start, end, on, off = pattern
    ctx = SignalContext(dt, n_steps, 1, np.random.default_rng(0), 1, 1, 0)
    probe = PeriodicAttack(AdditiveAttack("a_uMC", None, start, end), start, end, on, off)
    return probe.gate(ctx)


def gated(inj: Injection, pattern, dt: float, n_steps: int) -> np.ndarray:
    """Deterministic part of the periodic version of ``inj`` (:func:`periodic_object`)."""
    base = replace(inj, start=pattern[0], end=pattern[1])
    return deterministic(base, dt, n_steps) * gate(pattern, dt, n_steps)[:, None]
