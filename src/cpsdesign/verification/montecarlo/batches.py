"""Monte Carlo plumbing of the suites: seeded batches of simulator runs, reduced as they come, and progress.

Every batch of :data:`BATCH_RUNS` runs draws from ``SeedSequence([seed, crc32(key), batch])``,
so a run's numbers do not depend on how many runs a claim uses, and paired arms that share a
key share their noise (common random numbers). A :class:`Runner` with an ``executor`` (a
``concurrent.futures.Executor``, e.g. ``distributed.Client.get_executor()``) simulates and reduces
the batches as independent tasks and concatenates their reductions in batch order: the numbers
are those of the serial runner, whatever the executor.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from ...lti.timegrid import sample_count
from ...progress import Progress

#: Runs per simulator call (the simulator's throughput is best and stable at 100-200 runs).
BATCH_RUNS = 100


class WorkMeter:
    """Work counter: ``callback(message, fraction)`` (a :class:`~cpsdesign.progress.Progress`) after every
    simulated batch."""

    def __init__(self, callback: Progress | None, total: float = 1.0):
        self.callback = callback or (lambda _m, _f: None)
        self.total = max(float(total), 1.0)
        self.done = 0.0

    def add(self, samples: float, message: str) -> None:
        self.done += samples
        self.callback(message, min(self.done / self.total, 1.0))


def batch_seed(seed: int, key: str, batch: int) -> int:
    """The simulator's seed of one batch: ``SeedSequence([seed, crc32(key), batch])`` as one integer."""
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(key.encode()), int(batch)])
    return int(ss.generate_state(1, np.uint64)[0])


def batches(runs: int) -> Iterable[tuple[int, int]]:
    """``(batch index, runs in it)`` covering ``runs``."""
    b, done = 0, 0
    while done < runs:
        n = min(BATCH_RUNS, runs - done)
        yield b, n
        b, done = b + 1, done + n


@dataclass(frozen=True, eq=False)
class Job:
    """One simulated arm: ``simulate(config, scenario, runs=, seed=, record=)``."""

    simulate: Callable[..., Any]
    config: Any
    scenario: Any
    record: Sequence[str] | None = ()


def simulate_batch(jobs: Sequence[Job], runs: int, seed: int,
                   reduce: Callable[[list], dict[str, np.ndarray]]) -> tuple[dict[str, np.ndarray], float]:
    """One batch: every job simulated ``runs`` times from ``seed``, reduced; and its run-samples."""
    res = [j.simulate(j.config, j.scenario, runs=runs, seed=seed, record=j.record) for j in jobs]
    return {k: np.asarray(v) for k, v in reduce(res).items()}, float(sum(runs * r.t.size for r in res))


@dataclass(frozen=True, eq=False)
class Runner:
    """Simulates jobs batch by batch with a common seed per batch and reduces each batch (in this
    process, or as tasks of ``executor``: module docstring)."""

    seed: int
    progress: WorkMeter
    executor: Any = None

    def run(self, key: str, jobs: Sequence[Job], runs: int,
            reduce: Callable[[list], dict[str, np.ndarray]], label: str) -> dict[str, np.ndarray]:
        """``reduce(results)`` maps one batch (one result per job) to arrays whose first axis is the
        batch's runs; the batches are concatenated."""
        out: dict[str, list[np.ndarray]] = {}
        work = [(n, batch_seed(self.seed, key, b)) for b, n in batches(runs)]
        if self.executor is None:
            done = (simulate_batch(jobs, n, s, reduce) for n, s in work)
        else:
            futures = [self.executor.submit(simulate_batch, jobs, n, s, reduce) for n, s in work]
            done = (f.result() for f in futures)
        for reduced, samples in done:
            for k, v in reduced.items():
                out.setdefault(k, []).append(v)
            self.progress.add(samples, label)
        return {k: np.concatenate(v, axis=0) for k, v in out.items()}


def cost(jobs: Sequence[Job], runs: int, dt: float) -> float:
    """Run-samples of simulating ``jobs`` ``runs`` times (for the progress bar)."""
    return float(sum(runs * max(1, sample_count(j.scenario.duration, dt)) for j in jobs))
