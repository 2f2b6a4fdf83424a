"""Figure of the stealthy suite: the detector schedule, each detector's statistic where it is active, and the
alarm rates per active phase beside their predictions (:func:`cpsdesign.verification.montecarlo.traces.stealthy_traces`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from ...lti.systems import Array
from ...synthesis.pipeline import Design
from ...verification.montecarlo.traces import AlarmTrace, SuiteTraces
from .common import (
    ARM_COLORS, COLORS, PRED, STAT, envelope, legend, new_figure, rate_axis, runs_text, stat_panel, time_span, title,
)

SYMBOLS = {"regular": "J", "additive": "J_a", "multiplicative": "J_m"}
FREE = {"regular": "free.regular", "additive": "free.pdd", "multiplicative": "free.glr"}
RATE_COLORS = {"regular": STAT, "additive": ARM_COLORS[3], "multiplicative": ARM_COLORS[1]}


def _segments(active: ArrayLike) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(active, int), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def phase_rates(a: AlarmTrace) -> list[tuple[int, int, float, float]]:
    """Per active phase ``(k0, k1, simulated, predicted)``: over the compared samples where the phase has some
    (predicted: their mean prediction), else over the whole phase (predicted NaN)."""
    out = []
    alarms = a.alarms
    for k0, k1 in _segments(np.isfinite(a.J).any(axis=0)):
        sel = np.zeros(a.compared.size, bool)
        sel[k0:k1] = True
        cmp_ = sel & a.compared
        use = cmp_ if cmp_.any() else sel
        pred = a.predicted[use]
        p = float(np.nanmean(pred)) if cmp_.any() and np.isfinite(pred).any() else math.nan
        out.append((k0, k1, float(alarms[:, use].mean()), p))
    return out


def _strip(ax: Axes, traces: SuiteTraces) -> None:
    phases = [i for i in traces.intervals if i.kind == "phase"]
    for iv in phases:
        ax.axvspan(iv.t0, iv.t1, ymin=0.52, ymax=1, color=COLORS.get(iv.label, "0.8"), lw=0)
    for iv in traces.intervals:
        if iv.kind in ("eavesdrop", "attack"):
            ax.axvspan(iv.t0, iv.t1, ymin=0, ymax=0.45, color=COLORS[iv.kind], alpha=0.55, lw=0)
            ax.text((iv.t0 + iv.t1) / 2, 0.22, iv.label, ha="center", va="center", fontsize=7,
                    transform=ax.get_xaxis_transform(), clip_on=True)
    ax.set_yticks([0.22, 0.76], ["events", "schedule" if phases else "regular only"])
    ax.set_ylim(0, 1)
    names = list(dict.fromkeys(i.label for i in phases))
    if names:
        ax.legend(handles=[Patch(color=COLORS.get(n, "0.8"), label=f"{n} detector active") for n in names],
                  ncol=len(names), fontsize=7.5, loc="lower right", bbox_to_anchor=(1, 1.0), frameon=False)


def _shade_attacks(ax: Axes, traces: SuiteTraces) -> None:
    for iv in traces.intervals:
        if iv.kind == "attack":
            ax.axvspan(iv.t0, iv.t1, color=COLORS["attack"], alpha=0.10, lw=0)
        elif iv.kind == "phase":
            ax.axvline(iv.t0, color="0.85", lw=0.6, zorder=0)


def _rates(ax: Axes, traces: SuiteTraces) -> None:
    t, dt = traces.t, traces.dt
    for name, a in traces.alarms.items():
        color = RATE_COLORS.get(name, STAT)
        for k0, k1, sim, pred in phase_rates(a):
            ax.hlines(sim, t[k0], t[k1 - 1] + dt, color=color, lw=3.0, alpha=0.8, label=f"{SYMBOLS[name]}: simulated")
            if math.isfinite(pred):
                ax.hlines(pred, t[k0], t[k1 - 1] + dt, color=PRED, lw=1.1, ls="--",
                          label="predicted (on the compared samples)")
    rate_axis(ax, (0.0, float(t[-1] + dt)))
    ax.set_title("alarm rate per active phase (over the samples a claim compares where the phase has some)",
                 fontsize=9)
    handles, labels = ax.get_legend_handles_labels()
    by = dict(zip(labels, handles))
    ax.legend(by.values(), by.keys(), fontsize=7.5, ncol=4, loc="lower left", framealpha=0.85)


def _rate_in(a: AlarmTrace, window: Array) -> tuple[float, float]:
    sel = a.compared & np.asarray(window, bool)
    if not sel.any():
        return math.nan, math.nan
    pred = a.predicted[sel]
    return float(a.alarms[:, sel].mean()), float(np.nanmean(pred)) if np.isfinite(pred).any() else math.nan


def stealthy_figure(traces: SuiteTraces, design: Design) -> Figure:
    """Stealthy suite: schedule strip, the statistics of run 0 (grey: the attack-free pass), rates per phase."""
    t, span = traces.t, time_span(traces)
    span = (0.0, span[1])
    names = list(traces.alarms)
    fig = new_figure(2.2 + 2.2 * len(names) + 2.2)
    axes = fig.subplots(2 + len(names), 1, sharex=True, height_ratios=[0.45] + [1.0] * len(names) + [0.9])
    _strip(axes[0], traces)
    for ax, name in zip(axes[1:], names):
        a = traces.alarms[name]
        _shade_attacks(ax, traces)
        free = traces.extra.get(FREE[name])
        if free is not None:
            ax.semilogy(*envelope(t, np.where(free[0] > 0, free[0], np.nan)), color="0.6", lw=0.6,
                        label="attack-free pass, same noise (run 0)")
        stat_panel(ax, t, a.J[0], a.threshold, "with the stealthy attacks (run 0)", "threshold", headroom=1e3)
        ax.set_ylabel(f"{SYMBOLS[name]} [-]")
        ax.set_title(a.label + " - drawn where it is active", fontsize=9)
        legend(ax, ncol=3)
    _shade_attacks(axes[-1], traces)
    _rates(axes[-1], traces)
    axes[-1].set_xlabel("time t [s]")
    axes[-1].set_xlim(*span)
    reg = traces.alarms["regular"]
    add_s, add_p = _rate_in(reg, traces.extra["attack.additive"])
    mul_s, mul_p = _rate_in(reg, traces.extra["attack.multiplicative"])
    text = (f"regular detector: alarm rate {add_s:.3g} under the additive attack (predicted {add_p:.3g} = alpha), "
            f"{mul_s:.3g} under Pi_a (predicted {mul_p:.3g}, eq-sa-fd)")
    if "additive" in traces.alarms:
        s, p = _rate_in(traces.alarms["additive"], traces.extra["attack.additive"])
        g = traces.alarms["multiplicative"]
        glr = float(g.alarms[:, g.compared].mean()) if g.compared.any() else math.nan
        pred = g.predicted[g.compared]
        model = (f" (attacked r_PDD model {float(np.nanmean(pred)):.3g})" if np.isfinite(pred).any()
                 else " (no settled window: a detection requirement)")
        text += f"\nr_PDD chi2 test: {s:.3g} (predicted {p:.3g}); GLR windows alarming under Pi_a: {glr:.3g}{model}"
    else:
        text += "\n(no dedicated stealthy detectors: the design has no 'stealthy' section)"
    title(fig, "e", "stealthy attacks under the detector schedule", design, text + f"; {runs_text(traces.runs)}")
    return fig
