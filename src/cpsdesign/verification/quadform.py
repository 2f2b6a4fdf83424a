"""Laws of Gaussian quadratic forms: the alarm probabilities of chi-square detectors.

A chi-square detector alarms when ``J = ||r||^2`` exceeds a threshold, with ``r ~ N(mean,
cov)`` per sample (a white residual plus a fault or attack signature). Through
``cov = V diag(lambda) V^T`` the statistic is a generalized noncentral chi-square variable::

    J = sum_j lambda_j chi2_1(delta_j) + offset,   delta_j = (v_j^T mean)^2 / lambda_j,

where ``offset`` collects ``(v_j^T mean)^2`` over the null directions of ``cov``. Its tail is
computed by Imhof's (1961) inversion integral (any signs of the weights) or, for positive
weights, by Ruben's (1962) chi-square mixture whose mixing law is obtained by an FFT of its
closed-form generating function; both reach an absolute accuracy ``tol`` (default 1e-10).
Deterministic; uses only numpy and scipy.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft
import scipy.stats as st
from scipy import integrate

from ..errors import DesignError

__all__ = ["GeneralizedChi2", "RUBEN_MAX_TERMS", "SF_TOL", "gaussian_quadratic_law",
           "gaussian_quadratic_sf", "generalized_chi2_sf"]

#: Default absolute accuracy of the tail probabilities.
SF_TOL = 1e-10
#: Largest number of mixture terms the FFT route uses before handing over to Imhof.
RUBEN_MAX_TERMS = 1 << 18


def _bad(name: str, expected: str, found) -> ValueError:
    return ValueError(f"{name}: expected {expected}; found {found!r}")


@dataclass(frozen=True)
class GeneralizedChi2:
    """The law of ``Q = sum_j w_j chi2_1(delta_j) + offset``: independent terms, nonzero
    weights ``w_j`` of any sign, noncentralities ``delta_j >= 0``, deterministic ``offset``."""

    weights: tuple[float, ...]
    noncentralities: tuple[float, ...]
    offset: float = 0.0

    @property
    def mean(self) -> float:
        """``E Q = sum_j w_j (1 + delta_j) + offset``."""
        return float(sum(w * (1 + d) for w, d in zip(self.weights, self.noncentralities)) + self.offset)

    @property
    def variance(self) -> float:
        """``Var Q = sum_j 2 w_j^2 (1 + 2 delta_j)``."""
        return float(sum(2 * w * w * (1 + 2 * d) for w, d in zip(self.weights, self.noncentralities)))

    def sf(self, x, *, tol: float = SF_TOL, method: str = "auto"):
        """``Pr(Q > x)``; see :func:`generalized_chi2_sf`."""
        return generalized_chi2_sf(x, self.weights, self.noncentralities, self.offset,
                                   tol=tol, method=method)


def _imhof_parts(u, lam: np.ndarray, nc: np.ndarray):
    """``phi(u) = 1/2 sum_j [atan(lam_j u) + nc_j lam_j u / (1 + lam_j^2 u^2)]`` and ``log rho(u)``."""
    lu = np.multiply.outer(np.asarray(u, float), lam)
    lu2 = lu * lu
    phi = 0.5 * np.sum(np.arctan(lu) + nc * lu / (1 + lu2), axis=-1)
    log_rho = 0.25 * np.sum(np.log1p(lu2), axis=-1) + 0.5 * np.sum(nc * lu2 / (1 + lu2), axis=-1)
    return phi, log_rho


def _imhof_tail_bound(U, lam: np.ndarray, nc: np.ndarray):
    """Imhof's bound on ``(1/pi) int_U^inf |integrand|``:
    ``2 / (pi n U^{n/2} prod |lam_j|^{1/2} exp(1/2 sum nc_j lam_j^2 U^2 / (1 + lam_j^2 U^2)))``."""
    lu = np.multiply.outer(np.asarray(U, float), np.abs(lam))
    lu2 = lu * lu
    return 2 / (math.pi * lam.size) * np.exp(-0.5 * np.sum(nc * lu2 / (1 + lu2), axis=-1)
                                            - 0.5 * np.sum(np.log(lu), axis=-1))


def _imhof_breaks(y: float, lam: np.ndarray, nc: np.ndarray, tol: float):
    """Break points ``[0, ..., U_T]`` with about 8 periods of ``sin(theta)`` between two of them,
    where the tail bound at ``U_T`` is below ``tol / 8``; ``None`` if that needs more than 2000
    periods (slowly decaying integrand of a small, nearly central form)."""
    grid = np.geomspace(1e-4, 1e20, 241)
    below = np.flatnonzero(_imhof_tail_bound(grid, lam, nc) < tol / 8)
    if below.size == 0:
        return None
    U_T = float(grid[below[0]])
    u = np.unique(np.concatenate([[0.0], np.geomspace(U_T * 1e-8, U_T, 400), np.linspace(0, U_T, 2001)]))
    theta = _imhof_parts(u, lam, nc)[0] - 0.5 * y * u
    turns = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(theta)))])
    if turns[-1] > 2 * math.pi * 2000:
        return None
    marks = np.interp(np.arange(1, turns[-1] / (16 * math.pi)) * 16 * math.pi, turns, u)
    decades = [10.0 ** e for e in range(-3, 21) if 10.0 ** e < U_T]
    return np.unique(np.concatenate([[0.0, U_T], marks, decades]))


def _imhof_sf(y: float, lam: np.ndarray, nc: np.ndarray, tol: float) -> float:
    """``Pr(sum_j lam_j chi2_1(nc_j) > y)`` by Imhof's (1961) integral.

    ``Pr(Q > y) = 1/2 + (1/pi) int_0^inf sin(theta(u)) / (u rho(u)) du`` with
    ``theta(u) = phi(u) - y u / 2``, ``phi`` and ``rho`` as in :func:`_imhof_parts`. When
    Imhof's tail bound (:func:`_imhof_tail_bound`) falls below ``tol / 8`` within a moderate
    number of periods of ``sin(theta)``, ``quad`` integrates up to there piece by piece.
    Otherwise it integrates ``[0, pi / omega]`` (``omega = |y| / 2``, split at decades) and
    the rest by QUADPACK's Fourier rule (QAWF) on
    ``sin(theta) = sin(phi) cos(omega u) - sign(y) cos(phi) sin(omega u)``, whose amplitudes
    are smooth there. The quadrature error estimates (at most ``tol / 4`` for each of the two
    parts) plus the neglected tail (``tol / 8``) must stay within ``tol``.
    """
    s = float(np.max(np.abs(lam)))
    lam, y = lam / s, y / s
    omega, c0 = abs(y) / 2, 0.5 * float(np.sum(lam * (1 + nc)))

    def integrand(u):
        if u == 0.0:
            return c0 - 0.5 * y
        phi, log_rho = _imhof_parts(u, lam, nc)
        return math.sin(phi - 0.5 * y * u) * math.exp(-log_rho) / u

    breaks = _imhof_breaks(y, lam, nc, tol)
    fourier = breaks is None
    if fourier:
        U0 = math.inf if omega == 0 else math.pi / omega
        breaks = [0.0] + [10.0 ** e for e in range(-2, 20) if 10.0 ** e < U0] + [U0]
    total, err = 0.0, 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        for a, b in itertools.pairwise(breaks):
            if a > 0 and _imhof_tail_bound(a, lam, nc) < tol / 8:
                fourier = False
                break
            v, e = integrate.quad(integrand, a, b, epsabs=tol / (4 * len(breaks)), epsrel=0, limit=200)
            total, err = total + v, err + e
        if fourier and math.isfinite(U0) and _imhof_tail_bound(U0, lam, nc) >= tol / 8:
            sgn = math.copysign(1.0, y)
            amplitudes = {"cos": lambda p, u: math.sin(p[0]) * math.exp(-p[1]) / u,
                          "sin": lambda p, u: -sgn * math.cos(p[0]) * math.exp(-p[1]) / u}
            for wt, amp in amplitudes.items():
                v, e = integrate.quad(lambda u, amp=amp: amp(_imhof_parts(u, lam, nc), u), U0, math.inf,
                                      weight=wt, wvar=omega, epsabs=tol / 8, limit=200, limlst=100)
                total, err = total + v, err + e
    if not err + tol / 8 <= tol:
        raise DesignError(f"Imhof integral did not reach accuracy {tol:g} (estimated error {err:.3g}; "
                          f"weights {np.array2string(lam * s, precision=4)}, x {y * s:.6g})")
    return min(1.0, max(0.0, 0.5 + total / math.pi))


def _ruben_terms(q: np.ndarray, log_c0: float, delta: np.ndarray, tail: float) -> np.ndarray:
    """Per row of ``delta``, a number ``N`` of mixture terms with ``Pr(K >= N) <= tail``.

    ``K`` has the generating function ``C(z)`` of :func:`_ruben_sf`, so by Chernoff
    ``Pr(K >= N) <= C(z) z^{-N}`` for every real ``1 < z < 1 / max q``; the best ``z`` of a
    grid gives a valid bound.
    """
    q_max = float(q.max())
    v = np.logspace(-12, -0.3, 80)
    z = 1 + (1 / q_max - 1) * np.concatenate([v, 1 - v]) if q_max > 0 else 1 + np.logspace(-8, 8, 160)
    z = z[(z > 1) & (1 - q_max * z > 0)]
    log_C = (log_c0 - 0.5 * np.sum(np.log1p(-np.outer(q, z)), axis=0)
             + 0.5 * (z - 1) * (delta @ (1 / (1 - np.outer(q, z)))))
    return np.ceil(np.min((log_C - math.log(tail)) / np.log(z), axis=1))


def _ruben_sf(y: np.ndarray, w: np.ndarray, delta: np.ndarray, tol: float, max_terms: int):
    """``Pr(sum_j w_j chi2_1(delta_ij) > y_ip)`` for positive ``w``; ``None`` if too many terms.

    Ruben's (1962) mixture with ``beta = min w``: ``Q / beta ~ chi2(n + 2K)``, where ``K`` has
    the probability generating function (from the moment generating function of ``Q``, with
    ``q_j = 1 - beta / w_j``)::

        C(z) = prod_j (beta / w_j)^{1/2} (1 - q_j z)^{-1/2} exp(sum_j delta_j (z - 1) / (2 (1 - q_j z))).

    ``c_k = Pr(K = k)`` are the DFT coefficients of ``C`` on ``N`` roots of unity. Their
    aliasing ``sum_{j>=1} c_{k + jN} >= 0`` and the omitted terms both total at most
    ``Pr(K >= N) <= tol / 2`` (:func:`_ruben_terms`); the FFT round-off is of order
    ``sqrt(N) log2(N) eps`` because ``|C| <= 1`` on the unit circle. Means needing similar
    ``N`` are transformed together.
    """
    beta = float(w.min())
    q = 1.0 - beta / w
    log_c0 = 0.5 * float(np.sum(np.log(beta / w)))
    need = _ruben_terms(q, log_c0, delta, tol / 2)
    if need.max() > max_terms:
        return None
    sizes = np.maximum(16, 2 ** np.ceil(np.log2(np.maximum(need, 1)))).astype(int)
    rows, row_of = np.unique(y, axis=0, return_inverse=True)
    row_of = row_of.ravel()
    out = np.empty(y.shape)
    for N in np.unique(sizes):
        z = np.exp(2j * np.pi * np.arange(N) / N)
        qz = np.outer(q, z)
        log_C0, inv = log_c0 - 0.5 * np.sum(np.log1p(-qz), axis=0), 1 / (1 - qz)
        dof = w.size + 2 * np.arange(N)
        S = {}
        members = np.flatnonzero(sizes == N)
        for start in range(0, members.size, max(1, (1 << 21) // N)):
            sel = members[start:start + max(1, (1 << 21) // N)]
            c = sfft.fft(np.exp(log_C0 + 0.5 * (z - 1) * (delta[sel] @ inv)), axis=1).real / N
            for i, ci in zip(sel, c):
                r = row_of[i]
                if r not in S:
                    S[r] = st.chi2.sf(rows[r][:, None] / beta, dof[None, :])
                out[i] = S[r] @ ci
    return np.clip(out, 0.0, 1.0)


def _sf_batch(y: np.ndarray, w: np.ndarray, delta: np.ndarray, tol: float, method: str) -> np.ndarray:
    """``Pr(sum_j w_j chi2_1(delta_ij) > y_ip)`` for nonzero ``w``: shapes ``(m, p), (k,), (m, k)``."""
    if w.size == 0:
        return (y < 0).astype(float)
    scale = float(np.max(np.abs(w)))
    if method in ("auto", "ncx2") and np.ptp(w) <= 1e-12 * scale:
        law = st.ncx2(w.size, delta.sum(axis=1, keepdims=True))
        return law.sf(y / w[0]) if w[0] > 0 else law.cdf(y / w[0])
    if method == "ncx2":
        raise _bad("method", "'ncx2' only for equal weights", method)
    same_sign = bool(np.all(w > 0) or np.all(w < 0))
    if method in ("auto", "ruben") and same_sign:
        flip = w[0] < 0
        out = _ruben_sf(-y if flip else y, -w if flip else w, delta, tol, RUBEN_MAX_TERMS)
        if out is not None:
            return 1.0 - out if flip else out
        if method == "ruben":
            raise DesignError(f"Ruben mixture needs more than {RUBEN_MAX_TERMS} terms "
                              f"(weight spread {scale / np.min(np.abs(w)):.3g}); use method='imhof'")
    elif method == "ruben":
        raise _bad("method", "'ruben' only for weights of one sign", method)
    out = np.empty(y.shape)
    for i in range(y.shape[0]):
        for j in range(y.shape[1]):
            out[i, j] = _imhof_sf(float(y[i, j]), w, delta[i], tol)
    return out


def generalized_chi2_sf(x, weights, noncentralities, offset: float = 0.0, *,
                        tol: float = SF_TOL, method: str = "auto"):
    """``Pr(Q > x)`` for ``Q = sum_j w_j chi2_1(delta_j) + offset`` (independent terms).

    Parameters
    ----------
    x : float or array_like
        Thresholds; the result has the shape of ``x``.
    weights, noncentralities : array_like, shape (k,)
        Real weights ``w_j`` (zeros are dropped) and ``delta_j >= 0``.
    offset : float
        Deterministic part of ``Q``.
    tol : float
        Absolute accuracy of the result.
    method : {"auto", "ncx2", "ruben", "imhof"}
        ``"ncx2"``: equal weights, ``Q - offset = w chi2(k, sum delta)`` (scipy, exact).
        ``"ruben"``: weights of one sign, Ruben's mixture with an FFT-computed mixing law
        and a Chernoff bound on the omitted terms. ``"imhof"``: Imhof's integral, any
        weights. ``"auto"`` takes the first that applies (Imhof when the mixture would
        need more than ``RUBEN_MAX_TERMS`` terms, i.e. for a large weight spread).

    Returns float or ndarray. Raises ValueError for invalid arguments, DesignError when the
    chosen method cannot reach ``tol``.
    """
    w = np.asarray(weights, float).ravel()
    d = np.asarray(noncentralities, float).ravel()
    if w.shape != d.shape:
        raise _bad("noncentralities", f"{w.size} values (one per weight)", d.size)
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(d)) and np.all(d >= 0)):
        raise _bad("weights/noncentralities", "finite weights and noncentralities >= 0", (w, d))
    _check_method(method, tol)
    xa = np.asarray(x, float)
    keep = w != 0
    y = (xa.ravel() - float(offset))[None, :]
    out = _sf_batch(y, w[keep], d[keep][None, :], tol, method)[0]
    return float(out[0]) if xa.ndim == 0 else out.reshape(xa.shape)


def _check_method(method: str, tol: float) -> None:
    if method not in ("auto", "ncx2", "ruben", "imhof"):
        raise _bad("method", "one of 'auto', 'ncx2', 'ruben', 'imhof'", method)
    if not (1e-15 <= tol < 1):
        raise _bad("tol", "an absolute accuracy in [1e-15, 1)", tol)


def _psd_eig(cov) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (near-zero ones set to 0) and eigenvectors of a symmetric PSD ``cov``.

    Eigenvalues within ``100 n eps`` of zero relative to the largest are the numerical null
    space; eigenvalues below ``-1e-8`` times the largest make ``cov`` not PSD.
    """
    S = np.asarray(cov, float)
    if S.ndim != 2 or S.shape[0] != S.shape[1] or not np.all(np.isfinite(S)):
        raise _bad("cov", "a finite square matrix", S.shape)
    scale = float(np.max(np.abs(S))) if S.size else 0.0
    if np.max(np.abs(S - S.T), initial=0.0) > 1e-10 * scale:
        raise _bad("cov", "a symmetric matrix", "asymmetry " + str(np.max(np.abs(S - S.T))))
    lam, V = np.linalg.eigh(0.5 * (S + S.T))
    top = float(np.max(np.abs(lam), initial=0.0))
    if lam.size and lam.min() < -1e-8 * top:
        raise _bad("cov", "a positive semidefinite matrix", f"eigenvalue {lam.min():.3g}")
    lam = np.where(lam <= 100 * S.shape[0] * np.finfo(float).eps * top, 0.0, lam)
    return lam, V


