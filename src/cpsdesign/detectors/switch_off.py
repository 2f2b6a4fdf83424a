"""Detection of the switching-off of cyber-attacks (``eq16-17`` ... ``eq16-16`` and the theorem after it).

Model (``eq16-19``): over the window ``k0 .. k0+s`` the whitened attack residual is
``r_bar_s(k0) = eps_s(k0) + eta_bar_s(k0)``, ``eps_s ~ N(0, I_{(s+1) k_y})``, with
``eta_bar = R eta_a`` and ``R = (A_R, B_R, C_R, D_R)`` the post-filter of ``eq16-14``.

**Stacking** (corrected, ``docs/paper-errors.md``). From
``x_R(k0) = A^g x_R(k0 - g) + [A^{g-1} B_R ... A B_R  B_R] eta_[k0-g, k0-1]`` (``g`` =
``horizon``, the paper's gamma) and ``A^g ~ 0``::

    eta_bar_s(k0) = H eta_[k0 - g, k0 + s],   H = [H_1  H_2],
    H_1 = H_o,s [A^{g-1} B_R ... B_R],        H_o,s = [C_R; C_R A; ...; C_R A^s],
    H_2 = block lower-triangular Toeplitz of D_R, C_R B_R, ..., C_R A^{s-1} B_R,

``H`` is ``k_y (s+1) x k_y (g+s+1)``; block ``(i, m)`` is the Markov parameter
``h_{g+i-m}`` (``h_0 = D_R``, ``h_j = C_R A^{j-1} B_R``), zero for ``m > g + i``. The paper
prints ``H_1 = H_o,s [A^{g-1} ... A]`` (no ``B_R``, ``g - 1`` blocks) and a window of
``g + s`` samples; the form above is the one its own state-space derivation gives.

**tau.** ``||eta_stack||^2 <= tau L0^2`` is the RMS bound ``||eta_a||_RMS <= L0`` over the
stacked window iff ``tau`` is the number of stacked samples, ``g + s + 1``; this is the default.
The paper uses ``tau = s + g`` (530 for ``s = 30``, ``g = 500``); pass ``tau`` to reproduce it.
``sigma_min, sigma_max`` are the extreme eigenvalues of ``H H^T``, and (``eq16-17a``)
``L_l^2 = tau sigma_min L0^2``, ``L_u^2 = tau sigma_max L0^2``.

**LLR** (corrected, ``docs/paper-errors.md``). With ``rho = ||r_bar_s(k0)||`` the solution of
the two sup-problems of ``eq16-16`` is::

    J(rho) =  1/2 (L_u - rho)^2                          rho <= L_l
              1/2 (L_u - rho)^2 - 1/2 (rho - L_l)^2      L_l <= rho <= L_u
             -1/2 (rho - L_l)^2                          rho >= L_u

(the paper prints the case split in terms of the unknown ``||eta_bar||^2``). ``J`` is
strictly decreasing in ``rho``, so "``J > J_th`` => attack switched off" is "``rho^2 < c``".

**Threshold** (two conventions, ``docs/paper-errors.md``). Under ``H0`` (attack on,
``||eta_bar||^2 >= L_u^2``) ``rho^2`` is noncentral ``chi2((s+1) k_y, ||eta_bar||^2)``; the worst
case is ``||eta_bar||^2 = L_u^2``.
``convention="stated"``: the FAR ``sup Pr(J > J_th) = alpha`` of the paper's text, i.e. ``c`` is
the **lower** ``alpha``-quantile; ``convention="paper"``: the case study's ``c = 129.15``, which
is the **upper** ``alpha``-quantile (129.135 for ``alpha = 0.01``, ``s = 30``, ``k_y = 3``,
``L_u = 1.0474``). ``J_th`` lists the three branch formulas evaluated at ``rho = sqrt(c)``, as
the case study prints them; the decision uses ``rho^2 < c``, which equals ``J(rho) > J(sqrt(c))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DesignError
from ..lti.systems import Array, require_finite, ss_data
from ..plantfile.limits import MAX_HORIZON, MAX_NONCENTRALITY, MAX_SWITCH_OFF_BYTES, switch_off_bytes
from .quantiles import ncx2_quantile, ncx2_tail_mp

__all__ = [
    "CONVENTIONS", "SwitchOffBounds", "SwitchOffDetector", "SwitchOffThreshold", "llr_branches",
    "markov_parameters", "switch_off_bounds", "switch_off_detector", "switch_off_error_rates",
    "switch_off_llr", "switch_off_matrix", "switch_off_rho2", "switch_off_threshold",
    "switched_off", "HORIZON_LIMIT", "HORIZON_TOL", "smallest_horizon",
]

CONVENTIONS = ("stated", "paper")

#: ``||A_R^horizon||_2`` at most this makes the truncation ``A^gamma ~ 0`` valid.
HORIZON_TOL = 1e-8
#: The largest horizon :func:`smallest_horizon` searches (the documented maximum of a horizon).
HORIZON_LIMIT = MAX_HORIZON


def _power_norm(A: Array, h: int) -> float:
    return float(np.linalg.norm(np.linalg.matrix_power(A, h), 2))


def smallest_horizon(A: ArrayLike, tol: float = HORIZON_TOL, limit: int = HORIZON_LIMIT) -> int | None:
    """The smallest horizon ``h >= 1`` with ``||A^h||_2 <= tol`` (``None`` if there is none up to ``limit``).

    ``A`` is the post-filter's state matrix ``A_R``; without states every horizon works (1).
    """
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return 1
    n = A.shape[0]
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return None
    P = np.eye(n)
    for h in range(1, int(limit) + 1):
        P = P @ A
        # ||P||_2 <= ||P||_F: the SVD only once the cheap bound is close.
        if np.linalg.norm(P) <= tol * math.sqrt(n) and np.linalg.norm(P, 2) <= tol:
            while h <= limit and _power_norm(A, h) > tol:  # the same product switch_off_bounds checks
                h += 1
            return h if h <= limit else None
        if not np.all(np.isfinite(P)):
            return None
    return None


def markov_parameters(sys: ct.StateSpace, n: int) -> Array:
    """``h_0 = D``, ``h_j = C A^{j-1} B`` for ``j = 0 .. n-1``; shape ``(n, p, m)``."""
    A, B, C, D = ss_data(sys)
    h = np.zeros((n, *D.shape))
    h[0] = D
    if A.shape[0] == 0:
        return h
    G = B.copy()
    for j in range(1, n):
        h[j] = C @ G
        G = A @ G
    return h


def switch_off_matrix(R: ct.StateSpace, s: int, horizon: int) -> Array:
    """``H = [H_1 H_2]`` of the switch-off section (module docstring), ``k_y (s+1) x k_y (horizon+s+1)``.

    Row block ``i`` is the output at ``k0 + i``; column block ``m`` the input at
    ``k0 - horizon + m``.
    """
    if s < 0 or horizon < 0:
        raise ValueError("s and horizon must be non-negative")
    need = switch_off_bytes(s, horizon, max(R.noutputs, R.ninputs))
    if need > MAX_SWITCH_OFF_BYTES:
        raise DesignError(f"switch-off stacking H: s = {s} and horizon = {horizon} need {need / 2 ** 30:.3g} GiB "
                          f"(at most {MAX_SWITCH_OFF_BYTES / 2 ** 30:g} GiB)")
    h = markov_parameters(R, horizon + s + 1)
    require_finite("the Markov parameters of the switch-off stacking H", h)
    p, m = h.shape[1:]
    i = np.arange(s + 1)[:, None]
    j = np.arange(horizon + s + 1)[None, :]
    idx = horizon + i - j
    blocks = np.where((idx >= 0)[..., None, None], h[np.clip(idx, 0, None)], 0.0)
    return blocks.transpose(0, 2, 1, 3).reshape((s + 1) * p, (horizon + s + 1) * m)


@dataclass(frozen=True)
class SwitchOffBounds:
    """``sigma_min``, ``sigma_max`` of ``H H^T`` and the bounds ``L_l``, ``L_u`` (``eq16-17a``).

    Attributes
    ----------
    s, horizon : int
        Window length ``s + 1`` and the paper's gamma.
    L0 : float
        RMS level of ``eta_a`` separating "weak" from real attacks (``eq16-17``).
    tau : float
        Window size in ``L_l^2 = tau sigma_min L0^2`` (see the module docstring).
    sigma_min, sigma_max : float
        Extreme eigenvalues of ``H H^T``.
    """

    s: int
    horizon: int
    L0: float
    tau: float
    sigma_min: float
    sigma_max: float

    @property
    def L_l(self) -> float:
        return math.sqrt(self.tau * self.sigma_min) * self.L0

    @property
    def L_u(self) -> float:
        return math.sqrt(self.tau * self.sigma_max) * self.L0


def switch_off_bounds(R: ct.StateSpace, s: int, horizon: int, L0: float,
                      tau: float | None = None) -> SwitchOffBounds:
    """Eigenvalue bounds of ``H H^T`` and ``L_l``, ``L_u`` from the post-filter ``R``.

    Parameters
    ----------
    R : control.StateSpace
        The post-filter of ``eq16-14`` (:func:`~cpsdesign.detectors.postfilter.innovation_filter`).
    s, horizon : int
        Window ``s + 1`` samples; ``horizon`` samples before ``k0`` (the paper's gamma).
    L0 : float
        RMS level of ``eq16-17``.
    tau : float, optional
        Default ``horizon + s + 1``; the paper uses ``horizon + s``.

    Raises
    ------
    DesignError
        If ``H H^T`` is singular (the paper's rank assumption fails) or ``||A_R^horizon||_2`` exceeds
        :data:`HORIZON_TOL`, so the truncation ``A^gamma ~ 0`` is invalid (the message gives the
        spectral radius of ``A_R`` and :func:`smallest_horizon`).
    """
    if not L0 > 0:
        raise ValueError(f"L0 must be positive; got {L0!r}")
    A = ss_data(R)[0]
    if A.shape[0] and _power_norm(A, horizon) > HORIZON_TOL:
        need = smallest_horizon(A)
        fix = (f"the smallest horizon that works is {need}" if need is not None
               else f"no horizon up to {HORIZON_LIMIT} works")
        rho = float(np.max(np.abs(np.linalg.eigvals(A))))
        raise DesignError(f"design.switch_off.horizon = {horizon} is too small: ||A_R^{horizon}|| = "
                          f"{_power_norm(A, horizon):.3g} > {HORIZON_TOL:g} (the post-filter's spectral "
                          f"radius is {rho:.6g}); {fix}")
    H = switch_off_matrix(R, s, horizon)
    lam = np.linalg.eigvalsh(H @ H.T)
    if lam[0] <= 1e-12 * lam[-1]:
        raise DesignError("H H^T of the switch-off detector is singular (rank assumption fails)")
    tau = float(horizon + s + 1 if tau is None else tau)
    return SwitchOffBounds(s=int(s), horizon=int(horizon), L0=float(L0), tau=tau,
                           sigma_min=float(lam[0]), sigma_max=float(lam[-1]))


def switch_off_llr(rho: ArrayLike, L_l: float, L_u: float) -> Array:
    """The log-likelihood ratio ``J(rho)`` of ``eq16-16`` (piecewise in ``rho``), elementwise."""
    rho = np.asarray(rho, dtype=float)
    up, lo = 0.5 * (L_u - rho) ** 2, 0.5 * (rho - L_l) ** 2
    return np.where(rho <= L_l, up, np.where(rho <= L_u, up - lo, -lo))


def llr_branches(rho: float, L_l: float, L_u: float) -> tuple[float, float, float]:
    """The three branch formulas of ``J`` evaluated at the same ``rho`` (the case study's ``J_th``)."""
    up, lo = 0.5 * (L_u - rho) ** 2, 0.5 * (rho - L_l) ** 2
    return (up, up - lo, -lo)


@dataclass(frozen=True)
class SwitchOffThreshold:
    """Threshold of the switch-off test ``rho^2 < r2_threshold`` => attack switched off.

    Attributes
    ----------
    L_l, L_u : float
        Bounds of ``eq16-17a``.
    dof : int
        ``(s + 1) k_y``.
    far : float
        ``alpha``.
    convention : {"stated", "paper"}
        Which quantile of ``chi2(dof, L_u^2)`` (module docstring).
    r2_threshold : float
        ``c`` on ``rho^2``.
    J_th : tuple of 3 floats
        The three branches of ``J`` at ``rho = sqrt(c)``.
    """

    L_l: float
    L_u: float
    dof: int
    far: float
    convention: str
    r2_threshold: float
    J_th: tuple[float, float, float]

    @property
    def J_th_effective(self) -> float:
        """``J(sqrt(c))``: the branch ``sqrt(c)`` actually falls in (``J > this`` <=> ``rho^2 < c``)."""
        return float(switch_off_llr(math.sqrt(self.r2_threshold), self.L_l, self.L_u))


def switch_off_threshold(L_l: float, L_u: float, s: int, k_y: int, far: float,
                         convention: str = "stated") -> SwitchOffThreshold:
    """The ``rho^2`` threshold and ``J_th`` of the switch-off detector (conventions: module docstring).

    Paper check (section "An experimental study"): ``L_u = 1.0474``, ``L_l = 0.1433``,
    ``s = 30``, ``k_y = 3``, ``alpha = 0.01`` give ``c = 129.135`` and
    ``J_th = 53.214, -9.736, -62.950`` under ``"paper"`` and ``c = 64.997`` under ``"stated"``.
    The quantile is confirmed by :func:`~cpsdesign.detectors.quantiles.ncx2_quantile`.
    """
    if convention not in CONVENTIONS:
        raise ValueError(f"convention must be one of {CONVENTIONS}; got {convention!r}")
    if not 0 < L_l <= L_u:
        raise ValueError(f"need 0 < L_l <= L_u; got L_l={L_l!r}, L_u={L_u!r}")
    if not L_u <= math.sqrt(MAX_NONCENTRALITY):
        raise DesignError(f"switch-off threshold: L_u^2 = {L_u * L_u:.3g} (L_u = sqrt(tau sigma_max) L0) exceeds "
                          f"{MAX_NONCENTRALITY:g}, beyond which its noncentral chi-square quantile is not computed; "
                          "lower design.switch_off.L0")
    dof = int((s + 1) * k_y)
    c = ncx2_quantile(far, dof, L_u * L_u, upper=(convention == "paper"))
    return SwitchOffThreshold(L_l=float(L_l), L_u=float(L_u), dof=dof, far=float(far),
                              convention=convention, r2_threshold=c,
                              J_th=llr_branches(math.sqrt(c), L_l, L_u))


def switch_off_error_rates(thr: SwitchOffThreshold) -> dict[str, float]:
    """Probabilities of the test ``rho^2 < c`` ("switched off") under the model ``eq16-19``.

    Returns
    -------
    dict
        ``false_switch_off``: ``Pr(rho^2 < c)`` at ``||eta_bar||^2 = L_u^2`` (worst-case attack
        still on; ``alpha`` under ``"stated"``, ``1 - alpha`` under ``"paper"``);
        ``missed_switch_off_free``: ``Pr(rho^2 >= c)`` with no attack (``eta_bar = 0``);
        ``missed_switch_off_weak``: ``Pr(rho^2 >= c)`` at ``||eta_bar||^2 = L_l^2``.
    """
    c, k = thr.r2_threshold, thr.dof
    return {
        "false_switch_off": ncx2_tail_mp(c, k, thr.L_u ** 2, upper=False),
        "missed_switch_off_free": ncx2_tail_mp(c, k, 0.0, upper=True),
        "missed_switch_off_weak": ncx2_tail_mp(c, k, thr.L_l ** 2, upper=True),
    }


@dataclass(frozen=True)
class SwitchOffDetector:
    """The designed switch-off detector: bounds from ``R`` and the threshold."""

    bounds: SwitchOffBounds
    threshold: SwitchOffThreshold


def switch_off_detector(R: ct.StateSpace, s: int, horizon: int, L0: float, far: float,
                        convention: str = "stated", tau: float | None = None) -> SwitchOffDetector:
    """Design the switch-off detector of one mode from its post-filter ``R`` (``eq16-14``)."""
    b = switch_off_bounds(R, s, horizon, L0, tau)
    return SwitchOffDetector(bounds=b, threshold=switch_off_threshold(
        b.L_l, b.L_u, s, R.noutputs, far, convention))


def switch_off_rho2(r: ArrayLike, s: int) -> Array:
    """``rho^2(k0) = sum_{i=0}^{s} ||r(k0 + i)||^2`` over all sliding windows of ``s + 1`` samples.

    Parameters
    ----------
    r : array_like, shape (..., T, k)
        Whitened attack residual ``r_bar_eta_a`` (e.g. ``(runs, T, k_y)``).
    s : int

    Returns
    -------
    array, shape (..., T - s)
        Entry ``j`` belongs to the window ``j .. j + s`` (available at sample ``j + s``).
    """
    r = np.asarray(r, dtype=float)
    if r.shape[-2] < s + 1:
        raise ValueError(f"need at least s + 1 = {s + 1} samples; got {r.shape[-2]}")
    sq = np.einsum("...i,...i->...", r, r)
    return np.lib.stride_tricks.sliding_window_view(sq, s + 1, axis=-1).sum(axis=-1)


def switched_off(r: ArrayLike, s: int, r2_threshold: float) -> NDArray[np.bool_]:
    """Decision "attack switched off" (``J > J_th`` <=> ``rho^2 < c``) for every window; see :func:`switch_off_rho2`."""
    return switch_off_rho2(r, s) < r2_threshold
