"""The sample grid: sample ``k`` is at ``t_k = k dt``; times in seconds become sample indices here, once.

Every module that turns seconds into samples (the simulator's events and intervals, the attacks'
windows, the scenario suites' comparison windows and detector phases) uses these functions, so that
a claim compares exactly the samples the simulator switched:

* an event at ``t`` takes effect from the first sample with ``k dt >= t``, with a relative slack of
  :data:`cpsdesign.lti.tolerances.GRID_EPS` samples (50 s at ``dt = 0.1`` is sample 500 although
  ``50 / 0.1 = 499.99999999999994``): :func:`sample_index`;
* an interval ``[t0, t1)`` covers the samples ``sample_index(t0) <= k < sample_index(t1)``:
  :func:`sample_range`, :func:`interval_mask`;
* a duration holds ``round(duration / dt)`` samples: :func:`sample_count`;
* a piecewise-constant value given by ``(time, value)`` events holds at sample ``k`` the value of
  the latest event with ``sample_index(time) <= k``: :func:`step_series`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from .tolerances import GRID_EPS

__all__ = ["interval_mask", "sample_count", "sample_index", "sample_range", "sample_times", "step_series",
           "window_mask"]


def sample_index(t: float, dt: float) -> int:
    """First sample index ``k`` with ``k dt >= t`` (robust to floating-point round-off); ``t`` finite."""
    return int(np.ceil(t / dt - GRID_EPS))


def sample_count(duration: float, dt: float) -> int:
    """Samples in ``duration`` seconds: ``round(duration / dt)``."""
    return int(round(float(duration) / dt))


def sample_times(n_steps: int, dt: float) -> np.ndarray:
    """The times ``t_k = k dt`` (s) of the samples ``k = 0 .. n_steps - 1``."""
    return np.arange(n_steps) * dt


def sample_range(t0: float, t1: float, dt: float, n_steps: int) -> tuple[int, int]:
    """Samples ``[k0, k1)`` of the interval ``[t0, t1)`` (``t1 = inf``: to the end), clipped to ``0 .. n_steps``
    with ``k0 <= k1``."""
    k0 = min(max(sample_index(t0, dt), 0), n_steps)
    k1 = n_steps if math.isinf(t1) else min(max(sample_index(t1, dt), k0), n_steps)
    return k0, k1


def window_mask(n_steps: int, k0: int, k1: int) -> NDArray[np.bool_]:
    """The samples ``[k0, k1)`` of ``n_steps`` as a boolean mask (indices clipped to the grid)."""
    out = np.zeros(n_steps, bool)
    out[max(k0, 0):max(min(k1, n_steps), 0)] = True
    return out


def interval_mask(t0: float, t1: float, dt: float, n_steps: int) -> np.ndarray:
    """The samples of ``[t0, t1)`` (seconds) as a boolean mask of ``n_steps`` samples."""
    return window_mask(n_steps, *sample_range(t0, t1, dt, n_steps))


def step_series(events: Iterable[tuple[float, object]], n_steps: int, dt: float, initial) -> np.ndarray:
    """Per-sample value of ``(time, value)`` events: ``initial`` until the first, each from its
    :func:`sample_index` on (events in time order; at equal samples the later one wins).

    The dtype is that of ``numpy.asarray`` of the values and ``initial`` together (strings give a
    string array, so ``series == name`` works).
    """
    events = sorted(events, key=lambda e: e[0])
    values = np.asarray([initial] + [v for _, v in events])
    out = np.empty(n_steps, dtype=values.dtype)
    out[:] = values[0]
    for (t, _), v in zip(events, values[1:]):
        out[min(max(sample_index(float(t), dt), 0), n_steps):] = v
    return out