def _project(mean, lam: np.ndarray, V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mu = np.asarray(mean, float)
    if mu.shape[-1:] != (V.shape[0],) or mu.ndim > 2 or not np.all(np.isfinite(mu)):
        raise _bad("mean", f"finite array of shape (n,) or (m, n) with n = {V.shape[0]}", mu.shape)
    b = np.atleast_2d(mu) @ V
    pos = lam > 0
    return (b[:, pos] ** 2) / lam[pos], np.sum(b[:, ~pos] ** 2, axis=1)


def gaussian_quadratic_law(mean, cov) -> GeneralizedChi2:
    """The law of ``||z||^2`` for ``z ~ N(mean, cov)`` as a :class:`GeneralizedChi2`.

    With ``cov = V diag(lambda) V^T`` and ``b = V^T mean``: weights ``lambda_j > 0``,
    ``delta_j = b_j^2 / lambda_j``, and ``offset = sum b_j^2`` over ``lambda_j = 0``.
    """
    lam, V = _psd_eig(cov)
    delta, offset = _project(np.asarray(mean, float).ravel(), lam, V)
    return GeneralizedChi2(tuple(float(v) for v in lam[lam > 0]), tuple(float(v) for v in delta[0]),
                           float(offset[0]))


def gaussian_quadratic_sf(x, mean, cov, *, tol: float = SF_TOL, method: str = "auto"):
    """``Pr(||z||^2 > x)`` for ``z ~ N(mean, cov)``: the alarm probability of a chi-square test.

    Parameters
    ----------
    x : float or array_like, shape (p,)
        Thresholds.
    mean : array_like, shape (n,) or (m, n)
        One mean or a batch of means sharing ``cov`` (one decomposition, one FFT batch).
    cov : array_like, shape (n, n)
        Symmetric positive semidefinite; null directions contribute ``(v_j^T mean)^2``
        deterministically (see :func:`gaussian_quadratic_law`).
    tol, method
        As in :func:`generalized_chi2_sf`; ``cov = c I`` gives scipy's ``ncx2`` exactly.

    Returns float or ndarray of shape ``mean.shape[:-1] + x.shape``.
    """
    _check_method(method, tol)
    lam, V = _psd_eig(cov)
    delta, offset = _project(mean, lam, V)
    xa = np.asarray(x, float)
    if xa.ndim > 1:
        raise _bad("x", "a scalar or a 1-D array", xa.shape)
    y = xa.ravel()[None, :] - offset[:, None]
    out = _sf_batch(y, lam[lam > 0], delta, tol, method)
    shape = np.shape(mean)[:-1] + xa.shape
    return float(out.ravel()[0]) if shape == () else out.reshape(shape)
