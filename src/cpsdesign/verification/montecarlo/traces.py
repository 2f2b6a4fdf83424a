"""Seeded traces of the scenario suites, for figures: the arms the claims simulate, with their signals.

:func:`suite_traces` simulates one suite's arms as :mod:`.suites` and :mod:`.stealthy` do (same
configurations, scenarios, Monte Carlo keys and batch seeds, :func:`.montecarlo.batch_seed`): run
``i`` of a trace is run ``i`` of the claim with the same seed. A :class:`SuiteTraces` holds one
:class:`AlarmTrace` per detector (statistic of every run, threshold, the predicted per-sample alarm
probability of :mod:`cpsdesign.verification.predict` through :func:`.detection.alarm_probabilities` -- for the
switch-off test ``Pr(rho^2 < c)``, ``rho^2 ~ chi2((s+1) n_y, lambda)`` of ``eq16-19`` -- and the samples
the claim compares), one :class:`DeviationTrace` per deviation arm (noise-free simulated deviation of
``y - F_f f`` and its prediction by the closed-loop maps, ``eq16-20``, Theorem ``th3``), the first
:data:`SIGNAL_RUNS` run(s) of every noisy arm with every signal recorded, and the scenario's intervals.
The arms, windows and laws come from the helpers the suites use (:mod:`.deviation`, :mod:`.arms`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import scipy.stats as st
from numpy.typing import NDArray

from ... import detectors as det
from ...errors import SimulationError
from ...lti.systems import Array, spectral_radius, ss_data
from ...progress import Progress
from ...simulation import psi_events, simulate_modified
from ...simulation.attacks import Eavesdrop, StealthyAdditiveAttack, sample_index
from ...synthesis.pipeline import PHASE_SETTLE_DECAY, Design
from .. import predict
from .arms import (
    channel_inputs, dedicated, eavesdrop_concat, multiplicative_attack, multiplicative_regular_law, only, phase_mask,
    residual_law, stealthy_config, switch_time,
)
from .arms import window as window_mask
from .batches import Job, Runner, WorkMeter, batch_seed, batches
from .cases import Cases, resolve, settle_samples
from .context import Context
from .detection import alarm_probabilities
from .deviation import DeviationArm, comparison_window, measure, reconfiguration_arms, traditional_arms
from .glr_law import glr_comparison
from .signals import SpecSignal, attack_object, deterministic, gate, gated, periodic_object

#: Runs of every noisy arm kept with all signals recorded (the figures' time series show run 0).
SIGNAL_RUNS = 1
#: Suites with traces, in the order of :data:`cpsdesign.verification.montecarlo.SUITES`.
TRACE_SUITES = ("fault", "attack", "switch", "traditional", "stealthy")


@dataclass(frozen=True)
class MarkedInterval:
    """A marked interval ``[t0, t1)`` s: ``kind`` is ``fault``, ``attack``, ``mode``, ``eavesdrop`` or ``phase``."""

    kind: str
    label: str
    t0: float
    t1: float


@dataclass(frozen=True, eq=False)
class AlarmTrace:
    """A detector in every run: ``J`` ``(runs, T)`` (NaN where inactive or undefined), alarms ``J > threshold``
    (``J < threshold`` with ``below``), ``predicted`` ``Pr(alarm)`` per sample ``(T,)`` (NaN where none)
    and the samples ``compared`` ``(T,)`` by the claim."""

    label: str
    J: Array
    threshold: float
    predicted: Array
    compared: NDArray[np.bool_]
    below: bool = False

    @property
    def alarms(self) -> Array:
        """``(runs, T)`` bool; False where ``J`` is NaN."""
        J = np.asarray(self.J, float)
        with np.errstate(invalid="ignore"):
            hit = J < self.threshold if self.below else J > self.threshold
        return hit & np.isfinite(J)

    @property
    def rate(self) -> Array:
        """Fraction of runs alarming at each sample ``(T,)`` (NaN where ``J`` is undefined in every run)."""
        defined = np.isfinite(self.J).any(axis=0)
        return np.where(defined, self.alarms.mean(axis=0), np.nan)


@dataclass(frozen=True, eq=False)
class DeviationTrace:
    """A deviation arm: the simulated noise-free deviation of ``y - F_f f`` ``(T, n_y)``, its prediction (by
    the maps of the mode active at each sample: exact in one mode, off by the decaying switching transient
    after a switch) and the samples ``(T,)`` the deviation claims compare (:func:`comparison_window`)."""

    label: str
    measured: Array
    predicted: Array
    window: NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class SuiteTraces:
    """The traces of one suite (module docstring) around the cases' ``nominal`` mode; ``extra`` holds
    suite-specific arrays."""

    suite: str
    nominal: str
    t: Array
    runs: int
    seed: int
    intervals: tuple[MarkedInterval, ...]
    alarms: Mapping[str, AlarmTrace]
    deviations: Mapping[str, DeviationTrace]
    signals: Mapping[str, object]
    extra: Mapping[str, Array]

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else math.nan


# ------------------------------------------------------------------------------------------ helpers


def context(design: Design, *, runs: int | None = None, seed: int = 0, cases: Cases | None = None,
            progress: Progress | None = None) -> Context:
    """The suites' :class:`Context` of ``design`` (``runs`` default: the plant file's ``scenarios.runs``).

    Raises
    ------
    SimulationError
        ``runs < 1``, or the scenarios cannot be resolved (:func:`.cases.resolve`).
    """
    cases = resolve(design) if cases is None else cases
    runs = cases.runs if runs is None else int(runs)
    if runs < 1:
        raise SimulationError(f"runs must be >= 1; found {runs}")
    return Context(design, cases, runs, Runner(int(seed), WorkMeter(progress)))


def _pad(a: Array, n: int, axis: int = 0) -> Array:
    """``a`` cut or NaN-padded to ``n`` samples along its time axis ``axis``."""
    a = np.take(np.asarray(a, float), np.arange(min(n, np.shape(a)[axis])), axis=axis)
    width = [(0, 0)] * a.ndim
    width[axis] = (0, n - a.shape[axis])
    return np.pad(a, width, constant_values=np.nan)


def _stationary(ctx: Context, p: Array) -> Array:
    """``p`` with NaN during the burn-in: the residuals start from zero states, and the predicted law is their
    stationary one."""
    p = np.array(p, float)
    p[:ctx.cases.burn_in] = np.nan
    return p


def _signals(ctx: Context, key: str, jobs: Sequence[Job]) -> tuple:
    """The first :data:`SIGNAL_RUNS` runs of ``jobs`` with every signal (batch 0 of ``key``, as the claims)."""
    seed = batch_seed(ctx.runner.seed, key, 0)
    n = min(SIGNAL_RUNS, ctx.runs)
    return tuple(j.simulate(j.config, j.scenario, runs=n, seed=seed, record=None) for j in jobs)


def _deviations(ctx: Context, key: str, arms: Sequence[DeviationArm], labels: Sequence[str],
                n: int) -> dict[str, DeviationTrace]:
    if not arms:
        return {}
    preds = [a.predictions() for a in arms]
    window = window_mask(n, *comparison_window(arms, preds))
    out = {}
    for arm, label, (pred, before) in zip(arms, labels, preds):
        meas = measure(ctx, f"{key}.{arm.name}", arm, (0, ctx.n_steps(arm.disturbed.scenario.duration)))
        pred = np.array(pred, float)
        if before is not None and arm.switch is not None:
            pred[:arm.switch[0]] = before[:arm.switch[0]]
        out[label] = DeviationTrace(label, _pad(meas, n), _pad(pred, n), window)
    return out


def _intervals(injections, kind: str, duration: float) -> list[MarkedInterval]:
    """One interval per distinct ``[start, end)`` of ``injections``, labelled by their channels."""
    spans: dict[tuple[float, float], list[str]] = {}
    for inj in injections:
        spans.setdefault((inj.start, min(inj.end, duration)), []).append(inj.channel)
    return [MarkedInterval(kind, ", ".join(chs), t0, t1) for (t0, t1), chs in spans.items()]


def _traces(ctx: Context, suite: str, n: int, intervals, alarms, deviations, signals, extra=None) -> SuiteTraces:
    times = np.arange(n, dtype=np.float64) * ctx.dt
    return SuiteTraces(suite, ctx.cases.nominal, times, ctx.runs, ctx.runner.seed, tuple(intervals),
                       MappingProxyType(dict(alarms)), MappingProxyType(dict(deviations)),
                       MappingProxyType(dict(signals)), MappingProxyType(dict(extra or {})))


# ------------------------------------------------------------------------------------------ fault, attack


def _detection(ctx: Context, suite: str, arm: Job, statistic, threshold: float, law: tuple, label: str,
               arms_from: Callable[[float | None], list[DeviationArm]], intervals: list[MarkedInterval]) -> SuiteTraces:
    """A detection arm's statistic vs its law ``(maps, output, injections)``, and the deviation arms
    ``arms_from(t_switch)`` switched when the claims switch them (:func:`switch_time`)."""
    c = getattr(ctx.cases, suite)
    n_det = ctx.n_steps(c.detection[1])
    n = max(n_det, ctx.n_steps(c.duration))
    J = ctx.runner.run(f"{suite}.detect", [arm], ctx.runs, lambda r: {"J": statistic(r[0])}, f"{suite} detection")
    maps, output, injections = law
    p = alarm_probabilities(threshold, *residual_law(maps, output, *channel_inputs(ctx, injections, n_det), n_det))
    alarms = {"J": AlarmTrace(label, _pad(J["J"], n, 1), threshold, _pad(_stationary(ctx, p), n),
                              window_mask(n, ctx.k(c.detection[0]), ctx.k(c.detection[1])))}
    r = c.reconfiguration
    t_s = switch_time(ctx, r, J["J"] > threshold) if r is not None else None
    arms = arms_from(t_s)
    labels = [f"'{a.name}' throughout" if a.switch is None else f"switched to '{a.name}'" for a in arms]
    if r is not None and t_s is not None:
        intervals += [MarkedInterval("mode", f"mode '{r.mode}'", t_s, min(r.end, c.duration))]
    return _traces(ctx, suite, n, intervals, alarms, _deviations(ctx, suite, arms, labels, n),
                   {"detection": _signals(ctx, f"{suite}.detect", [arm])[0]})


def fault_traces(ctx: Context) -> SuiteTraces:
    """``J_rel`` under the fault vs its predicted law (``eq15-55a``) and the fault-tolerant control's deviations."""
    d, c, nominal = ctx.design, ctx.cases.fault, ctx.cases.nominal
    E_f, F_f = c.input.E_f, c.input.F_f
    arm = ctx.job(ctx.modified([nominal], E_f=E_f, F_f=F_f),
                  ctx.scenario(c.detection[1], faults=(attack_object(c.fault, ctx.dt),)), ("r_y",))
    iv = [MarkedInterval("fault", f"fault ({c.input.label})", c.fault.start, min(c.fault.end, c.duration))]
    return _detection(ctx, "fault", arm, lambda r: r.J_rel, d.fault_detector.threshold,
                      (predict.modified_maps(d, nominal, E_f=E_f, F_f=F_f), "z_rel", [c.fault]),
                      "J_rel = r_y^T Sigma_ry^-1 r_y (eq15-55a)",
                      lambda t_s: reconfiguration_arms(ctx, [c.fault], c.reconfiguration, c.duration, c.fault.start,
                                                       channel="faults", E_f=E_f, F_f=F_f, t_switch=t_s), iv)


