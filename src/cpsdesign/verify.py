"""Independent re-checking of a design bundle (``cpsdesign verify``).

Nothing stored in the bundle is trusted: every claim is recomputed from the stored plant,
gains and systems. Structural claims are computed here; statistical (false-alarm rates) and
scenario claims (the case study's experiments) by Monte Carlo in :mod:`cpsdesign.scenarios`.
Each check yields a :class:`Claim` with an id, a kind, a description, the measured value, the
bound and whether it passed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import control as ct
import numpy as np

from . import detectors as det
from . import resilient
from .bundle import manifest_mismatches, read_bundle
from .claims import Claim, Report, claim_gt, claim_le
from .design import BEZOUT_TOL, DARE_TOL
from .detectors import chi2_threshold
from .factorization import bezout_residual, coprime_factors
from .errors import BundleError, DesignError, SimulationError
from .kalman import dare_filter_residual
from .lti import SCHUR_MARGIN, spectral_radius, ss_from_dict
from .norms import hinf_norm

#: Relative tolerance of recomputed thresholds and gain consistency.
RECOMPUTE_RTOL = 1e-9


def _arr(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(1.0, np.linalg.norm(b)))


def _structural(doc: dict[str, Any]) -> Iterator[Claim]:
    p, g = doc["plant"], doc["gains"]
    A, B, C, D = (_arr(p[k]) for k in "ABCD")
    F, L, S, P = (_arr(g[k]) for k in ("F", "L", "Sigma_ry", "P"))
    Sw, Sv = _arr(p["Sigma_w"]), _arr(p["Sigma_nu"])
    stab = 1.0 - SCHUR_MARGIN
    yield claim_le("stability.A_plus_BF", "structural", "spectral radius of A + B F",
              spectral_radius(A + B @ F), stab)
    yield claim_le("stability.A_minus_LC", "structural", "spectral radius of A - L C",
              spectral_radius(A - L @ C), stab)
    for name, mode in doc["modes"].items():
        for q in ("Q_r1", "Q_r2", "Q_uMC"):
            yield claim_le(f"stability.{name}.{q}", "structural", f"spectral radius of {q} ({name})",
                      spectral_radius(_arr(mode[q]["A"]) if mode[q]["A"] else np.zeros((0, 0))), stab)
    yield claim_le("kalman.dare_residual", "structural",
              "relative residual of the filtering DARE at the stored P (eq-observer-ka)",
              dare_filter_residual(A, C, Sw, Sv, P), DARE_TOL)
    S_re = C @ P @ C.T + Sv
    L_re = A @ P @ C.T @ np.linalg.inv(S_re)
    yield claim_le("kalman.Sigma_ry", "structural", "stored Sigma_ry vs C P C^T + Sigma_nu (relative)",
              _rel(S, S_re), RECOMPUTE_RTOL)
    yield claim_le("kalman.L", "structural", "stored L vs A P C^T Sigma_ry^-1 (relative)",
              _rel(L, L_re), RECOMPUTE_RTOL)
    yield claim_gt("kalman.Sigma_ry_definite", "structural",
              "smallest eigenvalue of Sigma_ry (must be > 0: it is inverted)",
              np.linalg.eigvalsh(0.5 * (S + S.T)).min(), 0.0)
    factors = coprime_factors(A, B, C, D, F, L, float(p["dt"]))
    yield claim_le("bezout", "structural",
              "max |[X Y; -N_hat M_hat][M -Y_hat; N X_hat] - I| on 200 frequencies (eq-3a)",
              bezout_residual(factors), BEZOUT_TOL)
    fd = doc["detectors"]["fault"]
    ref = chi2_threshold(int(fd["dof"]), float(fd["far"]))
    yield claim_le("threshold.fault", "structural",
              f"fault threshold vs chi2 quantile (1 - {fd['far']}, {fd['dof']}) (relative error)",
              abs(float(fd["threshold"]) - ref) / ref, RECOMPUTE_RTOL)
    yield claim_le("dof.fault", "structural", "fault-detector dof vs n_y (absolute difference)",
              abs(int(fd["dof"]) - C.shape[0]), 0)


#: A stored H-infinity level may lie at most this much (relative) below the recomputed one.
GAMMA_RTOL = 1e-6


def _gamma_claim(id_: str, description: str, stored: float, recompute: Callable[[], float]) -> Claim:
    """Pass when ``stored >= recomputed (1 - GAMMA_RTOL)``; value = relative shortfall of the claim."""
    try:
        actual = recompute()
    except DesignError as exc:
        return Claim(id_, "structural", f"{description}: {exc}", math.inf, GAMMA_RTOL, False)
    shortfall = (actual - float(stored)) / actual if actual > 0 else -float(stored)
    return claim_le(id_, "structural",
               f"{description}: claimed {float(stored):.9g}, recomputed {actual:.9g} "
               "(relative shortfall of the claim)", shortfall, GAMMA_RTOL)


def _gammas(doc: dict[str, Any]) -> Iterator[Claim]:
    """Every H-infinity level recomputed by the level-set method of :mod:`cpsdesign.norms`."""
    p, g = doc["plant"], doc["gains"]
    A, B, C, D = (_arr(p[k]) for k in "ABCD")
    factors = coprime_factors(A, B, C, D, _arr(g["F"]), _arr(g["L"]), float(p["dt"]))
    for name, mode in doc["modes"].items():
        Q_r1, Q_r2, Q_uMC = (ss_from_dict(mode[q]) for q in ("Q_r1", "Q_r2", "Q_uMC"))
        yield _gamma_claim(f"gamma_theta_a.{name}", f"||(I - Q_uMC Q_r2)^-1||_inf ({name}, eq16-21a)",
                           mode["gamma_theta_a"],
                           lambda: resilient.gamma_theta_a(Q_r2, Q_uMC).gamma)
        yield _gamma_claim(f"gamma_r_y.{name}", f"||[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1||_inf "
                           f"({name}, eq16-21b)", mode["gamma_r_y"],
                           lambda: resilient.gamma_r_y(factors, Q_r1, Q_r2, Q_uMC).gamma)
    t = doc["traditional"]
    Q = ss_from_dict(t["Q"])
    yield claim_le("stability.traditional.Q", "structural", "spectral radius of the traditional Q",
              spectral_radius(Q.A), 1.0 - SCHUR_MARGIN)
    yield _gamma_claim("gamma.traditional", "||[-Y_hat; X_hat] + [M; N] Q||_inf (traditional)",
                       t["gamma"], lambda: hinf_norm(
                           ct.parallel(factors.T1, ct.series(Q, factors.MN))).gamma)


#: Tolerance of the whiteness (Lyapunov) and post-filter (frequency grid) checks (issue 4).
WHITENESS_TOL = 1e-8
POST_FILTER_TOL = 1e-9
#: The GLR threshold must agree with an independent simulation within this relative error.
GLR_RTOL = 0.05
#: Samples of the independent (Wishart) simulation of the GLR statistic under H0.
GLR_CHECK_SAMPLES = 200_000


def _rel_claim(id_: str, description: str, stored: float, recomputed: float,
               rtol: float = RECOMPUTE_RTOL, kind: str = "structural") -> Claim:
    err = abs(float(stored) - recomputed) / max(abs(recomputed), 1e-300)
    return claim_le(id_, kind, f"{description}: stored {float(stored):.9g}, recomputed "
               f"{recomputed:.9g} (relative error)", err, rtol)


def _detectors(doc: dict[str, Any], seed: int) -> Iterator[Claim]:
    """Thresholds recomputed from their quantiles; whiteness and post-filter identities.

    A mode whose detectors cannot even be re-derived (e.g. an unstable inverse after
    tampering) yields one failing claim ``detectors.<mode>`` instead of stopping verification.
    """
    p, g = doc["plant"], doc["gains"]
    A, B, C, D = (_arr(p[k]) for k in "ABCD")
    ctx = {
        "n_y": C.shape[0],
        "Sigma_ry": _arr(g["Sigma_ry"]),
        "factors": coprime_factors(A, B, C, D, _arr(g["F"]), _arr(g["L"]), float(p["dt"])),
        "stealthy": doc.get("stealthy"),
        "glr_reference": {},
        "seed": seed,
    }
    for name, mode in doc["modes"].items():
        try:
            yield from _mode_detectors(name, mode, ctx)
        except DesignError as exc:
            yield Claim(f"detectors.{name}", "structural",
                        f"the detectors of mode '{name}' cannot be re-derived: {exc}",
                        math.inf, 0.0, False)


def _mode_detectors(name: str, mode: dict[str, Any], ctx: dict[str, Any]) -> Iterator[Claim]:
    """Detector claims of one mode (see :func:`_detectors`)."""
    n_y, Sigma_ry, factors, stealthy = ctx["n_y"], ctx["Sigma_ry"], ctx["factors"], ctx["stealthy"]
    Q_r1, Q_r2, Q_uMC = (ss_from_dict(mode[q]) for q in ("Q_r1", "Q_r2", "Q_uMC"))
    d = mode["detectors"]
    a = d["attack"]
    R, post = ss_from_dict(a["R"]), ss_from_dict(a["post_filter"])
    yield _rel_claim(f"threshold.attack.{name}", f"attack threshold vs chi2_(1-{a['far']})({n_y})",
                     a["threshold"], chi2_threshold(n_y, float(a["far"])))
    white = det.whiteness_check(Q_r1, R, Sigma_ry)
    yield claim_le(f"whiteness.attack.{name}", "structural",
              "R Q_r1 r_y ~ N(0, I) white: max error of covariance and lags 1-10 (Lyapunov)",
              white.max_error, WHITENESS_TOL)
    yield claim_le(f"post_filter.attack.{name}", "structural",
              "post_filter vs R (I - Q_r2 Q_uMC) on 200 frequencies (max abs error)",
              det.post_filter_error(post, R, Q_r2, Q_uMC), POST_FILTER_TOL)
    so = d["switch_off"]
    b = det.switch_off_bounds(R, int(so["s"]), int(so["horizon"]), float(so["L0"]),
                              float(so["tau"]))
    for key in ("sigma_min", "sigma_max", "L_l", "L_u"):
        yield _rel_claim(f"switch_off.{key}.{name}", f"switch-off {key} from H H^T of the stored R",
                         so[key], getattr(b, key))
    th = det.switch_off_threshold(b.L_l, b.L_u, int(so["s"]), n_y, float(so["far"]),
                                  so["convention"])
    yield _rel_claim(f"threshold.switch_off.{name}",
                     f"rho^2 threshold vs noncentral chi2 quantile ({so['convention']} convention)",
                     so["r2_threshold"], th.r2_threshold)
    yield claim_le(f"switch_off.J_th.{name}", "structural", "J_th branches vs J at sqrt(threshold) "
              "(max relative error)", max(abs(x - y) / max(abs(y), 1e-300)
                                          for x, y in zip(so["J_th"], th.J_th)), RECOMPUTE_RTOL)
    if stealthy is None or "stealthy_additive" not in d:
        return
    sa, sm = d["stealthy_additive"], d["stealthy_multiplicative"]
    Psi = ss_from_dict(stealthy["Psi"])
    Gamma = det.pdd_model(factors, Q_r1, Q_r2, Q_uMC, Psi)
    white = det.whiteness_check(Gamma, ss_from_dict(sa["post_filter"]), Sigma_ry)
    yield claim_le(f"whiteness.stealthy_additive.{name}", "structural",
              "whitened r_PDD ~ N(0, I) white under H0 (Lyapunov; r_PDD = Gamma r_y)",
              white.max_error, WHITENESS_TOL)
    yield _rel_claim(f"threshold.stealthy_additive.{name}",
                     f"additive stealthy threshold vs chi2_(1-{sa['far']})({n_y})",
                     sa["threshold"], chi2_threshold(n_y, float(sa["far"])))
    key = (int(sm["window"]), float(sm["far"]))
    glr_reference = ctx["glr_reference"]
    if key not in glr_reference:
        J = det.glr_null_samples_direct(n_y, key[0], GLR_CHECK_SAMPLES,
                                        np.random.default_rng(ctx["seed"]))
        glr_reference[key] = float(np.quantile(J, 1 - key[1]))
    yield _rel_claim(f"threshold.stealthy_multiplicative.{name}",
                     "GLR threshold vs an independent simulation of whitened windows under H0",
                     sm["threshold"], glr_reference[key], GLR_RTOL, kind="statistical")


def verify_bundle(path: str | Path, progress: Callable[[str, float | None], None] | None = None, *,
                  seed: int = 0, runs: int | None = None,
                  scenarios: Sequence[str] | str | None = None) -> Report:
    """Re-check every claim of a bundle: structural, statistical and scenario claims.

    Parameters
    ----------
    path : path
        Bundle directory (or its ``bundle.json``).
    progress : callable, optional
        ``progress(message, fraction)``: ``fraction`` is ``None`` for the analytic stages and the
        completed share in [0, 1] of the Monte Carlo work (:mod:`cpsdesign.scenarios`) after
        every simulated batch.
    seed : int
        Root of every ``numpy.random.default_rng`` stream (Monte Carlo and the GLR check).
    runs : int, optional
        Monte Carlo runs per scenario arm (default
        :data:`cpsdesign.scenarios.DEFAULT_RUNS`).
    scenarios : sequence of str or str, optional
        Monte Carlo suites among :data:`cpsdesign.scenarios.SUITES`, ``"all"`` (default) or
        ``"none"`` (structural claims only).

    Raises
    ------
    BundleError
        If the bundle cannot be read or does not follow the bundle format.
    SimulationError
        For ``runs < 1`` or an unknown suite name (checked before any work is done).
    """
    from .scenarios import monte_carlo_claims, parse_suites

    say = progress or (lambda _m, _f=None: None)
    parse_suites(scenarios)  # reject unknown names before any work
    if runs is not None and int(runs) < 1:
        raise SimulationError(f"runs must be >= 1; found {runs}")
    doc = read_bundle(path)
    claims: list[Claim] = []
    path = Path(path)
    if path.is_dir():
        bad = manifest_mismatches(path)
        claims.append(Claim("integrity.manifest", "integrity",
                            "files whose sha256 differs from manifest.json: " + (", ".join(bad) or "none"),
                            float(len(bad)), 0.0, not bad))
    say("structural claims", None)
    try:
        claims.extend(_structural(doc))
        say("H-infinity levels", None)
        claims.extend(_gammas(doc))
        say("detectors", None)
        claims.extend(_detectors(doc, seed))
        say("Monte Carlo", 0.0)
        claims.extend(monte_carlo_claims(doc, runs=runs, seed=seed, scenarios=scenarios, progress=progress))
    except (ValueError, np.linalg.LinAlgError, KeyError, TypeError) as exc:
        raise BundleError(f"{path}: inconsistent bundle contents ({exc})") from exc
    return Report(str(path), tuple(claims))
