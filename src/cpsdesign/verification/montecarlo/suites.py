"""The scenario suites of ``verify``: each simulates the design's closed loop and compares with predictions.

* ``fault``: detection of the fault by ``J_rel`` (rate and delay vs the predicted noncentral law)
  and fault-tolerant control (deviation with and without the reconfigured mode vs ``eq16-20``);
* ``attack``: detection by the attack detector (Algorithm 1, Theorem ``th4a``) and resilient
  control (deviation vs ``eq16-20``);
* ``switch``: periodic attacks: switch-on delay (predicted law) and switch-off delay
  (``rho^2 < c`` of ``eq16-16``, predicted by simulating the residual model ``eq16-19`` alone);
* ``traditional``: the same attacks on the traditional configuration (``eq15-1a``, ``eq14-4b``;
  ``a_ryu`` sent as ``a_y``): its Kalman chi-square detector, the new detector under the input
  attack alone, and resilience of the modified vs the traditional min-``Q`` design (Theorem ``th3``).

Statistical claims carry p-values (adjusted family-wise by :func:`cpsdesign.verification.claims.family_adjusted`);
deviation claims are deterministic. The stealthy suite is in :mod:`.stealthy`.
"""

from __future__ import annotations

import numpy as np

from ...detectors import switch_off_rho2
from .. import predict, stats
from ..claims import Claim, statistical_claim
from .arms import channel_inputs, only, residual_law, switch_time
from .context import Context
from .detection import alarm_probabilities, delay_claim, delay_details, pooled_delay_claim, rate_claim
from .deviation import deviation_claims, reconfiguration_arms, traditional_arms
from .signals import attack_object, gate, gated, periodic_object

#: Model runs of the switch-off prediction per closed-loop run.
SWITCH_OFF_MODEL_FACTOR = 20


# ------------------------------------------------------------------------------------------ fault


def fault_suite(ctx: Context) -> list[Claim]:
    """Detection of the fault and fault-tolerant control."""
    d, c = ctx.design, ctx.cases.fault
    E_f, F_f = c.input.E_f, c.input.F_f
    k_f0, (k_d0, k_d1) = ctx.k(c.fault.start), (ctx.k(c.detection[0]), ctx.k(c.detection[1]))
    n_det = ctx.n_steps(c.detection[1])
    cfg = ctx.modified([ctx.cases.nominal], E_f=E_f, F_f=F_f)
    arm = ctx.job(cfg, ctx.scenario(c.detection[1], faults=(attack_object(c.fault, ctx.dt),)), ("r_y",))
    alarms = ctx.runner.run("fault.detect", [arm], ctx.runs,
                            lambda r: {"a": r[0].J_rel > d.fault_detector.threshold}, "fault detection")["a"]
    mean, var = channel_inputs(ctx, [c.fault], n_det)
    maps = predict.modified_maps(d, ctx.cases.nominal, E_f=E_f, F_f=F_f)
    p = alarm_probabilities(d.fault_detector.threshold, *residual_law(maps, "z_rel", mean, var, n_det))
    what = f"fault ({c.input.label}) from {c.fault.start:g} s, J_rel > J_rel,th (eq15-55a)"
    claims = [rate_claim("fault.detection.rate", "scenario", what, alarms, p, k_d0, k_d1),
              delay_claim("fault.detection.delay", "scenario", what, alarms, p, k_f0, k_d1, ctx.dt)]
    return claims + _ftc_claims(ctx, alarms)


def _ftc_claims(ctx: Context, alarms: np.ndarray) -> list[Claim]:
    c, r = ctx.cases.fault, ctx.cases.fault.reconfiguration
    arms = reconfiguration_arms(ctx, [c.fault], r, c.duration, c.fault.start, channel="faults", E_f=c.input.E_f,
                                F_f=c.input.F_f, t_switch=None if r is None else switch_time(ctx, r, alarms))
    return deviation_claims(ctx, "fault", "fault-induced deviation of y - F_f f", arms,
                            ratio=None if r is None else (r.mode, ctx.cases.nominal))  # type: ignore[arg-type]  # mode is None only on a one-mode design (kept as it is)


# ------------------------------------------------------------------------------------------ attack


def attack_suite(ctx: Context) -> list[Claim]:
    """Detection of the attacks and resilient control."""
    d, c, nominal = ctx.design, ctx.cases.attack, ctx.cases.nominal
    k_a0, k_d1 = ctx.k(c.detection[0]), ctx.k(c.detection[1])
    n_det = ctx.n_steps(c.detection[1])
    m = d.modes[nominal]
    cfg = ctx.modified([nominal])
    arm = ctx.job(cfg, ctx.scenario(c.detection[1], attacks=tuple(attack_object(a, ctx.dt) for a in c.attacks)), ())
    alarms = ctx.runner.run("attack.detect", [arm], ctx.runs,
                            lambda r: {"a": r[0].J[nominal] > m.attack.threshold}, "attack detection")["a"]
    mean, var = channel_inputs(ctx, c.attacks, n_det)
    p = alarm_probabilities(m.attack.threshold, *residual_law(predict.modified_maps(d, nominal), "r_bar", mean, var, n_det))
    what = f"attacks ({', '.join(a.channel for a in c.attacks)}) from {c.detection[0]:g} s, J > J_th (Algorithm 1)"
    claims = [rate_claim("attack.detection.rate", "scenario", what, alarms, p, k_a0, k_d1),
              delay_claim("attack.detection.delay", "scenario", what, alarms, p, k_a0, k_d1, ctx.dt)]
    return claims + _resilience_claims(ctx, alarms)


