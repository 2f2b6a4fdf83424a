"""Shared drawing of the report's figures: canvas, intervals, statistics against thresholds, alarm rates
against their predicted probabilities, deviations against their predictions, and saving.

Matplotlib is used through its object API on the Agg canvas (no ``pyplot`` state).
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ...lti.systems import Array
from ...synthesis.pipeline import Design
from ...verification.montecarlo.traces import AlarmTrace, MarkedInterval, SuiteTraces

#: Size (inches) and resolution of every figure: 1000 px wide.
WIDTH_IN, DPI = 10.0, 100
#: Samples of the moving average of simulated and predicted alarm rates: this fraction of the plotted span.
RATE_SMOOTHING = 0.01
#: Time axis: the span of the marked intervals, widened on the left by this fraction of it (the burn-in
#: before the first event is dropped from view).
LEAD_FRACTION = 0.2

COLORS = {"fault": "#f4a261", "attack": "#e63946", "mode": "#2a9d8f", "eavesdrop": "#7b2cbf",
          "regular": "#adb5bd", "additive": "#4dabf7", "multiplicative": "#b197fc", "window": "#ffd166"}
#: Points drawn per curve at most (1000 px wide figures; longer series are reduced to their envelope).
MAX_POINTS = 2500
#: Lowest value of a deviation axis relative to its largest value (below it: rounding of a deviation that
#: has decayed to zero).
DEVIATION_DECADES_FLOOR = 1e-8
#: Characters per line of a figure's outcome lines.
TITLE_WIDTH = 115

STAT = "#1d3557"
PRED = "#000000"
ARM_COLORS = ("#2a9d8f", "#e76f51", "#264653", "#8338ec")


def new_figure(height: float) -> Figure:
    """A constrained-layout figure :data:`WIDTH_IN` wide on its own Agg canvas."""
    fig = Figure(figsize=(WIDTH_IN, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def output_names(design: Design) -> list[tuple[str, str]]:
    """Names and units of the outputs: the plant file's ``report.outputs``, else ``y[i]`` without unit."""
    given = design.plant_file.report.outputs
    return list(given) if given else [(f"y[{i}]", "") for i in range(design.plant.n_y)]


def time_span(traces: SuiteTraces) -> tuple[float, float]:
    """The plotted time range (:data:`LEAD_FRACTION`)."""
    t_end = float(traces.t[-1] + traces.dt)
    events = [i.t0 for i in traces.intervals if i.kind != "phase"]
    t0 = min(events) if events else 0.0
    return max(0.0, t0 - LEAD_FRACTION * (t_end - t0)), t_end


def shade(ax: Axes, intervals: Sequence[MarkedInterval], kinds=("fault", "attack", "mode", "eavesdrop"), *,
          labels: bool = True) -> None:
    """Shade fault/attack/eavesdrop intervals; hatch reconfiguration (mode) intervals."""
    seen = set()
    for iv in intervals:
        if iv.kind not in kinds:
            continue
        label = None if (iv.kind, iv.label) in seen or not labels else iv.label
        seen.add((iv.kind, iv.label))
        if iv.kind == "mode":
            ax.axvspan(iv.t0, iv.t1, facecolor="none", edgecolor=COLORS["mode"], hatch="//", lw=0, alpha=0.5,
                       label=label, zorder=0)
            ax.axvline(iv.t0, color=COLORS["mode"], lw=1.0, zorder=1)
        else:
            ax.axvspan(iv.t0, iv.t1, color=COLORS[iv.kind], alpha=0.16, lw=0, label=label, zorder=0)


def threshold_line(ax: Axes, value: float, label: str, ls: str = "--") -> None:
    """A horizontal threshold with its value written at the right end."""
    ax.axhline(value, color="k", ls=ls, lw=1.0, label=label)
    ax.annotate(f"{value:.4g}", (1.0, value), xycoords=("axes fraction", "data"), xytext=(2, 0),
                textcoords="offset points", fontsize=7.5, va="center", ha="left")


