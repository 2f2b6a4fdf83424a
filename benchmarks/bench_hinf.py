"""Benchmark: LMI model matching (problem (56)) against slycot SB10DD with gamma bisection.

Run ``python benchmarks/bench_hinf.py`` (from the repository root, installed environment). One table:

* for seeded random plants (open-loop unstable, D != 0, diagonal first-order Q_r2, Q_uMC,
  k_u = k_y = 3) of k_x in {3, 6, 10, 16}: the median synthesis time of the LMI route
  (cpsdesign.resilient.synthesize_Q_r1, the whole call), its gamma_r_y, the validated SB10DD
  bisection (cpsdesign.lmi.riccati_hinf_bisection: every controller's closed loop checked)
  with its median time, the gamma gap (LMI - Riccati) / Riccati and the time ratio.
  These plants *are* FTC problems (56) with diagonal first-order Q's; the k_x = 10 rows are
  the issue's speed target (<= 10 s) and are marked;
* the robotino reconfigured (56) synthesis alone;
* the whole process ``cpsdesign synth designs/robotino.yaml -o <tmp> --force -q``
  (subprocess, median of 5; target <= 3 s).

Times are wall-clock medians over ``REPEATS`` runs and depend on the machine's load.
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cpsdesign import read_bundle
from cpsdesign.factorization import coprime_factors
from cpsdesign.kalman import kalman_predictor, lq_gain
from cpsdesign.lmi import joint_realization, riccati_hinf_bisection
from cpsdesign.lti import block_diag, ss, ss_data
from cpsdesign.resilient import Q_uMC_loop, gamma_theta_a, synthesize_Q_r1

ROOT = Path(__file__).resolve().parents[1]

REPEATS = 3


def plant(k_x: int, seed: int):
    rng = np.random.default_rng(1000 * k_x + seed)
    dt, k_u, k_y = 0.1, 3, 3
    A = rng.standard_normal((k_x, k_x))
    A *= rng.uniform(1.02, 1.2) / max(abs(np.linalg.eigvals(A)))
    B, C = rng.standard_normal((k_x, k_u)), rng.standard_normal((k_y, k_x))
    D = 0.3 * rng.standard_normal((k_y, k_u))
    F = lq_gain(A, B, np.eye(k_x), np.eye(k_u))
    L = kalman_predictor(A, C, np.eye(k_x), 0.5 * np.eye(k_y)).L
    f = coprime_factors(A, B, C, D, F, L, dt)

    def diag(scale):
        return block_diag([ss([[rng.uniform(-0.8, 0.8)]], [[1.0]], [[scale * rng.uniform(0.5, 2)]],
                              [[scale * rng.uniform(0.2, 1.5)]], dt) for _ in range(3)])

    # small loop gain: |Q_uMC Q_r2| < 1 keeps (I - Q_uMC Q_r2)^{-1} stable
    Q_r2, Q_uMC = diag(1.0), diag(0.05)
    gamma_theta_a(Q_r2, Q_uMC)
    return f, Q_r2, Q_uMC


def riccati(f, Q_r2, Q_uMC):
    T2 = f.MN * Q_uMC_loop(Q_r2, Q_uMC)
    A, B, C, D = ss_data(joint_realization(f.T1, T2))
    n, m, q = A.shape[0], 3, 3
    P = ss(A, B, np.vstack([C, np.zeros((m, n))]),
           np.block([[D], [np.eye(m), np.zeros((m, q))]]), 0.1)
    return riccati_hinf_bisection(P, q, m), n


def med(fn):
    ts, out = [], None
    for _ in range(REPEATS):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def synth_process_time(repeats: int = 5) -> float:
    """Median wall time of ``cpsdesign synth designs/robotino.yaml -o <tmp> --force -q``."""
    exe = shutil.which("cpsdesign") or str(Path(sys.executable).with_name("cpsdesign"))
    ts = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            t = time.perf_counter()
            subprocess.run([exe, "synth", str(ROOT / "designs" / "robotino.yaml"), "-o",
                            str(Path(tmp) / "bundle"), "--force", "-q"], check=True,
                           capture_output=True)
            ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main() -> None:
    print(f"{'k_x':>4} {'seed':>4} {'n_FI':>4} {'n_gen':>5} {'t_LMI[s]':>9} {'t_Ric[s]':>9} "
          f"{'ratio':>7} {'gamma_LMI':>14} {'gamma_Ric':>14} {'gap':>10}  note")
    for k_x in (3, 6, 10, 16):
        for seed in range(2):
            f, Q_r2, Q_uMC = plant(k_x, seed)
            note = "FTC target <= 10 s" if k_x == 10 else ""
            try:
                t_l, d = med(lambda: synthesize_Q_r1(f, Q_r2, Q_uMC))
                g_l, n_fi = d.gamma_r_y, d.Q_r1.nstates
            except Exception as exc:  # noqa: BLE001 -- report and continue
                t_l, g_l, n_fi = float("nan"), float("nan"), 0
                note += f" LMI failed: {exc}"
            t_r, (ref, n_gen) = med(lambda: riccati(f, Q_r2, Q_uMC))
            g_r = ref.gamma if ref.gamma is not None else float("nan")
            gap = (g_l - g_r) / g_r if ref.gamma is not None else float("nan")
            if ref.gamma is None:
                note += " (no validated SB10DD design)"
            print(f"{k_x:>4} {seed:>4} {n_fi:>4} {n_gen:>5} {t_l:>9.3f} {t_r:>9.3f} "
                  f"{t_l / t_r:>7.2f} {g_l:>14.9f} {g_r:>14.9f} {gap:>10.2e}  {note}")
    r = read_bundle(ROOT / "designs" / "golden" / "robotino")
    rec = r.modes["reconfigured"]
    t, d = med(lambda: synthesize_Q_r1(r.factors, rec.Q_r2, rec.Q_uMC))
    print(f"robotino (56) synthesis: median {t:.3f} s, gamma_r_y = {d.gamma_r_y:.9f} "
          "(validated SB10DD: 1.1880225)")
    print(f"robotino whole process (cpsdesign synth ... -q, median of 5): "
          f"{synth_process_time():.2f} s (target <= 3 s)")


if __name__ == "__main__":
    main()