def _resilience_claims(ctx: Context, alarms: np.ndarray) -> list[Claim]:
    c, r = ctx.cases.attack, ctx.cases.attack.reconfiguration
    arms = reconfiguration_arms(ctx, c.attacks, r, c.duration, c.detection[0], channel="attacks",
                                t_switch=None if r is None else switch_time(ctx, r, alarms))
    return deviation_claims(ctx, "attack", "attack-induced deviation of y", arms,
                            ratio=None if r is None else (r.mode, ctx.cases.nominal))  # type: ignore[arg-type]  # mode is None only on a one-mode design (kept as it is)


# ------------------------------------------------------------------------------------------ switch


def switch_suite(ctx: Context) -> list[Claim]:
    """Periodic attacks: switch-on by ``J > J_th``, switch-off by ``rho^2 < c`` (``eq16-16``)."""
    d, c, nominal = ctx.design, ctx.cases.switch, ctx.cases.nominal
    m = d.modes[nominal]
    n = ctx.n_steps(c.duration)
    s = m.switch_off.bounds.s
    c2 = m.switch_off.threshold.r2_threshold
    arm = ctx.job(ctx.modified([nominal]), ctx.scenario(c.duration, attacks=tuple(
        periodic_object(a, c.pattern, ctx.dt) for a in c.attacks)), ())
    out = ctx.runner.run("switch", [arm], ctx.runs, lambda r: {
        "on": r[0].J[nominal] > m.attack.threshold,
        "off": _off_decisions(r[0].post[nominal], s, c2)}, "periodic attacks")
    mean: dict[str, np.ndarray] = {}
    for a in c.attacks:
        mean[a.channel] = mean.get(a.channel, 0) + gated(a, c.pattern, ctx.dt, n)
    sig = only(predict.modified_maps(d, nominal), "r_bar").response(mean, n)["r_bar"]
    p = alarm_probabilities(m.attack.threshold, sig)
    phases = _phases(ctx, c.pattern, n)
    what = f"periodic attacks ({c.pattern[2]:g} s on / {c.pattern[3]:g} s off from {c.pattern[0]:g} s)"
    claims = [pooled_delay_claim("switch.on.delay", "scenario", f"{what}: switch-on by J > J_th", out["on"], p,
                                 phases, ctx.dt)]
    claims.append(_switch_off_claim(ctx, what, out["off"], sig, phases, n, s, c2))
    return claims


def _off_decisions(post: np.ndarray, s: int, c2: float) -> np.ndarray:
    """``rho^2 < c`` decided at every sample (False before the first full window), ``(runs, T)``."""
    rho2 = switch_off_rho2(post, s)
    out = np.zeros(post.shape[:2], bool)
    out[:, s:] = rho2 < c2
    return out


