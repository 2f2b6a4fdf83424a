"""The detector schedule of the remark after ``eq-PFD3`` and the case study.

The base (regular) attack detector runs most of the time; the additive (``eq-PFD3``) and
multiplicative (``eq-PFD2`` GLR) stealthy-attack detectors take short turns. The case study:
a 25 s period, regular 15 s, additive 5 s, multiplicative 5 s, in that order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..lti.timegrid import step_series

__all__ = ["DetectorSchedule", "PAPER_PHASES"]

#: The paper's schedule (section "Detection of additive and multiplicative stealthy attacks").
PAPER_PHASES = (("regular", 15.0), ("additive", 5.0), ("multiplicative", 5.0))


@dataclass(frozen=True)
class DetectorSchedule:
    """A periodic schedule: ``phases`` run in order, each for its duration, from ``start``.

    Attributes
    ----------
    phases : tuple of (name, seconds)
        Detector names and durations (> 0); the period is their sum.
    start : float
        Time at which the first phase begins; the schedule is periodic in both directions.

    Phase ``i`` is active on the half-open interval ``[t_i, t_{i+1})`` within each period.
    Times within ``1e-12`` periods below a boundary count as on it, so that sample times
    ``k * dt`` with rounding error switch on the intended sample.
    """

    phases: tuple[tuple[str, float], ...] = PAPER_PHASES
    start: float = 0.0

    def __post_init__(self):
        phases = tuple((str(n), float(d)) for n, d in self.phases)
        if not phases or any(not d > 0 for _, d in phases):
            raise ValueError("a schedule needs at least one phase, every duration > 0")
        object.__setattr__(self, "phases", phases)

    @classmethod
    def for_detectors(cls, window: int, dt: float, settle_regular: int = 0,
                      settle_stealthy: int = 0) -> "DetectorSchedule":
        """Phases in samples of the GLR window ``N``: regular ``3 N + settle_regular``, additive and
        multiplicative ``N + settle_stealthy`` each.

        The settling terms let a post-filter's transient after its phase starts decay, so that
        each phase holds at least ``N`` samples of a stationary residual (the case study's
        15 s, 5 s, 5 s at 10 Hz are ``3 N``, ``N``, ``N`` with ``N = 50`` and no settling).
        """
        n = int(window)
        return cls((("regular", round((3 * n + settle_regular) * dt, 12)),
                    ("additive", round((n + settle_stealthy) * dt, 12)),
                    ("multiplicative", round((n + settle_stealthy) * dt, 12))))

    @property
    def period(self) -> float:
        return float(sum(d for _, d in self.phases))

    def phase_index(self, t: ArrayLike) -> np.ndarray:
        """Index into ``phases`` of the phase active at each time ``t`` (seconds)."""
        ends = np.cumsum([d for _, d in self.phases])
        pos = np.mod(np.asarray(t, dtype=float) - self.start, self.period)
        idx = np.searchsorted(ends, pos + 1e-12 * self.period, side="right")
        return np.where(idx >= len(ends), 0, idx)

    def active(self, t: ArrayLike):
        """Name of the detector active at ``t``: a ``str`` for a scalar, an array of names otherwise."""
        names = np.array([n for n, _ in self.phases])
        out = names[self.phase_index(t)]
        return str(out) if out.ndim == 0 else out

    def on_grid(self, n_steps: int, dt: float) -> np.ndarray:
        """Name of the detector active at each sample ``k = 0 .. n_steps - 1`` as the simulator switches it.

        Each phase holds from the sample of its start (:meth:`switch_times`, turned into samples by
        :func:`cpsdesign.lti.timegrid.step_series`, as the simulator's ``psi_events`` are), so a mask built
        from it selects exactly the samples the simulated loop spent in the phase; :meth:`active` at the
        sample times uses its own slack of ``1e-12`` periods at a phase boundary instead.
        """
        events = self.switch_times(n_steps * dt)
        first: dict[str, int] = {}
        for i, (name, _) in enumerate(self.phases):
            first.setdefault(name, i)
        k = step_series([(t, first[name]) for t, name in events[1:]], n_steps, dt, first[events[0][1]])
        return np.array([n for n, _ in self.phases])[k]

    def switch_times(self, duration: float) -> list[tuple[float, str]]:
        """``(time, name)`` of every phase start in ``[0, duration)``, the phase active at 0 first."""
        events = [(0.0, self.active(0.0))]
        offsets = np.concatenate([[0.0], np.cumsum([d for _, d in self.phases])[:-1]])
        first = np.floor((0.0 - self.start) / self.period) * self.period + self.start
        t0 = first
        while t0 < duration:
            for (name, _), off in zip(self.phases, offsets):
                t = float(t0 + off)
                if 0.0 < t < duration and events[-1][1] != name:
                    events.append((t, name))
            t0 += self.period
        return events
