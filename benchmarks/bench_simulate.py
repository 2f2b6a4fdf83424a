"""Throughput of the closed-loop simulator on the robotino case study.

Run from the repository root::

    python benchmarks/bench_simulate.py [--repeat 5] [--quick]

Prints one row per case: configuration, Monte Carlo runs, samples per run, median wall time
over the repeats and the throughput in samples per second (runs x samples / median time).
"""

from __future__ import annotations

from cpsdesign.threads import single_blas_thread

single_blas_thread()  # as the console script runs; before numpy loads

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from cpsdesign.plantfile.read import load_plant  # noqa: E402
from cpsdesign.simulation import (  # noqa: E402
    DetectionSwitch,
    ModifiedConfig,
    PostFilter,
    Scenario,
    TraditionalConfig,
    simulate_modified,
    simulate_traditional,
)
from cpsdesign.simulation.attacks import BiasFault, Eavesdrop, KalmanStealthyAttack, paper_attack1  # noqa: E402
from cpsdesign.synthesis.pipeline import design  # noqa: E402

V_BAR = np.array([0.1, 0.05, 0.02])


def build():
    """The robotino design's configurations: one mode; both modes with Psi and a PDD post-filter; traditional."""
    d = design(load_plant(ROOT / "designs" / "robotino.yaml"))
    one = ModifiedConfig.from_design(d, ("nominal",))
    pdd = d.modes["nominal"].stealthy_additive.post_filter
    full = ModifiedConfig.from_design(d, stealthy=True, post_filters=(PostFilter("pdd", pdd, "nominal", "pdd"),))
    trad = TraditionalConfig.from_design(d)
    return one, full, trad


def cases(quick: bool):
    one, full, trad = build()
    T = 200.0  # s: 2000 samples at 10 Hz, the length of the paper's experiments
    plain = Scenario(T, V_BAR)
    busy = Scenario(T, V_BAR, faults=(BiasFault(50, 125, 0.025, 1e-6),), attacks=paper_attack1(50, 150),
                    mode_events=((100.0, "reconfigured"), (150.0, "nominal")),
                    psi_events=((15.0, True), (25.0, False)))
    first = simulate_modified(one, plain, runs=8, seed=0)
    kal = KalmanStealthyAttack.from_eavesdrop(Eavesdrop(5.0, 20.0).collect(first.t, first.r_yu), 25.0, 50.0)
    runs_list = (1, 10, 100) if quick else (1, 10, 100, 1000)
    for runs in runs_list:
        yield "modified, 1 mode", runs, lambda r=runs: simulate_modified(one, plain, runs=r, seed=1)
    for runs in runs_list:
        yield "modified, 2 modes+Psi+3 filters", runs, lambda r=runs: simulate_modified(full, busy, runs=r, seed=1)
    yield "modified, J only (record=r_y)", 100, lambda: simulate_modified(full, plain, runs=100, seed=1,
                                                                          record=("r_y",))
    yield "modified, step path", 100, lambda: simulate_modified(full, busy, runs=100, seed=1, method="step")
    # Switching at detection (always the per-sample path): the FTC scenario (a) with the switch
    # to the reconfigured mode at the first J_rel alarm after 50 s (two modes evaluated per
    # sample from then on), against the same scenario with the switch at a given time.
    fault = (BiasFault(50, 125, 0.025, 1e-6),)
    ftc_det = Scenario(T, V_BAR, faults=fault, switch_on_detection=(
        DetectionSwitch("J_rel", stats.chi2.ppf(0.99, 3), "reconfigured", t0=50.0),))
    ftc_given = Scenario(T, V_BAR, faults=fault, mode_events=((50.0, "reconfigured"),))
    never = Scenario(T, V_BAR, faults=fault, switch_on_detection=(DetectionSwitch("J_rel", np.inf, "reconfigured"),))
    yield "FTC at given time, fast", 100, lambda: simulate_modified(full, ftc_given, runs=100, seed=1)
    yield "FTC at given time, step", 100, lambda: simulate_modified(full, ftc_given, runs=100, seed=1,
                                                                    method="step")
    yield "FTC at detection (per-run modes)", 100, lambda: simulate_modified(full, ftc_det, runs=100, seed=1)
    yield "detection switch never firing", 100, lambda: simulate_modified(full, never, runs=100, seed=1)
    if not quick:
        yield "FTC at detection (per-run modes)", 1000, lambda: simulate_modified(full, ftc_det, runs=1000, seed=1)
    yield "modified, Kalman attack 25 s", 8, lambda: simulate_modified(one, Scenario(T, V_BAR, attacks=(kal,)),
                                                                       runs=8, seed=0)
    for runs in runs_list[1:]:
        yield "traditional, 2 modes", runs, lambda r=runs: simulate_traditional(trad, busy_trad(), runs=r, seed=1)


def busy_trad():
    a_u, a_r = paper_attack1(50, 150)
    return Scenario(200.0, V_BAR, attacks=(a_u, a_r.on_channel("a_y")), mode_events=((100.0, "resilient"),))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="skip the 1000-run cases")
    args = ap.parse_args()
    rows = []
    for name, runs, fn in cases(args.quick):
        res = fn()  # warm-up (builds matrices, touches memory)
        n = res.t.size
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        med = statistics.median(times)
        rows.append((name, runs, n, med, runs * n / med))
    head = f"{'case':34s} {'runs':>6s} {'T':>6s} {'median s':>10s} {'samples/s':>12s}"
    print(head)
    print("-" * len(head))
    for name, runs, n, med, thr in rows:
        print(f"{name:34s} {runs:6d} {n:6d} {med:10.4f} {thr:12.3e}")


if __name__ == "__main__":
    main()
