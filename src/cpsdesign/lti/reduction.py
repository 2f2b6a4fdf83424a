"""Rank decisions that rounding cannot change, and Gramian factors accurate enough to make them on.

A truncation (how many states a balanced reduction keeps, the numerical rank of a matrix) is a
discrete decision taken on floating-point singular values. Taken at a fixed threshold inside the
rounding noise, it depends on the machine's floating-point kernels, and so do the realizations
stored downstream of it. :func:`gap_rank` decides it by a gap far above rounding instead (the rule
of docs/decisions.md, "Rank decisions"), and reports how far the decision is from changing
(:attr:`RankDecision.margin`). :func:`gramian_factor` builds the Gramian factors of a balanced
reduction directly, so that Hankel singular values are resolved to about ``eps`` relative to the
largest rather than ``sqrt(eps)`` (the floor of a factor taken from a computed Gramian).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DesignError
from .tolerances import GRAMIAN_DOUBLING_TOL, RANK_GAP_MIN, RANK_NOISE_PER_DIM

__all__ = ["RankDecision", "decide_rank", "full_rank", "gap_rank", "gramian_factor"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class RankDecision:
    """A rank decided by :func:`gap_rank`, with what it was decided on and how clearly.

    Attributes
    ----------
    rank : int
        Singular values kept.
    size : int
        Singular values in all.
    values : array
        The singular values relative to the largest (descending).
    threshold : float
        Every dropped value is at most this (``max(rtol, noise)``).
    noise : float
        Rounding level of the relative values (``RANK_NOISE_PER_DIM * size``).
    gap : float
        ``values[rank - 1] / values[rank]`` (``inf`` if the first dropped value is 0; ``nan`` if
        nothing is dropped or everything is).
    margin : float
        How far the decision is from changing, in decades (see :func:`gap_rank`); ``inf`` when no
        value lies near the threshold.
    """

    rank: int
    size: int
    values: Array
    threshold: float
    noise: float
    gap: float
    margin: float

    @property
    def ambiguous(self) -> bool:
        """Nothing was dropped although a kept value is at or below the rounding level."""
        return self.rank == self.size and bool(np.any(self.values <= self.noise))

    @property
    def undecided(self) -> bool:
        """Nothing was dropped although a kept value is at or below ``threshold``: the caller's own
        threshold would drop it, but no gap separates it from the kept values (a rounding-level
        change could move it across)."""
        return self.rank == self.size and bool(np.any(self.values <= self.threshold))

    def describe(self) -> str:
        """One line: the rank, the cut (or why there is none) and the margin."""
        if self.rank == self.size:
            return (f"rank {self.rank} of {self.size}: no admissible gap (nothing dropped); "
                    f"margin {self.margin:.3g} decades")
        return (f"rank {self.rank} of {self.size}: cut between {self.values[self.rank - 1]:.3g} and "
                f"{self.values[self.rank]:.3g} (gap {self.gap:.3g} >= {RANK_GAP_MIN:g}, dropped <= "
                f"{self.threshold:.3g}, kept > noise {self.noise:.3g}); margin {self.margin:.3g} decades")


def _admissible_cuts(s: Array, thr: float, noise: float, gap_min: float) -> list[tuple[float, int]]:
    """``(gap, k)`` of every admissible cut after ``k`` values, largest gap first."""
    cuts = []
    for k in range(1, s.size):
        if s[k] <= thr and s[k - 1] > noise:
            g = s[k - 1] / s[k] if s[k] > 0 else math.inf
            if g >= gap_min:
                cuts.append((g, k))
    return sorted(cuts, key=lambda c: (-c[0], c[1]))


def gap_rank(sv: ArrayLike, rtol: float, *, gap_min: float = RANK_GAP_MIN,
             noise_per_dim: float = RANK_NOISE_PER_DIM) -> RankDecision:
    """Numerical rank of descending singular values ``sv``, decided by a gap far above rounding.

    With ``s = sv / sv[0]`` and ``noise = noise_per_dim * len(s)``, a cut after ``k`` values is
    admissible when every dropped value is at most ``max(rtol, noise)``, the last kept one exceeds
    ``noise`` and ``s[k-1] / s[k] >= gap_min``. Of the admissible cuts the one with the largest gap
    is taken; with none, nothing is dropped. An all-zero (or empty) ``sv`` has rank 0.

    Parameters
    ----------
    sv : array_like
        Singular values, descending, nonnegative.
    rtol : float
        The caller's relative threshold: no value above ``max(rtol, noise)`` is dropped.
    gap_min, noise_per_dim : float
        The gap rule (:data:`~cpsdesign.lti.tolerances.RANK_GAP_MIN`,
        :data:`~cpsdesign.lti.tolerances.RANK_NOISE_PER_DIM`).

    Returns
    -------
    RankDecision
        Its ``margin`` is the smallest of ``log10(gap / gap_min)``, ``log10(threshold /
        s[rank])``, ``log10(s[rank - 1] / noise)`` and, when another cut was admissible too,
        ``log10`` of the ratio of the two gaps (those that apply); with nothing dropped, the
        distance in decades of the value nearest the threshold. Relative perturbations of the
        values far below ``10**margin`` cannot change the rank.
    """
    s = np.asarray(sv, dtype=float).ravel()
    size = s.size
    noise = noise_per_dim * max(size, 1)
    thr = max(float(rtol), noise)
    if size == 0 or not s[0] > 0:
        return RankDecision(0, size, np.zeros(size), thr, noise, math.nan, math.inf)
    s = s / s[0]
    cuts = _admissible_cuts(s, thr, noise, gap_min)
    if not cuts:
        near = [abs(math.log10(v / thr)) for v in s if v > 0]
        return RankDecision(size, size, s, thr, noise, math.nan, min(near, default=math.inf))
    g, k = cuts[0]
    margin = [math.log10(s[k - 1] / noise)]
    if s[k] > 0:
        margin += [math.log10(g / gap_min), math.log10(thr / s[k])]
    if len(cuts) > 1:  # two infinite gaps cannot occur: only one cut has s[k-1] > 0 = s[k]
        margin.append(math.log10(g / cuts[1][0]) if math.isfinite(g) else math.inf)
    return RankDecision(k, size, s, thr, noise, g, min(margin))


def decide_rank(sv: ArrayLike, rtol: float, *, what: str, fix: str) -> RankDecision:
    """:func:`gap_rank` of ``sv``, refusing an undecided rank (:attr:`RankDecision.undecided`).

    Parameters
    ----------
    sv : array_like
        Singular values, descending.
    rtol : float
        As for :func:`gap_rank`.
    what : str
        The matrix and the YAML path of the choice it comes from, for the message.
    fix : str
        What to try, for the message.

    Raises
    ------
    DesignError
        ``"{what}: rank undecided ({values}; ...); {fix}"`` if a value at or below the threshold is
        not separated from the kept ones by a gap of :data:`RANK_GAP_MIN`.
    """
    d = gap_rank(sv, rtol)
    if d.undecided:
        vals = ", ".join(f"{v:.3g}" for v in d.values)
        raise DesignError(f"{what}: rank undecided: the singular values relative to the largest are "
                          f"[{vals}], with a value at or below {d.threshold:.3g} but no gap of "
                          f"{RANK_GAP_MIN:g} above it (docs/decisions.md 'Rank decisions'); {fix}")
    return d


def full_rank(M: ArrayLike) -> bool:
    """Whether ``M`` has full rank (``min(M.shape)``) by :func:`gap_rank` at the rounding level.

    A value at or below the noise level counts as 0 whether a gap separates it or not (an
    undecided rank is not full): the replacement of ``np.linalg.matrix_rank(M) == min(M.shape)``,
    whose threshold ``eps * max(M.shape)`` is itself at the rounding level.
    """
    sv = np.linalg.svd(np.atleast_2d(np.asarray(M)), compute_uv=False)
    d = gap_rank(sv, 0.0)
    return d.size > 0 and d.rank == d.size and not d.undecided


def gramian_factor(A: ArrayLike, B: ArrayLike, *, max_doublings: int = 64) -> Array:
    """A square factor ``F`` with ``F F^T = sum_k A^k B B^T (A^T)^k`` (the Gramian) of a stable ``A``.

    Squared Smith iteration on the factor with QR compression: ``F <- R^T`` of
    ``qr([F, A_k F]^T)``, ``A_k <- A_k^2``, until ``||A_k||_2 <= GRAMIAN_DOUBLING_TOL``. The
    singular values of ``F`` are accurate to about ``eps ||F||``, whereas those of a factor of the
    computed Gramian (``psd_sqrt(dlyap(...))``) have a floor of ``sqrt(eps) ||F||``: Hankel singular
    values are then resolved down to about 1e-15 of the largest.

    Parameters
    ----------
    A : (n, n) array_like
        Schur-stable.
    B : (n, m) array_like
    max_doublings : int
        Squarings of ``A`` before giving up.

    Returns
    -------
    (n, n) array

    Raises
    ------
    DesignError
        If ``A`` is not stable or ``A^(2^k)`` does not vanish in ``max_doublings`` squarings.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    rho = float(np.abs(np.linalg.eigvals(A)).max(initial=0.0)) if np.all(np.isfinite(A)) else math.nan
    if not rho < 1.0:
        raise DesignError(f"Gramian factor of an unstable system (spectral radius {rho:.6g}); "
                          "a balanced reduction needs a stable system")
    F = _r_factor(B.T).T if B.shape[1] > n else B.copy()
    Ak = A.copy()
    for _ in range(max_doublings):
        F = _r_factor(np.hstack([F, Ak @ F]).T).T
        Ak = Ak @ Ak
        if np.linalg.norm(Ak, 2) <= GRAMIAN_DOUBLING_TOL:
            return np.hstack([F, np.zeros((n, n - F.shape[1]))]) if F.shape[1] < n else F
    raise DesignError(f"Gramian factor: A^(2^k) does not vanish after {max_doublings} squarings "
                      f"(spectral radius {rho:.6g})")


def _r_factor(M: NDArray[np.float64]) -> NDArray[np.float64]:
    """The triangular factor ``R`` of ``M = Q R``."""
    # numpy's stubs type every qr() as QRResult; with mode="r" it returns the array R.
    return np.linalg.qr(M, mode="r")  # type: ignore[return-value]
