"""Throughput of ``cpsdesign sweep``: points per second serially and on a 2-worker local Dask cluster.

Run from the repository root::

    python benchmarks/bench_sweep.py [--points 8] [--scenarios none] [--workers 2]

The sweep is a grid of ``--points`` values of ``design.far`` on designs/robotino.yaml; each point is
a synth and a verify restricted to ``--scenarios`` (``none``: the structural claims; ``false``:
synth only). *serial* evaluates the points one after another in this process
(:func:`cpsdesign.sweep.evaluate_point`, no Dask); *cluster* runs the same points with
:func:`cpsdesign.sweep.run_sweep` on a ``LocalCluster`` of ``--workers`` single-threaded worker
processes, started and warmed up (cpsdesign imported on every worker) before the clock starts.
The results of both are compared (they must be equal but for the wall times). Prints the wall
time, points/s and the speed-up; timings depend on the machine's load (the 2-core machine is shared).
"""

from __future__ import annotations

from cpsdesign.threads import single_blas_thread

single_blas_thread()  # as the console script runs; before numpy loads

import argparse
import logging
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from cpsdesign.sweep import apply_point, evaluate_point, grid_points, load_sweep, make_point, read_results, run_sweep  # noqa: E402  # noqa: E402

TIMES = ("synth_seconds", "verify_seconds")


def _warm() -> str:
    import cpsdesign.synthesis.pipeline  # noqa: F401
    import cpsdesign.verification.pipeline  # noqa: F401

    return "ready"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=8)
    ap.add_argument("--scenarios", default="none")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    with tempfile.TemporaryDirectory() as tmp:
        spec = {"base": str(ROOT / "designs" / "robotino.yaml"),
                "grid": [{"path": "design.far", "logspace": {"start": -1, "stop": -3, "num": args.points}}],
                "verify": False if args.scenarios == "false" else {"scenarios": args.scenarios}}
        (Path(tmp) / "s.yaml").write_text(yaml.safe_dump(spec))
        sw = load_sweep(Path(tmp) / "s.yaml")
        vopts = None if sw.doc.verify is False else {"scenarios": sw.doc.verify.scenarios, "runs": sw.doc.verify.runs}
        root = 0 if sw.doc.verify is False else sw.doc.verify.seed
        points = [make_point(p, root) for p in grid_points(sw)]
        evaluate_point(apply_point(sw, points[0].params), points[0], vopts)  # warm-up (imports, caches)
        t0 = time.perf_counter()
        serial = {p.id: evaluate_point(apply_point(sw, p.params), p, vopts).record for p in points}
        t_serial = time.perf_counter() - t0
        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                          silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
            client.run(_warm)
            t0 = time.perf_counter()
            run_sweep(sw, Path(tmp) / "out", client=client)
            t_cluster = time.perf_counter() - t0
        table = {r["point_id"]: r for r in read_results(Path(tmp) / "out").to_pylist()}
    same = all({k: v for k, v in table[i].items() if k not in TIMES and k != "exit_code"} ==
               {k: v for k, v in serial[i].items() if k not in TIMES} for i in serial)
    n = len(points)
    print(f"robotino, {n} points (synth + verify --scenarios {args.scenarios}); results equal: {same}")
    head = f"{'run':28s} {'wall s':>8s} {'points/s':>9s}"
    print(head)
    print("-" * len(head))
    print(f"{'serial (in-process)':28s} {t_serial:8.2f} {n / t_serial:9.3f}")
    print(f"{f'local cluster, {args.workers} workers':28s} {t_cluster:8.2f} {n / t_cluster:9.3f}")
    print(f"speed-up: {t_serial / t_cluster:.2f}")


if __name__ == "__main__":
    main()
