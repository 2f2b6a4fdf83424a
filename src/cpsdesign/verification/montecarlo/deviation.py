"""Deterministic claims: the noise-free deviation a fault or an attack causes, simulated vs predicted.

Each arm runs the closed-loop simulator without noise and with only the deterministic parts of
the injected signals, once with and once without the injection; the difference of the true
outputs ``y - F_f f`` is the deviation (linear in the injection, so it does not depend on the
noise). The prediction is the response of the design's closed-loop maps (:mod:`cpsdesign.verification.predict`,
``eq16-20``, Theorem ``th3``) to the same signals from a zero state. In one mode the two agree
exactly. After a mode switch at sample ``k_s`` the simulated loop follows the new mode's
response to the whole history once the switching transient has decayed: the transient starts
from a state mismatch of the order of the difference between the two modes' responses and
decays with the new loop's spectral radius ``rho``, so the comparison starts
``log(decay) / log(rho)`` samples after ``k_s`` with
``decay = SETTLE_MARGIN * DEVIATION_RTOL * max|new response| / max|difference|``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...lti.systems import Array, spectral_radius, ss_data
from ...lti.timegrid import sample_count
from .. import predict
from ..claims import Claim, claim_failed, claim_in, claim_le
from ..predict import SignatureMaps
from .arms import channel_inputs, only
from .batches import Job
from .cases import loop_radius, settle_samples
from .context import DEVIATION_RTOL, Context
from .signals import attack_object

#: Factor below the tolerance that a switching transient must have decayed to.
SETTLE_MARGIN = 1e-2


@dataclass(frozen=True, eq=False)
class DeviationArm:
    """One compared deviation: the disturbed and clean jobs, the predicting maps, their inputs
    (deterministic parts by channel, ``(T, dim)``) and the window ``[k0, k1)``."""

    name: str
    disturbed: Job
    clean: Job
    maps: SignatureMaps
    window: tuple[int, int]
    inputs: dict
    switch: tuple[int, SignatureMaps, float] | None = None  # (k_s, maps before the switch, rho of the new loop)

    def predicted(self, maps: SignatureMaps | None = None) -> np.ndarray:
        """The predicted deviation of ``y_true`` over the whole run, ``(T, n_y)``."""
        n = sample_count(self.disturbed.scenario.duration, self.disturbed.config.plant.dt)
        return (maps or self.maps).response(self.inputs, n)["y_true"]

    def predictions(self) -> tuple[np.ndarray, np.ndarray | None]:
        """:meth:`predicted` by this arm's maps and, after a switch, by the maps before it."""
        return self.predicted(), (self.predicted(self.switch[1]) if self.switch is not None else None)


def _start(arm: DeviationArm, pred: Array, before: Array | None, k1: int) -> int:
    """First compared sample of ``arm``: after a switch, once the transient has decayed (see the module docstring)."""
    k0 = arm.window[0]
    if arm.switch is None:
        return k0
    assert before is not None  # an arm with a switch has its predictions before it (predictions())
    k_s, _, radius = arm.switch
    diff = float(np.abs(before[:k1] - pred[:k1]).max())
    scale = float(np.abs(pred[k_s:k1]).max()) if k1 > k_s else 0.0
    if diff <= 0.0 or scale <= 0.0:
        return max(k0, k_s)
    return max(k0, k_s + settle_samples(radius, min(SETTLE_MARGIN * DEVIATION_RTOL * scale / diff, 0.5)))


def comparison_window(arms: Sequence[DeviationArm], predictions=None) -> tuple[int, int]:
    """Samples ``[k0, k1)`` over which the deviation claims compare ``arms``: from the latest start any arm
    needs (after a mode switch, once the switching transient has decayed below the claims' tolerance,
    the module docstring) to the earliest end. ``predictions``: each arm's predicted deviation with the new and
    (after a switch) the old mode's maps, if already computed."""
    predictions = predictions or [a.predictions() for a in arms]
    k1 = min(arm.window[1] for arm in arms)
    return max(_start(a, p, b, k1) for a, (p, b) in zip(arms, predictions)), k1


