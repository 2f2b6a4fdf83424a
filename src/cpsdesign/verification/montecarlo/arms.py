"""Building blocks shared by the suites and the figures' traces: inputs of the predictions, predicted laws, and the stealthy suite's loop and phases.

The claims (:mod:`.suites`, :mod:`.stealthy`) and the report's traces (:mod:`.traces`) simulate the
same arms and compare with the same predictions; these functions are their one definition.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ...errors import SimulationError
from ...lti.systems import Array, freqresp, static_gain
from ...lti.timegrid import interval_mask, window_mask
from ...simulation import PostFilter
from ...simulation.attacks import EavesdropData, KalmanStealthyAttack, MultiplicativeAttack, sample_index
from .. import predict
from .cases import settle_samples
from .channel_law import AttackChannels, RegularLaw, attacked_regular_law, kalman_limit
from .context import Context
from .detection import random_covariance
from .signals import deterministic, variance


def channel_inputs(ctx: Context, injections, n_steps: int, channel_map: Mapping[str, str] | None = None
                   ) -> tuple[dict[str, Array], dict[str, Array]]:
    """Deterministic parts and variances of ``injections`` by channel, ``(n_steps, dim)`` each
    (``channel_map`` renames channels, e.g. ``a_ryu`` sent as ``a_y``)."""
    mean: dict = {}
    var: dict = {}
    for inj in injections:
        ch = (channel_map or {}).get(inj.channel, inj.channel)
        mean[ch] = mean.get(ch, 0) + deterministic(inj, ctx.dt, n_steps)
        var[ch] = var.get(ch, 0) + variance(inj, ctx.dt, n_steps)
    return mean, var


def residual_law(maps: predict.SignatureMaps, output: str, mean: Mapping, var: Mapping,
                 n_steps: int) -> tuple[Array, Array | None]:
    """Signature ``(T, n)`` and per-sample covariance ``(T, n, n)`` of the random part of ``output``
    (``N(signature_k, I + cov_k)``, :mod:`cpsdesign.verification.predict`)."""
    known = dict(maps.channels)
    sig = only(maps, output).response({ch: m for ch, m in mean.items() if ch in known}, n_steps)[output]
    parts = [var[ch] if ch in var else np.zeros((n_steps, dim)) for ch, dim in maps.channels]
    stacked = np.concatenate(parts, axis=1)
    cov = random_covariance(maps.outputs[output], stacked) if np.any(stacked) else None
    return sig, cov


def only(maps: predict.SignatureMaps, output: str) -> predict.SignatureMaps:
    """``maps`` restricted to one output (its responses are those of ``maps``; the others are not computed)."""
    return predict.SignatureMaps(maps.channels, MappingProxyType({output: maps.outputs[output]}))


def switch_time(ctx: Context, r, alarms: NDArray[np.bool_]) -> float:
    """When the deviation arms switch to ``r.mode``: ``r.start``, or with ``r.at_detection`` one sample after the
    median over runs of the first alarm at or after ``r.start`` (``alarms`` ``(runs, T)``).

    Raises
    ------
    SimulationError
        With ``at_detection``, if no run alarms after ``r.start``.
    """
    if not r.at_detection:
        return r.start
    k0 = ctx.k(r.start)
    first = [int(np.argmax(a[k0:])) + k0 for a in alarms if a[k0:].any()]
    if not first:
        raise SimulationError(f"reconfiguration at detection: the detector never alarmed after {r.start:g} s")
    return round((int(np.median(first)) + 1) * ctx.dt, 12)


def dedicated(ctx: Context) -> bool:
    """Whether the nominal mode has the stealthy detectors (``design.stealthy``)."""
    m = ctx.design.modes[ctx.cases.nominal]
    return ctx.design.stealthy is not None and m.stealthy_additive is not None


def stealthy_config(ctx: Context):
    """The stealthy suite's loop: the nominal mode with its regular (and ``r_PDD``) post-filter, ``Psi`` where
    the design has the stealthy detectors."""
    d, nominal = ctx.design, ctx.cases.nominal
    m = d.modes[nominal]
    if not dedicated(ctx):
        return ctx.modified([nominal], post_filters=(PostFilter("regular", m.attack.post_filter, nominal),),
                            own_posts=False)
    posts = (PostFilter("regular", m.attack.post_filter, nominal, "pdd"),
             PostFilter("pdd", ctx.stealthy_additive(nominal).post_filter, nominal, "pdd"))
    return ctx.modified([nominal], Psi=True, post_filters=posts, own_posts=False)


def phase_mask(ctx: Context, name: str, t0: float, t1: float, settle: int, n: int) -> NDArray[np.bool_]:
    """Samples of ``[t0, t1)`` in the schedule's phase ``name``, from ``settle`` samples after each phase start
    (without stealthy detectors the regular detector runs throughout, from ``settle`` after ``t0``)."""
    if dedicated(ctx):
        active = ctx.design.schedule.on_grid(n, ctx.dt) == name
    else:
        active = np.zeros(n, bool)
        active[sample_index(t0, ctx.dt):] = name == "regular"
    start = active & ~np.concatenate([[False], active[:-1]])
    ok = active.copy()
    for k in np.flatnonzero(start):
        ok[k:k + settle] = False
    return ok & interval_mask(t0, t1, ctx.dt, n)


def multiplicative_attack(ctx: Context, data: EavesdropData) -> MultiplicativeAttack | KalmanStealthyAttack:
    """The stealthy suite's multiplicative attack, designed from each run's eavesdropped ``data``: the static
    ``Pi_a`` (``eq-sa-de``) with ``zeta_hat``, or the attacker's Kalman design (``eq-sa-de1``)."""
    c = ctx.cases.stealthy
    if c.kalman is None:
        return MultiplicativeAttack(*c.multiplicative, data.zeta_hat, c.Pi)
    return KalmanStealthyAttack.from_eavesdrop(data, *c.multiplicative, c.kalman.U, c.kalman.W_Pi)


