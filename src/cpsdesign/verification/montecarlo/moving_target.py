"""Suite ``moving_target``: the moving-target defense of Theorem ``th1`` simulated against the nominal loop.

Arms (same noise per batch, :mod:`cpsdesign.simulation.moving_target`, exact parallel banks): the nominal plant side
and the switched one, each attack-free and attacked. The mode sequence is the design's switching rule with the
stated test seed :data:`MTD_TEST_SEED` (a deployment reads its own secret seed, ``docs/moving-target.md``).
The attacked arms carry the stealthy suite's attacks designed on the nominal loop: the additive
``a_ryu = -Q_r2 a_uMC`` over ``scenarios.stealthy.additive`` and the multiplicative
``r_yu^a = Pi_a (r_yu - zeta_hat) + zeta_hat`` (``eq-sa-de``) over ``scenarios.stealthy.multiplicative``, each
run's ``zeta_hat`` eavesdropped from the signal it sees over ``scenarios.stealthy.eavesdrop``. For the Kalman
design of ``eq-sa-de1`` the static ``Pi_a = U`` is used: its LTI limit for the paper's recursion (``W_Pi = 0``)
and ``U = -I`` (:mod:`.channel_law`); other ``U`` or ``W_Pi`` are approximated so (the switched simulator takes
one static channel gain for all runs).

Claims:

* ``moving_target.exact`` -- attack-free, the switched loop's ``y, u, u_MC, r_yu`` and the regular
  detector's residual equal the nominal loop's within ``MOVING_TARGET_RTOL`` of their peak.
* ``moving_target.far`` -- the regular detector's false-alarm rate under switching is ``alpha`` (binomial).
* ``moving_target.additive.static`` / ``.switched`` -- the additive stealthy attack: without switching the
  residual is the attack-free one (rate ``alpha``); with switching it carries the signature
  ``R d``, ``d_k = Q_r2 (V_0,i_k - I) a_uMC`` (``R`` the regular detector's innovation filter), so the predicted
  per-sample alarm probabilities are those of ``N(R d_k, I)`` (:mod:`.detection`).
* ``moving_target.multiplicative`` -- switching does not make the multiplicative attack less visible to the
  regular detector (one-sided test of the per-run rate differences, switched minus static,
  :func:`cpsdesign.verification.stats.mean_test`: a t-test where they vary, Hoeffding's exact bound for one run
  or all-equal differences).
* ``moving_target.identification`` -- the attacker's estimate ``zeta_hat`` of ``eq-sa-de`` goes stale: the
  squared Mahalanobis distance (``Sigma_ryu^-1``) between the sent signal's mean over the eavesdrop window and
  over the multiplicative attack's window. Switching's bias (noise-free arms, deterministic) must be at least
  :data:`STALE_FACTOR` times the attacker's expected statistical error without switching (exact, from the
  stationary autocovariances of the nominal sent signal); the Monte Carlo medians of both arms are reported. With a
  zero ``scenarios.reference`` the claim is not applicable (the noise-free loop is at rest and the sent signal's
  mean is zero in every mode) and passes on the stated comparison ``peak |reference| <= 0``.

:data:`STATION` says how the simulated MC station reconstructs ``r_yu`` (``"tracking"``: with the active mode's
filters); the tests set ``"nominal"`` to check that a wrong reconstruction fails the suite.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl

from ...lti.systems import Array, lsim, ss, static_gain, stationary_autocovariances
from ...lti.timegrid import interval_mask
from ...lti.tolerances import MOVING_TARGET_RTOL
from ...simulation import Scenario
from ...simulation.attacks import Eavesdrop, MultiplicativeAttack, StealthyAdditiveAttack, sample_index
from ...simulation.moving_target import NOMINAL, moving_target_loop, simulate_moving_target
from .. import stats
from ..claims import Claim, claim_ge, claim_le, statistical_claim
from .batches import batch_seed, batches
from .context import Context
from .detection import alarm_probabilities, rate_claim
from .signals import SpecSignal, deterministic

__all__ = ["MTD_TEST_SEED", "MovingTargetTraces", "STALE_FACTOR", "STATION", "moving_target_suite",
           "moving_target_traces", "switching_sequence"]

#: The switching seed ``verify`` uses (a deployment's seed is its secret, read from ``seed_source``).
MTD_TEST_SEED = 20240613
#: ``moving_target.identification`` passes when switching's bias of ``zeta_hat`` is this many times the attacker's
#: expected statistical error.
STALE_FACTOR = 2.0
#: How the simulated MC station reconstructs ``r_yu`` (module docstring).
STATION = "tracking"
SIGNALS = ("y", "u", "u_MC", "r_yu", "r")


def switching_sequence(ctx: Context, n_steps: int) -> np.ndarray:
    """The test mode sequence: the design's rule with :data:`MTD_TEST_SEED`."""
    mt = ctx.moving_target
    return mt.switching.sequence(mt.kappa, n_steps, MTD_TEST_SEED)


