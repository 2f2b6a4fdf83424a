"""Independent re-checking of a design (``cpsdesign verify``).

Nothing stored is trusted: every claim is recomputed from the design's plant, gains and
systems. Structural claims are computed here; the design against its plant file in
:mod:`cpsdesign.verification.specification`; the optimality of synthesized parameters in
:mod:`cpsdesign.verification.near_optimal`; statistical (false-alarm rates) and scenario claims by Monte Carlo
in :mod:`cpsdesign.verification.montecarlo`. Each check yields a
:class:`~cpsdesign.verification.claims.Claim`; the statistical ones are adjusted together
(:func:`~cpsdesign.verification.claims.family_adjusted`) so that a correct design fails with probability at
most ``family_level``.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Sequence

import control as ct
import numpy as np

from .. import __version__
from .. import detectors as det
from ..bundle.environment import environment_differences
from ..bundle.io import read_checked
from ..detectors import chi2_threshold
from ..errors import DesignError, SimulationError
from ..lti.factorization import bezout_residual
from ..lti.norms import hinf_norm
from ..lti.systems import SCHUR_MARGIN, spectral_radius, ss_data
from ..lti.tolerances import BEZOUT_TOL, DARE_TOL, ROUNDING_RTOL, VERIFY_RTOL, WHITENESS_TOL
from ..progress import Progress
from ..synthesis import resilient
from ..synthesis.kalman import dare_filter_residual
from ..synthesis.pipeline import Design, ModeDesign
from .claims import Claim, Report, claim_failed, claim_ge, claim_le, family_adjusted, timed
from .montecarlo.cases import DEFAULT_RUNS

if TYPE_CHECKING:
    from concurrent.futures import Executor

#: Relative tolerance of recomputed thresholds and gain consistency.
RECOMPUTE_RTOL = ROUNDING_RTOL
#: A stored H-infinity level may lie at most this much (relative) below the recomputed one.
GAMMA_RTOL = VERIFY_RTOL
#: Tolerance of the post-filter (frequency grid) check (the whiteness check uses WHITENESS_TOL).
POST_FILTER_TOL = 1e-9
#: The GLR threshold must agree with an independent simulation within this relative error.
GLR_RTOL = 0.05
#: Samples of the independent (direct) simulation of the GLR statistic under H0.
GLR_CHECK_SAMPLES = 200_000
#: Default bound on the probability that a correct design fails a statistical claim.
FAMILY_LEVEL = 1e-3



def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(1.0, np.linalg.norm(b)))


def _radius(sys: ct.StateSpace) -> float:
    return spectral_radius(ss_data(sys)[0])


def _structural(d: Design) -> Iterator[Claim]:
    p, kp = d.plant, d.kalman
    A, B, C = p.A, p.B, p.C
    F, L, S, P = d.F, kp.L, kp.Sigma_ry, kp.P
    stab = 1.0 - SCHUR_MARGIN
    yield claim_le("stability.A_plus_BF", "structural", "spectral radius of A + B F",
                   spectral_radius(A + B @ F), stab)
    yield claim_le("stability.A_minus_LC", "structural", "spectral radius of A - L C",
                   spectral_radius(A - L @ C), stab)
    for name, mode in d.modes.items():
        for q in ("Q_r1", "Q_r2", "Q_uMC"):
            yield claim_le(f"stability.{name}.{q}", "structural", f"spectral radius of {q} ({name})",
                           _radius(getattr(mode, q)), stab)
    yield claim_le("kalman.dare_residual", "structural",
                   "relative residual of the filtering DARE at the stored P (eq-observer-ka)",
                   dare_filter_residual(A, C, p.Sigma_w, p.Sigma_nu, P), DARE_TOL)
    S_re = C @ P @ C.T + p.Sigma_nu
    L_re = A @ P @ C.T @ np.linalg.inv(S_re)
    yield claim_le("kalman.Sigma_ry", "structural", "stored Sigma_ry vs C P C^T + Sigma_nu (relative)",
                   _rel(S, S_re), RECOMPUTE_RTOL)
    yield claim_le("kalman.L", "structural", "stored L vs A P C^T Sigma_ry^-1 (relative)",
                   _rel(L, L_re), RECOMPUTE_RTOL)
    yield _positive("kalman.Sigma_ry_definite", "smallest eigenvalue of Sigma_ry (it is inverted)",
                    float(np.linalg.eigvalsh(0.5 * (S + S.T)).min()))
    yield claim_le("bezout", "structural",
                   "max |[X Y; -N_hat M_hat][M -Y_hat; N X_hat] - I| on 200 frequencies (eq-3a)",
                   bezout_residual(d.factors), BEZOUT_TOL)
    fd = d.fault_detector
    ref = chi2_threshold(fd.dof, fd.far)
    yield claim_le("threshold.fault", "structural",
                   f"fault threshold vs chi2 quantile (1 - {fd.far:g}, {fd.dof}) (relative error)",
                   abs(fd.threshold - ref) / ref, RECOMPUTE_RTOL)
    yield claim_le("dof.fault", "structural", "fault-detector dof vs n_y (absolute difference)",
                   abs(fd.dof - p.n_y), 0)


def _positive(id_: str, description: str, value: float) -> Claim:
    """A claim that ``value`` is positive, as ``value >= tiny`` (the smallest normal float)."""
    return claim_ge(id_, "structural", description, value, np.finfo(float).tiny)


def _gamma_claim(id_: str, description: str, stored: float, recompute: Callable[[], float]) -> Claim:
    """Pass when ``stored >= recomputed (1 - GAMMA_RTOL)``; value = relative shortfall of the claim."""
    try:
        actual = recompute()
    except DesignError as exc:
        return claim_failed(id_, "structural", f"{description}: {exc}")
    shortfall = (actual - float(stored)) / actual if actual > 0 else -float(stored)
    return claim_le(id_, "structural",
                    f"{description}: claimed {float(stored):.9g}, recomputed {actual:.9g} "
                    "(relative shortfall of the claim)", shortfall, GAMMA_RTOL)


def _silent(message: str, fraction: float | None = None) -> None:
    """No progress report."""


def _theta_a_level(m: ModeDesign) -> float:
    return resilient.gamma_theta_a(m.Q_r2, m.Q_uMC).gamma


def _r_y_level(d: Design, m: ModeDesign) -> float:
    return resilient.gamma_r_y(d.factors, m.Q_r1, m.Q_r2, m.Q_uMC).gamma


def _gammas(d: Design) -> Iterator[Claim]:
    """Every H-infinity level recomputed by the level-set method of :mod:`cpsdesign.lti.norms`."""
    for name, m in d.modes.items():
        yield _gamma_claim(f"gamma_theta_a.{name}", f"||(I - Q_uMC Q_r2)^-1||_inf ({name}, eq16-21a)",
                           m.gamma_theta_a, functools.partial(_theta_a_level, m))
        yield _gamma_claim(f"gamma_r_y.{name}", f"||[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1||_inf "
                           f"({name}, eq16-21b)", m.gamma_r_y,
                           functools.partial(_r_y_level, d, m))
    t = d.traditional
    yield claim_le("stability.traditional.Q", "structural", "spectral radius of the traditional Q",
                   _radius(t.Q), 1.0 - SCHUR_MARGIN)
    yield _gamma_claim("gamma.traditional", "||[-Y_hat; X_hat] + [M; N] Q||_inf (traditional)",
                       t.gamma, lambda: hinf_norm(ct.parallel(d.factors.T1, ct.series(t.Q, d.factors.MN))).gamma)


def _rel_claim(id_: str, description: str, stored: float, recomputed: float,
               rtol: float = RECOMPUTE_RTOL, kind: str = "structural") -> Claim:
    err = abs(float(stored) - recomputed) / max(abs(recomputed), 1e-300)
    return claim_le(id_, kind, f"{description}: stored {float(stored):.9g}, recomputed "
                    f"{recomputed:.9g} (relative error)", err, rtol)


def _detectors(d: Design, seed: int) -> Iterator[Claim]:
    """Thresholds recomputed from their quantiles; whiteness and post-filter identities.

    A mode whose detectors cannot even be re-derived (e.g. an unstable inverse after
    tampering) yields one failing claim ``detectors.<mode>`` instead of stopping verification.
    """
    for name, m in d.modes.items():
        try:
            yield from _mode_detectors(d, m, seed)
        except DesignError as exc:
            yield claim_failed(f"detectors.{name}", "structural",
                               f"the detectors of mode '{name}' cannot be re-derived: {exc}")


def _mode_detectors(d: Design, m: ModeDesign, seed: int) -> Iterator[Claim]:
    """Detector claims of one mode (see :func:`_detectors`)."""
    name, n_y, Sigma_ry = m.name, d.plant.n_y, d.kalman.Sigma_ry
    a = m.attack
    yield _rel_claim(f"threshold.attack.{name}", f"attack threshold vs chi2_(1-{a.far:g})({n_y})",
                     a.threshold, chi2_threshold(n_y, a.far))
    white = det.whiteness_check(m.Q_r1, a.R, Sigma_ry)
    yield claim_le(f"whiteness.attack.{name}", "structural",
                   "R Q_r1 r_y ~ N(0, I) white: max error of covariance and lags 1-10 (Lyapunov)",
                   white.max_error, WHITENESS_TOL)
    yield claim_le(f"post_filter.attack.{name}", "structural",
                   "post_filter vs R (I - Q_r2 Q_uMC) on 200 frequencies (max abs error)",
                   det.post_filter_error(a.post_filter, a.R, m.Q_r2, m.Q_uMC), POST_FILTER_TOL)
    b, t = m.switch_off.bounds, m.switch_off.threshold
    re = det.switch_off_bounds(a.R, b.s, b.horizon, b.L0, b.tau)
    stored = {"sigma_min": b.sigma_min, "sigma_max": b.sigma_max, "L_l": t.L_l, "L_u": t.L_u}
    for key, value in stored.items():
        yield _rel_claim(f"switch_off.{key}.{name}", f"switch-off {key} from H H^T of the stored R",
                         value, getattr(re, key))
    th = det.switch_off_threshold(re.L_l, re.L_u, b.s, n_y, t.far, t.convention)
    yield _rel_claim(f"threshold.switch_off.{name}",
                     f"rho^2 threshold vs noncentral chi2 quantile ({t.convention} convention)",
                     t.r2_threshold, th.r2_threshold)
    stored_J, re_J = np.asarray(t.J_th, dtype=float), np.asarray(th.J_th, dtype=float)
    # np.max propagates NaN (Python's max would skip it); a wrong number of branches fails too.
    J_err = (float(np.max(np.abs(stored_J - re_J) / np.maximum(np.abs(re_J), 1e-300)))
             if stored_J.shape == re_J.shape else float("inf"))
    yield claim_le(f"switch_off.J_th.{name}", "structural", "J_th branches vs J at sqrt(threshold) "
                   "(max relative error)", J_err, RECOMPUTE_RTOL)
    if m.stealthy_additive is None or d.stealthy is None:
        return
    sa, sm = m.stealthy_additive, m.stealthy_multiplicative
    Gamma = det.pdd_model(d.factors, m.Q_r1, m.Q_r2, m.Q_uMC, d.stealthy.Psi)
    white = det.whiteness_check(Gamma, sa.post_filter, Sigma_ry)
    yield claim_le(f"whiteness.stealthy_additive.{name}", "structural",
                   "whitened r_PDD ~ N(0, I) white under H0 (Lyapunov; r_PDD = Gamma r_y)",
                   white.max_error, WHITENESS_TOL)
    yield _rel_claim(f"threshold.stealthy_additive.{name}",
                     f"additive stealthy threshold vs chi2_(1-{sa.far:g})({n_y})",
                     sa.threshold, chi2_threshold(n_y, sa.far))
    if sm is None:
        return
    yield _rel_claim(f"threshold.stealthy_multiplicative.{name}",
                     "GLR threshold vs an independent simulation of whitened windows under H0",
                     sm.threshold, glr_direct_quantile(n_y, sm.window, sm.calibration.far, seed), GLR_RTOL,
                     kind="statistical")


@functools.lru_cache(maxsize=32)
def glr_direct_quantile(k: int, window: int, far: float, seed: int) -> float:
    """The ``(1 - far)``-quantile of the GLR statistic on :data:`GLR_CHECK_SAMPLES` directly simulated
    whitened windows (independent of the calibration's Wishart route); cached, it is deterministic."""
    J = det.glr_null_samples_direct(k, window, GLR_CHECK_SAMPLES, np.random.default_rng(seed))
    return float(np.quantile(J, 1 - far))


def verify(design: Design, progress: Progress | None = None, *, seed: int = 0,
           runs: int | None = None, scenarios: Sequence[str] | str | None = None,
           family_level: float = FAMILY_LEVEL, label: str | None = None, far_samples: int | None = None,
           executor: Executor | None = None) -> Report:
    """Re-check every claim of a design: structural, statistical and scenario claims.

    Parameters
    ----------
    design : Design
        From :func:`cpsdesign.synthesis.pipeline.design` or :func:`cpsdesign.bundle.io.read`.
    progress : callable, optional
        ``progress(message, fraction)``: ``fraction`` is ``None`` for the analytic stages and the
        completed share in [0, 1] of the Monte Carlo work after every simulated batch.
    seed : int
        Root of every ``numpy.random.default_rng`` stream (Monte Carlo and the GLR check).
    runs : int, optional
        Monte Carlo runs per scenario arm (default :data:`cpsdesign.verification.montecarlo.DEFAULT_RUNS`).
    scenarios : sequence of str or str, optional
        Monte Carlo suites among :data:`cpsdesign.verification.montecarlo.SUITES`, ``"all"`` (default) or
        ``"none"`` (structural claims only).
    family_level : float
        Bound on the probability that a correct design fails any statistical claim.
    label : str, optional
        Name of the verified object in the report (default: the design's name).
    far_samples : int, optional
        Samples per detector of the false-alarm suite (default 10^5); for rare-event rates (an
        alpha of 1e-4 needs about 10^7 for a 10 % interval).
    executor : concurrent.futures.Executor, optional
        Simulate the Monte Carlo batches as tasks of this executor (``distributed.Client.get_executor()``
        runs them on a Dask cluster); the claims are the same as without it.

    Raises
    ------
    SimulationError
        For ``runs < 1``, ``far_samples < 1`` or an unknown suite name (checked before any work is done).

    Examples
    --------
    The analytic claims of a design (``scenarios="none"``; by default the Monte Carlo suites run too):

    >>> import cpsdesign as cd
    >>> report = cd.verify(cd.read_bundle("designs/golden/robotino"), scenarios="none")
    >>> report.passed, len(report.failed)
    (True, 0)
    >>> sorted({c.kind for c in report.claims})
    ['optimality', 'scenario', 'specification', 'statistical', 'structural']
    """
    from .montecarlo import monte_carlo_claims, parse_suites
    from .moving_target import moving_target_claims
    from .near_optimal import optimality_claims
    from .specification import specification_claims

    say = progress or _silent
    parse_suites(scenarios)
    if runs is not None and int(runs) < 1:
        raise SimulationError(f"runs must be >= 1; found {runs}")
    if far_samples is not None and int(far_samples) < 1:
        raise SimulationError(f"far_samples must be >= 1; found {far_samples}")
    if not 0.0 < family_level < 1.0:
        raise SimulationError(f"family_level must lie in (0, 1); found {family_level}")
    claims: list[Claim] = []
    say("structural claims", None)
    claims.extend(timed(lambda: _structural(design)))
    say("H-infinity levels", None)
    claims.extend(timed(lambda: _gammas(design)))
    say("detectors", None)
    claims.extend(timed(lambda: _detectors(design, seed)))
    say("specification", None)
    claims.extend(timed(lambda: specification_claims(design)))
    say("moving-target modes", None)
    claims.extend(timed(lambda: moving_target_claims(design)))
    say("optimality of the synthesized parameters", None)
    claims.extend(timed(lambda: optimality_claims(design)))
    say("Monte Carlo", 0.0)
    claims.extend(timed(lambda: monte_carlo_claims(design, runs=runs, seed=seed, scenarios=scenarios,
                                                   progress=progress, far_samples=far_samples,
                                                   executor=executor)))
    final = family_adjusted(claims, family_level)
    spec_runs = design.plant_file.scenarios.runs
    return Report(label or design.name, final, seed=int(seed),
                  runs=int(runs if runs is not None else spec_runs or DEFAULT_RUNS),
                  family_level=float(family_level), version=__version__,
                  environment=tuple(environment_differences(design)))


def verify_bundle(path: str | Path, progress: Progress | None = None, **options: Any) -> Report:
    """:func:`verify` of the bundle at ``path``, with the integrity of its manifest as a claim.

    ``path`` must be the bundle directory (its ``bundle.json`` alone carries no manifest); the
    design, the manifest check and ``bundle_sha256`` come from one read of ``bundle.json``.

    Raises
    ------
    BundleError
        If ``path`` is not a bundle directory, or the bundle cannot be read or does not follow the
        bundle format.
    SimulationError
        As :func:`verify`.

    Examples
    --------
    >>> import cpsdesign as cd
    >>> report = cd.verify_bundle("designs/golden/robotino", scenarios="none")
    >>> report.claims[0].id, report.claims[0].passed       # the manifest's sha256 sums
    ('integrity.manifest', True)
    """
    from .montecarlo import parse_suites

    parse_suites(options.get("scenarios"))
    design, mismatches, digest = read_checked(path)
    claims = list(timed(lambda: [_manifest_claim(mismatches)]))
    report = verify(design, progress, label=str(path), **options)
    return Report(report.bundle, tuple(claims) + report.claims, seed=report.seed, runs=report.runs,
                  family_level=report.family_level, version=report.version, bundle_sha256=digest,
                  environment=report.environment)


def _manifest_claim(bad: Sequence[str]) -> Claim:
    return claim_le("integrity.manifest", "integrity",
                    "files whose sha256 differs from manifest.json: " + (", ".join(bad) or "none"),
                    float(len(bad)), 0.0)
