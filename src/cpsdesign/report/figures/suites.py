"""Figures of the fault, attack, switch and traditional suites, drawn from their traces
(:class:`~cpsdesign.verification.montecarlo.traces.SuiteTraces`).

* fault / attack: the detector's statistic (run 0) against its threshold; the fraction of runs
  alarming beside the predicted per-sample alarm probability; each output's noise-free deviation
  with and without the reconfigured mode beside its prediction by the closed-loop maps.
* switch: switch-on (``J > J_th``) and switch-off (``rho^2 < c``) statistics and their rates
  beside the predicted probabilities.
* traditional: the MC-side chi-square statistic under all attacks; the alarm rates of both
  configurations' detectors beside their predictions; the deviations with the resilient modes.

Nothing here builds a scenario: every curve comes from the traces.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ...synthesis.pipeline import Design
from ...verification.montecarlo.detection import delay_law, first_alarm
from ...verification.montecarlo.traces import AlarmTrace, SuiteTraces
from .common import (
    ARM_COLORS, STAT, compared_band, deviation_panels, legend, new_figure, output_grid, rate_axis, rate_panel,
    runs_text, shade, smoothing, stat_panel, time_span, title,
)


def _rms(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan


def window_rate(a: AlarmTrace) -> tuple[float, float]:
    """Simulated and predicted alarm rate over the samples the claim compares."""
    if not a.compared.any():
        return math.nan, math.nan
    pred = a.predicted[a.compared]
    return float(a.alarms[:, a.compared].mean()), float(np.nanmean(pred)) if np.isfinite(pred).any() else math.nan


def median_delays(a: AlarmTrace, onsets, dt: float) -> tuple[float, float]:
    """Median delay to the first alarm after each onset ``(k0, k1)``: simulated (runs x onsets) and predicted
    (median of the first-alarm law of independent trials, averaged over onsets)."""
    sim, pred = [], []
    p = np.nan_to_num(a.predicted, nan=0.0)
    for k0, k1 in onsets:
        d = first_alarm(a.alarms, k0, k1)
        sim.append(np.where(d >= 0, d * dt, np.inf))
        cdf = delay_law(p, k0, k1)
        if cdf.size and cdf[-1] >= 0.5 and np.isfinite(a.predicted[k0:k1]).all():
            pred.append(int(np.searchsorted(cdf, 0.5)) * dt)
    sim_all = np.concatenate(sim) if sim else np.array([np.inf])
    return float(np.median(sim_all)), float(np.mean(pred)) if pred else math.nan


def _s(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.3g} s"


def _ratio(traces: SuiteTraces) -> tuple[float, float] | None:
    """RMS deviation of the second arm over the first over the compared samples: simulated, predicted."""
    devs = list(traces.deviations.values())
    if len(devs) < 2:
        return None
    w = devs[0].window
    return (_rms(devs[1].measured[w]) / _rms(devs[0].measured[w]),
            _rms(devs[1].predicted[w]) / _rms(devs[0].predicted[w]))


def detection_figure(traces: SuiteTraces, design: Design, *, letter: str, heading: str, key: str,
                     symbol: str, what: str) -> Figure:
    """Fault or attack suite: statistic, alarm rate vs predicted, deviations vs predicted."""
    a = traces.alarms[key]
    t, span, w = traces.t, time_span(traces), smoothing(traces)
    rows, cols = output_grid(design.plant.n_y) if traces.deviations else (0, 1)
    fig = new_figure(5.6 + 2.4 * rows + (0.9 if rows else 0.0))
    gs = fig.add_gridspec(2 + rows, cols, height_ratios=[1.25, 0.9] + [1.0] * rows)
    ax = fig.add_subplot(gs[0, :])
    shade(ax, traces.intervals)
    stat_panel(ax, t, a.J[0], a.threshold, f"{symbol} (run 0)", f"threshold {symbol}_th")
    ax.set_xlim(*span)
    ax.set_ylabel(f"{symbol} [-]")
    ax.set_title(a.label, fontsize=9)
    legend(ax, ncol=3)
    ax = fig.add_subplot(gs[1, :], sharex=fig.axes[0])
    shade(ax, traces.intervals, labels=False)
    rate_panel(ax, t, a, f"{symbol} > threshold", STAT, w, runs=traces.runs)
    compared_band(ax, t, a.compared)
    rate_axis(ax, span)
    ax.set_xlabel("time t [s]")
    ax.set_title(f"fraction of runs alarming and the predicted per-sample alarm probability ({w}-sample moving "
                 "average; band: +-2 sd of the simulated rate)", fontsize=9)
    legend(ax, ncol=3, loc="upper right")
    if rows:
        axes = [fig.add_subplot(gs[2 + i // cols, i % cols]) for i in range(design.plant.n_y)]
        deviation_panels(fig, axes, traces, design, what)
    sim, pred = window_rate(a)
    k = np.flatnonzero(a.compared)
    d_sim, d_pred = median_delays(a, [(int(k[0]), int(k[-1]) + 1)] if k.size else [], traces.dt)
    text = (f"alarm rate {sim:.3g} (predicted {pred:.3g}), median first-alarm delay {_s(d_sim)} (predicted "
            f"{_s(d_pred)}), {runs_text(traces.runs)}")
    r = _ratio(traces)
    if r is not None:
        names = list(traces.deviations)
        text += f"\nRMS deviation {names[1]} / {names[0]}: {r[0]:.4g} simulated, {r[1]:.4g} predicted"
    title(fig, letter, heading, design, text)
    return fig


def fault_figure(traces: SuiteTraces, design: Design) -> Figure:
    return detection_figure(traces, design, letter="a", heading="fault detection and fault-tolerant control",
                            key="J", symbol="J_rel", what="fault-induced deviation")


def attack_figure(traces: SuiteTraces, design: Design) -> Figure:
    return detection_figure(traces, design, letter="b", heading="attack detection and resilient control",
                            key="J", symbol="J", what="attack-induced deviation")


def switch_phases(traces: SuiteTraces) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """On-phases ``[k0, k1)`` of the periodic attacks and the off-phases from each end to the next start."""
    on = np.asarray(traces.extra["on"], bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(int), [0]])))
    starts, ends = [int(k) for k in edges[::2]], [int(k) for k in edges[1::2]]
    return list(zip(starts, ends)), list(zip(ends, starts[1:] + [on.size]))


def switch_figure(traces: SuiteTraces, design: Design) -> Figure:
    """Switch suite: ``J`` and its alarm rate (switch-on), ``rho^2`` and its rate of ``rho^2 < c`` (switch-off)."""
    t, span, w = traces.t, time_span(traces), smoothing(traces)
    on_a, off_a = traces.alarms["J"], traces.alarms["rho2"]
    conv = design.modes[traces.nominal].switch_off.threshold.convention
    fig = new_figure(10.0)
    axes = fig.subplots(4, 1, sharex=True, height_ratios=[1.1, 0.8, 1.1, 0.8])
    for i, ax in enumerate(axes):
        shade(ax, traces.intervals, labels=i == 0)
        ax.set_xlim(*span)
    stat_panel(axes[0], t, on_a.J[0], on_a.threshold, "J (run 0)", "J_th", headroom=10)
    axes[0].set_ylabel("J [-]")
    axes[0].set_title(on_a.label, fontsize=9)
    legend(axes[0], ncol=3)
    rate_panel(axes[1], t, on_a, "J > J_th", STAT, w, runs=traces.runs)
    compared_band(axes[1], t, on_a.compared, "on-phases")
    stat_panel(axes[2], t, off_a.J[0], off_a.threshold, "rho^2 (run 0)", f"c ('{conv}' convention): below = "
               "switched off", below=True, headroom=10)
    axes[2].set_ylabel("rho^2 [-]")
    axes[2].set_title(off_a.label, fontsize=9)
    legend(axes[2], ncol=3)
    rate_panel(axes[3], t, off_a, "rho^2 < c", ARM_COLORS[1], w, runs=traces.runs)
    compared_band(axes[3], t, off_a.compared, "off-phases")
    for ax, loc in ((axes[1], "upper right"), (axes[3], "center right")):
        rate_axis(ax, span)
        legend(ax, ncol=4, loc=loc)
    axes[3].set_xlabel("time t [s]")
    axes[1].set_title(f"switch-on: fraction of runs with J > J_th vs the predicted probability ({w}-sample "
                      "moving average)", fontsize=9)
    axes[3].set_title("switch-off: fraction of runs with rho^2 < c vs Pr(chi2((s+1) n_y, lambda) < c) of the "
                      "residual model eq16-19", fontsize=9)
    on_ph, off_ph = switch_phases(traces)
    d_on, p_on = median_delays(on_a, on_ph, traces.dt)
    d_off, _ = median_delays(off_a, off_ph, traces.dt)
    found = np.mean([first_alarm(off_a.alarms, k0, k1) >= 0 for k0, k1 in off_ph]) if off_ph else math.nan
    title(fig, "c", "switch-on and switch-off of periodic attacks", design,
          f"median switch-on delay {_s(d_on)} (predicted {_s(p_on)}); switch-off detected before the next "
          f"switch-on in {found:.0%} of the off-phases x runs, median delay {_s(d_off)}; {len(on_ph)} cycles x "
          f"{runs_text(traces.runs)}")
    return fig


def traditional_figure(traces: SuiteTraces, design: Design) -> Figure:
    """Traditional suite: chi-square statistic, detectors of both configurations, deviations of both."""
    t, span, w = traces.t, time_span(traces), smoothing(traces)
    full = traces.alarms["full"]
    rows, cols = output_grid(design.plant.n_y) if traces.deviations else (0, 1)
    fig = new_figure(5.8 + 2.4 * rows + (0.9 if rows else 0.0))
    gs = fig.add_gridspec(2 + rows, cols, height_ratios=[1.1, 1.1] + [1.0] * rows)
    ax = fig.add_subplot(gs[0, :])
    shade(ax, traces.intervals)
    stat_panel(ax, t, full.J[0], full.threshold, "J_chi2 = r_d^T Sigma_ry^-1 r_d (run 0)", "threshold")
    ax.set_xlim(*span)
    ax.set_ylabel("J_chi2 [-]")
    ax.set_title(full.label + " (a_ryu sent as a_y)", fontsize=9)
    legend(ax, ncol=3)
    ax = fig.add_subplot(gs[1, :], sharex=fig.axes[0])
    shade(ax, traces.intervals, labels=False)
    short = {"full": "trad., all attacks", "trad": "trad., a_uMC alone", "mod": "modified, a_uMC alone"}
    parts = []
    for (key, a), color in zip(traces.alarms.items(), (STAT, ARM_COLORS[1], ARM_COLORS[0])):
        rate_panel(ax, t, a, short[key], color, w, runs=traces.runs)
        sim, pred = window_rate(a)
        parts.append(f"{short[key]} {sim:.3g} (predicted {pred:.3g})")
    compared_band(ax, t, full.compared)
    rate_axis(ax, span)
    ax.set_xlabel("time t [s]")
    ax.set_title(f"alarm rates: traditional MC-side chi2 detector and the modified configuration's attack detector "
                 f"({w}-sample moving average)", fontsize=9)
    handles, labels = ax.get_legend_handles_labels()
    by = dict(zip(labels, handles))
    ax.legend(by.values(), by.keys(), fontsize=7, ncol=2, loc="upper right", framealpha=0.85)
    text = "alarm rates over the compared window: " + "; ".join(parts)
    if rows:
        axes = [fig.add_subplot(gs[2 + i // cols, i % cols]) for i in range(design.plant.n_y)]
        deviation_panels(fig, axes, traces, design, "attack-induced deviation")
        devs = traces.deviations
        w_c = next(iter(devs.values())).window
        rm = {k: (_rms(v.measured[w_c]), _rms(v.predicted[w_c])) for k, v in devs.items()}
        sim, pred = rm["modified"][0] / rm["traditional"][0], rm["modified"][1] / rm["traditional"][1]
        text += f"\nresilient modes: RMS deviation modified / traditional {sim:.4g} simulated, {pred:.4g} predicted"
    title(fig, "d", "comparison with the traditional configuration", design, text)
    return fig