def _attacks(ctx: Context, data, m):
    c = ctx.cases.stealthy
    add = c.additive
    Pi = c.Pi if c.kalman is None else c.kalman.U
    return (MultiplicativeAttack(*c.multiplicative, data.zeta_hat, Pi),
            StealthyAdditiveAttack(SpecSignal(add.signal, sample_index(add.start, ctx.dt)), m.Q_r2, add.start, add.end))


def _simulate(ctx: Context, seq: np.ndarray, first_batch: bool = False) -> dict[str, np.ndarray]:
    d, c = ctx.design, ctx.cases.stealthy
    m = d.modes[ctx.cases.nominal]
    cfg = ctx.modified([ctx.cases.nominal])
    scen = ctx.scenario(c.duration)
    spy, late = Eavesdrop(*c.eavesdrop), Eavesdrop(*c.multiplicative)
    out: dict[str, list] = {}
    for b, n in batches(ctx.runs):
        seed = batch_seed(ctx.runner.seed, "moving_target", b)
        for arm, modes in (("static", None), ("switched", seq)):
            free = simulate_moving_target(cfg, ctx.moving_target, scen, runs=n, seed=seed, modes=modes,
                                          station=STATION)
            data = spy.collect(free.t, free.r_yu_i)
            later = late.collect(free.t, free.r_yu_i)
            dz = data.zeta_hat - later.zeta_hat
            out.setdefault(f"stale.{arm}", []).append(np.einsum("ri,rij,rj->r", dz, np.linalg.inv(data.Sigma_hat), dz))
            hit = simulate_moving_target(cfg, ctx.moving_target, Scenario(scen.duration, scen.v_bar,
                                         attacks=_attacks(ctx, data, m)), runs=n, seed=seed, modes=modes,
                                         station=STATION)
            out.setdefault(f"J.{arm}", []).append(free.J)
            out.setdefault(f"Ja.{arm}", []).append(hit.J)
            for s in SIGNALS:
                out.setdefault(f"{s}.{arm}", []).append(getattr(free, s))
            ctx.runner.progress.add(2 * n * free.t.size, "moving-target defense")
        if first_batch:
            break
    return {k: np.concatenate(v) for k, v in out.items()}


def _exact(res) -> Claim:
    dev = max(float(np.abs(res[f"{s}.switched"] - res[f"{s}.static"]).max() / np.abs(res[f"{s}.static"]).max())
              for s in SIGNALS)
    return claim_le("moving_target.exact", "scenario", "attack-free: switched loop vs nominal loop, max |difference| "
                    "of y, u, u_MC, r_yu and the regular residual relative to their peak (th1, parallel banks)",
                    dev, MOVING_TARGET_RTOL)


def _signature(ctx: Context, seq: np.ndarray, n: int) -> np.ndarray:
    """``R d`` with ``d_k = Q_r2 (V_0,i_k - I) a_uMC`` (every filter from zero state, exact parallel banks)."""
    d = ctx.design
    m = d.modes[ctx.cases.nominal]
    a_u = deterministic(ctx.cases.stealthy.additive, ctx.dt, n)
    I_u = static_gain(np.eye(d.plant.n_u), ctx.dt)
    per_mode = np.stack([lsim(m.Q_r2 * (mode.V_0i - I_u), a_u) for mode in ctx.moving_target.modes])
    dk = per_mode[seq, np.arange(n)]
    return lsim(m.attack.R, dk)