def attack_traces(ctx: Context) -> SuiteTraces:
    """The attack detector under the attacks vs its predicted law (Theorem ``th4a``) and resilient control."""
    d, c, nominal = ctx.design, ctx.cases.attack, ctx.cases.nominal
    arm = ctx.job(ctx.modified([nominal]), ctx.scenario(
        c.detection[1], attacks=tuple(attack_object(a, ctx.dt) for a in c.attacks)), ())
    return _detection(ctx, "attack", arm, lambda r: r.J[nominal], d.modes[nominal].attack.threshold,
                      (predict.modified_maps(d, nominal), "r_bar", c.attacks),
                      f"J = ||R_bar (r_yu^a - Q_r2 v)||^2, mode '{nominal}' (Algorithm 1)",
                      lambda t_s: reconfiguration_arms(ctx, c.attacks, c.reconfiguration, c.duration,
                                                       c.detection[0], channel="attacks", t_switch=t_s),
                      _intervals(c.attacks, "attack", c.duration))


# ------------------------------------------------------------------------------------------ switch


def switch_traces(ctx: Context) -> SuiteTraces:
    """Switch-on (``J > J_th``) and switch-off (``rho^2 < c``, ``eq16-16``) of periodic attacks vs their laws."""
    d, c, nominal = ctx.design, ctx.cases.switch, ctx.cases.nominal
    m = d.modes[nominal]
    n = ctx.n_steps(c.duration)
    s, c2, n_y = m.switch_off.bounds.s, m.switch_off.threshold.r2_threshold, d.plant.n_y
    arm = ctx.job(ctx.modified([nominal]), ctx.scenario(c.duration, attacks=tuple(
        periodic_object(a, c.pattern, ctx.dt) for a in c.attacks)), ())

    def reduce(r):
        rho2 = np.full(r[0].J[nominal].shape, np.nan)
        rho2[:, s:] = det.switch_off_rho2(r[0].post[nominal], s)
        return {"J": r[0].J[nominal], "rho2": rho2}

    out = ctx.runner.run("switch", [arm], ctx.runs, reduce, "periodic attacks")
    mean: dict = {}
    for a in c.attacks:
        mean[a.channel] = mean.get(a.channel, 0) + gated(a, c.pattern, ctx.dt, n)
    sig = only(predict.modified_maps(d, nominal), "r_bar").response(mean, n)["r_bar"]
    lam = np.full(n, np.nan)
    csum = np.concatenate([[0.0], np.cumsum(np.sum(sig ** 2, axis=1))])
    lam[s:] = csum[s + 1:] - csum[:n - s]
    dof = (s + 1) * n_y
    p_off = np.where(lam > 0, st.ncx2.cdf(c2, dof, np.maximum(lam, 1e-300)), st.chi2.cdf(c2, dof))
    on = np.asarray(gate(c.pattern, ctx.dt, n), bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
    phases = list(zip(edges[::2], edges[1::2]))
    alarms = {
        "J": AlarmTrace(f"J, mode '{nominal}' (switch-on)", out["J"], m.attack.threshold,
                        _stationary(ctx, alarm_probabilities(m.attack.threshold, sig)), on),
        "rho2": AlarmTrace(f"rho^2 over s+1 = {s + 1} samples (switch-off, eq16-16)", out["rho2"], c2,
                           _stationary(ctx, p_off), ~on & (np.arange(n) >= phases[0][1] if phases else False),
                           below=True)}
    iv = [MarkedInterval("attack", "attack on", k0 * ctx.dt, k1 * ctx.dt) for k0, k1 in phases]
    return _traces(ctx, "switch", n, iv, alarms, {}, {"periodic": _signals(ctx, "switch", [arm])[0]},
                   {"on": on, "lambda": lam})


# ------------------------------------------------------------------------------------------ traditional


def traditional_traces(ctx: Context) -> SuiteTraces:
    """Both configurations under the attacks (``a_ryu`` as ``a_y``): chi-square and attack detectors vs their laws,
    and the deviations with the resilient modes of both."""
    d, c, nominal = ctx.design, ctx.cases.traditional, ctx.cases.nominal
    m = d.modes[nominal]
    n_det = ctx.n_steps(c.detection[1])
    n = max(n_det, ctx.n_steps(c.duration))
    thr = d.fault_detector.threshold
    slight = tuple(a for a in c.attacks if a.channel == "a_uMC")
    full = tuple(attack_object(a, ctx.dt, channel="a_y" if a.channel == "a_ryu" else None) for a in c.attacks)
    slight_obj = tuple(attack_object(a, ctx.dt) for a in slight)
    trad = ctx.traditional()
    jobs = [ctx.job(trad, ctx.scenario(c.detection[1], attacks=full), ("r_d",)),
            ctx.job(trad, ctx.scenario(c.detection[1], attacks=slight_obj), ("r_d",)),
            ctx.job(ctx.modified([nominal]), ctx.scenario(c.detection[1], attacks=slight_obj), ())]
    out = ctx.runner.run("traditional", jobs, ctx.runs, lambda r: {
        "full": r[0].J, "trad": r[1].J, "mod": r[2].J[nominal]}, "comparison study")
    tmaps = predict.traditional_maps(d, ctx.default_Q, E_f=np.zeros((d.plant.n_x, 0)),
                                     F_f=np.zeros((d.plant.n_y, 0)))
    law_full = residual_law(tmaps, "z_d", *channel_inputs(ctx, c.attacks, n_det, {"a_ryu": "a_y"}), n_det)
    mean_sl, var_sl = channel_inputs(ctx, slight, n_det)
    window = window_mask(n, ctx.k(c.detection[0]), ctx.k(c.detection[1]))

    def trace(label, J, threshold, law):
        return AlarmTrace(label, _pad(J, n, 1), threshold, _pad(_stationary(ctx, alarm_probabilities(threshold, *law)),
                                                               n), window)

    alarms = {"full": trace("traditional, all attacks: MC-side Kalman chi2", out["full"], thr, law_full)}
    if slight:
        alarms["trad"] = trace("traditional, a_uMC alone: MC-side Kalman chi2", out["trad"], thr,
                               residual_law(tmaps, "z_d", mean_sl, var_sl, n_det))
        alarms["mod"] = trace(f"modified, a_uMC alone: attack detector ('{nominal}')", out["mod"],
                              m.attack.threshold,
                              residual_law(predict.modified_maps(d, nominal), "r_bar", mean_sl, var_sl, n_det))
    arms = traditional_arms(ctx)
    devs = _deviations(ctx, "traditional", arms, [a.name for a in arms], n)
    iv = _intervals(c.attacks, "attack", c.duration)
    if c.reconfiguration is not None and devs:
        start, end = c.reconfiguration
        iv.append(MarkedInterval("mode", "resilient modes", start, min(end, c.duration)))
    names = ("traditional, all attacks", "traditional, a_uMC alone", "modified, a_uMC alone")
    return _traces(ctx, "traditional", n, iv, alarms, devs,
                   dict(zip(names, _signals(ctx, "traditional", jobs))))


# ------------------------------------------------------------------------------------------ stealthy


def _stealthy_pass(ctx: Context, cfg, scen, runs: int, seed: int, record):
    """Attack-free pass, the eavesdropped data, then the attacked pass (as the stealthy suite)."""
    c = ctx.cases.stealthy
    m = ctx.design.modes[ctx.cases.nominal]
    free = simulate_modified(cfg, scen, runs=runs, seed=seed, record=None if record is None else ("r_yu",))
    assert free.r_yu is not None  # recorded
    data = Eavesdrop(*c.eavesdrop).collect(free.t, free.r_yu)
    add = c.additive
    attacks = (multiplicative_attack(ctx, data),
               StealthyAdditiveAttack(SpecSignal(add.signal, sample_index(add.start, ctx.dt)), m.Q_r2,
                                      add.start, add.end))
    return free, simulate_modified(cfg, replace(scen, attacks=attacks), runs=runs, seed=seed, record=record), data


def _stealthy_statistics(ctx: Context, cfg, scen) -> dict[str, Any]:
    N = ctx.stealthy_multiplicative(ctx.cases.nominal).window if dedicated(ctx) else 0
    out: dict[str, list] = {}
    eavesdropped = []
    for b, n in batches(ctx.runs):
        free, att, data = _stealthy_pass(ctx, cfg, scen, n, batch_seed(ctx.runner.seed, "stealthy", b), ())
        eavesdropped.append(data)
        parts = {"zeta": data.zeta_hat}
        for tag, r in (("", att), ("free.", free)):
            parts[tag + "regular"] = r.J["regular"]
            if N:
                glr = np.full(r.post["pdd"].shape[:2], np.nan)
                glr[:, N - 1:] = det.sliding_glr(r.post["pdd"], N)
                parts[tag + "pdd"], parts[tag + "glr"] = r.J["pdd"], glr
        for k, v in parts.items():
            out.setdefault(k, []).append(v)
        ctx.runner.progress.add(2 * n * att.t.size, "stealthy attacks")
    return {k: np.concatenate(v) for k, v in out.items()} | {"eavesdrop": eavesdrop_concat(eavesdropped)}


def stealthy_traces(ctx: Context) -> SuiteTraces:
    """The stealthy suite's detectors, each where it is active, vs their laws (:mod:`.stealthy`)."""
    c, d = ctx.cases.stealthy, ctx.design
    m = d.modes[ctx.cases.nominal]
    n = ctx.n_steps(c.duration)
    cfg, own = stealthy_config(ctx), dedicated(ctx)
    scen = ctx.scenario(c.duration, psi_events=psi_events(d.schedule, c.duration) if own else ())
    res = _stealthy_statistics(ctx, cfg, scen)
    phase = d.schedule.on_grid(n, ctx.dt) if own else np.full(n, "regular")
    settle_reg = settle_samples(spectral_radius(ss_data(m.attack.post_filter)[0]), PHASE_SETTLE_DECAY)
    add_reg = phase_mask(ctx, "regular", c.additive.start, c.additive.end, settle_reg, n)
    law = multiplicative_regular_law(ctx, res["eavesdrop"])
    p_run, start = law.p, law.start
    mult_reg = phase_mask(ctx, "regular", *c.multiplicative, settle_reg, n)
    mult_reg[:start] = False
    p_reg = np.full(n, np.nan)
    p_reg[add_reg], p_reg[mult_reg] = m.attack.far, float(p_run.mean())
    alarms = {"regular": AlarmTrace("regular detector J (Algorithm 1)", np.where(phase == "regular", res["regular"],
                                                                              np.nan),
                                    m.attack.threshold, p_reg, add_reg | mult_reg)}
    extra = {"phase": phase, "zeta": res["zeta"], "p_multiplicative_run": p_run,
             "free.regular": np.where(phase == "regular", res["free.regular"], np.nan),
             "attack.multiplicative": window_mask(n, ctx.k(c.multiplicative[0]), ctx.k(c.multiplicative[1])),
             "attack.additive": window_mask(n, ctx.k(c.additive.start), ctx.k(c.additive.end))}
    if own:
        alarms.update(_dedicated_alarms(ctx, res, phase, n))
        for name, key in (("additive", "pdd"), ("multiplicative", "glr")):
            extra[f"free.{key}"] = np.where(phase == name, res[f"free.{key}"], np.nan)
    iv = [MarkedInterval("eavesdrop", "eavesdropping r_yu", *c.eavesdrop),
          MarkedInterval("attack", "Pi_a on r_yu (multiplicative)", *c.multiplicative),
          MarkedInterval("attack", "a_ryu = -Q_r2 a_uMC (additive, eq-stealthy)", c.additive.start, c.additive.end)]
    if own:
        times = d.schedule.switch_times(c.duration) + [(c.duration, "")]
        iv += [MarkedInterval("phase", name, t0, t1) for (t0, name), (t1, _) in zip(times[:-1], times[1:])]
    free, att, _ = _stealthy_pass(ctx, cfg, scen, min(SIGNAL_RUNS, ctx.runs),
                                  batch_seed(ctx.runner.seed, "stealthy", 0), None)
    return _traces(ctx, "stealthy", n, iv, alarms, {}, {"attack-free": free, "attacked": att}, extra)


def _dedicated_alarms(ctx: Context, res, phase: Array, n: int) -> dict[str, AlarmTrace]:
    c, d = ctx.cases.stealthy, ctx.design
    sa, sm = ctx.stealthy_additive(ctx.cases.nominal), ctx.stealthy_multiplicative(ctx.cases.nominal)
    settle = settle_samples(spectral_radius(ss_data(sa.post_filter)[0]), PHASE_SETTLE_DECAY)
    maps = only(predict.pdd_maps(d, ctx.cases.nominal, E_f=np.zeros((d.plant.n_x, 0)),
                                 F_f=np.zeros((d.plant.n_y, 0))), "r_bar_pdd")
    sig = maps.response({"a_uMC": deterministic(c.additive, ctx.dt, n)}, n)["r_bar_pdd"]
    mask = phase_mask(ctx, "additive", c.additive.start, c.additive.end, settle, n)
    p = np.where(phase == "additive", alarm_probabilities(sa.threshold, sig), np.nan)
    mult = phase == "multiplicative"
    N = sm.window
    glr = glr_comparison(ctx, res, n)
    ends, p_glr = np.zeros(n, bool), np.full(n, np.nan)
    ends[glr.settled or glr.ends] = True
    if glr.settled and glr.model is not None:
        p_glr[glr.settled] = float(glr.model.mean())
    return {"additive": AlarmTrace("additive stealthy detector: chi2 on r_PDD (eq-PFD3)",
                                   np.where(phase == "additive", res["pdd"], np.nan), sa.threshold,
                                   _stationary(ctx, p), mask),
            "multiplicative": AlarmTrace(f"multiplicative stealthy detector: GLR, window {N} (eq-PFD2)",
                                         np.where(mult, res["glr"], np.nan), sm.threshold, p_glr, ends)}


# ------------------------------------------------------------------------------------------ entry point

_TRACES: dict[str, Callable[[Context], SuiteTraces]] = {
    "fault": fault_traces, "attack": attack_traces, "switch": switch_traces, "traditional": traditional_traces,
    "stealthy": stealthy_traces}


def suite_traces(ctx: Context, suite: str) -> SuiteTraces:
    """The traces of ``suite`` (one of :data:`TRACE_SUITES`) on the context's design, cases, runs and seed.

    Raises
    ------
    SimulationError
        For an unknown suite.
    """
    if suite not in _TRACES:
        raise SimulationError(f"no traces for suite {suite!r}; choose from {', '.join(TRACE_SUITES)}")
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        return _TRACES[suite](ctx)


__all__ = ["AlarmTrace", "DeviationTrace", "MarkedInterval", "SIGNAL_RUNS", "SuiteTraces", "TRACE_SUITES", "context",
           "suite_traces"]
