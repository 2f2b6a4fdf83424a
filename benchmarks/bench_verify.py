"""Wall time of ``cpsdesign verify`` on a fresh robotino bundle, and the simulator's throughput.

Run from the repository root::

    python benchmarks/bench_verify.py [--repeat 5] [--runs 100]

Prints one row per stage: the full verify (structural + every Monte Carlo suite, what
``cpsdesign verify BUNDLE`` does), the structural claims alone (``--scenarios none``) and each
Monte Carlo suite of :mod:`cpsdesign.verification.montecarlo` alone. Columns: median wall time over the
repeats, the simulated run-samples (runs x samples per run, summed over every simulation of the
stage) and the throughput in samples per second (run-samples / median time). Issue 5's target:
the full verify <= 60 s on the 2-core machine.
"""

from __future__ import annotations

from cpsdesign.threads import single_blas_thread

single_blas_thread()  # as the console script runs; before numpy loads

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from cpsdesign.bundle import io as bundles  # noqa: E402
from cpsdesign.plantfile.read import load_plant  # noqa: E402
from cpsdesign.synthesis.pipeline import design  # noqa: E402
from cpsdesign.verification import montecarlo as sc  # noqa: E402
from cpsdesign.verification.pipeline import verify_bundle  # noqa: E402


def _samples(fn) -> float:
    """Run ``fn()`` once and return the run-samples the Monte Carlo runner reported to its progress meter."""
    from cpsdesign.verification.montecarlo.batches import Progress

    total = [0.0]
    add = Progress.add

    def counting(self, samples, message):
        total[0] += samples
        add(self, samples, message)

    Progress.add = counting
    try:
        fn()
    finally:
        Progress.add = add
    return total[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--runs", type=int, default=sc.DEFAULT_RUNS)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bundle = Path(tmp) / "robotino"
        bundles.write(design(load_plant(ROOT / "designs" / "robotino.yaml")), bundle)
        doc = bundles.read(bundle)
        cases = [("verify (all claims)", lambda: verify_bundle(bundle, runs=args.runs), sc.SUITES),
                 ("verify --scenarios none", lambda: verify_bundle(bundle, scenarios="none"), ())]
        for name in sc.SUITES:
            cases.append((f"suite '{name}'",
                          lambda n=name: sc.monte_carlo_claims(doc, runs=args.runs, scenarios=n), (name,)))
        rows = []
        for label, fn, _ in cases:
            n = _samples(fn)  # also the warm-up
            times = []
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t0)
            med = statistics.median(times)
            rows.append((label, med, min(times), n, n / med if n else float("nan")))
    head = f"{'stage':28s} {'median s':>9s} {'min s':>8s} {'run-samples':>12s} {'samples/s':>11s}"
    print(f"robotino, {args.runs} runs per arm, {args.repeat} repeats")
    print(head)
    print("-" * len(head))
    for label, med, lo, n, thr in rows:
        print(f"{label:28s} {med:9.3f} {lo:8.3f} {n:12.4g} {thr:11.3e}")


if __name__ == "__main__":
    main()
