"""Figure of the moving-target suite: the mode sequence, the regular detector's statistic and alarm rates with and
without switching under the stealthy attacks, and the outputs with and without switching
(:func:`cpsdesign.verification.montecarlo.moving_target.moving_target_traces`)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ...synthesis.pipeline import Design
from ...verification.montecarlo.moving_target import MTD_TEST_SEED, MovingTargetTraces
from .common import (
    ARM_COLORS, COLORS, PRED, STAT, legend, moving_average, new_figure, output_names, runs_text, stat_panel,
    threshold_line, title,
)

__all__ = ["HEADING", "PANELS", "moving_target_figure"]

HEADING = "Moving-target defense (Theorem th1)"
PANELS = ("From the top: the active mode of the switched plant side (test seed); the regular detector's J of run 0 "
          "under the stealthy attacks designed on the nominal loop, without switching (grey) and with it, against "
          "J_th; the fraction of runs alarming (moving average) without and with switching beside the predicted "
          "per-sample alarm probability of N(R Q_r2 (V_0i - I) a_uMC, I) over the additive attack and alpha; the "
          "attack-free outputs of run 0 without (solid) and with switching (dashed) and their largest difference.")
SHADES = {"eavesdrop": COLORS["eavesdrop"], "multiplicative": COLORS["attack"], "additive": COLORS["attack"]}


def _shade(ax, tr: MovingTargetTraces) -> None:
    for label, t0, t1 in tr.intervals:
        ax.axvspan(t0, t1, color=SHADES[label], alpha=0.12 if label == "eavesdrop" else 0.08, lw=0)


def moving_target_figure(tr: MovingTargetTraces, design: Design) -> Figure:
    """The figure (module docstring)."""
    n_y = tr.y_static.shape[2]
    fig = new_figure(2.0 + 1.6 * (3 + n_y))
    axes = fig.subplots(4 + n_y, 1, sharex=True, height_ratios=[0.6, 1.2, 1.2] + [1.0] * n_y + [0.8])
    t = tr.t
    ax = axes[0]
    ax.step(t, tr.modes, where="post", color=ARM_COLORS[0], lw=1.0)
    mt = design.moving_target
    assert mt is not None  # the figure of a design with a moving-target defense
    kappa = mt.kappa
    ax.set_yticks(range(kappa), [f"mode {i}" for i in range(kappa)], fontsize=7)
    ax.set_ylim(-0.5, kappa - 0.5)
    _shade(ax, tr)
    for label, t0, t1 in tr.intervals:
        ax.text((t0 + t1) / 2, kappa - 0.7, label, ha="center", va="top", fontsize=7, clip_on=True)
    ax = axes[1]
    ax.semilogy(t, np.where(tr.J_static[0] > 0, tr.J_static[0], np.nan), color="0.6", lw=0.6, label="no switching")
    stat_panel(ax, t, tr.J_switched[0], tr.threshold, "with switching", "J_th")
    _shade(ax, tr)
    legend(ax, ncol=3)
    ax.set_ylabel("J (run 0)")
    ax = axes[2]
    w = 10
    ax.plot(t, moving_average((tr.J_static > tr.threshold).mean(axis=0), w), color="0.5", lw=0.8,
            label="no switching")
    ax.plot(t, moving_average((tr.J_switched > tr.threshold).mean(axis=0), w), color=STAT, lw=0.8,
            label="with switching")
    ax.plot(t, tr.predicted, color=PRED, lw=1.0, ls="--", label="predicted (switching, additive)")
    threshold_line(ax, tr.alpha, "alpha", ls=":")
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(f"alarm rate ({runs_text(tr.J_static.shape[0])})")
    _shade(ax, tr)
    legend(ax, ncol=2, loc="center left")
    for i, (name, unit) in enumerate(output_names(design)):
        ax = axes[3 + i]
        ax.plot(t, tr.y_static[0, :, i], color=ARM_COLORS[2], lw=0.8, label="no switching")
        ax.plot(t, tr.y_switched[0, :, i], color=ARM_COLORS[1], lw=0.8, ls="--", label="with switching")
        ax.set_ylabel(f"{name}" + (f" [{unit}]" if unit else ""))
        if i == 0:
            legend(ax, ncol=2)
    ax = axes[-1]
    diff = np.abs(tr.y_switched - tr.y_static).max(axis=(0, 2))
    ax.semilogy(t, np.maximum(diff, 1e-18), color=ARM_COLORS[3], lw=0.7)
    ax.set_ylabel("max |dy|")
    ax.set_xlabel("t [s]")
    peak = float(np.abs(tr.y_static).max())
    title(fig, "g", HEADING, design, f"kappa = {kappa}, rule {mt.switching.rule}, dwell "
          f"{mt.switching.dwell} samples, test seed {MTD_TEST_SEED}; attack-free outputs with "
          f"switching within {diff.max() / peak:.2g} of the nominal loop's (relative to their peak)")
    return fig
