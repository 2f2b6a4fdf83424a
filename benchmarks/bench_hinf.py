"""Benchmark: LMI model matching (problem (56)) against slycot SB10DD with gamma bisection.

Run ``python benchmarks/bench_hinf.py`` (from the repository root, installed environment;
``python benchmarks/bench_hinf.py 4,10,20`` for other k_x). It prints:

* the (56) table for seeded random plants (open-loop unstable, D != 0, diagonal first-order
  Q_r2, Q_uMC, k_u = k_y = 3) of k_x in :data:`K_X` (4 ... 40): the synthesis time of
  cpsdesign (cpsdesign.synthesis.resilient.synthesize_Q_r1, the whole call) with the default settings
  (``t_cps``) and with ``SolverSettings(large_route="lmi")`` (``t_lmi``: one centered SDP on
  joint realizations of 14 states or more, the engine before the central Riccati design), and
  of the validated SB10DD bisection (cpsdesign.synthesis.lmi.riccati_hinf_bisection: every controller's
  closed loop checked), the ratio cps/SB10DD, the gammas and the gaps (cpsdesign - SB10DD) /
  SB10DD of both routes, and where the default route's seconds went (its certificate:
  Clarabel's solve time, and the setup -- the Riccati level bisection, the DARE of the design
  and cvxpy's compilation); failures are named in the note column. Times are medians of 3
  runs up to k_x = 13 and single runs above; a route that took more than :data:`BUDGET`
  seconds is skipped for larger k_x;
* the growth exponent of each route's time in k_x (least-squares slope of log t on log k_x
  for k_x >= 10);
* the robotino reconfigured (56) synthesis alone, and the whole process
  ``cpsdesign synth designs/robotino.yaml -o <tmp> --force -q`` (subprocess, median of 5).

Times are wall-clock and depend on the machine's load. There is no output-feedback family:
``lmi.hinf_syn`` was removed (issue 14, item 3; docs/decisions.md, "The H-infinity engine").
"""

from __future__ import annotations

import os

from cpsdesign.threads import BLAS_THREAD_VARS, single_blas_thread

single_blas_thread()  # as the console script runs; before numpy loads

import shutil  # noqa: E402
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cpsdesign import read_bundle
from cpsdesign.lti.factorization import coprime_factors
from cpsdesign.lti.systems import block_diag, ss, ss_data
from cpsdesign.synthesis.kalman import kalman_predictor, lq_gain
from cpsdesign.synthesis.lmi import SolverSettings, joint_realization, riccati_hinf_bisection
from cpsdesign.synthesis.resilient import Q_uMC_loop, gamma_theta_a, synthesize_Q_r1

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


def synth_process_time(repeats: int = 5, blas_threads: str | None = None) -> float:
    """Median wall time of ``cpsdesign synth designs/robotino.yaml -o <tmp> --force -q``.

    ``blas_threads`` sets the BLAS/OpenMP thread variables of the process (default: the
    console script's 1).
    """
    exe = shutil.which("cpsdesign") or str(Path(sys.executable).with_name("cpsdesign"))
    env = dict(os.environ)
    for var in BLAS_THREAD_VARS:
        env.pop(var, None)
        if blas_threads is not None:
            env[var] = blas_threads
    ts = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            t = time.perf_counter()
            subprocess.run([exe, "synth", str(ROOT / "designs" / "robotino.yaml"), "-o",
                            str(Path(tmp) / "bundle"), "--force", "-q"], check=True,
                           capture_output=True, env=env)
            ts.append(time.perf_counter() - t)
    return statistics.median(ts)


#: k_x of the (56) table (issue 14: 4 ... 40).
K_X = (4, 6, 8, 10, 13, 16, 20, 24, 30, 40)
#: A route whose median exceeded this many seconds is not run for larger k_x (the old SDP
#: route grows like k_x^5; its k_x = 40 row would take many minutes).
BUDGET = 120.0


def repeats(k_x: int) -> int:
    """Median over 3 runs up to k_x = 13, one run above (bounded total time)."""
    return REPEATS if k_x <= 13 else 1


def timed(fn, n):
    ts, out = [], None
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def _cps(f, Q_r2, Q_uMC, k_x, route):
    """``(time, gamma, n_FI, clarabel seconds, setup seconds, note)`` of cpsdesign on one route."""
    settings = SolverSettings(large_route=route)
    try:
        t, d = timed(lambda: synthesize_Q_r1(f, Q_r2, Q_uMC, settings=settings), repeats(k_x))
    except Exception as exc:  # noqa: BLE001 -- report and continue
        return float("nan"), float("nan"), 0, float("nan"), float("nan"), f" {route} FAILED: {exc}"
    c = d.certificate
    return t, d.gamma_r_y, d.Q_r1.nstates, c.solve_time, c.setup_time, ""