def _phases(ctx: Context, pattern, n: int) -> list[tuple[int, int]]:
    g = np.concatenate([[False], gate(pattern, ctx.dt, n), [False]])
    edges = np.flatnonzero(np.diff(g.astype(int)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def _switch_off_claim(ctx: Context, what: str, off: np.ndarray, sig: np.ndarray, phases, n: int, s: int,
                      c2: float) -> Claim:
    """Delay from each switch-off to the first ``rho^2 < c``, closed loop vs the model ``eq16-19``.

    The model is the residual of ``eq16-19``: ``r_bar = e + R eta_a``, ``e ~ N(0, I)`` white, with
    the deterministic signature ``R eta_a`` of the periodic attacks (Theorem ``th4a``); it is
    simulated alone, :data:`SWITCH_OFF_MODEL_FACTOR` times as many runs as the closed loop.
    """
    ends = [b for _, b in phases]
    nexts = [a for a, _ in phases[1:]] + [n]
    rng = np.random.default_rng(ctx.runner.seed + 7919)
    M = SWITCH_OFF_MODEL_FACTOR * ctx.runs
    hits_cl = hits_model = 0
    medians, measured = [], []
    for k_off, k_end in zip(ends, nexts):
        lo = max(k_off - s, 0)
        e = rng.standard_normal((M, k_end - lo, sig.shape[1])) + sig[lo:k_end]
        model = _off_decisions(e, s, c2)[:, k_off - lo:]
        d_model = _first(model)
        finite = np.sort(d_model[d_model >= 0])
        d_star = int(finite[(M - 1) // 2]) if finite.size > M // 2 else k_end - k_off - 1
        medians.append(d_star * ctx.dt)
        hits_model += int(np.count_nonzero((d_model >= 0) & (d_model <= d_star)))
        d_cl = _first(off[:, k_off:k_end])
        hits_cl += int(np.count_nonzero((d_cl >= 0) & (d_cl <= d_star)))
        measured.append(np.where(d_cl >= 0, d_cl * ctx.dt, np.inf))
    n_cl, n_model = ctx.runs * len(ends), M * len(ends)
    pv = stats.two_proportion_test(hits_cl, n_cl, hits_model, n_model)
    return statistical_claim(
        "switch.off.delay", "scenario",
        f"{what}: switch-off detected by rho^2 < c over s+1 = {s + 1} samples within the model's median delay "
        f"({', '.join(f'{m:.3g}' for m in medians)} s) in {hits_cl} of {n_cl} switch-offs x runs, model "
        f"{hits_model} of {n_model} (residual model eq16-19 simulated alone; Fisher's exact test)",
        hits_cl / n_cl, hits_model / n_model, pv, k=hits_cl, n=n_cl,
        details=delay_details(float(np.median(np.concatenate(measured))), float(np.median(medians))))


def _first(a: np.ndarray) -> np.ndarray:
    hit = a.any(axis=1)
    return np.where(hit, np.argmax(a, axis=1), -1)


# ------------------------------------------------------------------------------------------ traditional


def traditional_suite(ctx: Context) -> list[Claim]:
    """The attacks on the traditional configuration (``a_ryu`` as ``a_y``) beside the modified one."""
    d, c, nominal = ctx.design, ctx.cases.traditional, ctx.cases.nominal
    k0, k1 = ctx.k(c.detection[0]), ctx.k(c.detection[1])
    n_det = ctx.n_steps(c.detection[1])
    thr = d.fault_detector.threshold
    slight = tuple(a for a in c.attacks if a.channel == "a_uMC")
    full = tuple(attack_object(a, ctx.dt, channel="a_y" if a.channel == "a_ryu" else None) for a in c.attacks)
    trad = ctx.traditional()
    m = d.modes[nominal]
    jobs = [ctx.job(trad, ctx.scenario(c.detection[1], attacks=full), ("r_d",)),
            ctx.job(trad, ctx.scenario(c.detection[1], attacks=tuple(attack_object(a, ctx.dt) for a in slight)), ("r_d",)),
            ctx.job(ctx.modified([nominal]), ctx.scenario(c.detection[1],
                                                         attacks=tuple(attack_object(a, ctx.dt) for a in slight)), ())]
    out = ctx.runner.run("traditional", jobs, ctx.runs, lambda r: {
        "full": r[0].J > thr, "trad": r[1].J > thr, "mod": r[2].J[nominal] > m.attack.threshold}, "comparison study")
    tmaps = predict.traditional_maps(d, ctx.default_Q, E_f=np.zeros((d.plant.n_x, 0)), F_f=np.zeros((d.plant.n_y, 0)))
    mean_full, var_full = channel_inputs(ctx, c.attacks, n_det, {"a_ryu": "a_y"})
    mean_sl, var_sl = channel_inputs(ctx, slight, n_det)
    p_full = alarm_probabilities(thr, *residual_law(tmaps, "z_d", mean_full, var_full, n_det))
    p_trad = alarm_probabilities(thr, *residual_law(tmaps, "z_d", mean_sl, var_sl, n_det))
    p_mod = alarm_probabilities(m.attack.threshold, *residual_law(predict.modified_maps(d, nominal), "r_bar", mean_sl,
                                                          var_sl, n_det))
    claims = [rate_claim("traditional.chi2.full", "scenario", "traditional configuration, all attacks (a_ryu as a_y): "
                         "MC-side Kalman chi2 detector", out["full"], p_full, k0, k1)]
    if slight:
        claims += [rate_claim("traditional.chi2.input_attack", "scenario",
                              "input attack a_uMC alone: traditional MC-side chi2 detector", out["trad"], p_trad, k0, k1),
                   rate_claim("traditional.new_detector.input_attack", "scenario",
                              "input attack a_uMC alone: the modified configuration's attack detector",
                              out["mod"], p_mod, k0, k1)]
    return claims + _traditional_resilience(ctx)


def _traditional_resilience(ctx: Context) -> list[Claim]:
    arms = traditional_arms(ctx)
    r = ctx.cases.attack.reconfiguration
    if not arms:
        return []
    assert r is not None  # traditional_arms is empty without it
    return deviation_claims(ctx, "traditional", "attack-induced deviation of y (modified "
                            f"'{r.mode}' vs traditional min-Q)", arms,
                            ratio=("modified", "traditional"))