def stat_panel(ax: Axes, t: Array, J: Array, threshold: float, label: str, thr_label: str, *,
               color: str = STAT, below: bool = False, headroom: float = 30.0) -> None:
    """One run's statistic on a log axis, its threshold and the samples that alarm (dots)."""
    J = np.asarray(J, float)
    pos = J[np.isfinite(J) & (J > 0)]
    ax.semilogy(*envelope(t, np.where(J > 0, J, np.nan)), color=color, lw=0.7, label=label)
    with np.errstate(invalid="ignore"):
        hit = np.isfinite(J) & ((J < threshold) if below else (J > threshold))
    if not below:
        ax.plot(*envelope(t[hit], J[hit]), ".", color=color, ms=2.0)
    threshold_line(ax, threshold, thr_label)
    if pos.size:
        ax.set_ylim(max(float(np.percentile(pos, 0.5)) / 2, threshold * 1e-4),
                    max(float(pos.max()), threshold) * headroom)


def envelope(t: Array, y: Array, max_points: int = MAX_POINTS) -> tuple[Array, Array]:
    """``(t, y)`` reduced to at most ``max_points`` points that keep its envelope: each of ``max_points / 2``
    bins contributes its smallest and largest value in time order (NaN bins stay NaN, so gaps stay)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if y.size <= max_points:
        return t, y
    bins = max_points // 2
    edges = np.linspace(0, y.size, bins + 1).astype(int)
    tt, yy = [], []
    for k0, k1 in zip(edges[:-1], edges[1:]):
        seg = y[k0:k1]
        ok = np.isfinite(seg)
        if not ok.any():
            tt += [t[k0], t[k1 - 1]]
            yy += [np.nan, np.nan]
            continue
        i, j = sorted((int(np.nanargmin(seg)), int(np.nanargmax(seg))))
        tt += [t[k0 + i], t[k0 + j]]
        yy += [seg[i], seg[j]]
    return np.array(tt), np.array(yy)


def moving_average(x: Array, window: int) -> Array:
    """Centered moving average over ``window`` samples, ignoring NaN (NaN where a window holds none)."""
    x = np.asarray(x, float)
    if window <= 1:
        return x.copy()
    ok = np.isfinite(x)
    kernel = np.ones(window)
    num = np.convolve(np.where(ok, x, 0.0), kernel, mode="same")
    den = np.convolve(ok.astype(float), kernel, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


def smoothing(traces: SuiteTraces) -> int:
    t0, t1 = time_span(traces)
    return max(1, int(round(RATE_SMOOTHING * (t1 - t0) / traces.dt)))


def rate_panel(ax: Axes, t: Array, trace: AlarmTrace, label: str, color: str, window: int, *,
               runs: int) -> None:
    """Fraction of runs alarming (solid) beside the predicted probability (dashed black), both averaged over
    ``window`` samples, with a band of +-2 standard deviations of the simulated rate around the prediction
    (independent Bernoulli trials)."""
    has = np.isfinite(trace.predicted)
    # Smoothed within the predicted samples and within the others separately, so that both curves average
    # the same samples.
    sim = np.where(has, moving_average(np.where(has, trace.rate, np.nan), window),
                   moving_average(np.where(has, np.nan, trace.rate), window))
    pred = moving_average(trace.predicted, window)
    ax.plot(*envelope(t, sim), color=color, lw=1.6, alpha=0.85, label=f"{label}: simulated ({runs_text(runs)})")
    if np.isfinite(pred).any():
        q = np.clip(trace.predicted, 0, 1)
        sd = np.sqrt(np.maximum(moving_average(q * (1 - q), window) / (runs * window), 0))
        step = max(1, int(np.ceil(t.size / MAX_POINTS)))
        ax.fill_between(t[::step], np.maximum(pred - 2 * sd, 0)[::step], (pred + 2 * sd)[::step], color=color,
                        alpha=0.2, lw=0)
        ax.plot(*envelope(t, pred), color=PRED, lw=0.9, ls="--", dashes=(4, 2), label="predicted")


def rate_axis(ax: Axes, span: tuple[float, float]) -> None:
    """A rate axis on [0, 1]: logarithmic above 1e-3 so that rates near the false-alarm rate stay apart."""
    ax.set_yscale("symlog", linthresh=1e-3, linscale=0.25)
    ax.set_ylim(0, 1.3)
    ax.set_yticks([0, 1e-3, 1e-2, 1e-1, 1], ["0", "0.001", "0.01", "0.1", "1"])
    ax.set_xlim(*span)
    ax.set_ylabel("alarm rate [-]")
    ax.grid(axis="y", color="0.9", lw=0.6)


def compared_band(ax: Axes, t: Array, mask: ArrayLike, label: str = "compared by the claim") -> None:
    """Mark the samples a claim compares by a bar along the bottom of the axis."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    first = True
    for k0, k1 in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[k0], t[k1 - 1] + dt, ymin=0, ymax=0.035, color=COLORS["window"], lw=0,
                   label=label if first else None)
        first = False