def _true_y(r, F_f: np.ndarray) -> np.ndarray:
    return r.y[0] - r.f[0] @ F_f.T


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def measure(ctx: Context, key: str, arm: DeviationArm, window: tuple[int, int]) -> np.ndarray:
    """The simulated deviation of ``y - F_f f`` over ``window``, ``(k1 - k0, n_y)``."""
    F_f = arm.disturbed.config.plant.F_f
    out = ctx.runner.run(key, [arm.disturbed, arm.clean], 1,
                         lambda r: {"dev": (_true_y(r[0], F_f) - _true_y(r[1], F_f))[None]}, f"deviation ({arm.name})")
    k0, k1 = window
    return out["dev"][0, k0:k1]


def deviation_claims(ctx: Context, key: str, what: str, arms: list[DeviationArm],
                     ratio: tuple[str, str] | None = None) -> list[Claim]:
    """One claim per arm (measured vs predicted deviation) and, with ``ratio = (a, b)``, the RMS ratio ``a / b``.

    All arms are compared over one window, :func:`comparison_window`.
    """
    preds = [arm.predictions() for arm in arms]
    k0, k1 = comparison_window(arms, preds)
    claims, rms = [], {}
    for arm, (full, _) in zip(arms, preds):
        if k1 <= k0:
            claims.append(claim_failed(f"{key}.deviation.{arm.name}", "scenario",
                                       f"{what} ({arm.name}): the measurement window [{k0}, {k1}) is empty "
                                       "(lengthen the scenario: the switching transient has not decayed)"))
            continue
        meas = measure(ctx, f"{key}.{arm.name}", arm, (k0, k1))
        pred = full[k0:k1]
        scale = float(np.abs(pred).max())
        err = float(np.abs(meas - pred).max()) / max(scale, 1e-300)
        rms[arm.name] = (_rms(meas), _rms(pred))
        claims.append(claim_le(
            f"{key}.deviation.{arm.name}", "scenario",
            f"{what} ({arm.name}), samples [{k0}, {k1}): RMS {_rms(meas):.4g} simulated, {_rms(pred):.4g} "
            "predicted by the closed-loop maps (value: max |simulated - predicted| / max |predicted|)",
            err if scale > 0 else float(np.abs(meas).max() > 0), DEVIATION_RTOL))
    if ratio is not None and all(n in rms for n in ratio):
        (ma, pa), (mb, pb) = rms[ratio[0]], rms[ratio[1]]
        if mb == 0.0 or pb == 0.0:  # a zero injection (or none that is deterministic): no ratio to compare
            claims.append(claim_le(
                f"{key}.ratio", "scenario",
                f"{what}: RMS deviation '{ratio[0]}' / '{ratio[1]}' is undefined, the deviation of '{ratio[1]}' "
                f"being {mb:.4g} simulated, {pb:.4g} predicted (an injection without a deterministic part); value: "
                f"the largest RMS of both arms, simulated or predicted, which must then be 0; samples [{k0}, {k1})",
                max(ma, pa, mb, pb), 0.0))
            return claims
        measured, predicted = ma / mb, pa / pb
        claims.append(claim_in(
            f"{key}.ratio", "scenario",
            f"{what}: RMS deviation '{ratio[0]}' / '{ratio[1]}' = {measured:.4g} simulated, {predicted:.4g} "
            f"predicted, samples [{k0}, {k1}) (tolerance {2 * DEVIATION_RTOL:g} relative)", measured,
            predicted * (1 - 2 * DEVIATION_RTOL), predicted * (1 + 2 * DEVIATION_RTOL)))
    return claims


# ------------------------------------------------------------------------------------------ arms

