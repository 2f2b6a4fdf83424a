"""The GLR test's law under a multiplicative attack with ``Psi`` on: the attacked ``r_PDD`` model, simulated alone.

**Attacked residual** (derived here). With ``Psi`` on (``eq16-32``, ``eq16-32a``) the plant side sends
``r_yu = Q_r1 r_y + Q_r2 r_u + Psi [u; y]`` and applies ``r_u = u_MC - Q_uMC Psi [u; y]``; the MC station
forms ``u_MC = Q_uMC (r_yu^a - Q_r2 v) + v`` and ``r_PDD^a = r_yu^a - (Q_r2 + Q_Psi) v`` (``eq-PFD2``).
Writing the channel as ``r_yu^a = r_yu + a`` the ``Psi`` terms cancel in ``r_u``:
``r_u = v + W Q_uMC (Q_r1 r_y + a)``, ``W = (I - Q_uMC Q_r2)^{-1}``, so with ``[u; y] = [M; N] r_u +
[-Y_hat; X_hat] r_y`` (``eq16-20``)::

    r_yu = Gamma r_y + G_a a + G_v v,   G_a = (Q_r2 + Q_Psi) W Q_uMC,   G_v = Q_r2 + Q_Psi,

with ``Gamma`` of ``eq-PFD3`` (attack-free ``r_PDD = Gamma r_y``). The multiplicative attack
``r_yu^a = Pi_a (r_yu - zeta_hat) + zeta_hat`` (``eq-sa-de``; ``Pi_a(z)`` static or the LTI limit of the
attacker's Kalman design, :mod:`.channel_law`) is ``a = (Pi_a - I) r_yu + (I - Pi_a) zeta_hat``, hence::

    r_yu     = S (Gamma r_y + G_a (I - Pi_a) zeta_hat + G_v v),   S = (I - G_a (Pi_a - I))^{-1},
    r_PDD^a  = Pi_a r_yu + (I - Pi_a) zeta_hat - G_v v,

and the whitened ``r_bar_PDD = R_PDD r_PDD^a`` is Gaussian: ``G_s r_y`` with ``G_s = R_PDD Pi_a S Gamma``
plus, per run, the DC mean of the constant terms. Unlike the regular detector's case (``Psi`` off), the
``Psi`` terms do not cancel in the attacked loop: ``Pi_a`` acts on ``Psi [u; y]`` as well.

**The GLR law.** The GLR statistic (:func:`cpsdesign.detectors.sliding_glr`) of a window of a coloured
Gaussian process with a mean has no closed-form law, so the model above is simulated alone
(:func:`cpsdesign.lti.systems.lsim` of ``G_s`` on seeded ``r_y ~ N(0, Sigma_ry)``, plus the mean) and its window
alarm rate compared per run with the closed-loop simulator's: a route that shares only the design's
systems with the simulator, not its step equations. The model reproduces the closed loop's window layout
(one stretch per attack phase), so under the model a run's measured and modelled rates are identically
distributed and their difference is symmetric: the comparison is an exact sign-flip test
(:func:`cpsdesign.verification.stats.sign_flip_test`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import control as ct
import numpy as np
from numpy.typing import NDArray

from ...detectors import sliding_glr
from ...errors import SimulationError
from ...lti.systems import Array, freqresp, inv_I_minus, lsim, psd_sqrt, settle_samples, spectral_radius, ss_data
from ...lti.timegrid import step_series
from ...simulation import psi_events
from ...simulation.attacks import sample_index
from .arms import multiplicative_channels
from .batches import batch_seed
from .cases import SETTLE_DECAY
from .context import Context

__all__ = ["AttackedPDD", "GLRComparison", "attacked_pdd", "glr_comparison", "model_glr_rates"]


@dataclass(frozen=True, eq=False)
class AttackedPDD:
    """The whitened ``r_PDD`` of the attacked loop, per run (module docstring).

    Attributes
    ----------
    G_s : list of control.StateSpace
        Per run, ``r_y -> r_bar_PDD`` (``R_PDD Pi_a S Gamma``).
    mean : (runs, n_y) array
        Per run, the stationary mean of ``r_bar_PDD``.
    settle : int
        Samples after which every mode of every ``G_s`` has decayed by the suite's settling decay.
    """

    G_s: list
    mean: Array
    settle: int


def _dc(sys: ct.StateSpace) -> Array:
    return np.real(freqresp(sys, np.array([1.0]))[0])


def attacked_pdd(md, channels: Sequence[tuple[ct.StateSpace, ct.StateSpace]], zeta_hat: Array, v: Array,
                 decay: float) -> AttackedPDD:
    """The attacked ``r_PDD`` model of mode design ``md`` for each run's ``(Pi_a, I - Pi_a)`` (module docstring).

    Parameters
    ----------
    md : cpsdesign.synthesis.pipeline.ModeDesign
        A mode with the stealthy-attack detectors.
    channels : sequence of (control.StateSpace, control.StateSpace)
        Per run, ``Pi_a(z)`` and ``I - Pi_a(z)`` (``n_y x n_y``).
    zeta_hat : (runs, n_y) array
        Each run's eavesdropped mean.
    v : (n_y,) array
        The MC station's (constant) reference ``v``.
    decay : float
        Settling decay of :func:`cpsdesign.lti.systems.settle_samples`.

    Raises
    ------
    SimulationError
        If the attacked loop is unstable in a run (no stationary law).
    """
    pdd = md.stealthy_additive.pdd
    R, Gamma = pdd.post_filter, pdd.Gamma
    G_v = ct.parallel(md.Q_r2, pdd.Q_Psi)
    G_a = ct.series(md.Q_uMC, md.objective_theta_a, G_v)
    Rd, Gad, Gvd = _dc(R), _dc(G_a), _dc(G_v)
    systems, means, built = [], [], {}
    for (Pi, I_Pi), zeta in zip(channels, zeta_hat):
        key = (id(Pi), id(I_Pi))
        if key not in built:  # runs sharing one channel (a static Pi_a) share one system
            S = inv_I_minus(ct.series(-I_Pi, G_a))
            rho = spectral_radius(ss_data(S)[0]) if ss_data(S)[0].size else 0.0
            if rho >= 1.0:
                raise SimulationError(f"the loop under the multiplicative attack is unstable with Psi on (spectral "
                                      f"radius {rho:.6g}): the GLR test has no stationary law")
            built[key] = (ct.series(Gamma, S, Pi, R), _dc(Pi), _dc(I_Pi), _dc(S))
        G_s, Pid, IPd, Sd = built[key]
        systems.append(G_s)
        r_pdd = Pid @ Sd @ (Gad @ IPd @ zeta + Gvd @ v) + IPd @ zeta - Gvd @ v
        means.append(Rd @ r_pdd)
    return AttackedPDD(systems, np.array(means), settle_samples(list({id(G): G for G in systems}.values()), decay))


def model_glr_rates(law: AttackedPDD, Sigma_ry: Array, window: int, threshold: float, segments: Sequence[int] | NDArray[np.int_],
                    rng: np.random.Generator) -> Array:
    """Per run, the fraction of the model's GLR windows that alarm, with the window layout of the closed loop.

    ``segments`` are the numbers of consecutive windows of each stretch the closed loop is measured on (one
    per attack phase). Each stretch of each run is simulated on its own: ``G_s`` from zero state on white
    ``r_y ~ N(0, Sigma_ry)`` for ``law.settle`` samples of burn-in, then ``window - 1 + L`` samples, plus the
    run's mean. The closed loop's stretches lie in phases far apart compared with the loop's settling, so
    under the model its per-run rate has the law of this one (the paired comparison is then symmetric).
    Runs that share one ``G_s`` are simulated together.
    """
    n_y = Sigma_ry.shape[0]
    L = psd_sqrt(Sigma_ry)
    runs = len(law.G_s)
    alarms = np.zeros(runs)
    groups: dict[int, list[int]] = {}
    for r, G in enumerate(law.G_s):
        groups.setdefault(id(G), []).append(r)
    for idx in groups.values():
        G = law.G_s[idx[0]]
        for n_windows in segments:
            T = law.settle + window - 1 + int(n_windows)
            x = lsim(G, rng.standard_normal((len(idx), T, n_y)) @ L.T)[:, law.settle:] + law.mean[idx][:, None, :]
            alarms[idx] += np.count_nonzero(sliding_glr(x, window) > threshold, axis=-1)
    return alarms / float(sum(int(k) for k in segments))


@dataclass(frozen=True, eq=False)
class GLRComparison:
    """The GLR test's windows in the stealthy suite and, where the model applies, its prediction on them.

    Attributes
    ----------
    ends : list of int
        Last samples of the GLR windows that lie inside a multiplicative phase during the attack.
    settled : list of int
        Those whose window starts after the attacked loop with ``Psi`` on has settled (empty: no comparison).
    sim, model : (runs,) arrays or None
        Per run, the closed loop's and the model's fraction of ``settled`` windows that alarm.
    n_segments : int
        Stretches of consecutive ``settled`` windows (one per attack phase).
    why : str
        Why there is no comparison (empty when there is one).
    """

    ends: list
    settled: list
    sim: Array | None
    model: Array | None
    n_segments: int
    why: str


def glr_comparison(ctx: Context, res, n: int) -> GLRComparison:
    """The GLR test of the suite's runs ``res`` (``"glr"`` ``(runs, n)``, ``"eavesdrop"``) against the model.

    The model's generator is seeded from the run's seed alone, so the claim and the report's figure draw the
    same model runs.
    """
    c, d = ctx.cases.stealthy, ctx.design
    m = d.modes[ctx.cases.nominal]
    sm = ctx.stealthy_multiplicative(ctx.cases.nominal)
    N = sm.window
    phase = d.schedule.on_grid(n, ctx.dt) == "multiplicative"
    k0, k1 = sample_index(c.multiplicative[0], ctx.dt), min(n, sample_index(c.multiplicative[1], ctx.dt))
    ends = [k for k in range(k0, k1) if phase[k] and k >= N - 1 and phase[k - N + 1:k + 1].all()]
    if not ends:
        return GLRComparison(ends, [], None, None, 0, "no full GLR window of the multiplicative phases falls in "
                             "the attack")
    try:
        ch = multiplicative_channels(ctx, res["eavesdrop"])
        law = attacked_pdd(m, ch.pairs, res["eavesdrop"].zeta_hat, ctx.T @ ctx.cases.reference, SETTLE_DECAY)
    except SimulationError as exc:
        return GLRComparison(ends, [], None, None, 0, f"the attacked loop has no stationary law ({exc})")
    psi_on = step_series(psi_events(d.schedule, c.duration), n, ctx.dt, False)
    on_start = np.maximum.accumulate(np.where(psi_on & ~np.r_[False, psi_on[:-1]], np.arange(n), 0))
    first = k0 + max(ch.converged, 0) + law.settle
    settled = [k for k in ends if ch.converged >= 0 and k - N + 1 >= max(on_start[k] + law.settle, first)]
    if not settled:
        return GLRComparison(ends, [], None, None, 0, "no GLR window starts after the attacked loop with Psi on "
                             f"has settled ({law.settle} samples)")
    sim = (res["glr"][:, settled] > sm.threshold).mean(axis=1)
    segments = np.diff(np.flatnonzero(np.diff(np.r_[-2, settled, -2]) != 1))
    rng = np.random.default_rng(batch_seed(ctx.runner.seed, "stealthy.glr-model", 0))
    model = model_glr_rates(law, d.kalman.Sigma_ry, N, sm.threshold, segments, rng)
    return GLRComparison(ends, settled, sim, model, int(segments.size), "")
