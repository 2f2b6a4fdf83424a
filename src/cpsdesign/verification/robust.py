"""A nominal design evaluated on another plant: does it survive the identification error?

A design is synthesized for a nominal plant (its ``F``, ``L``, ``Sigma_ry``, every mode's ``Q_r1,
Q_r2, Q_uMC`` and detectors). :func:`evaluate_on_member` runs that design, unchanged, on a
*member* plant of the same dimensions (a draw of a plant family within the identification
uncertainty) and reports, per mode:

* **The member's closed loop** (process = member; observer, ``F``, ``L`` and the mode's filters
  nominal; :func:`member_loop`). Its spectral radius; a radius ``>= 1`` is a failed claim with
  the radius, never an exception.
* **gamma_r_y on the member**: the objective of ``eq16-21b``,
  ``||[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1||_inf``, with the member's coprime factors
  (``eq-TF-MN``) built with the *nominal* ``F`` and ``L`` (defined when ``A + B F`` and
  ``A - L C`` of the member are Schur), beside the nominal value. It is the design's objective
  re-evaluated on the member's factorization -- the response of ``[u; y]`` to ``r_y`` if the
  plant side's observer used the member's model with the nominal gains. It is *not* a response
  of the loop that actually runs (there the nominal observer mismatches the member, and its
  residual ``r_y`` is neither white nor independent of the loop): that loop is judged by its
  spectral radius and its detectors' false-alarm rates.
* **gamma_theta_a**: ``||(I - Q_uMC Q_r2)^{-1}||_inf`` (``eq16-21a``) involves only the mode's
  parameters, not the plant: it is reported unchanged.
* **False-alarm rates** of the nominal chi-square detectors at their nominal thresholds: the
  fault detector ``J_rel = r_y^T Sigma_ry^{-1} r_y`` (first ``eq15-55a``, nominal ``Sigma_ry``) and
  the mode's attack detector ``J = ||R_bar (r_yu^a - Q_r2 v)||^2`` (Algorithm 1). *Predicted*
  exactly from the member loop's stationary law: the residual is Gaussian with the mean of the
  constant reference (the plant file's ``scenarios.reference``; on the nominal plant ``r_y`` does
  not depend on it, on a member it may) and the covariance of the discrete Lyapunov equation, so
  ``J`` is a weighted sum of noncentral chi-square(1) terms whose tail
  :func:`cpsdesign.verification.quadform.gaussian_quadratic_sf` computes by Imhof's / Ruben's method to
  ``1e-10``. *Measured* by a seeded Monte Carlo of the simulator with the member as true process
  (:class:`cpsdesign.simulation.PlantSide` ``process``). On a member the alarms of one run are
  correlated in time (the residual is no longer white), so the measured rate's interval comes
  from the spread of the per-run rates of independent runs (Student t; asymptotic in the samples).

Claims (``robust.*``, :class:`cpsdesign.verification.claims.Claim`): the member's ``A + B F``, ``A - L C``
and every mode's loop are Schur; every predicted rate lies in *the nominal alpha's interval* --
the acceptance region of verify's exact binomial false-alarm test of ``alpha`` with
:data:`FAR_REFERENCE_SAMPLES` samples at level :data:`FAR_INTERVAL_LEVEL`, i.e. a rate that
verify's default false-alarm claim could not tell from ``alpha`` -- and every measured rate
agrees with its prediction (statistical claims, Holm-adjusted together at
:data:`FAMILY_LEVEL`, as in verify).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Mapping, Sequence

import numpy as np
import scipy.stats as st

from ..errors import CpsDesignError, SimulationError
from ..lti.factorization import coprime_factors, feedforward
from ..lti.systems import Array, is_schur, psd_sqrt, spectral_radius, ss, static_gain, stationary_autocovariances
from ..lti.tolerances import SCHUR_MARGIN
from ..plantfile.read import Plant
from ..simulation.config import check_like_model
from ..synthesis import resilient
from ..synthesis.pipeline import Design
from . import stats
from .claims import Claim, claim_failed, claim_in, claim_le, family_adjusted, statistical_claim
from .montecarlo.far import FAR_MIN_SAMPLES
from .pipeline import FAMILY_LEVEL as VERIFY_FAMILY_LEVEL
from .quadform import gaussian_quadratic_sf
from .stats import binomial_acceptance

__all__ = ["DETECTORS", "DetectorRate", "FAMILY_LEVEL", "FAR_INTERVAL_LEVEL", "FAR_REFERENCE_SAMPLES", "MAX_BURN_IN",
           "MemberEvaluation", "ModeOnMember", "evaluate_on_member", "member_loop", "stationary_outputs"]

#: Samples per detector of verify's false-alarm claim: the nominal alpha's interval is the acceptance
#: region of the exact binomial test with this many samples.
FAR_REFERENCE_SAMPLES = FAR_MIN_SAMPLES
#: Level of that test (the 99% intervals verify prints).
FAR_INTERVAL_LEVEL = 0.01
#: Family level of the member's statistical claims (verify's default).
FAMILY_LEVEL = VERIFY_FAMILY_LEVEL
#: A mode's transient decays by this factor before the Monte Carlo counts alarms.
SETTLE_DECAY = 1e-6
#: Least and most burn-in samples; a loop slower than the largest is not simulated (a note says so).
MIN_BURN_IN, MAX_BURN_IN = 50, 100_000
#: Detectors evaluated per mode.
DETECTORS = ("fault", "attack")


@dataclass(frozen=True)
class DetectorRate:
    """The false-alarm rate of one nominal detector in one mode on the member.

    Attributes
    ----------
    detector : {"fault", "attack"}
        ``J_rel`` with the nominal ``Sigma_ry``, or the mode's attack detector (``R_bar``).
    mode : str
    threshold, alpha : float
        Nominal threshold and false-alarm rate.
    interval : (float, float)
        The nominal alpha's interval (module docstring).
    predicted : float or None
        Exact stationary rate on the member (``None``: the loop has no stationary law).
    measured : float or None
        Mean of the per-run rates of the Monte Carlo (``None``: not simulated).
    measured_interval : (float, float) or None
        Its 99% Student-t interval over the runs.
    k, n, runs : int or None
        Alarms, samples and runs counted.
    """

    detector: str
    mode: str
    threshold: float
    alpha: float
    interval: tuple[float, float]
    predicted: float | None
    measured: float | None = None
    measured_interval: tuple[float, float] | None = None
    k: int | None = None
    n: int | None = None
    runs: int | None = None


@dataclass(frozen=True)
class ModeOnMember:
    """One mode of the nominal design on the member (module docstring).

    ``spectral_radius`` is that of the member's closed loop in this mode; ``gamma_r_y`` the
    ``eq16-21b`` objective on the member's factors with the nominal ``F``, ``L`` (``None`` where
    they do not stabilize the member), ``gamma_r_y_nominal`` and ``gamma_theta_a`` the design's;
    ``Sigma_ry`` the stationary covariance of ``r_y`` on the member (``None`` if unstable).
    """

    name: str
    spectral_radius: float
    gamma_r_y: float | None
    gamma_r_y_nominal: float
    gamma_theta_a: float
    Sigma_ry: Array | None
    detectors: tuple[DetectorRate, ...]


@dataclass(frozen=True)
class MemberEvaluation:
    """The nominal design on one member: radii, every mode, the claims and notes.

    ``rho_A_plus_BF``, ``rho_A_minus_LC``: spectral radii of the member's ``A + B F`` and
    ``A - L C`` with the nominal ``F``, ``L``. ``notes`` say what was not evaluated and why.
    """

    member: str
    rho_A_plus_BF: float
    rho_A_minus_LC: float
    modes: Mapping[str, ModeOnMember]
    claims: tuple[Claim, ...]
    notes: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.claims)

    @property
    def failed(self) -> tuple[str, ...]:
        return tuple(c.id for c in self.claims if not c.passed)


def member_loop(design: Design, member: Plant, mode: str):
    """The closed loop of ``mode`` of the nominal design running on ``member`` (no attacks, no fault).

    Blocks (:func:`cpsdesign.simulation.network.connect`, exact): the process ``x+ = A_m x + B_m u
    + w``, ``y = C_m x + D_m u + nu``; the nominal observer ``x_hat+ = A x_hat + B u + L r_y``,
    ``r_y = y - C x_hat - D u``; ``e = Q_r1 r_y + Q_r2 d``, ``d = Q_uMC e``, ``u = F x_hat + T v_bar
    + d`` and ``post = R_bar e``. Here ``d = r_u - v`` and ``e = r_yu - Q_r2 v``, the residual
    input of the MC station's ``Q_uMC`` and post-filter (``eq15-38``, ``eq15-38c``;
    ``v = T v_bar``, ``T`` the nominal feedforward ``N(1)^{-1}``).

    Returns
    -------
    cpsdesign.simulation.network.LinearSystem
        Exogenous inputs ``[w, nu, v_bar]``; outputs ``r_y``, ``post``, ``u``, ``y``.
    """
    from ..simulation.network import Block, connect

    check_like_model(member, design.plant, "the member")
    p, m, F, L = design.plant, design.modes[mode], design.F, design.kalman.L
    n_x, n_u, n_y, dt = p.n_x, p.n_u, p.n_y, p.dt
    T = feedforward(p.A, p.B, p.C, p.D, F)
    n_r, n_p = T.shape[1], m.attack.post_filter.noutputs
    I_u, I_y, q = np.eye(n_u), np.eye(n_y), member
    blocks = [
        Block("process", ss(q.A, np.hstack([q.B, np.eye(n_x), np.zeros((n_x, n_y))]), q.C,
                            np.hstack([q.D, np.zeros((n_y, n_x)), I_y]), dt), ("u", "w", "nu"), (("y", n_y),)),
        Block("observer", ss(p.A - L @ p.C, np.hstack([p.B - L @ p.D, L]), np.vstack([-p.C, F]),
                             np.block([[-p.D, I_y], [np.zeros((n_u, n_u + n_y))]]), dt),
              ("u", "y"), (("r_y", n_y), ("F_x_hat", n_u))),
        Block("Q_r1", m.Q_r1, ("r_y",), (("q1", n_y),)),
        Block("Q_r2", m.Q_r2, ("d",), (("q2", n_y),)),
        Block("e", static_gain(np.hstack([I_y, I_y]), dt), ("q1", "q2"), (("e", n_y),)),
        Block("Q_uMC", m.Q_uMC, ("e",), (("d", n_u),)),
        Block("u", static_gain(np.hstack([I_u, T, I_u]), dt), ("F_x_hat", "v_bar", "d"), (("u", n_u),)),
        Block("post", m.attack.post_filter, ("e",), (("post", n_p),)),
    ]
    return connect(blocks, [("w", n_x), ("nu", n_y), ("v_bar", n_r)], ["r_y", "post", "u", "y"])


def stationary_outputs(loop, Sigma_w: Array, Sigma_nu: Array, v_bar: Array) -> dict[str, tuple[Array, Array]]:
    """Stationary mean and covariance of every output of a stable :func:`member_loop`.

    The mean is the DC response to the constant ``v_bar`` (``x = (I - A)^{-1} B_v v_bar``); the
    covariance ``C X C^T + D S D^T`` with ``X`` the discrete Lyapunov solution for the noise
    ``S = diag(Sigma_w, Sigma_nu)`` (:func:`cpsdesign.lti.systems.stationary_autocovariances`).
    """
    n_w, n_nu = Sigma_w.shape[0], Sigma_nu.shape[0]
    A, B, C, D = loop.A, loop.B, loop.C, loop.D
    Bn, Dn = B[:, :n_w + n_nu], D[:, :n_w + n_nu]
    Bv, Dv = B[:, n_w + n_nu:], D[:, n_w + n_nu:]
    S = np.block([[Sigma_w, np.zeros((n_w, n_nu))], [np.zeros((n_nu, n_w)), Sigma_nu]])
    cov = stationary_autocovariances(ss(A, Bn, C, Dn, 1.0), S, 0)[0]
    x_bar = np.linalg.solve(np.eye(A.shape[0]) - A, Bv @ v_bar)
    mean = C @ x_bar + Dv @ v_bar
    return {name: (mean[sl], cov[sl, sl]) for name, sl in loop.outputs.items()}


def _interval(alpha: float) -> tuple[float, float]:
    acc = binomial_acceptance(FAR_REFERENCE_SAMPLES, alpha, FAR_INTERVAL_LEVEL)
    return acc.lower / FAR_REFERENCE_SAMPLES, acc.upper / FAR_REFERENCE_SAMPLES


def _predicted(design: Design, mode: str, moments) -> dict[str, float]:
    """Exact stationary false-alarm rates of :data:`DETECTORS` (module docstring)."""
    m = design.modes[mode]
    W = psd_sqrt(np.linalg.inv(design.kalman.Sigma_ry)).T      # W^T W = Sigma_ry^{-1}: J_rel = ||W r_y||^2
    mu, S = moments["r_y"]
    mu_p, S_p = moments["post"]
    return {"fault": float(gaussian_quadratic_sf(design.fault_detector.threshold, W @ mu, _sym(W @ S @ W.T))),
            "attack": float(gaussian_quadratic_sf(m.attack.threshold, mu_p, _sym(S_p)))}


def _sym(X: Array) -> Array:
    """``X`` symmetrized (the rounding of the Lyapunov solution)."""
    return 0.5 * (X + X.T)


def _gamma_r_y(design: Design, member: Plant, mode: str) -> float | None:
    F, L, q = design.F, design.kalman.L, member
    if not (is_schur(q.A + q.B @ F) and is_schur(q.A - L @ q.C)):
        return None
    m = design.modes[mode]
    factors = coprime_factors(q.A, q.B, q.C, q.D, F, L, q.dt)
    return resilient.gamma_r_y(factors, m.Q_r1, m.Q_r2, m.Q_uMC).gamma


def _measure(design: Design, member: Plant, mode: str, v_bar: Array, radius: float, runs: int, samples: int,
             seed) -> dict[str, tuple[Array, int]] | str:
    """Per-run alarm counts of :data:`DETECTORS` after the burn-in, or the reason for not simulating."""
    from ..simulation import ModifiedConfig, Scenario, simulate_modified

    burn = MIN_BURN_IN if radius <= 0 else max(MIN_BURN_IN, math.ceil(math.log(SETTLE_DECAY) / math.log(radius)))
    if burn > MAX_BURN_IN:
        return f"mode '{mode}': not simulated (the loop's radius {radius:.9g} needs {burn} burn-in samples)"
    try:
        cfg = ModifiedConfig.from_design(design, [mode], process=member)
    except SimulationError as exc:
        return f"mode '{mode}': not simulated ({exc})"
    res = simulate_modified(cfg, Scenario((burn + samples) * design.plant.dt, v_bar), runs=runs, seed=seed,
                            record=("r_y",))
    m = design.modes[mode]
    assert res.J_rel is not None  # r_y is recorded
    J = {"fault": (res.J_rel[:, burn:], design.fault_detector.threshold),
         "attack": (res.J[mode][:, burn:], m.attack.threshold)}
    return {k: (np.count_nonzero(j > thr, axis=1), j.shape[1]) for k, (j, thr) in J.items()}


def _measured_rate(counts: Array, n: int) -> tuple[float, tuple[float, float], float]:
    """Mean per-run rate, its 99% Student-t interval and standard error."""
    rates = counts / n
    mean = float(rates.mean())
    se = float(rates.std(ddof=1) / math.sqrt(rates.size)) if rates.size > 1 else math.inf
    h = float(st.t.ppf(0.995, max(rates.size - 1, 1))) * se
    return mean, (mean - h, mean + h), se


def _rate_claims(r: DetectorRate, se: float | None) -> list[Claim]:
    what = (f"false-alarm rate of {'J_rel (eq15-55a)' if r.detector == 'fault' else 'the attack detector'} "
            f"({r.mode}) on the member at the nominal threshold {r.threshold:.6g}")
    lo, hi = r.interval
    assert r.predicted is not None  # rates are claimed on a stable loop, which has a stationary law
    out = [claim_in(f"robust.far.{r.detector}.{r.mode}", "robust",
                    f"{what}, exact from the member's stationary law: {r.predicted:.5g} vs the nominal alpha "
                    f"{r.alpha:g} (interval [{lo:.5g}, {hi:.5g}]: verify's binomial test at "
                    f"{FAR_REFERENCE_SAMPLES} samples, level {FAR_INTERVAL_LEVEL:g})", r.predicted, lo, hi)]
    if r.measured is not None:
        assert r.measured_interval is not None and r.runs is not None and se is not None  # set with measured
        d = abs(r.measured - r.predicted)
        # stats.mean_test's two branches: the t-test where the per-run rates vary, Hoeffding's exact bound for one
        # run (se infinite) or equal rates (se 0: e.g. no alarm in any run); p doubled over the branches
        p = (stats.mean_test(np.full(r.runs, r.measured), r.predicted) if se == 0 or not math.isfinite(se)
             else min(1.0, 4 * float(st.t.sf(d / se, r.runs - 1))))
        mlo, mhi = r.measured_interval
        out.append(statistical_claim(
            f"robust.far_measured.{r.detector}.{r.mode}", "robust",
            f"{what}, measured: {r.k} alarms in {r.n} samples of {r.runs} runs (mean per-run rate {r.measured:.5g}, "
            f"99% CI [{mlo:.5g}, {mhi:.5g}] over the runs) vs predicted {r.predicted:.5g}", r.measured,
            r.predicted, p, k=r.k, n=r.n))
    return out


def _mode(design: Design, member: Plant, mode: str, v_bar: Array, runs: int, samples: int, seed,
          notes: list[str]) -> tuple[ModeOnMember, list[Claim]]:
    m = design.modes[mode]
    loop = member_loop(design, member, mode)
    radius = spectral_radius(loop.A)
    claims = [claim_le(f"robust.stability.{mode}", "robust",
                       f"spectral radius of the closed loop of mode '{mode}' on the member", radius, 1 - SCHUR_MARGIN)]
    g = _gamma_r_y(design, member, mode)
    if not claims[0].passed:
        for det in DETECTORS:
            claims.append(claim_failed(f"robust.far.{det}.{mode}", "robust",
                                       f"no stationary false-alarm rate: the loop of mode '{mode}' is unstable "
                                       f"(spectral radius {radius:.9g})"))
        return ModeOnMember(mode, radius, g, m.gamma_r_y, m.gamma_theta_a, None, ()), claims
    moments = stationary_outputs(loop, member.Sigma_w, member.Sigma_nu, v_bar)
    pred = _predicted(design, mode, moments)
    counts = _measure(design, member, mode, v_bar, radius, runs, samples, seed) if runs > 0 else None
    if isinstance(counts, str):
        notes.append(counts)
        counts = None
    rates = []
    for det in DETECTORS:
        thr, alpha = ((design.fault_detector.threshold, design.fault_detector.far) if det == "fault"
                      else (m.attack.threshold, m.attack.far))
        r = DetectorRate(det, mode, float(thr), float(alpha), _interval(alpha), pred[det])
        se = None
        if counts is not None:
            k, n = counts[det]
            mean, ci, se = _measured_rate(k, n)
            r = DetectorRate(det, mode, r.threshold, r.alpha, r.interval, r.predicted, mean, ci, int(k.sum()),
                             int(n * k.size), int(k.size))
        rates.append(r)
        claims += _rate_claims(r, se)
    return ModeOnMember(mode, radius, g, m.gamma_r_y, m.gamma_theta_a, moments["r_y"][1], tuple(rates)), claims


def evaluate_on_member(design: Design | str | Path, member: Plant, *, modes: Sequence[str] | None = None,
                       runs: int = 20, samples: int = 2000, seed: int = 0,
                       reference: np.ndarray | None = None) -> MemberEvaluation:
    """Evaluate the nominal ``design`` on the plant ``member`` (module docstring).

    Parameters
    ----------
    design : Design or path
        The nominal design, or the path of its bundle (:func:`cpsdesign.bundle.io.read`).
    member : Plant
        A plant with the design plant's ``n_x, n_u, n_y`` and sample time.
    modes : sequence of str, optional
        Default every mode of the design.
    runs, samples : int
        Monte Carlo runs per mode and samples per run counted after the burn-in (``runs = 0``: no
        measurement, predictions only; otherwise ``runs >= 2``).
    seed : int
        Root of the Monte Carlo streams; mode ``i`` (in ``modes`` order) is simulated with seed ``[seed, i]``.
    reference : array, optional
        The constant target ``v_bar``; default the plant file's ``scenarios.reference`` (else 0).

    Returns
    -------
    MemberEvaluation
        A member on which the design is unstable or cannot run is a result with failed claims
        and notes, not an exception.

    Raises
    ------
    SimulationError
        ``member`` is not a plant of the design plant's dimensions and sample time, or ``runs`` is 1.

    Examples
    --------
    The robotino design on a plant whose ``A`` is 2 % larger than the one it was designed for:

    >>> import dataclasses, cpsdesign as cd
    >>> d = cd.read_bundle("designs/golden/robotino")
    >>> member = dataclasses.replace(d.plant, A=1.02 * d.plant.A)
    >>> ev = cd.evaluate_on_member(d, member, runs=4, samples=500)
    >>> ev.rho_A_plus_BF < 1.0, sorted(ev.modes)
    (True, ['nominal', 'reconfigured'])
    >>> ev.modes["nominal"].gamma_r_y > ev.modes["nominal"].gamma_r_y_nominal
    True
    """
    if isinstance(design, (str, Path)):
        from ..bundle.io import read

        design = read(design)
    check_like_model(member, design.plant, "the member")
    if runs == 1 or runs < 0 or samples < 1:
        raise SimulationError(f"runs must be 0 or at least 2 and samples at least 1; found runs={runs}, "
                              f"samples={samples}")
    p, q, F, L = design.plant, member, design.F, design.kalman.L
    names = list(design.modes) if modes is None else list(modes)
    if reference is None:
        ref = design.plant_file.scenarios.reference
        reference = np.zeros(p.n_y) if ref is None else np.asarray(ref, float)
    seeds = [[int(seed), i] for i in range(len(names))]
    claims = [claim_le("robust.stability.A_plus_BF", "robust", "spectral radius of the member's A + B F (nominal F)",
                       spectral_radius(q.A + q.B @ F), 1 - SCHUR_MARGIN),
              claim_le("robust.stability.A_minus_LC", "robust",
                       "spectral radius of the member's A - L C (nominal L)", spectral_radius(q.A - L @ q.C),
                       1 - SCHUR_MARGIN)]
    notes: list[str] = []
    out = {}
    for name, s in zip(names, seeds):
        try:
            out[name], mc = _mode(design, q, name, reference, runs, samples, s, notes)
        except CpsDesignError as exc:     # a numerical failure on this member is its outcome
            notes.append(f"mode '{name}': not evaluated ({type(exc).__name__}: {exc})")
            mc = [claim_failed(f"robust.evaluated.{name}", "robust", f"mode '{name}' could not be evaluated: {exc}")]
        claims += mc
    return MemberEvaluation(q.name, claims[0].value, claims[1].value, MappingProxyType(out),
                            family_adjusted(claims, FAMILY_LEVEL), tuple(notes))