def moving_rms(x: Array, window: int) -> Array:
    """Centered moving RMS over ``window`` samples along the first axis (NaN where a window holds none)."""
    x = np.asarray(x, float)
    return np.sqrt(np.column_stack([moving_average(x[:, i] ** 2, window) for i in range(x.shape[1])]))


def deviation_panels(fig: Figure, axes: Sequence[Axes], traces: SuiteTraces, design: Design, what: str) -> None:
    """One panel per output: each arm's simulated deviation and its prediction (dashed black), as moving RMS
    over :func:`smoothing` samples on a log axis (the arms may differ by orders of magnitude and the
    signals may oscillate faster than the axis resolves)."""
    t = traces.t
    names = output_names(design)
    span = time_span(traces)
    w = smoothing(traces)
    handles: dict[str, object] = {}
    window = next(iter(traces.deviations.values())).window
    rms = {label: (moving_rms(d.measured, w), moving_rms(d.predicted, w)) for label, d in traces.deviations.items()}
    for i, ax in enumerate(axes):
        shade(ax, traces.intervals, ("fault", "attack", "mode"), labels=False)
        for j, (label, (meas, pred)) in enumerate(rms.items()):
            (h,) = ax.semilogy(*envelope(t, np.where(meas[:, i] > 0, meas[:, i], np.nan)),
                               color=ARM_COLORS[j % len(ARM_COLORS)], lw=2.4 - 0.8 * min(j, 1), alpha=0.85,
                               label=label)
            handles[label] = h
            (hp,) = ax.semilogy(*envelope(t, np.where(pred[:, i] > 0, pred[:, i], np.nan)), color=PRED, lw=0.8,
                                ls="--", dashes=(3, 2))
            handles["predicted (closed-loop maps, eq16-20 / th3)"] = hp
        top = max([np.nanmax(m[:, i], initial=0.0) for m, _ in rms.values()] +
                  [np.nanmax(p[:, i], initial=0.0) for _, p in rms.values()])
        if top > 0:
            bottom = max(ax.get_ylim()[0], top * DEVIATION_DECADES_FLOOR)
            ax.set_ylim(bottom, top * 2.0)
        name, unit = names[i]
        ax.set_title(f"{name}: {what}", fontsize=9)
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(f"RMS of Δ{name}" + (f" [{unit}]" if unit else ""))
        ax.set_xlim(*span)
        compared_band(ax, t, window)
    fig.legend(handles=list(handles.values()), labels=list(handles), loc="outside lower center", ncol=3,
               fontsize=8, frameon=False,
               title=f"{what} of y - F_f f, noise-free, moving RMS over {w} samples (yellow bar: samples compared "
                     "by the deviation claims)", title_fontsize=8)


def output_grid(n_y: int) -> tuple[int, int]:
    """Rows and columns of the deviation panels (at most three per row)."""
    cols = min(3, n_y)
    return int(math.ceil(n_y / cols)), cols


def legend(ax: Axes, **kw) -> None:
    kw.setdefault("loc", "upper left")
    ax.legend(fontsize=7.5, framealpha=0.85, **kw)


def title(fig: Figure, letter: str, text: str, design: Design, subtitle: str) -> None:
    """The figure's heading and its outcome lines, wrapped to the figure's width."""
    lines = [textwrap.fill(line, TITLE_WIDTH) for line in subtitle.splitlines()]
    fig.suptitle(f"({letter}) {text} - {design.name}\n" + "\n".join(lines), fontsize=10, fontweight="bold")


def runs_text(n: int) -> str:
    return f"{n} run{'s' if n != 1 else ''}"


def save_figure(fig: Figure, path: str | Path) -> tuple[Path, Path]:
    """Write ``fig`` as an RGBA PNG at :data:`DPI` and as PDF (vector) beside it; return both paths.

    PDF rather than SVG: the same figure is about five times smaller (compressed streams). Neither file
    carries a date, so that the same figure gives the same bytes.
    """
    png = Path(path).with_suffix(".png")
    pdf = png.with_suffix(".pdf")
    fig.savefig(png, dpi=DPI, format="png", metadata={"Software": None})
    # The first save has placed every axes; keeping those positions spares the layout a second pass.
    fig.set_layout_engine("none")
    fig.savefig(pdf, format="pdf", metadata={"CreationDate": None, "Creator": None})
    return png, pdf
