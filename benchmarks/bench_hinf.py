"""Benchmark: LMI model matching (problem (56)) against slycot SB10DD with gamma bisection.

Run ``/work/venv/bin/python benchmarks/bench_hinf.py``. For seeded random plants (open-loop
unstable, D != 0, diagonal first-order Q_r2, Q_uMC) of k_x in {3, 6, 10, 16} it prints the
median synthesis time of the LMI route (cpsdesign.resilient.synthesize_Q_r1) and of the
validated SB10DD bisection, the gamma gap (LMI - Riccati) / Riccati, and the time ratio;
then the robotino (56) end-to-end time. Medians over ``REPEATS`` runs.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from conftest import _robotino  # noqa: E402

from cpsdesign.factorization import coprime_factors  # noqa: E402
from cpsdesign.kalman import kalman_predictor, lq_gain  # noqa: E402
from cpsdesign.lmi import joint_realization, riccati_hinf_bisection  # noqa: E402
from cpsdesign.lti import block_diag, ss, ss_data  # noqa: E402
from cpsdesign.resilient import _H, gamma_theta_a, synthesize_Q_r1  # noqa: E402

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
    T2 = f.MN * _H(Q_r2, Q_uMC)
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


def main() -> None:
    print(f"{'k_x':>4} {'seed':>4} {'n_gen':>5} {'t_LMI[s]':>9} {'t_Ric[s]':>9} {'ratio':>7} "
          f"{'gamma_LMI':>12} {'gamma_Ric':>12} {'gap':>10}")
    for k_x in (3, 6, 10, 16):
        for seed in range(2):
            f, Q_r2, Q_uMC = plant(k_x, seed)
            try:
                t_l, d = med(lambda: synthesize_Q_r1(f, Q_r2, Q_uMC))
                g_l = d.gamma_r_y
            except Exception as exc:  # noqa: BLE001 -- report and continue
                t_l, g_l = float("nan"), float("nan")
                print(f"  LMI failed: {exc}")
            t_r, (ref, n_gen) = med(lambda: riccati(f, Q_r2, Q_uMC))
            g_r = ref.gamma if ref.gamma is not None else float("nan")
            gap = (g_l - g_r) / g_r if ref.gamma is not None else float("nan")
            print(f"{k_x:>4} {seed:>4} {n_gen:>5} {t_l:>9.3f} {t_r:>9.3f} {t_l / t_r:>7.1f} "
                  f"{g_l:>12.8f} {g_r:>12.8f} {gap:>10.2e}")
    r = _robotino()
    rec = r.modes["reconfigured"]
    t, d = med(lambda: synthesize_Q_r1(r.factors, rec["Q_r2"], rec["Q_uMC"]))
    print(f"robotino (56): median {t:.3f} s, gamma_r_y = {d.gamma_r_y:.8f}")


if __name__ == "__main__":
    main()
