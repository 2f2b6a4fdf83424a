"""Detection of stealthy attacks (section "Stealthy attacks and performance-based detection").

**Residual.** With ``r_yu = Q_r1 r_y + Q_r2 r_u + Psi [u; y]`` (``eq16-32``), the plant-side
compensation ``u = F x_hat + u_MC - Q_uMC Psi [u; y]`` (``eq16-32a``) and ``Q_Psi = Psi [M; N]``
(the paper's second ``Q_v``, ``eq16-32b``, renamed: ``Q_v`` also names the reference
pre-filter of ``eq15-38c``), the MC station forms
``r_PDD^a = r_yu^a - (Q_r2 + Q_Psi) v`` (``eq-PFD2``, ``eq-PFD3``).

**Its law under H0** (derived here; the paper states the model without proof). Attack-free,
``r_u = u_MC - Q_uMC Psi [u; y]`` and ``u_MC = Q_uMC (r_yu - Q_r2 v) + v`` give
``r_u = v + Q_uMC Q_bar_r1 r_y`` exactly as in the nominal loop, hence
``[u; y] = [M; N] r_u + [-Y_hat; X_hat] r_y`` (``eq16-20``) and::

    r_PDD = Gamma r_y,
    Gamma = Q_bar_r1 + Psi ([-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1)
          = (I + Q_Psi Q_uMC) Q_bar_r1 + Psi [-Y_hat; X_hat],
    Q_bar_r1 = (I - Q_r2 Q_uMC)^{-1} Q_r1,

(the paper's model of ``r_PDD`` before the GLR test, and ``Gamma`` of ``eq-PFD3``). With
``r_y ~ N(0, Sigma_ry)`` white, ``r_PDD`` is a stationary **coloured** Gaussian process with
spectrum ``Gamma Sigma_ry Gamma^*``; the chi-square threshold 11.345 of the case study is only
valid after whitening. The post-filter is therefore the innovation filter of ``Gamma`` driven
by ``r_y ~ N(0, Sigma_ry)`` (:func:`~cpsdesign.detectors.postfilter.innovation_filter`), so
``r_bar_PDD = R_PDD r_PDD ~ N(0, I)`` white under H0 (the paper's ``Sigma_r_bar_PDD = I``).

* Additive stealthy attacks (``eq-stealthy``: ``Q_r2 a_uMC + a_ryu = 0``):
  ``r_PDD^a = Q_Psi a_uMC + Gamma r_y`` (``eq-PFD3``); test ``r_bar^T r_bar`` vs
  ``chi2_{1-alpha}(k_y)``.
* Multiplicative stealthy attacks (``eq-sa-de``; the case study's ``Pi_a = -I``): the GLR test
  for a change of covariance over a window of ``N`` samples of the whitened residual,
  ``J = N/2 [ln det Sigma - ln det Sigma_hat + tr(Sigma^{-1} Sigma_hat) - k_y]`` with ``Sigma = I``
  and ``Sigma_hat = (1/N) sum r r^T`` (zero mean known). This equals the paper's
  ``N/2 ln(det Sigma / det Sigma_hat) + 1/2 sum r^T (Sigma^{-1} - Sigma_hat^{-1}) r``.
  Under H0, ``N Sigma_hat ~ Wishart_k(N, I)``; the threshold is calibrated by seeded Monte Carlo
  (:func:`calibrate_glr`) and cross-checked against Wilks' ``2 J ~ chi2(k(k+1)/2)`` and its
  Bartlett adjustment (scaled by the exact null mean of ``2 J``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.special as sps
import scipy.stats as st
from numpy.typing import ArrayLike

from ..errors import DesignError
from ..lti.factorization import CoprimeFactors
from ..lti.systems import Array, inv_I_minus, is_schur, reduced_if_exact, spectral_radius, ss_data, static_gain
from .chi2 import ChiSquareDetector, ChiSquareTest, chi2_test
from .postfilter import InnovationFilter, innovation_filter
from .quantiles import chi2_threshold

__all__ = [
    "DEFAULT_MC_SAMPLES", "DEFAULT_WINDOW", "GLRCalibration", "PDDFilter",
    "StealthyAdditiveDetector", "StealthyMultiplicativeDetector", "calibrate_glr",
    "glr_bartlett_threshold", "glr_null_mean", "glr_null_samples_direct",
    "glr_null_samples_wishart", "glr_statistic", "glr_wilks_threshold", "pdd_filter", "pdd_gamma",
    "pdd_model", "q_bar_r1", "q_psi", "quantile_with_ci", "sliding_glr",
    "stealthy_additive_detector", "stealthy_multiplicative_detector",
]

#: Default GLR window (``design.stealthy.window``).
DEFAULT_WINDOW = 50
#: Default number of Monte Carlo windows of the GLR calibration.
DEFAULT_MC_SAMPLES = 200_000
_CHUNK = 20_000


def q_psi(Psi: ct.StateSpace, factors: CoprimeFactors) -> ct.StateSpace:
    """``Q_Psi = Psi [M; N]`` (``eq16-32b``; the paper calls it ``Q_v``), ``k_y x k_u``."""
    return ct.series(factors.MN, Psi)


def q_bar_r1(Q_r1: ct.StateSpace, Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace) -> ct.StateSpace:
    """``Q_bar_r1 = (I - Q_r2 Q_uMC)^{-1} Q_r1`` (``eq16-20``); the inverse must be stable as realized."""
    try:
        inv = inv_I_minus(ct.series(Q_uMC, Q_r2))
    except np.linalg.LinAlgError as exc:
        raise DesignError("(I - Q_r2 Q_uMC)^{-1} is not proper (I - D_r2 D_uMC singular)") from exc
    A = ss_data(inv)[0]
    if not is_schur(A):
        raise DesignError(f"(I - Q_r2 Q_uMC)^{{-1}} is unstable (spectral radius {spectral_radius(A):.6g})")
    return ct.series(Q_r1, inv)


def pdd_model(factors: CoprimeFactors, Q_r1: ct.StateSpace, Q_r2: ct.StateSpace,
              Q_uMC: ct.StateSpace, Psi: ct.StateSpace) -> ct.StateSpace:
    """``Gamma`` with ``r_PDD = Gamma r_y`` under H0 (module docstring; ``eq-PFD3``).

    Returns the full interconnection (states of ``Q_Psi``, ``Q_uMC``, ``Q_bar_r1`` and
    ``[-Y_hat; X_hat]``); stable when ``(I - Q_r2 Q_uMC)^{-1}`` is.
    """
    k = Q_r1.noutputs
    Qb = q_bar_r1(Q_r1, Q_r2, Q_uMC)
    I_k = static_gain(np.eye(k), Q_r1.dt)
    left = ct.parallel(I_k, ct.series(Q_uMC, q_psi(Psi, factors)))
    return ct.parallel(ct.series(Qb, left), ct.series(factors.T1, Psi))


@dataclass(frozen=True)
class PDDFilter:
    """The stealthy-attack residual ``r_PDD`` and its whitening post-filter.

    Attributes
    ----------
    Q_Psi : control.StateSpace
        ``Psi [M; N]``; the MC station subtracts ``(Q_r2 + Q_Psi) v``.
    Gamma : control.StateSpace
        ``r_PDD = Gamma r_y`` under H0 (a minimal realization when one matches).
    innovation : InnovationFilter
        Innovation filter of ``Gamma`` for ``r_y ~ N(0, Sigma_ry)``; ``R_PDD = innovation.R``.
    rank_margin : float or None
        Margin in decades of the rank decision that fixed ``Gamma``'s states
        (:attr:`cpsdesign.lti.reduction.RankDecision.margin`; ``None`` when no reduction was
        accepted, not recorded, or the margin is infinite).
    """

    Q_Psi: ct.StateSpace
    Gamma: ct.StateSpace
    innovation: InnovationFilter
    rank_margin: float | None = None

    @property
    def post_filter(self) -> ct.StateSpace:
        """``R_PDD``, applied to ``r_PDD^a``; output ``N(0, I)`` white under H0."""
        return self.innovation.R


def pdd_gamma(factors: CoprimeFactors, Q_r1: ct.StateSpace, Q_r2: ct.StateSpace,
              Q_uMC: ct.StateSpace, Psi: ct.StateSpace) -> ct.StateSpace:
    """``Gamma`` of :func:`pdd_model` in a minimal realization when one matches it exactly."""
    return _pdd_gamma(factors, Q_r1, Q_r2, Q_uMC, Psi)[0]


def _pdd_gamma(factors: CoprimeFactors, Q_r1: ct.StateSpace, Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace,
               Psi: ct.StateSpace) -> tuple[ct.StateSpace, float | None]:
    """:func:`pdd_gamma` and the margin of its rank decision (``None``: none accepted, or infinite)."""
    Gamma, dec = reduced_if_exact(pdd_model(factors, Q_r1, Q_r2, Q_uMC, Psi), decision=True)
    margin = None if dec is None or not math.isfinite(dec.margin) else float(dec.margin)
    return Gamma, margin


def pdd_filter(factors: CoprimeFactors, Q_r1: ct.StateSpace, Q_r2: ct.StateSpace,
               Q_uMC: ct.StateSpace, Psi: ct.StateSpace, Sigma_ry: ArrayLike) -> PDDFilter:
    """``Q_Psi``, ``Gamma`` and the whitening post-filter of ``r_PDD`` for one mode."""
    Gamma, margin = _pdd_gamma(factors, Q_r1, Q_r2, Q_uMC, Psi)
    return PDDFilter(Q_Psi=q_psi(Psi, factors), Gamma=Gamma,
                     innovation=innovation_filter(Gamma, Sigma_ry, what="Gamma (r_PDD model)"), rank_margin=margin)


@dataclass(frozen=True)
class StealthyAdditiveDetector(ChiSquareDetector):
    """Chi-square test on the whitened ``r_PDD^a`` (``eq-PFD3``)."""

    pdd: PDDFilter
    test: ChiSquareTest

    @property
    def post_filter(self) -> ct.StateSpace:
        return self.pdd.post_filter


def stealthy_additive_detector(pdd: PDDFilter, far: float) -> StealthyAdditiveDetector:
    """The additive stealthy-attack test ``r_bar_PDD^T r_bar_PDD`` vs ``chi2_{1-far}(k_y)``."""
    return StealthyAdditiveDetector(pdd=pdd, test=chi2_test(pdd.Gamma.noutputs, far))


# ------------------------------------------------------------------------------ GLR test


def glr_statistic(windows: ArrayLike) -> Array:
    """GLR covariance statistic of whitened windows, ``J = N/2 [tr S - ln det S - k]``, ``S = (1/N) sum r r^T``.

    Parameters
    ----------
    windows : array_like, shape (..., N, k)

    Returns
    -------
    array, shape (...)
        ``+inf`` where ``S`` is singular (e.g. ``N < k``).
    """
    r = np.asarray(windows, dtype=float)
    n, k = r.shape[-2:]
    S = np.matmul(np.swapaxes(r, -1, -2), r) / n  # matmul: ~5x faster than einsum here
    return _glr_from_cov(S, n, k)


def _glr_from_cov(S: Array, n: int, k: int) -> Array:
    if n < k:  # Sigma_hat has rank <= n < k
        return np.full(S.shape[:-2], np.inf)
    sign, logdet = np.linalg.slogdet(S)
    tr = np.trace(S, axis1=-2, axis2=-1)
    return np.where(sign > 0, 0.5 * n * (tr - np.where(sign > 0, logdet, 0.0) - k), np.inf)


def sliding_glr(r: ArrayLike, window: int) -> Array:
    """GLR statistic over every sliding window of ``window`` samples of a whitened residual.

    Parameters
    ----------
    r : array_like, shape (..., T, k)
    window : int

    Returns
    -------
    array, shape (..., T - window + 1)
        Entry ``j`` belongs to samples ``j .. j + window - 1``.
    """
    r = np.asarray(r, dtype=float)
    T, k = r.shape[-2:]
    if T < window:
        raise ValueError(f"need at least window = {window} samples; got {T}")
    outer = np.einsum("...i,...j->...ij", r, r)
    S = np.lib.stride_tricks.sliding_window_view(outer, window, axis=-3).sum(axis=-1) / window
    return _glr_from_cov(S, window, k)


def glr_null_samples_wishart(k: int, window: int, n: int, rng: np.random.Generator) -> Array:
    """``n`` draws of the GLR statistic under H0 by the Bartlett decomposition of ``Wishart_k(N, I)``.

    ``W = T T^T`` with ``T`` lower triangular, ``T_ii^2 ~ chi2(N - i + 1)`` and
    ``T_ij ~ N(0, 1)`` (``i > j``), so ``2 J = tr W - N ln det W + N k ln N - N k`` with
    ``det W = prod T_ii^2``. An independent route to the null law of :func:`glr_statistic`.
    """
    if window < k:
        raise ValueError("the GLR statistic is infinite for window < k")
    diag = rng.chisquare(window - np.arange(k), size=(n, k))
    off = rng.standard_normal((n, k * (k - 1) // 2))
    two_j = (diag.sum(1) + (off ** 2).sum(1) - window * np.log(diag).sum(1)
             + window * k * math.log(window) - window * k)
    return 0.5 * two_j


def glr_null_samples_direct(k: int, window: int, n: int, rng: np.random.Generator) -> Array:
    """``n`` draws of the GLR statistic under H0 from ``window x k`` standard normal windows.

    The direct route (:func:`glr_statistic` of simulated whitened residual windows), independent
    of the Wishart decomposition used by :func:`calibrate_glr`.
    """
    return np.concatenate([glr_statistic(rng.standard_normal((min(_CHUNK, n - i), window, k)))
                           for i in range(0, n, _CHUNK)])


def glr_wilks_threshold(k: int, far: float) -> float:
    """Wilks' asymptotic threshold: ``2 J ~ chi2(k (k+1)/2)``, ``J_th = chi2_{1-far}(k(k+1)/2) / 2``."""
    return 0.5 * chi2_threshold(k * (k + 1) // 2, far)


def glr_null_mean(k: int, window: int) -> float:
    """Exact ``E[2 J]`` under H0: ``N sum_{i=1}^k [ln(N/2) - digamma((N - i + 1)/2)]``.

    From ``E tr W = N k`` and ``E ln det W = sum_i digamma((N - i + 1)/2) + k ln 2`` for
    ``W ~ Wishart_k(N, I)``. Its ratio to ``k (k+1)/2`` is the Bartlett factor, which agrees
    with the classical ``1 + (2k^2 + 3k - 1) / (6 N (k + 1))`` to ``O(N^-2)``.
    """
    i = np.arange(1, k + 1)
    return float(window * np.sum(math.log(window / 2) - sps.digamma((window - i + 1) / 2)))


def glr_bartlett_threshold(k: int, window: int, far: float) -> float:
    """Bartlett-adjusted threshold ``b/2 chi2_{1-far}(f)``, ``f = k(k+1)/2``, ``b = E[2J]/f``."""
    f = k * (k + 1) // 2
    return 0.5 * glr_null_mean(k, window) / f * chi2_threshold(f, far)


@dataclass(frozen=True)
class GLRCalibration:
    """Monte Carlo calibration of the GLR threshold under H0 (whitened residual, ``Sigma = I``).

    Attributes
    ----------
    k, window, far : int, int, float
        Residual dimension, window ``N``, false-alarm rate per window.
    threshold : float
        Empirical ``(1 - far)``-quantile of ``n_samples`` null draws of :func:`glr_statistic`.
    standard_error : float
        Of the quantile, from the distribution-free 95 % order-statistic interval
        (``(hi - lo) / (2 * 1.96)``).
    ci95 : tuple of 2 floats
        That interval.
    n_samples, seed : int
        Monte Carlo size and the seed of ``numpy.random.default_rng``.
    wilks_threshold, bartlett_threshold : float
        Asymptotic cross-checks (:func:`glr_wilks_threshold`, :func:`glr_bartlett_threshold`).
    """

    k: int
    window: int
    far: float
    threshold: float
    standard_error: float
    ci95: tuple[float, float]
    n_samples: int
    seed: int
    wilks_threshold: float
    bartlett_threshold: float

    @property
    def bartlett_relative_difference(self) -> float:
        """``(threshold - bartlett_threshold) / bartlett_threshold``."""
        return (self.threshold - self.bartlett_threshold) / self.bartlett_threshold


def quantile_with_ci(samples: ArrayLike, p: float, level: float = 0.95) -> tuple[float, tuple[float, float], float]:
    """Empirical ``p``-quantile, its distribution-free order-statistic interval and the implied SE.

    The interval ``[X_(r), X_(s)]`` has ``r, s`` the ``(1 -+ level)/2`` quantiles of
    ``Binomial(n, p)``, so it covers the true quantile with probability about ``level``.
    """
    x = np.sort(np.asarray(samples, dtype=float).ravel())
    n = x.size
    a = 0.5 * (1 - level)
    lo = int(st.binom.ppf(a, n, p))
    hi = min(int(st.binom.ppf(1 - a, n, p)), n - 1)
    q = float(np.quantile(x, p))
    z = float(st.norm.isf(a))
    return q, (float(x[max(lo - 1, 0)]), float(x[hi])), float((x[hi] - x[max(lo - 1, 0)]) / (2 * z))


def calibrate_glr(k: int, window: int = DEFAULT_WINDOW, far: float = 0.01, *,
                  n_samples: int = DEFAULT_MC_SAMPLES, seed: int = 0) -> GLRCalibration:
    """Calibrate the GLR threshold by Monte Carlo of the statistic under H0 (``Sigma = I``).

    Draws ``n_samples`` values of the statistic from ``numpy.random.default_rng(seed)`` by
    :func:`glr_null_samples_wishart` (the exact null law of :func:`glr_statistic` on
    ``window x k`` standard normal windows: ``N Sigma_hat ~ Wishart_k(N, I)``, six draws per
    value instead of ``N k``) and takes the ``(1 - far)`` quantile. ``cpsdesign verify``
    re-derives it independently by :func:`glr_null_samples_direct`.

    Raises
    ------
    DesignError
        If ``window <= k`` or the Monte Carlo quantile and the Bartlett-adjusted asymptotic
        disagree by more than 10 % (a broken calibration, not a statistical fluctuation).
    """
    if window <= k:
        raise DesignError(f"GLR window {window} must exceed the residual dimension {k}")
    if n_samples * far < 100:
        raise DesignError(f"n_samples = {n_samples} gives fewer than 100 exceedances at far = {far}")
    J = glr_null_samples_wishart(k, window, n_samples, np.random.default_rng(seed))
    q, ci, se = quantile_with_ci(J, 1 - far)
    bart = glr_bartlett_threshold(k, window, far)
    if abs(q - bart) > 0.1 * bart:
        raise DesignError(f"GLR calibration {q:.6g} disagrees with the Bartlett asymptotic {bart:.6g} by "
                          "more than 10 %")
    return GLRCalibration(k=int(k), window=int(window), far=float(far), threshold=q,
                          standard_error=se, ci95=ci, n_samples=int(n_samples), seed=int(seed),
                          wilks_threshold=glr_wilks_threshold(k, far), bartlett_threshold=bart)


@dataclass(frozen=True)
class StealthyMultiplicativeDetector:
    """GLR covariance test on the whitened ``r_PDD^a`` (post-filter of :class:`PDDFilter`)."""

    pdd: PDDFilter
    calibration: GLRCalibration

    @property
    def window(self) -> int:
        return self.calibration.window

    @property
    def threshold(self) -> float:
        return self.calibration.threshold


def stealthy_multiplicative_detector(pdd: PDDFilter, far: float, window: int = DEFAULT_WINDOW, *,
                                     n_samples: int = DEFAULT_MC_SAMPLES,
                                     seed: int = 0) -> StealthyMultiplicativeDetector:
    """The GLR test for multiplicative stealthy attacks with its Monte Carlo threshold."""
    return StealthyMultiplicativeDetector(pdd=pdd, calibration=calibrate_glr(
        pdd.Gamma.noutputs, window, far, n_samples=n_samples, seed=seed))