def moving_target_suite(ctx: Context) -> list[Claim]:
    """Claims of the moving-target suite (module docstring); none without ``design.moving_target``."""
    d = ctx.design
    if d.moving_target is None:
        return []
    c = ctx.cases.stealthy
    m = d.modes[ctx.cases.nominal]
    n = ctx.n_steps(c.duration)
    seq = switching_sequence(ctx, n)
    res = _simulate(ctx, seq)
    thr, alpha = m.attack.threshold, m.attack.far
    burn = ctx.cases.burn_in
    k0, k1 = sample_index(c.additive.start, ctx.dt), min(sample_index(c.additive.end, ctx.dt), n)
    sig = _signature(ctx, seq, n)
    claims = [_exact(res),
              rate_claim("moving_target.far", "statistical", f"attack-free under switching (test seed {MTD_TEST_SEED}, "
                         f"kappa = {ctx.moving_target.kappa}): false-alarm rate of the regular detector after the "
                         f"burn-in", res["J.switched"] > thr, np.full(n, alpha), burn, n),
              rate_claim("moving_target.additive.static", "scenario", "additive stealthy attack a_ryu = -Q_r2 a_uMC "
                         "without switching: invisible (rate alpha)", res["Ja.static"] > thr, np.full(n, alpha), k0, k1),
              rate_claim("moving_target.additive.switched", "scenario", "the same attack under switching: signature "
                         "R Q_r2 (V_0i - I) a_uMC", res["Ja.switched"] > thr, alarm_probabilities(thr, sig), k0, k1)]
    claims.append(_multiplicative(ctx, res, n, thr))
    claims.append(_identification(ctx, res, seq))
    return claims


def _multiplicative(ctx: Context, res, n: int, thr: float) -> Claim:
    c = ctx.cases.stealthy
    a, b = sample_index(c.multiplicative[0], ctx.dt), min(sample_index(c.multiplicative[1], ctx.dt), n)
    r_static = (res["Ja.static"][:, a:b] > thr).mean(axis=1)
    r_sw = (res["Ja.switched"][:, a:b] > thr).mean(axis=1)
    diff = r_sw - r_static
    pv = stats.mean_test(diff, 0.0, -1.0, 1.0, alternative="less")
    k = int((res["Ja.switched"][:, a:b] > thr).sum())
    return statistical_claim("moving_target.multiplicative", "scenario",
                             f"multiplicative attack (eq-sa-de, zeta_hat eavesdropped): regular detector's rate "
                             f"{r_sw.mean():.4g} with switching vs {r_static.mean():.4g} without (mean over "
                             f"{diff.size} runs; one-sided test that switching lowers it: t-test, or Hoeffding's bound for one run or "
                             "equal differences)",
                             float(r_sw.mean()), float(r_static.mean()), pv, k=k, n=int(r_sw.size * (b - a)))


def _window_means(ctx: Context, t: Array, r: Array, windows) -> list[Array]:
    return [Eavesdrop(*w).collect(t, r).zeta_hat for w in windows]


def _expected_error(ctx: Context, windows) -> tuple[float, Array]:
    """``E[(zeta_1 - zeta_2)^T Sigma^-1 (zeta_1 - zeta_2)]`` of the two windows' sample means of the nominal sent signal
    (stationary autocovariances of its noise part, :func:`cpsdesign.lti.systems.stationary_autocovariances`) and ``Sigma``."""
    d = ctx.design
    p = d.plant
    sys = moving_target_loop(ctx.modified([ctx.cases.nominal]), ctx.moving_target, NOMINAL)
    rows, nw = sys.outputs["r_yu_i"], p.n_x + p.n_y
    G = ss(sys.A, sys.B[:, :nw], sys.C[rows], sys.D[rows, :nw], ctx.dt)
    ks = [np.flatnonzero(interval_mask(a, b, ctx.dt, 10 ** 7)) for a, b in windows]
    lag = int(ks[1][-1] - ks[0][0])
    R = stationary_autocovariances(G, sl.block_diag(p.Sigma_w, p.Sigma_nu), lag)

    def cov(ka, kb):  # Cov(mean over ka, mean over kb)
        diff = kb[None, :] - ka[:, None]
        Rl = np.where(diff[..., None, None] >= 0, R[np.abs(diff)], np.swapaxes(R[np.abs(diff)], -1, -2))
        return Rl.sum(axis=(0, 1)) / (ka.size * kb.size)

    C12 = cov(ks[0], ks[1])
    V = cov(ks[0], ks[0]) + cov(ks[1], ks[1]) - C12 - C12.T
    return float(np.trace(np.linalg.solve(R[0], V))), R[0]


