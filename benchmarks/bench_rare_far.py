"""Rare-event false-alarm rates: verify's false-alarm suite at alpha = 1e-4 with 1e7 samples per detector,
in one process and on a local Dask cluster (``verify --far-samples N --workers 2``).

Run from the repository root::

    python benchmarks/bench_rare_far.py [--samples 10000000] [--workers 2] [--serial]

The design is designs/robotino.yaml with ``design.far = 1e-4`` and without its stealthy-attack
detectors (their GLR calibration needs alpha >= 5e-4). The false-alarm suite
(:func:`cpsdesign.verification.montecarlo.monte_carlo_claims` with ``scenarios="far"``) is run with
``far_samples = --samples``: ``ceil(samples / 10 000)`` runs of at most 10 000 samples, in seeded
batches of 100 runs, each batch one Dask task. Prints the wall times, the speed-up (with
``--serial``), whether both runs gave the same claims, and every chi-square detector's alarm count,
rate and 99 % Clopper-Pearson interval against alpha.
"""

from __future__ import annotations

from cpsdesign.threads import single_blas_thread

single_blas_thread()  # as the console script runs; before numpy loads

import argparse
import logging
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from cpsdesign.plantfile.read import parse_plant  # noqa: E402
from cpsdesign.synthesis.pipeline import design  # noqa: E402
from cpsdesign.verification import stats  # noqa: E402
from cpsdesign.verification.montecarlo import monte_carlo_claims  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000_000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--serial", action="store_true", help="also run in one process (for the speed-up)")
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    doc = yaml.safe_load((ROOT / "designs" / "robotino.yaml").read_text())
    del doc["design"]["stealthy"], doc["scenarios"]["stealthy"]
    doc["design"]["far"] = 1e-4
    d = design(parse_plant(doc))
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        t0 = time.perf_counter()
        par = monte_carlo_claims(d, scenarios="far", far_samples=args.samples,
                                 executor=client.get_executor(pure=False))
        t_par = time.perf_counter() - t0
    rows = [f"local cluster, {args.workers} workers: {t_par:.1f} s"]
    if args.serial:
        t0 = time.perf_counter()
        ser = monte_carlo_claims(d, scenarios="far", far_samples=args.samples)
        t_ser = time.perf_counter() - t0
        same = [(c.id, c.k, c.n) for c in ser] == [(c.id, c.k, c.n) for c in par]
        rows = [f"serial (one process): {t_ser:.1f} s"] + rows + [f"speed-up: {t_ser / t_par:.2f}; same claims: {same}"]
    print(f"robotino at alpha = 1e-4, {args.samples:.3g} samples per detector")
    print("\n".join(rows))
    head = f"{'claim':28s} {'alarms':>8s} {'samples':>10s} {'rate':>10s} {'99% CI':>23s} {'p-value':>8s}"
    print(head)
    print("-" * len(head))
    for c in par:
        if c.id.startswith("far."):
            ci = stats.clopper_pearson(c.k, c.n, 0.01)
            print(f"{c.id:28s} {c.k:8d} {c.n:10d} {c.k / c.n:10.4g} [{ci.lower:.4g}, {ci.upper:.4g}] {c.p_value:8.3g}")


if __name__ == "__main__":
    main()
