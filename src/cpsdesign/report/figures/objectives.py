"""Singular values of the design's objective systems over frequency, with their H-infinity levels.

For each mode: problem (55), ``theta_a -> r_u`` = ``(I - Q_uMC Q_r2)^{-1}`` (``eq16-21a``), and problem
(56), ``r_y -> [u; y]`` = ``[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1`` (``eq16-21b``); and the traditional
configuration's ``[-Y_hat; X_hat] + [M; N] Q`` (Theorem ``th3``). Each panel shows every singular value
of the frequency response on ``z = exp(j omega dt)`` (the largest bold), the design's ``gamma`` as a
horizontal line and its peak frequency ``omega`` marked.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ...lti.systems import Array, freqresp
from ...synthesis.pipeline import Design
from .common import ARM_COLORS, PRED, STAT, new_figure, title

#: Decades of the frequency axis below the Nyquist frequency, and points on it.
DECADES, POINTS = 4, 600


def frequency_grid(dt: float, peaks=()) -> Array:
    """Log-spaced ``omega`` (rad/s) over :data:`DECADES` below ``pi / dt``, with the peaks inside it added."""
    nyq = np.pi / dt
    w = np.logspace(np.log10(nyq) - DECADES, np.log10(nyq), POINTS)
    extra = [p for p in peaks if w[0] <= p <= nyq]
    return np.unique(np.concatenate([w, extra]))


def singular_values(sys, omega: Array, dt: float) -> NDArray[np.floating]:
    """Singular values ``(len(omega), min(p, m))`` of ``sys`` at ``z = exp(j omega dt)``, largest first."""
    return np.linalg.svd(freqresp(sys, np.exp(1j * omega * dt)), compute_uv=False)


def value_axis(ax: Axes, values: Array) -> None:
    """Linear when the values span less than a decade (constant ones get a margin), logarithmic otherwise."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v > 0)]
    if not v.size:
        return
    lo, hi = float(v.min()), float(v.max())
    if hi <= 10 * lo:
        margin = max(0.08 * (hi - lo), 0.05 * hi)
        ax.set_ylim(max(lo - margin, 0.0), hi + margin)
    else:
        ax.set_yscale("log")


def _panel(ax: Axes, sys, gamma: float, omega_peak: float, dt: float, heading: str, color: str = STAT, *,
           zero_level: float | None = None) -> None:
    ax.set_title(heading, fontsize=8.5)
    ax.set_xlabel("omega [rad/s]")
    ax.set_xscale("log")
    if sys is None:
        ax.text(0.5, 0.5, "objective system unavailable (unstable or improper loop)", ha="center",
                transform=ax.transAxes, fontsize=8)
        return
    w = frequency_grid(dt, [omega_peak])
    sv = singular_values(sys, w, dt)
    for j in range(sv.shape[1] - 1, 0, -1):
        ax.plot(w, sv[:, j], color=color, lw=0.7, alpha=0.45, label="other singular values" if j == 1 else None)
    ax.plot(w, sv[:, 0], color=color, lw=1.6, label=f"largest (grid max {sv[:, 0].max():.5g})")
    ax.axhline(gamma, color=PRED, ls="--", lw=1.0, label=f"gamma = {gamma:.5g}")
    at = omega_peak if omega_peak >= w[0] else w[0]
    where = f"peak omega = {omega_peak:.4g} rad/s" + ("" if omega_peak >= w[0] else " (left of the axis)")
    ax.axvline(at, color=PRED, ls=":", lw=1.0)
    ax.plot([at], [gamma], marker="<" if omega_peak < w[0] else "o", color=PRED, ms=5, ls="none", label=where)
    levels = [gamma]
    if zero_level is not None:
        ax.axhline(zero_level, color="0.5", ls=":", lw=1.0, label=f"level of Q = 0: {zero_level:.5g}")
        levels.append(zero_level)
    ax.set_xlim(w[0], w[-1])
    value_axis(ax, np.concatenate([sv.ravel(), levels]))
    ax.legend(fontsize=7, loc="best", framealpha=0.85)


def objectives_figure(design: Design) -> Figure:
    """One row per mode ((55) left, (56) right) and a last row: the traditional objective and a comparison of
    the largest singular values of every (56) objective with it."""
    dt = design.plant.dt
    modes = list(design.modes.values())
    fig = new_figure(2.9 * (len(modes) + 1) + 0.6)
    axes = fig.subplots(len(modes) + 1, 2, squeeze=False)
    for i, m in enumerate(modes):
        _panel(axes[i, 0], m.objective_theta_a, m.gamma_theta_a, m.omega_theta_a, dt,
               f"(55) theta_a -> r_u = (I - Q_uMC Q_r2)^-1, mode '{m.name}' (eq16-21a)")
        _panel(axes[i, 1], m.objective_r_y, m.gamma_r_y, m.omega_r_y, dt,
               f"(56) r_y -> [u; y], mode '{m.name}' (eq16-21b)")
        axes[i, 0].set_ylabel("singular value [-]")
    tr = design.traditional
    _panel(axes[-1, 0], tr.objective, tr.gamma, tr.omega, dt,
           "traditional: r_y -> [u; y] = [-Y_hat; X_hat] + [M; N] Q, resilient Q (th3)", ARM_COLORS[1],
           zero_level=tr.gamma_zero)
    axes[-1, 0].set_ylabel("singular value [-]")
    ax = axes[-1, 1]
    w = frequency_grid(dt)
    systems = [(f"(56) '{m.name}'", m.objective_r_y) for m in modes] + [("traditional", tr.objective)]
    peaks = []
    for j, (label, sys) in enumerate(systems):
        if sys is not None:
            peak = singular_values(sys, w, dt)[:, 0]
            peaks.append(peak)
            last = j == len(systems) - 1
            ax.plot(w, peak, lw=1.2 if last else 2.4, ls="--" if last else "-", alpha=1.0 if last else 0.8,
                    color=PRED if last else ARM_COLORS[j % len(ARM_COLORS)], label=label)
    ax.set_xscale("log")
    ax.set_xlim(w[0], w[-1])
    if peaks:
        value_axis(ax, np.concatenate(peaks))
    ax.set_xlabel("omega [rad/s]")
    ax.set_title("largest singular value of r_y -> [u; y]: modified modes vs traditional", fontsize=8.5)
    ax.legend(fontsize=7, loc="best", framealpha=0.85)
    title(fig, "f", "objective systems of problems (55) and (56)", design,
          f"singular values on z = exp(j omega dt), dt = {dt:g} s, up to the Nyquist frequency {np.pi / dt:.4g} rad/s")
    return fig
