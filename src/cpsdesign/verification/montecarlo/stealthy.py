"""The stealthy-attack suite: an eavesdropping attacker, ``Pi_a`` on ``r_yu`` and the additive stealthy attack, under the detector schedule.

Two passes with the same seeds: the attack-free loop under the schedule (``Psi`` on in the
stealthy detectors' phases), from which each run's attacker takes ``zeta_hat`` over the
eavesdropping interval (``eq-sa-de``); then the attacked loop. Each detector is compared with
its predicted law in its own phases, from the sample where its post-filter's transient after
the phase start has decayed:

* additive stealthy attack ``a_ryu = -Q_r2 a_uMC`` (``eq-stealthy``): the ``r_PDD`` test sees
  ``R_PDD Q_Psi a_uMC`` (``eq-PFD3``); the regular detector sees nothing (``eta_a = 0``), so its
  rate is ``alpha``;
* multiplicative attack ``r_yu^a = Pi_a (r_yu - zeta_hat) + zeta_hat``: with ``Psi`` off the loop
  gives ``e = r_yu^a - Q_r2 v = (I - Pi_a Q_r2 Q_uMC)^{-1} (Pi_a Q_r1 r_y + (I - Pi_a)(zeta_hat - Q_r2 v))``
  (solving ``eq15-38``, ``eq15-38c`` with the attacked channel; for ``Pi_a = -I`` this is
  ``eq-sa-fd``), so the regular residual ``R_bar e`` is Gaussian with the stationary covariance of
  the first term and, per run, the mean of the second: its per-run alarm probability follows
  (:func:`cpsdesign.verification.quadform.gaussian_quadratic_sf`). Under the attack the residual is coloured, so
  the alarms of one run are dependent; the claim tests the mean over runs of the per-run excess
  ``rate - predicted`` over independent runs (:func:`cpsdesign.verification.stats.mean_test`: a t-test,
  asymptotic in the number of runs, where the per-run rates vary; Hoeffding's exact bound for one run or rates
  that are all equal, e.g. every run's rate 1 when the predicted rate is 1 - 1e-12).
  ``Pi_a`` is the plant file's static matrix (``eq-sa-de``, default ``-I``), or, with
  ``scenarios.stealthy.multiplicative.kalman``, each run's attacker designs the Kalman attack of
  ``eq-sa-de1`` from its own eavesdropped data (:class:`cpsdesign.simulation.attacks.KalmanStealthyAttack`,
  simulated with its time-varying gains). The prediction then uses each run's LTI limit
  ``Pi_a(z) = Xi_inf [I - C_Pi (zI - A_Pi + K_inf C_Pi)^{-1} K_inf]`` from the stabilizing DARE solution
  (:mod:`.channel_law`), and the claim starts where the recursion's gains are within
  :data:`.channel_law.GAIN_TOL` of the limit and the attacked loop has settled after that;
* the GLR test (``eq-PFD2``) in the multiplicative phases, static or Kalman attack: per run, its window alarm
  rate on the windows that start after the attacked loop with ``Psi`` on has settled, against the rate of the
  attacked ``r_PDD`` model simulated alone (:mod:`.glr_law`; the GLR statistic of a coloured Gaussian window
  with a mean has no closed-form law), with a paired t-test over runs. Where no window is settled or the
  attacked loop has no stationary law, the claim falls back to a detection requirement: the window alarm
  rate's lower ``1 - 1e-6`` confidence bound must exceed ``alpha``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ... import detectors as det
from ...errors import SimulationError
from ...lti.systems import spectral_radius, ss_data
from ...simulation import psi_events, simulate_modified
from ...simulation.attacks import Eavesdrop, StealthyAdditiveAttack, sample_index
from ...synthesis.pipeline import PHASE_SETTLE_DECAY
from .. import predict, stats
from ..claims import Claim, claim_failed, claim_ge, statistical_claim
from .arms import (
    dedicated, eavesdrop_concat, multiplicative_attack, multiplicative_regular_law, phase_mask, stealthy_config,
)
from .batches import batch_seed, batches
from .cases import settle_samples
from .channel_law import GAIN_TOL
from .context import Context
from .detection import alarm_probabilities, rate_claim
from .glr_law import glr_comparison
from .signals import SpecSignal, deterministic


def _simulate(ctx: Context):
    """Both passes; returns the attacked runs' statistics and each run's eavesdropped data (``"eavesdrop"``)."""
    c, d = ctx.cases.stealthy, ctx.design
    m = d.modes[ctx.cases.nominal]
    cfg = stealthy_config(ctx)
    has_pdd = dedicated(ctx)
    scen = ctx.scenario(c.duration, psi_events=psi_events(d.schedule, c.duration) if has_pdd else ())
    spy = Eavesdrop(*c.eavesdrop)
    N = ctx.stealthy_multiplicative(ctx.cases.nominal).window if has_pdd else 0
    add = c.additive
    out: dict[str, list] = {"reg": [], "pdd": [], "glr": []}
    eavesdropped = []
    for b, n in batches(ctx.runs):
        seed = batch_seed(ctx.runner.seed, "stealthy", b)
        free = simulate_modified(cfg, scen, runs=n, seed=seed, record=("r_yu",))
        assert free.r_yu is not None  # recorded
        data = spy.collect(free.t, free.r_yu)
        attacks = (multiplicative_attack(ctx, data),
                   StealthyAdditiveAttack(SpecSignal(add.signal, sample_index(add.start, ctx.dt)), m.Q_r2,
                                          add.start, add.end))
        r = simulate_modified(cfg, replace(scen, attacks=attacks), runs=n, seed=seed, record=())
        out["reg"].append(r.J["regular"])
        if has_pdd:
            glr = np.full(r.post["pdd"].shape[:2], np.nan)
            glr[:, N - 1:] = det.sliding_glr(r.post["pdd"], N)
            out["pdd"].append(r.J["pdd"])
            out["glr"].append(glr)
        eavesdropped.append(data)
        ctx.runner.progress.add(2 * n * r.t.size, "stealthy attacks")
    return {k: np.concatenate(v) for k, v in out.items() if v} | {"eavesdrop": eavesdrop_concat(eavesdropped)}


def stealthy_suite(ctx: Context) -> list[Claim]:
    """Claims of the stealthy suite (module docstring)."""
    c, d = ctx.cases.stealthy, ctx.design
    m = d.modes[ctx.cases.nominal]
    n = ctx.n_steps(c.duration)
    res = _simulate(ctx)
    settle_reg = settle_samples(spectral_radius(ss_data(m.attack.post_filter)[0]), PHASE_SETTLE_DECAY)
    mask_reg = phase_mask(ctx, "regular", c.additive.start, c.additive.end, settle_reg, n)
    regular = [_masked_rate("stealthy.additive.regular", "additive stealthy attack: the regular detector in its "
                            "phases (eta_a = 0: invisible, rate alpha)", res["reg"] > m.attack.threshold,
                            np.full(n, m.attack.far), mask_reg),
               _multiplicative_regular(ctx, res, n, settle_reg)]
    if not dedicated(ctx):
        return regular
    sa = ctx.stealthy_additive(ctx.cases.nominal)
    settle_pdd = settle_samples(spectral_radius(ss_data(sa.post_filter)[0]), PHASE_SETTLE_DECAY)
    a_u = deterministic(c.additive, ctx.dt, n)
    sig = predict.pdd_maps(d, ctx.cases.nominal, E_f=np.zeros((d.plant.n_x, 0)),
                           F_f=np.zeros((d.plant.n_y, 0))).response({"a_uMC": a_u}, n)["r_bar_pdd"]
    p_pdd = alarm_probabilities(sa.threshold, sig)
    mask_pdd = phase_mask(ctx, "additive", c.additive.start, c.additive.end, settle_pdd, n)
    claims = [_masked_rate("stealthy.additive.detection", "additive stealthy attack a_ryu = -Q_r2 a_uMC (eq-stealthy): "
                           "chi2 test on r_PDD (eq-PFD3) in its phases", res["pdd"] > sa.threshold,
                           p_pdd, mask_pdd)]
    return claims + regular + [_glr_claim(ctx, res, n)]


def _masked_rate(id_: str, what: str, alarms: np.ndarray, p: np.ndarray, mask: np.ndarray) -> Claim:
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return claim_failed(id_, "scenario", f"{what}: no sample of the attack falls in the detector's settled phases")
    return rate_claim(id_, "scenario", what, alarms[:, idx], p[idx], 0, idx.size)


def _multiplicative_regular(ctx: Context, res, n: int, settle: int) -> Claim:
    c, d = ctx.cases.stealthy, ctx.design
    m = d.modes[ctx.cases.nominal]
    try:
        law = multiplicative_regular_law(ctx, res["eavesdrop"])
    except SimulationError as exc:
        return claim_failed("stealthy.multiplicative.regular", "scenario",
                            f"multiplicative attack: the regular detector's law cannot be predicted: {exc}")
    mask = phase_mask(ctx, "regular", c.multiplicative[0], c.multiplicative[1], settle, n)
    mask[:law.start] = False
    idx = np.flatnonzero(mask)
    what = _multiplicative_what(ctx, law)
    if law.converged < 0:
        return claim_failed("stealthy.multiplicative.regular", "scenario",
                            f"{what}: the attacker's gains do not come within {GAIN_TOL:g} of their limit "
                            "during the attack")
    if idx.size == 0:
        return claim_failed("stealthy.multiplicative.regular", "scenario", f"{what}: no settled sample in the attack")
    rates = (res["reg"][:, idx] > m.attack.threshold).mean(axis=1)
    runs = rates.size
    pv = stats.mean_test(rates, np.clip(law.p, 0.0, 1.0))
    k = int((res["reg"][:, idx] > m.attack.threshold).sum())
    return statistical_claim("stealthy.multiplicative.regular", "scenario",
                             f"{what}: rate {rates.mean():.4g}, predicted {law.p.mean():.4g} (mean over {runs} runs; "
                             "test of the per-run excess: t-test, or Hoeffding's bound for one run or equal rates)",
                             float(rates.mean()), float(law.p.mean()), pv,
                             k=k, n=int(idx.size * runs))


def _multiplicative_what(ctx: Context, law) -> str:
    c = ctx.cases.stealthy
    t0, t1 = c.multiplicative
    if c.kalman is None:
        return (f"multiplicative attack Pi_a over [{t0:g}, {t1:g}) s: the regular "
                "detector in its phases vs the attacked loop's law (eq-sa-fd; the paper calls Pi_a = -I invisible to "
                "it, which holds only if Q_r2 Q_uMC = 0)")
    noise = "no W_Pi (the paper's recursion)" if c.kalman.W_Pi is None else "W_Pi given"
    return (f"multiplicative attack by the attacker's Kalman design (eq-sa-de1; each run's own A_Pi, Sigma_hat; "
            f"{noise}) over [{t0:g}, {t1:g}) s: the regular detector in its phases from sample {law.start} (gains "
            f"within {GAIN_TOL:g} of the DARE limit {law.converged} samples after the start, then the attacked loop "
            "settled) vs the law of the attacked loop with the LTI limit Pi_a(z) = Xi_inf [I - C_Pi (zI - A_Pi + "
            "K_inf C_Pi)^-1 K_inf] (eq-sa-fd)")


def _glr_claim(ctx: Context, res, n: int) -> Claim:
    """The GLR test (``eq-PFD2``) on its settled windows vs the attacked ``r_PDD`` model simulated alone
    (:func:`.glr_law.glr_comparison`); the detection requirement where the model has no settled window or no
    stationary law."""
    c = ctx.cases.stealthy
    sm = ctx.stealthy_multiplicative(ctx.cases.nominal)
    name = "multiplicative attack Pi_a" if c.kalman is None else "Kalman multiplicative attack (eq-sa-de1)"
    what = f"{name}: GLR test (eq-PFD2, window {sm.window}) on windows inside its phases"
    cmp_ = glr_comparison(ctx, res, n)
    if not cmp_.ends:
        return claim_failed("stealthy.multiplicative.glr", "scenario", f"{what}: {cmp_.why}")
    if not cmp_.settled:
        return _glr_detects(res, cmp_.ends, sm, what, cmp_.why)
    alarms = res["glr"][:, cmp_.settled] > sm.threshold
    sim, model = cmp_.sim, cmp_.model
    assert sim is not None and model is not None  # set with the settled windows
    rng = np.random.default_rng(batch_seed(ctx.runner.seed, "stealthy.glr-sign-flips", 0))
    return statistical_claim(
        "stealthy.multiplicative.glr", "scenario",
        f"{what}, {len(cmp_.settled)} windows per run ({cmp_.n_segments} stretches) after the attacked loop with "
        f"Psi on has settled: window alarm rate {sim.mean():.4g}, the attacked r_PDD model simulated alone with "
        f"the same layout {model.mean():.4g} (mean over {sim.size} runs; sign-flip test of the per-run "
        "difference)", float(sim.mean()), float(model.mean()), stats.sign_flip_test(sim - model, rng),
        k=int(alarms.sum()), n=int(alarms.size))


def _glr_detects(res, ends: list[int], sm, what: str, why: str) -> Claim:
    alarms = res["glr"][:, ends] > sm.threshold
    k, total = int(alarms.sum()), int(alarms.size)
    lo = stats.clopper_pearson(k, total, 1e-6).lower
    return claim_ge("stealthy.multiplicative.glr", "scenario",
                    f"{what}: {k} of {total} windows alarm; the rate's lower 1e-6 confidence bound must exceed "
                    f"alpha = {sm.calibration.far:g} (a detection requirement: {why})", lo, sm.calibration.far)