def reconfiguration_arms(ctx: Context, injections, reconfiguration, duration: float, onset: float, *,
                         channel: str, E_f: Array | None = None, F_f: Array | None = None,
                         t_switch: float | None = None) -> list[DeviationArm]:
    """The deviation arms of the fault (``channel="faults"``) or attack suite (``"attacks"``).

    Noise-free, deterministic parts of ``injections`` only: the nominal mode throughout and, with a
    ``reconfiguration``, the loop switched to its mode from ``t_switch`` (default: its start; see
    :func:`switch_time`) to its end, each with a clean twin.
    """
    d, nominal = ctx.design, ctx.cases.nominal
    n = ctx.n_steps(duration)
    injected = tuple(attack_object(a, ctx.dt, random=False) for a in injections)
    r = reconfiguration
    cfg = ctx.modified([nominal] + ([r.mode] if r is not None and r.mode != nominal else []), E_f=E_f, F_f=F_f)

    def job(events=(), disturbed=True):
        kw = {channel: injected} if disturbed else {}
        return ctx.job(cfg, ctx.scenario(duration, noise=False, mode_events=events, **kw), ("y",))

    mean, _ = channel_inputs(ctx, injections, n)
    before = only(predict.modified_maps(d, nominal, E_f=E_f, F_f=F_f), "y_true")
    if r is None:
        return [DeviationArm(nominal, job(), job(disturbed=False), before, (ctx.k(onset), n), mean)]
    t_s = r.start if t_switch is None else t_switch
    events = ((t_s, r.mode),) + (((r.end, nominal),) if np.isfinite(r.end) else ())
    k_s, k1 = ctx.k(t_s), min(n, ctx.k(r.end))
    after = only(predict.modified_maps(d, r.mode, E_f=E_f, F_f=F_f), "y_true")
    return [DeviationArm(nominal, job(), job(disturbed=False), before, (k_s, k1), mean),
            DeviationArm(r.mode, job(events), job(events, False), after, (k_s, k1), mean,
                         (k_s, before, loop_radius(d, [r.mode])))]


def traditional_arms(ctx: Context) -> list[DeviationArm]:
    """The comparison study's deviation arms: modified (reconfigured mode) and traditional (resilient
    ``Q``) over the traditional case's window, ``a_ryu`` sent as ``a_y`` to the traditional loop
    (empty without a window or a reconfigured mode)."""
    d, c, nominal = ctx.design, ctx.cases.traditional, ctx.cases.nominal
    if c.reconfiguration is None or ctx.cases.attack.reconfiguration is None:
        return []
    n = ctx.n_steps(c.duration)
    t0, t1 = c.reconfiguration
    rec = ctx.cases.attack.reconfiguration.mode
    to_y = {"a_ryu": "a_y"}
    tdet = tuple(attack_object(a, ctx.dt, random=False, channel=to_y.get(a.channel)) for a in c.attacks)
    mdet = tuple(attack_object(a, ctx.dt, random=False) for a in c.attacks)
    trad, mcfg = ctx.traditional(), ctx.modified([nominal, rec])  # type: ignore[list-item]  # mode is None only on a one-mode design (kept as it is)
    t_events = ((t0, "resilient"),) + (((t1, "default"),) if np.isfinite(t1) else ())
    m_events = ((t0, rec),) + (((t1, nominal),) if np.isfinite(t1) else ())
    radius_t = max(loop_radius(d, [nominal]),
                   *(spectral_radius(ss_data(Q)[0]) for Q in (d.traditional.Q, ctx.default_Q)))
    k0, k1 = ctx.k(t0), min(n, ctx.k(t1))
    mean_t, _ = channel_inputs(ctx, c.attacks, n, to_y)
    mean_m, _ = channel_inputs(ctx, c.attacks, n)

    def job(cfg, events, attacks=()):
        return ctx.job(cfg, ctx.scenario(c.duration, noise=False, attacks=attacks, mode_events=events), ("y",))

    def maps(build, *args):
        return only(build(d, *args), "y_true")

    return [DeviationArm("modified", job(mcfg, m_events, mdet), job(mcfg, m_events),
                         maps(predict.modified_maps, rec), (k0, k1), mean_m,
                         (k0, maps(predict.modified_maps, nominal), loop_radius(d, [rec]))),
            DeviationArm("traditional", job(trad, t_events, tdet), job(trad, t_events),
                         maps(predict.traditional_maps, d.traditional.Q), (k0, k1), mean_t,
                         (k0, maps(predict.traditional_maps, ctx.default_Q), radius_t))]
