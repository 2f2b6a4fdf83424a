"""What every suite gets: the design, its resolved cases, the Monte Carlo runner, and builders of simulator arms.

The arms are the bundled closed-loop simulator (:mod:`cpsdesign.simulation`) of the design:
plant and plant side from the design (with the scenario's fault input), its modes and their
post-filters, the feedforward ``T = (C (I - A - B F)^{-1} B + D)^{-1}`` as reference pre-filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import control as ct
import numpy as np

from ...detectors import StealthyAdditiveDetector, StealthyMultiplicativeDetector
from ...lti.factorization import feedforward
from ...lti.systems import static_gain
from ...lti.timegrid import sample_count, sample_index
from ...simulation import (
    Mode, ModifiedConfig, PlantSide, PostFilter, Scenario, TraditionalConfig, TraditionalMode, simulate_modified,
    simulate_traditional,
)
from ...synthesis.moving_target import MovingTargetDesign
from ...synthesis.pipeline import Design
from .batches import Job, Runner
from .cases import Cases, loop_radius, settle_samples

#: A noise-free deviation matches its prediction when ``max |measured - predicted|`` is at most this
#: times ``max |predicted|`` over the measurement window.
DEVIATION_RTOL = 1e-4


def _psi(d: Design) -> ct.StateSpace:
    """The design's ``Psi`` (the stealthy arms are built only for a design with stealthy detectors)."""
    assert d.stealthy is not None, "the design has no stealthy-attack detectors"
    return d.stealthy.Psi


@dataclass(frozen=True, eq=False)
class Context:
    """One verification's suites: ``design``, ``cases``, ``runs`` per arm, the seeded ``runner`` and
    ``far_samples``, the samples per detector of the false-alarm suite (``None``: its default)."""

    design: Design
    cases: Cases
    runs: int
    runner: Runner
    far_samples: int | None = None

    @property
    def dt(self) -> float:
        return self.design.plant.dt

    def k(self, t: float) -> int:
        """First sample at or after ``t`` seconds (``inf``: never)."""
        return 10 ** 12 if math.isinf(t) else sample_index(t, self.dt)

    def n_steps(self, duration: float) -> int:
        return sample_count(duration, self.dt)

    def settle(self, modes: Sequence[str]) -> int:
        """Samples for a switching transient of the loop in ``modes`` to decay."""
        return settle_samples(loop_radius(self.design, list(modes)))

    def stealthy_additive(self, mode: str) -> StealthyAdditiveDetector:
        """Mode ``mode``'s additive stealthy detector (asked for only by the suites of a design that has it)."""
        detector = self.design.modes[mode].stealthy_additive
        assert detector is not None, f"mode {mode!r} has no stealthy_additive detector"
        return detector

    def stealthy_multiplicative(self, mode: str) -> StealthyMultiplicativeDetector:
        """Mode ``mode``'s GLR detector (asked for only by the suites of a design that has it)."""
        detector = self.design.modes[mode].stealthy_multiplicative
        assert detector is not None, f"mode {mode!r} has no stealthy_multiplicative detector"
        return detector

    @property
    def moving_target(self) -> MovingTargetDesign:
        """The design's moving-target defense (asked for only by the suite of a design that has one)."""
        mt = self.design.moving_target
        assert mt is not None, "the design has no moving-target defense"
        return mt

    @property
    def T(self) -> np.ndarray:
        p = self.design.plant
        return feedforward(p.A, p.B, p.C, p.D, self.design.F)

    def side(self, E_f: np.ndarray | None = None, F_f: np.ndarray | None = None) -> PlantSide:
        """The design's plant side, with the scenario's fault input when given."""
        d = self.design
        plant = d.plant if E_f is None else replace(d.plant, E_f=E_f, F_f=F_f)
        return PlantSide(plant, d.F, d.kalman.L, d.kalman.Sigma_ry)

    def modified(self, modes: Sequence[str], *, E_f=None, F_f=None, Psi: bool = False,
                 post_filters: Sequence[PostFilter] = (), own_posts: bool = True) -> ModifiedConfig:
        d = self.design
        ms = tuple(Mode(n, d.modes[n].Q_r1, d.modes[n].Q_r2, d.modes[n].Q_uMC,
                        post_filter=d.modes[n].attack.post_filter if own_posts else None) for n in modes)
        return ModifiedConfig(self.side(E_f, F_f), ms, self.T, Psi=_psi(d) if Psi else None,
                              post_filters=tuple(post_filters))

    @property
    def default_Q(self):
        """The traditional configuration's default Youla parameter: the nominal ``Q_r1`` where it has the
        shape of a ``Q`` (``n_u x n_y``; the case study's choice), otherwise ``Q = 0`` (the plain
        observer-based state feedback)."""
        d = self.design
        Q_r1 = d.modes[self.cases.nominal].Q_r1
        if (Q_r1.noutputs, Q_r1.ninputs) == (d.plant.n_u, d.plant.n_y):
            return Q_r1
        return static_gain(np.zeros((d.plant.n_u, d.plant.n_y)), d.plant.dt)

    def traditional(self, *, E_f=None, F_f=None) -> TraditionalConfig:
        d = self.design
        modes = (TraditionalMode("default", self.default_Q), TraditionalMode("resilient", d.traditional.Q))
        return TraditionalConfig(self.side(E_f, F_f), modes, self.T, reference="output")

    def scenario(self, duration: float, **kw) -> Scenario:
        return Scenario(duration, self.cases.reference, **kw)

    def job(self, config, scenario: Scenario, record: Sequence[str] | None = ()) -> Job:
        fn = simulate_traditional if isinstance(config, TraditionalConfig) else simulate_modified
        return Job(fn, config, scenario, record)
