"""Chi-square tests: the plant-side fault detector and the generic ``J = r^T Sigma^{-1} r`` statistic.

* Fault detector (first ``eq15-55a``): ``J_rel = r_y^T Sigma_ry^{-1} r_y ~ chi2(k_y)`` under
  ``H0`` (the Kalman residual of ``eq-observer-ka`` is ``N(0, Sigma_ry)``), threshold
  ``J_rel,th = chi2_{1-alpha}(k_y)``.
* Attack detector (Algorithm 1, second ``eq15-55a``) and additive stealthy detector
  (``eq-PFD3``): the same test on a whitened residual (``Sigma = I``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike

from ..errors import DesignError
from ..lti.systems import Array
from .quantiles import chi2_threshold

__all__ = [
    "ChiSquareDetector", "ChiSquareTest", "FaultDetector", "chi2_statistic", "chi2_test",
    "fault_detector",
]


@dataclass(frozen=True)
class ChiSquareTest:
    """A chi-square test ``J > threshold => alarm`` with ``Pr_H0(J > threshold) = far``.

    Attributes
    ----------
    dof : int
        Degrees of freedom (the residual dimension).
    far : float
        False-alarm rate ``alpha``.
    threshold : float
        ``chi2_{1-alpha}(dof)`` (:func:`~cpsdesign.detectors.quantiles.chi2_threshold`).
    """

    dof: int
    far: float
    threshold: float


def chi2_test(dof: int, far: float) -> ChiSquareTest:
    """The chi-square test with ``dof`` degrees of freedom and false-alarm rate ``far``."""
    return ChiSquareTest(dof=int(dof), far=float(far), threshold=chi2_threshold(dof, far))


class ChiSquareDetector:
    """Mixin for detectors with a chi-square ``test`` attribute: its threshold, dof and FAR."""

    test: ChiSquareTest

    @property
    def threshold(self) -> float:
        return self.test.threshold

    @property
    def dof(self) -> int:
        return self.test.dof

    @property
    def far(self) -> float:
        return self.test.far


@dataclass(frozen=True)
class FaultDetector(ChiSquareDetector):
    """Plant-side fault detector of the first ``eq15-55a``.

    Attributes
    ----------
    Sigma_ry : (k_y, k_y) array
        Covariance of the Kalman residual ``r_y``.
    test : ChiSquareTest
        ``dof = k_y``.
    """

    Sigma_ry: Array
    test: ChiSquareTest

    def statistic(self, r_y: ArrayLike) -> Array:
        """``J_rel = r_y^T Sigma_ry^{-1} r_y`` per sample (:func:`chi2_statistic`)."""
        return chi2_statistic(r_y, self.Sigma_ry)


def fault_detector(Sigma_ry: ArrayLike, far: float) -> FaultDetector:
    """The fault detector ``J_rel = r_y^T Sigma_ry^{-1} r_y`` vs ``chi2_{1-far}(k_y)`` (first ``eq15-55a``).

    Raises
    ------
    DesignError
        If ``Sigma_ry`` is not symmetric positive definite.
    """
    S = np.atleast_2d(np.asarray(Sigma_ry, dtype=float))
    if S.shape[0] != S.shape[1] or not np.allclose(S, S.T, rtol=1e-12, atol=0.0):
        raise DesignError("Sigma_ry must be a symmetric square matrix")
    if np.linalg.eigvalsh(S).min() <= 0.0:
        raise DesignError("Sigma_ry is not positive definite; the fault test inverts it")
    return FaultDetector(Sigma_ry=S, test=chi2_test(S.shape[0], far))


def chi2_statistic(r: ArrayLike, Sigma: ArrayLike | None = None) -> Array:
    """``J = r^T Sigma^{-1} r`` for every sample of a residual array.

    Parameters
    ----------
    r : array_like, shape (..., k)
        Residual samples, e.g. ``(runs, T, k_y)``.
    Sigma : array_like, shape (k, k), optional
        Residual covariance; ``None`` for a whitened residual (``J = r^T r``).

    Returns
    -------
    array, shape (...)
    """
    r = np.asarray(r, dtype=float)
    if Sigma is None:
        return np.einsum("...i,...i->...", r, r)
    # Cholesky: J = ||L^{-1} r||^2 with Sigma = L L^T.
    Lc = np.linalg.cholesky(np.asarray(Sigma, dtype=float))
    z = sla.solve_triangular(Lc, r.reshape(-1, r.shape[-1]).T, lower=True).T.reshape(r.shape)
    return np.einsum("...i,...i->...", z, z)
