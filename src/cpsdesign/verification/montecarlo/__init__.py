"""Statistical and scenario claims of ``cpsdesign verify``: the design simulated in closed loop, compared with predictions.

Suites (:data:`SUITES`, in run order):

* ``far`` -- false-alarm rates of every detector of every mode (:mod:`.far`);
* ``fault``, ``attack``, ``switch``, ``traditional`` (:mod:`.suites`), ``stealthy``
  (:mod:`.stealthy`) and ``moving_target`` (:mod:`.moving_target`, only with ``design.moving_target``) -- the scenarios of the plant file's ``scenarios`` section, completed by
  defaults derived from the design (:mod:`.cases`), so that every plant gets every suite.

Every claim compares a value measured in the bundled simulator with a prediction computed from
the design by a different route: the paper's closed-loop theorems evaluated on the design's
systems (:mod:`cpsdesign.verification.predict`). Statistical claims carry exact (or conservative) p-values; verify adjusts
them together so that a correct design fails with probability at most the family level.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ...errors import CpsDesignError, SimulationError
from ...plantfile import limits
from ...progress import Progress
from ...synthesis.pipeline import Design
from ..claims import Claim, claim_failed, claim_ge, timed
from .batches import Runner, WorkMeter
from .cases import DEFAULT_RUNS, Cases, resolve
from .context import Context
from .far import far_layout, far_suite
from .moving_target import moving_target_suite
from .stealthy import stealthy_suite
from .suites import attack_suite, fault_suite, switch_suite, traditional_suite

#: Suites in the order they run.
SUITES = ("far", "fault", "attack", "switch", "traditional", "stealthy", "moving_target")

_RUN: dict[str, Callable[[Context], list[Claim]]] = {
    "far": far_suite, "fault": fault_suite, "attack": attack_suite, "switch": switch_suite,
    "traditional": traditional_suite, "stealthy": stealthy_suite, "moving_target": moving_target_suite}


@dataclass(frozen=True)
class Suite:
    """A suite: its name, what it checks and its relative cost (run-samples, for the progress bar)."""

    name: str
    description: str


SUITE_TABLE = {s.name: s for s in (
    Suite("far", "false-alarm rates of every chi2/GLR detector and switch-off rates"),
    Suite("fault", "fault detection and fault-tolerant control"),
    Suite("attack", "attack detection and resilient control"),
    Suite("switch", "switch-on/off of periodic attacks"),
    Suite("traditional", "comparison with the traditional configuration"),
    Suite("stealthy", "stealthy attacks under the detector schedule"),
    Suite("moving_target", "moving-target defense (th1): switched loop, stealthy attacks, identification"),
)}


def parse_suites(names: Sequence[str] | str | None) -> tuple[tuple[str, ...], bool]:
    """Normalize ``--scenarios``: ``None``/``"all"`` -> every suite; ``"none"`` -> none.

    Returns the suites in run order and whether they were requested explicitly.

    Raises
    ------
    SimulationError
        For an unknown suite name.
    """
    if names is None:
        return SUITES, False
    if isinstance(names, str):
        names = [names]
    flat = [n.strip() for item in names for n in str(item).split(",") if n.strip()]
    if not flat or flat == ["all"]:
        return SUITES, True
    if flat == ["none"]:
        return (), True
    bad = sorted(set(flat) - set(SUITES))
    if bad:
        raise SimulationError(f"unknown scenario suite(s) {bad}; choose from {', '.join(SUITES)}, all, none")
    return tuple(n for n in SUITES if n in flat), True


def _costs(cases: Cases, design: Design, runs: int, far_samples: int | None = None) -> dict[str, float]:
    """Relative run-samples of each suite (progress only)."""
    dt = design.plant.dt
    n = lambda t: runs * max(1.0, t / dt)  # noqa: E731
    far_runs, per_run = far_layout(runs, far_samples)
    far = len(design.modes) * far_runs * (cases.burn_in + 2 * per_run)
    return {"far": far, "fault": n(cases.fault.detection[1]) + 4 * cases.fault.duration / dt,
            "attack": n(cases.attack.detection[1]) + 4 * cases.attack.duration / dt,
            "switch": n(cases.switch.duration), "traditional": 3 * n(cases.traditional.detection[1]),
            "stealthy": 2 * n(cases.stealthy.duration),
            "moving_target": 0.0 if design.moving_target is None else 4 * n(cases.stealthy.duration)}


def monte_carlo_claims(design: Design, *, runs: int | None = None, seed: int = 0,
                       scenarios: Sequence[str] | str | None = None,
                       progress: Progress | None = None,
                       far_samples: int | None = None, executor=None) -> list[Claim]:
    """Statistical and scenario claims of a design (module docstring); statistical ones not yet adjusted.

    Parameters
    ----------
    design : Design
    runs : int, optional
        Monte Carlo runs per arm (default: the plant file's ``scenarios.runs``, else
        :data:`DEFAULT_RUNS`).
    seed : int
        Root of every ``numpy.random`` stream.
    scenarios : sequence of str or str, optional
        Suites among :data:`SUITES` (comma-separated strings allowed), ``"all"`` (default) or ``"none"``.
    progress : callable, optional
        ``progress(message, fraction)`` after every simulated batch.
    far_samples : int, optional
        Samples per detector of the false-alarm suite (default
        :data:`cpsdesign.verification.montecarlo.far.FAR_MIN_SAMPLES`; see :func:`cpsdesign.verification.montecarlo.far.far_layout`).
    executor : concurrent.futures.Executor, optional
        Simulate the Monte Carlo batches as its tasks (e.g. ``distributed.Client.get_executor()``);
        the claims are those of the serial run.

    Raises
    ------
    SimulationError
        ``runs < 1``, ``far_samples < 1`` or an unknown suite.
    """
    suites, _ = parse_suites(scenarios)
    if not suites:
        return [claim_ge("scenarios.run", "scenario", f"suites run: none (seed {seed})", 0.0, 0.0)]
    try:
        cases = resolve(design)
    except CpsDesignError as exc:
        return [claim_failed("scenarios.resolve", "scenario", f"the scenarios cannot be set up: {exc}")]
    runs = cases.runs if runs is None else int(runs)
    if runs < 1:
        raise SimulationError(f"runs must be >= 1; found {runs}")
    if far_samples is not None and int(far_samples) < 1:
        raise SimulationError(f"far_samples must be >= 1; found {far_samples}")
    if far_samples is not None and int(far_samples) > limits.MAX_FAR_SAMPLES:
        raise SimulationError(f"far_samples must be <= {limits.MAX_FAR_SAMPLES:.0e} (about "
                              f"{far_samples / limits.FAR_SAMPLES_PER_SECOND / 3600:.3g} hours per detector); "
                              f"found {far_samples:.3g}")
    costs = _costs(cases, design, runs, far_samples)
    ctx = Context(design, cases, runs, Runner(int(seed), WorkMeter(progress, sum(costs[s] for s in suites)), executor),
                  None if far_samples is None else int(far_samples))
    claims: list[Claim] = []
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        for name in suites:
            try:
                claims.extend(timed(lambda: _RUN[name](ctx)))  # noqa: B023 -- called at once
            except (CpsDesignError, np.linalg.LinAlgError, ValueError) as exc:
                claims.append(claim_failed(f"{name}.suite", "scenario",
                                           f"{SUITE_TABLE[name].description}: could not be evaluated: {exc}"))
    derived = [f"{s} ({getattr(cases, s).derived})" for s in ("fault", "attack", "switch", "traditional", "stealthy")
               if getattr(cases, s) is not None and getattr(cases, s).derived]
    no_psi = design.stealthy is None
    desc = (f"suites run ({runs} runs, seed {seed}): {', '.join(suites) or 'none'}; derived from the design: "
            + ("; ".join(derived) or "nothing")
            + ("; stealthy: against the regular detector only (no design.stealthy)" if no_psi else ""))
    claims.append(claim_ge("scenarios.run", "scenario", desc, float(len(suites)), float(len(suites))))
    return claims


__all__ = ["DEFAULT_RUNS", "SUITES", "SUITE_TABLE", "Cases", "monte_carlo_claims", "parse_suites", "resolve"]
