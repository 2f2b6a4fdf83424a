"""False-alarm rates of every detector of every mode, measured in the attack- and fault-free closed loop.

Each mode runs alone from ``t = 0``; statistics start after the burn-in. Under ``H0`` every
whitened residual is ``N(0, I)`` white (``eq-observer-ka``, Theorem ``th6``, ``eq-PFD3``), so the
alarms of a chi-square detector are independent Bernoulli(``alpha``) trials: the count over at
least :data:`FAR_MIN_SAMPLES` samples is tested exactly (binomial). The GLR test is counted on
non-overlapping windows, also independent. The switch-off test's attack-free windows of
``s + 1`` samples are counted on non-overlapping windows against ``Pr(chi2((s+1) k_y) < c)``
(``eq16-19`` with ``eta_bar = 0``), under both threshold conventions, so the user sees the
consequence of the convention. ``verify(far_samples=N)`` asks for at least ``N`` samples per
detector instead (:func:`far_layout`): the runs are independent seeded batches, so on a cluster
they are simulated as separate tasks and the alarm counts add up exactly.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.stats as st

from ... import detectors as det
from ...simulation import PostFilter
from .. import stats
from ..claims import Claim, claim_failed, statistical_claim
from .context import Context

#: Samples per chi-square detector (whatever the number of runs).
FAR_MIN_SAMPLES = 100_000
#: With more samples per detector asked for (``far_samples``), runs are added so that no run is longer
#: than this (a batch of 100 runs then holds at most 10^6 samples per signal).
FAR_RUN_SAMPLES = 10_000
#: Non-overlapping GLR windows per mode, and draws of the GLR null law that predict their rate.
GLR_FAR_WINDOWS = 10_000
GLR_MODEL_SAMPLES = 1_000_000


def _rate(id_: str, what: str, k: int, n: int, alpha: float) -> Claim:
    if n <= 0:
        return claim_failed(id_, "statistical", f"{what}: no samples")
    lo, hi = stats.clopper_pearson(k, n, 0.01).lower, stats.clopper_pearson(k, n, 0.01).upper
    return statistical_claim(id_, "statistical", f"{what}: {k} alarms in {n} samples (rate {k / n:.5g}, 99% CI "
                             f"[{lo:.5g}, {hi:.5g}]), predicted {alpha:.5g}", k / n, alpha,
                             stats.binomial_test(int(k), int(n), float(alpha)), k=int(k), n=int(n))


def _sq(x: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", x, x)


def far_layout(runs: int, far_samples: int | None) -> tuple[int, int]:
    """``(runs, samples per run)`` of the false-alarm arms: at least :data:`FAR_MIN_SAMPLES` samples
    over ``runs`` runs (``far_samples`` ``None``), or at least ``far_samples`` over at least ``runs``
    runs of at most :data:`FAR_RUN_SAMPLES` samples each."""
    if far_samples is None:
        return runs, int(math.ceil(FAR_MIN_SAMPLES / runs))
    runs = max(runs, int(math.ceil(far_samples / FAR_RUN_SAMPLES)))
    return runs, int(math.ceil(far_samples / runs))


def far_suite(ctx: Context) -> list[Claim]:
    """False-alarm claims of every mode (module docstring)."""
    d = ctx.design
    claims: list[Claim] = []
    burn = ctx.cases.burn_in
    runs, n1 = far_layout(ctx.runs, ctx.far_samples)
    fault_done = False
    for name, m in d.modes.items():
        claims += _mode_far(ctx, name, burn, runs, n1, record_fault=not fault_done)
        fault_done = True
        if m.stealthy_additive is not None and m.stealthy_multiplicative is not None:
            claims += _stealthy_far(ctx, name, burn, runs, n1)
    return claims


def _mode_far(ctx: Context, name: str, burn: int, runs: int, n1: int, record_fault: bool) -> list[Claim]:
    d = ctx.design
    m = d.modes[name]
    b, t = m.switch_off.bounds, m.switch_off.threshold
    win = b.s + 1
    convs = {c: (t.r2_threshold if c == t.convention else
                 det.switch_off_threshold(t.L_l, t.L_u, b.s, d.plant.n_y, t.far, c).r2_threshold)
             for c in det.CONVENTIONS}
    # Every run holds at least one switch-off window: with many runs (or a small far_samples) n1 can be below
    # s + 1, which left the switch-off claims without any sample.
    n1 = max(n1, win)
    job = ctx.job(ctx.modified([name]), ctx.scenario((burn + n1) * ctx.dt), ("r_y",) if record_fault else ())

    def reduce(res):
        r = res[0]
        J = r.J[name][:, burn:]
        post = r.post[name][:, burn:]
        nw = post.shape[1] // win
        rho2 = _sq(post[:, :nw * win]).reshape(post.shape[0], nw, win).sum(-1)
        out = {"attack": np.array([[np.count_nonzero(J > m.attack.threshold), J.size]])}
        for c, thr in convs.items():
            out[f"so.{c}"] = np.array([[np.count_nonzero(rho2 < thr), rho2.size]])
        if r.J_rel is not None:
            Jr = r.J_rel[:, burn:]
            out["fault"] = np.array([[np.count_nonzero(Jr > d.fault_detector.threshold), Jr.size]])
        return out

    tot = {k: v.sum(axis=0) for k, v in ctx.runner.run(f"far.{name}", [job], runs, reduce,
                                                        f"false-alarm rates ({name})").items()}
    claims = []
    if "fault" in tot:
        k, n = tot["fault"]
        claims.append(_rate("far.fault", "false-alarm rate of J_rel (eq15-55a), attack- and fault-free",
                            k, n, d.fault_detector.far))
    k, n = tot["attack"]
    claims.append(_rate(f"far.attack.{name}", f"false-alarm rate of the attack detector ({name}, Algorithm 1)",
                        k, n, m.attack.far))
    dof = win * d.plant.n_y
    for c, thr in convs.items():
        k, n = tot[f"so.{c}"]
        claims.append(_rate(f"switch_off.power.{name}.{c}",
                            f"'{c}' convention (rho^2 < {thr:.6g}): attack-free windows of s+1 = {win} samples "
                            f"declared 'switched off' vs Pr(chi2({dof}) < c) (eq16-19)", int(k), int(n),
                            float(st.chi2.cdf(thr, dof))))
    return claims


def _stealthy_far(ctx: Context, name: str, burn: int, runs: int, n1: int) -> list[Claim]:
    sa, sm = ctx.stealthy_additive(name), ctx.stealthy_multiplicative(name)
    N = sm.window
    n2 = max(n1, int(math.ceil(GLR_FAR_WINDOWS / runs)) * N)
    cfg = ctx.modified([name], Psi=True, own_posts=False,
                       post_filters=(PostFilter("pdd", sa.post_filter, name, "pdd"),))
    job = ctx.job(cfg, ctx.scenario((burn + n2) * ctx.dt, psi_events=((0.0, True),)), ())

    def reduce(res):
        z = res[0].post["pdd"][:, burn:]
        Ja = _sq(z[:, :n1])
        nw = z.shape[1] // N
        G = det.glr_statistic(z[:, :nw * N].reshape(z.shape[0], nw, N, z.shape[-1]))
        return {"sa": np.array([[np.count_nonzero(Ja > sa.threshold), Ja.size]]),
                "glr": np.array([[np.count_nonzero(G > sm.threshold), G.size]])}

    tot = {k: v.sum(axis=0) for k, v in ctx.runner.run(f"far.pdd.{name}", [job], runs, reduce,
                                                        f"false-alarm rates, stealthy detectors ({name})").items()}
    k, n = tot["sa"]
    return [_rate(f"far.stealthy_additive.{name}", f"false-alarm rate of the additive stealthy chi2 test ({name}, "
                  "eq-PFD3)", k, n, sa.far),
            _glr_rate(ctx, name, *tot["glr"])]


@functools.lru_cache(maxsize=32)
def glr_null_exceedances(k: int, window: int, threshold: float, seed: int, samples: int) -> int:
    """Exceedances of ``threshold`` among ``samples`` draws of the GLR null law (seeded; cached)."""
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 4729, window])
    J = det.glr_null_samples_wishart(k, window, samples, rng)
    return int(np.count_nonzero(J > threshold))


def _glr_rate(ctx: Context, name: str, k: int, n: int) -> Claim:
    """GLR window alarms vs the exact null law at the stored threshold, by an independent Monte Carlo.

    The stored threshold is a Monte Carlo quantile, so its false-alarm rate differs from the
    nominal ``alpha`` by the calibration error; the prediction is the rate at that threshold,
    from :data:`GLR_MODEL_SAMPLES` draws of the null law (``N Sigma_hat ~ Wishart_k(N, I)``),
    compared with Fisher's exact test.
    """
    sm = ctx.stealthy_multiplicative(name)
    k_model = glr_null_exceedances(ctx.design.plant.n_y, sm.window, sm.threshold, ctx.runner.seed,
                                   GLR_MODEL_SAMPLES)
    pv = stats.two_proportion_test(int(k), int(n), k_model, GLR_MODEL_SAMPLES)
    return statistical_claim(f"far.stealthy_multiplicative.{name}", "statistical",
                             f"false-alarm rate of the GLR test per non-overlapping window of {sm.window} ({name}, "
                             f"eq-PFD2): {k} alarms in {n} windows (rate {k / n:.5g}); the null law gives "
                             f"{k_model / GLR_MODEL_SAMPLES:.5g} at the stored threshold {sm.threshold:.6g} "
                             f"(nominal {sm.calibration.far:g}; Fisher's exact test)",
                             k / n, k_model / GLR_MODEL_SAMPLES, pv, k=int(k), n=int(n))
