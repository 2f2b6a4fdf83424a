"""Detectors of the paper and their thresholds.

* :mod:`.quantiles` — chi-square and noncentral chi-square quantiles, every one confirmed by
  an independent mpmath Poisson-series route.
* :mod:`.chi2` — the plant-side fault detector (first ``eq15-55a``) and ``r^T Sigma^{-1} r``.
* :mod:`.postfilter` — the innovation post-filter ``R`` of Theorem ``th6`` (``eq16-14``),
  ``R_bar = R (I - Q_r2 Q_uMC)`` (``eq-post-filter``), the attack detector of Algorithm 1 and
  the Lyapunov whiteness check.
* :mod:`.switch_off` — detection of the switching-off of attacks (``eq16-17`` ... ``eq16-16``).
* :mod:`.stealthy` — ``Q_Psi``, the ``r_PDD`` residual and its post-filter, the additive
  chi-square and the multiplicative GLR tests (``eq16-29`` ... ``eq-PFD3``).
* :mod:`.schedule` — the periodic detector schedule.

Statistics on residual arrays of shape ``(runs, T, k_y)`` are vectorized:
:func:`chi2_statistic`, :func:`switch_off_rho2` / :func:`switched_off`, :func:`sliding_glr`.
"""

from .chi2 import ChiSquareTest, FaultDetector, chi2_statistic, chi2_test, fault_detector
from .postfilter import (
    AttackDetector, InnovationFilter, WhitenessCheck, attack_detector, innovation_dare_residual, innovation_filter,
    post_filter, post_filter_error, whitened_system, whiteness_check,
)
from .quantiles import QUANTILE_RTOL, chi2_threshold, ncx2_quantile, ncx2_tail_mp
from .schedule import PAPER_PHASES, DetectorSchedule
from .stealthy import (
    DEFAULT_MC_SAMPLES, DEFAULT_WINDOW, GLRCalibration, PDDFilter, StealthyAdditiveDetector,
    StealthyMultiplicativeDetector, calibrate_glr, glr_bartlett_threshold, glr_null_mean, glr_null_samples_direct,
    glr_null_samples_wishart, glr_statistic, glr_wilks_threshold, pdd_filter, pdd_gamma, pdd_model, q_bar_r1, q_psi,
    quantile_with_ci, sliding_glr, stealthy_additive_detector, stealthy_multiplicative_detector,
)
from .switch_off import (
    CONVENTIONS, HORIZON_LIMIT, HORIZON_TOL, SwitchOffBounds, SwitchOffDetector, SwitchOffThreshold, llr_branches,
    markov_parameters, smallest_horizon, switch_off_bounds, switch_off_detector, switch_off_error_rates, switch_off_llr,
    switch_off_matrix, switch_off_rho2, switch_off_threshold, switched_off,
)

__all__ = [
    "AttackDetector", "CONVENTIONS", "ChiSquareTest", "DEFAULT_MC_SAMPLES", "DEFAULT_WINDOW",
    "DetectorSchedule", "FaultDetector", "GLRCalibration", "HORIZON_LIMIT", "HORIZON_TOL",
    "InnovationFilter", "PAPER_PHASES",
    "PDDFilter", "QUANTILE_RTOL", "StealthyAdditiveDetector", "StealthyMultiplicativeDetector",
    "SwitchOffBounds", "SwitchOffDetector", "SwitchOffThreshold", "WhitenessCheck",
    "attack_detector", "calibrate_glr", "chi2_statistic", "chi2_test", "chi2_threshold",
    "fault_detector", "glr_bartlett_threshold", "glr_null_mean", "glr_null_samples_direct",
    "glr_null_samples_wishart", "glr_statistic", "glr_wilks_threshold", "innovation_dare_residual",
    "innovation_filter", "llr_branches", "markov_parameters", "ncx2_quantile", "ncx2_tail_mp",
    "pdd_filter", "pdd_gamma", "pdd_model", "post_filter", "post_filter_error", "q_bar_r1", "q_psi",
    "quantile_with_ci", "sliding_glr", "smallest_horizon", "stealthy_additive_detector",
    "stealthy_multiplicative_detector", "switch_off_bounds", "switch_off_detector",
    "switch_off_error_rates", "switch_off_llr", "switch_off_matrix", "switch_off_rho2",
    "switch_off_threshold", "switched_off", "whitened_system", "whiteness_check",
]