def multiplicative_regular_law(ctx: Context, data: EavesdropData) -> RegularLaw:
    """Per-run alarm probability of the regular detector under the suite's multiplicative attack and the sample
    from which it holds (:mod:`.channel_law`).

    With ``Psi`` off, ``R_bar e = G_s r_y + G_d (zeta_hat - Q_r2 v)`` with
    ``G_s = R_bar (I - Pi Q_r2 Q_uMC)^{-1} Pi Q_r1`` and ``G_d = R_bar (I - Pi Q_r2 Q_uMC)^{-1} (I - Pi)``
    (``eq-sa-fd``): Gaussian with the stationary covariance of the first term and, per run, the DC mean of the
    second. A static ``Pi`` is shared by the runs; the Kalman design (``eq-sa-de1``) gives each run its LTI
    limit ``Pi_a(z) = Xi_inf [I - C_Pi (zI - A_Pi + K_inf C_Pi)^{-1} K_inf]``, and the law holds from the
    sample where the attacker's gains have converged and the attacked loop has settled.

    Raises
    ------
    SimulationError
        If a run's attacker filter has no stabilizing limit, or the attacked loop is unstable.
    """
    c, d = ctx.cases.stealthy, ctx.design
    m = d.modes[ctx.cases.nominal]
    offset = data.zeta_hat - np.real(freqresp(m.Q_r2, np.array([1.0]))[0]) @ (ctx.T @ ctx.cases.reference)
    k0 = sample_index(c.multiplicative[0], ctx.dt)
    ch = multiplicative_channels(ctx, data)
    if c.kalman is None:  # one static channel shared by every run
        p, radius = attacked_regular_law(m, *ch.pairs[0], offset, d.kalman.Sigma_ry)
        return RegularLaw(p, k0 + settle_samples(radius))
    laws = [attacked_regular_law(m, Pi, I_Pi, offset[r:r + 1], d.kalman.Sigma_ry)
            for r, (Pi, I_Pi) in enumerate(ch.pairs)]
    p = np.concatenate([law[0] for law in laws])
    if ch.converged < 0:
        return RegularLaw(p, 10 ** 12, -1)
    return RegularLaw(p, k0 + ch.converged + settle_samples(max(law[1] for law in laws)), ch.converged)


def multiplicative_channels(ctx: Context, data: EavesdropData) -> AttackChannels:
    """Each run's LTI attack channel ``(Pi_a, I - Pi_a)`` of the suite's multiplicative attack: the static ``Pi``
    for every run, or each run's Kalman limit (:func:`.channel_law.kalman_limit`) with the samples after the
    attack's start from which the attacker's gains are within :data:`.channel_law.GAIN_TOL` of it.

    Raises
    ------
    SimulationError
        If a run's attacker filter has no stabilizing limit.
    """
    c, d = ctx.cases.stealthy, ctx.design
    runs = data.zeta_hat.shape[0]
    if c.kalman is None:
        assert c.Pi is not None  # a case without a Kalman attacker has the static Pi
        pair = (static_gain(c.Pi, ctx.dt), static_gain(np.eye(d.plant.n_y) - c.Pi, ctx.dt))
        return AttackChannels([pair] * runs, 0)
    k0 = sample_index(c.multiplicative[0], ctx.dt)
    n_attack = max(min(ctx.n_steps(c.duration), sample_index(c.multiplicative[1], ctx.dt)) - k0, 0)
    attack = multiplicative_attack(ctx, data)
    assert isinstance(attack, KalmanStealthyAttack)  # c.kalman is set
    limit = kalman_limit(attack, runs, n_attack)
    return AttackChannels(limit.channels(ctx.dt), limit.converged)


def eavesdrop_concat(parts: Sequence[EavesdropData]) -> EavesdropData:
    """The eavesdropped statistics of several batches of runs as one (runs in order)."""
    return EavesdropData(np.concatenate([e.zeta_hat for e in parts]), np.concatenate([e.Sigma_hat for e in parts]),
                         np.concatenate([e.Sigma_lag1 for e in parts]), parts[0].N)


#: ``[k0, k1)`` of ``n`` samples as a boolean mask (:func:`cpsdesign.lti.timegrid.window_mask`).
window = window_mask


__all__ = ["channel_inputs", "residual_law", "only", "switch_time", "dedicated", "stealthy_config", "phase_mask",
           "multiplicative_attack", "multiplicative_channels", "multiplicative_regular_law", "eavesdrop_concat",
           "window"]
