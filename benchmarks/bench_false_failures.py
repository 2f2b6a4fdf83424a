"""False-failure rate of verify on correct designs, beside the stated family level.

Run from the repository root::

    python benchmarks/bench_false_failures.py [--plant robotino] [--seeds 100] [--runs 100]

For every seed the Monte Carlo claims of a fresh design are computed; Holm's procedure fails a
verification at family level ``a`` exactly when the smallest p-value is at most ``a / m`` (its
first step), so each seed yields the largest level at which it would fail, ``m * p_min``. The table
gives, for several levels ``a``, the fraction of seeds that would fail (with its 95 % Clopper-Pearson
interval): for a correct design and valid p-values it is at most ``a``. Deterministic claims do not
depend on the seed; any failing one is counted separately. Medians of the time per seed are printed.
"""

from __future__ import annotations

from cpsdesign.threads import single_blas_thread

single_blas_thread()  # as the console script runs; before numpy loads

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from cpsdesign.plantfile.read import load_plant  # noqa: E402
from cpsdesign.synthesis.pipeline import design  # noqa: E402
from cpsdesign.verification import stats  # noqa: E402
from cpsdesign.verification.montecarlo import monte_carlo_claims  # noqa: E402
from cpsdesign.verification.pipeline import FAMILY_LEVEL  # noqa: E402

LEVELS = (0.2, 0.1, 0.05, 0.01, FAMILY_LEVEL)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", default="robotino")
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--runs", type=int, default=None)
    args = ap.parse_args()
    d = design(load_plant(ROOT / "designs" / f"{args.plant}.yaml"))
    worst, deterministic_failures, times, m = [], 0, [], 0
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        t0 = time.perf_counter()
        claims = monte_carlo_claims(d, runs=args.runs, seed=seed)
        times.append(time.perf_counter() - t0)
        ps = [c.p_value for c in claims if c.statistical]
        m = len(ps)
        worst.append(m * min(ps))
        deterministic_failures += sum(1 for c in claims if not c.statistical and not c.passed)
    n = len(worst)
    print(f"{args.plant}: {n} seeds from {args.first_seed}, {m} statistical claims per seed, "
          f"median {statistics.median(times):.2f} s per seed; deterministic claim failures: {deterministic_failures}")
    head = f"{'family level':>12s} {'seeds failing':>14s} {'rate':>8s} {'95% CI':>20s}"
    print(head)
    print("-" * len(head))
    for a in LEVELS:
        k = sum(w <= a for w in worst)
        ci = stats.clopper_pearson(k, n, 0.05)
        print(f"{a:12.3g} {k:14d} {k / n:8.3g} {f'[{ci.lower:.3g}, {ci.upper:.3g}]':>20s}")


if __name__ == "__main__":
    main()