def _identification(ctx: Context, res, seq: np.ndarray) -> Claim:
    """Switching's bias of ``zeta_hat`` (noise-free arms) against the attacker's expected statistical error.

    Not applicable with a zero reference: the noise-free loop is then at rest, the sent signal's mean is zero in
    every mode (switching moves ``Q_r2 (V_0i - I) u_MC``, whose mean is zero with ``u_MC``'s), so there is no bias
    to measure; the claim passes on that stated comparison (the reference's peak ``0 <= 0``) and says so."""
    c = ctx.cases.stealthy
    d = ctx.design
    ref = float(np.max(np.abs(ctx.cases.reference))) if np.size(ctx.cases.reference) else 0.0
    if ref == 0.0:
        return claim_le("moving_target.identification", "scenario",
                        "eq-sa-de's zeta_hat goes stale: not applicable (scenarios.reference is zero: the noise-free "
                        "loop is at rest, the sent signal's mean is zero in every mode and switching cannot bias the "
                        "attacker's estimate of it; give a nonzero scenarios.reference to test it); peak |reference|",
                        ref, 0.0)
    windows = (c.eavesdrop, c.multiplicative)
    expected, Sigma = _expected_error(ctx, windows)
    cfg = ctx.modified([ctx.cases.nominal])
    quiet = Scenario(c.duration, ctx.cases.reference, noise=False)
    bias = {}
    for arm, modes in (("static", None), ("switched", seq)):
        r = simulate_moving_target(cfg, ctx.moving_target, quiet, runs=1, modes=modes, station=STATION)
        z1, z2 = _window_means(ctx, r.t, r.r_yu_i, windows)
        dz = (z1 - z2)[0]
        bias[arm] = float(dz @ np.linalg.solve(Sigma, dz))
    ratio = bias["switched"] / expected
    s, t = float(np.median(res["stale.switched"])), float(np.median(res["stale.static"]))
    return claim_ge("moving_target.identification", "scenario",
                    f"eq-sa-de's zeta_hat goes stale: squared Mahalanobis distance (Sigma_ryu^-1) between the mean of "
                    f"the sent signal over the eavesdrop window and over the attack window; switching's bias "
                    f"{bias['switched']:.4g} (noise-free; without switching {bias['static']:.3g}) vs the attacker's "
                    f"expected statistical error {expected:.4g} (stationary autocovariances); Monte Carlo medians "
                    f"{s:.4g} with switching, {t:.4g} without (ratio bias / expected error)", ratio, STALE_FACTOR)


@dataclass(frozen=True, eq=False)
class MovingTargetTraces:
    """The suite's first batch for the report's figure: ``t``, the test mode sequence ``modes``, the regular
    detector's ``J`` under the attacks without / with switching ``(runs, T)``, its threshold, the predicted per-sample
    alarm probability under switching over the additive attack (NaN elsewhere), the attack-free outputs ``y``
    without / with switching ``(runs, T, n_y)`` and the intervals ``(label, t0, t1)`` of eavesdropping and attacks."""

    t: Array
    modes: Array
    J_static: Array
    J_switched: Array
    threshold: float
    alpha: float
    predicted: Array
    y_static: Array
    y_switched: Array
    intervals: tuple[tuple[str, float, float], ...]


def moving_target_traces(ctx: Context) -> MovingTargetTraces:
    """The first batch of the suite's own runs (same seed and arms as its claims)."""
    c = ctx.cases.stealthy
    m = ctx.design.modes[ctx.cases.nominal]
    n = ctx.n_steps(c.duration)
    seq = switching_sequence(ctx, n)
    res = _simulate(ctx, seq, first_batch=True)
    k0, k1 = sample_index(c.additive.start, ctx.dt), min(sample_index(c.additive.end, ctx.dt), n)
    pred = np.full(n, np.nan)
    pred[k0:k1] = alarm_probabilities(m.attack.threshold, _signature(ctx, seq, n))[k0:k1]
    return MovingTargetTraces(np.arange(n, dtype=np.float64) * ctx.dt, seq, res["Ja.static"], res["Ja.switched"],
                              m.attack.threshold,
                              m.attack.far, pred, res["y.static"], res["y.switched"],
                              (("eavesdrop", *c.eavesdrop), ("multiplicative", *c.multiplicative),
                               ("additive", c.additive.start, c.additive.end)))

