"""Library entry points that combine modules: simulating a design.

The rest of the public API (:mod:`cpsdesign`) is the modules' own functions under short
names; this module holds what belongs to no single module.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence

if TYPE_CHECKING:
    from ..synthesis.pipeline import Design
    from . import Scenario, SimResult

__all__ = ["simulate"]


def simulate(design: "Design | str | Path", scenario: "Scenario", *, modes: Sequence[str] | None = None,
             runs: int = 1, seed: int = 0, stealthy: bool = False,
             record: Sequence[str] | None = None) -> "SimResult":
    """Simulate a design in the modified CPS configuration (``eq15-38a``, ``eq15-38``, ``eq15-38c``).

    The configuration is :meth:`cpsdesign.simulation.ModifiedConfig.from_design`: the design's
    plant side (``F``, the Kalman predictor of ``eq-observer-ka``), its modes with their attack
    post-filters ``R_bar = R (I - Q_r2 Q_uMC)`` (``eq-post-filter``) and the unit-DC-gain
    feedforward ``T = N(1)^{-1}``. The loop equations are those of :mod:`cpsdesign.simulation`.

    Parameters
    ----------
    design : Design or path
        A :class:`~cpsdesign.synthesis.pipeline.Design`, or the path of a bundle to read.
    scenario : Scenario
        Duration, reference, mode and ``Psi`` events, faults and attacks.
    modes : sequence of str, optional
        Modes in the configuration, in order; the first is active at the start (default: every
        mode of the design, in design order).
    runs : int
        Independent Monte Carlo runs, simulated in parallel.
    seed : int
        Seed of the noise, fault and attack streams (``numpy.random.default_rng``); run ``i``
        does not depend on ``runs``.
    stealthy : bool
        Include the design's ``Psi`` (``eq16-32``); it acts while ``scenario.psi_events``
        switches it on.
    record : sequence of str, optional
        Signals to keep among ``x, y, u, r_y, r_u, r_yu, r_yu_a, u_MC, r_attack_in`` (default
        all); the post-filter outputs ``post[mode]`` and statistics ``J[mode]`` are always kept.

    Returns
    -------
    SimResult
        Named signals, each ``(runs, T, dim)``: ``y``, ``u``, ``r_y``, ``r_yu``, ``u_MC``, ...;
        ``J_rel`` ``(runs, T)`` (``eq15-55a``); ``post[mode]`` and ``J[mode] = post^T post``
        (Algorithm 1).

    Raises
    ------
    SimulationError
        For an unknown mode, ``stealthy=True`` without stealthy detectors in the design, or an
        invalid scenario.
    BundleError
        If ``design`` is a path that does not hold a valid bundle.

    Examples
    --------
    A bias fault on sensor 1 from 10 s, seen by the plant side's chi-square test (``eq15-55a``):

    >>> import cpsdesign as cd
    >>> d = cd.read_bundle("designs/golden/robotino")
    >>> fault = cd.BiasFault(t0=10.0, t1=20.0, mean=0.05)
    >>> res = cd.simulate(d, cd.Scenario(duration=20.0, v_bar=[0.5, 0.0, 0.0], faults=(fault,)), runs=2)
    >>> res.y.shape, res.J_rel.shape                         # (runs, samples, n_y), (runs, samples)
    ((2, 200, 3), (2, 200))
    >>> threshold = d.fault_detector.test.threshold
    >>> bool((res.J_rel[:, 100:] > threshold).mean() > 0.5)  # alarms while the fault acts
    True
    """
    from . import ModifiedConfig, simulate_modified

    if isinstance(design, (str, Path)):
        from ..bundle.io import read

        design = read(design)
    config = ModifiedConfig.from_design(design, modes, stealthy=stealthy)
    return simulate_modified(config, scenario, runs, seed, record=record)