def table_56(k_xs=K_X, seed: int = 0) -> list[tuple[int, float, float, float]]:
    """Print the (56) table; return ``(k_x, t_riccati_route, t_riccati_ref, t_lmi_route)`` rows.

    ``cps`` is the default (``large_route="riccati"``: the central DARE design from 14 states
    of the joint realization), ``lmi`` the same call with ``large_route="lmi"`` (one centered
    SDP there: the route before issue 14's change); below 14 states both are the SDP route.
    """
    print(f"{'k_x':>4} {'n_FI':>4} {'t_cps[s]':>9} {'t_lmi[s]':>9} {'t_Ric[s]':>9} {'cps/Ric':>7} "
          f"{'gamma_cps':>14} {'gamma_Ric':>14} {'gap':>10} {'gap_lmi':>10} {'clarabel':>8} "
          f"{'setup':>6}  note")
    rows, skip = [], {"riccati": False, "lmi": False, "ref": False}
    for k_x in k_xs:
        f, Q_r2, Q_uMC = plant(k_x, seed)
        res, note = {}, ""
        for route in ("riccati", "lmi"):
            if skip[route]:
                res[route] = (float("nan"),) * 2 + (0,) + (float("nan"),) * 2
                note += f" {route} skipped (> {BUDGET:g} s at a smaller k_x)"
                continue
            *r, n = _cps(f, Q_r2, Q_uMC, k_x, route)
            res[route], note = tuple(r), note + n
            skip[route] = not r[0] <= BUDGET
        t_r, g_r = float("nan"), float("nan")
        if skip["ref"]:
            note += f" SB10DD skipped (> {BUDGET:g} s at a smaller k_x)"
        else:
            t_r, (ref, _) = timed(lambda: riccati(f, Q_r2, Q_uMC), repeats(k_x))
            skip["ref"] = not t_r <= BUDGET
            if ref.gamma is None:
                note += " SB10DD FAILED (no validated design)"
            else:
                g_r = ref.gamma
        t_l, g_l, n_fi, t_solve, t_setup = res["riccati"]
        t_m, g_m = res["lmi"][:2]
        print(f"{k_x:>4} {n_fi:>4} {t_l:>9.3f} {t_m:>9.3f} {t_r:>9.3f} {t_l / t_r:>7.2f} "
              f"{g_l:>14.9f} {g_r:>14.9f} {(g_l - g_r) / g_r:>10.2e} {(g_m - g_r) / g_r:>10.2e} "
              f"{t_solve:>8.2f} {t_setup:>6.2f}  {note}", flush=True)
        rows.append((k_x, t_l, t_r, t_m))
    return rows


def growth_exponent(rows, col: int, k_min: int = 10) -> float:
    """Slope of ``log t`` against ``log k_x`` over the rows with ``k_x >= k_min`` (least squares)."""
    pts = [(np.log(r[0]), np.log(r[col])) for r in rows if r[0] >= k_min and np.isfinite(r[col])]
    if len(pts) < 2:
        return float("nan")
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def main() -> None:
    k_xs = tuple(int(k) for k in sys.argv[1].split(",")) if len(sys.argv) > 1 else K_X
    rows = table_56(k_xs)
    print(f"growth exponent (fit of log t on log k_x, k_x >= 10): cpsdesign "
          f"{growth_exponent(rows, 1):.2f}, cpsdesign large_route='lmi' "
          f"{growth_exponent(rows, 3):.2f}, SB10DD bisection {growth_exponent(rows, 2):.2f}")
    r = read_bundle(ROOT / "designs" / "golden" / "robotino")
    rec = r.modes["reconfigured"]
    t, d = med(lambda: synthesize_Q_r1(r.factors, rec.Q_r2, rec.Q_uMC))
    print(f"robotino (56) synthesis: median {t:.3f} s, gamma_r_y = {d.gamma_r_y:.9f} "
          "(validated SB10DD: 1.1880225)")
    print(f"robotino whole process (cpsdesign synth ... -q, median of 5): "
          f"{synth_process_time():.2f} s with one BLAS thread (the default), "
          f"{synth_process_time(blas_threads=str(os.cpu_count())):.2f} s with {os.cpu_count()}")


if __name__ == "__main__":
    main()
