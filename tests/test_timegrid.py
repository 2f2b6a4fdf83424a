"""The sample grid (cpsdesign.lti.timegrid): one indexing for the simulator, the attacks and the suites' masks."""

from __future__ import annotations

import numpy as np
import pytest

from cpsdesign.detectors.schedule import DetectorSchedule
from cpsdesign.lti.timegrid import (
    interval_mask, sample_count, sample_index, sample_range, sample_times, step_series, window_mask,
)
from cpsdesign.simulation.attacks import SignalContext
from cpsdesign.simulation.config import psi_events
from cpsdesign.simulation.engine import event_series


@pytest.mark.parametrize("dt", [1.0, 0.01])
def test_sample_index_is_the_first_sample_at_or_after_t(dt):
    for k in (0, 1, 7, 500, 12345):
        assert sample_index(k * dt, dt) == k                  # on the grid, despite round-off of k * dt
        assert sample_index(k * dt + 0.5 * dt, dt) == k + 1    # between samples: the next one
        assert sample_index(k * dt - 0.5 * dt, dt) == k
    assert sample_count(12.0, dt) == round(12.0 / dt)
    assert np.array_equal(sample_times(4, dt), np.arange(4) * dt)


@pytest.mark.parametrize("dt", [1.0, 0.01])
def test_interval_masks_select_what_the_simulator_switches(dt):
    n = 3000
    rng = np.random.default_rng(0)
    for t0, t1 in [(5 * dt, 15 * dt), (0.0, np.inf), (2.5 * dt, 2.6 * dt), *rng.uniform(0, n * dt, (20, 2))]:
        t0, t1 = min(t0, t1), max(t0, t1)
        mask = interval_mask(t0, t1, dt, n)
        # The simulator turns events into samples by event_series; an interval is "on" at t0 and "off" at t1.
        on = event_series([(t0, True)] + ([] if np.isinf(t1) else [(t1, False)]), n, dt, False, bool, "test")
        assert np.array_equal(mask, on)
        if np.isfinite(t1):
            assert sample_range(t0, t1, dt, n) == SignalContext(dt, n, 1, rng, 1, 1, 0).window(t0, t1)
    assert np.array_equal(window_mask(5, -2, 3), [True, True, True, False, False])
    assert np.array_equal(step_series([(2 * dt, "b"), (4 * dt, "c")], 6, dt, "a"), list("aabbcc"))


@pytest.mark.parametrize("dt", [1.0, 0.01])
def test_schedule_phases_on_the_grid_agree_with_the_simulated_psi_switching(dt):
    # A phase boundary 5e-10 samples after a sample: the simulator switches Psi on at that sample (its relative
    # slack is 1e-9 samples); the schedule's own test of the sample times (a slack of 1e-12 periods, in seconds)
    # switched one sample later, so a phase mask built from it disagreed with the simulated loop.
    regular = 15 * dt + 5e-10 * dt
    schedule = DetectorSchedule((("regular", regular), ("additive", 5 * dt), ("multiplicative", 5 * dt)))
    n = 200
    psi = event_series(psi_events(schedule, n * dt), n, dt, False, bool, "psi")
    phases = schedule.on_grid(n, dt)
    assert np.array_equal(phases != "regular", psi)
    assert phases[15] == "additive"
    assert np.asarray(schedule.active(sample_times(n, dt)))[15] == "regular"   # the old variant
    # On the grid both agree wherever the boundaries are (the case study's 15/5/5 s at 10 Hz, here at dt).
    grid = DetectorSchedule((("regular", 15 * dt), ("additive", 5 * dt), ("multiplicative", 5 * dt)))
    assert np.array_equal(grid.on_grid(n, dt), np.asarray(grid.active(sample_times(n, dt))))
