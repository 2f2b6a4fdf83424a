"""Predicted alarm laws of a chi-square detector under a fault or attack, and the statistical claims that test them.

A detector ``J_k = ||r_k||^2`` on a whitened residual (``eq15-55a``, Algorithm 1, ``eq-PFD3``)
sees, by the theorems the predictions rest on (:mod:`cpsdesign.verification.predict`), ``r_k = e_k + s_k``
with ``e_k ~ N(0, I)`` white and ``s_k`` the deterministic signature of the fault or attack; a
random (white Gaussian) part of the injected signal adds a Gaussian term of covariance
``C_k`` (:func:`random_covariance`). The per-sample alarm probability is therefore
``p_k = Pr(||z||^2 > J_th)``, ``z ~ N(s_k, I + C_k)`` (:func:`alarm_probabilities`, a
generalized chi-square tail).

For a deterministic signature the ``e_k`` are independent, so the alarms are independent
Bernoulli(``p_k``) trials and two exact consequences are tested:

* the number of alarms over a window and the runs (:func:`rate_claim`; conservative binomial
  bound of the Poisson-binomial law, :func:`cpsdesign.verification.stats.poisson_binomial_test`);
* the delay to the first alarm after an onset: ``Pr(T <= d) = 1 - prod_{j <= d} (1 - p_j)``; the
  number of runs whose delay is at most the predicted median ``d*`` is ``Binomial(runs, q)``
  with ``q = Pr(T <= d*)`` (:func:`delay_claim`).

A colored random part (a random fault seen through the residual generator's dynamics) makes
successive alarms slightly dependent; the claims then rest on the exact marginal law and the
independence approximation, which the descriptions state.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.stats as st

from ...lti.systems import ss_data
from .. import quadform, stats
from ..claims import Claim, claim_failed, statistical_claim


def random_covariance(G, var: np.ndarray) -> np.ndarray:
    """Per-sample covariance ``(T, p, p)`` of ``G w`` for white ``w`` of elementwise variance ``var`` ``(T, m)``.

    Exact from a zero initial state: ``X_{k+1} = A X_k A^T + B V_k B^T``,
    ``Cov_k = C X_k C^T + D V_k D^T`` with ``V_k = diag(var_k)``.
    """
    A, B, C, D = ss_data(G)
    T = var.shape[0]
    out = np.empty((T, C.shape[0], C.shape[0]))
    X = np.zeros((A.shape[0], A.shape[0]))
    for k in range(T):
        V = np.diag(var[k])
        out[k] = C @ X @ C.T + D @ V @ D.T
        X = A @ X @ A.T + B @ V @ B.T
    return 0.5 * (out + np.swapaxes(out, 1, 2))


def alarm_probabilities(threshold: float, mean: np.ndarray, cov: np.ndarray | None = None) -> np.ndarray:
    """``p_k = Pr(||z_k||^2 > threshold)``, ``z_k ~ N(mean_k, I + cov_k)``; ``mean`` ``(T, n)``, ``cov`` ``(T, n, n)`` or None."""
    mean = np.asarray(mean, float)
    T, n = mean.shape
    eye = np.eye(n)
    if cov is None or not np.any(cov):
        return np.asarray(quadform.gaussian_quadratic_sf(threshold, mean, eye), float).reshape(T)
    p = np.empty(T)
    # The covariance of a random part settles geometrically: group samples whose covariances agree
    # to 10 significant digits and evaluate each group in one batched call.
    key = np.round(cov.reshape(T, -1) / max(float(np.abs(cov).max()), 1e-300), 10)
    groups: dict[bytes, list[int]] = {}
    for k in range(T):
        groups.setdefault(key[k].tobytes(), []).append(k)
    for idx in groups.values():
        p[idx] = np.asarray(quadform.gaussian_quadratic_sf(threshold, mean[idx], eye + cov[idx[0]]), float).reshape(-1)
    return np.clip(p, 0.0, 1.0)


def rate_claim(id_: str, kind: str, what: str, alarms: np.ndarray, p: np.ndarray, k0: int, k1: int) -> Claim:
    """Alarms of ``runs`` runs over samples ``[k0, k1)`` vs the predicted per-sample probabilities ``p``."""
    a = np.asarray(alarms[:, k0:k1], bool)
    if a.size == 0:
        return claim_failed(id_, kind, f"{what}: the window [{k0}, {k1}) holds no samples")
    runs = a.shape[0]
    probs = np.asarray(p[k0:k1], float)
    k, n = int(a.sum()), int(a.size)
    pred = float(probs.mean())
    pv = stats.poisson_binomial_test(k, probs, np.full(probs.size, runs, dtype=np.int64))
    return statistical_claim(id_, kind, f"{what}: {k} alarms in {n} samples (rate {k / n:.4g}), predicted "
                             f"rate {pred:.4g} (per-sample alarm probabilities of the predicted law)",
                             k / n, pred, pv, k=k, n=n)


def first_alarm(alarms: np.ndarray, k0: int, k1: int) -> np.ndarray:
    """Samples from ``k0`` to the first alarm in ``[k0, k1)`` per run (``-1`` if none)."""
    a = np.asarray(alarms[:, k0:k1], bool)
    hit = a.any(axis=1)
    return np.where(hit, np.argmax(a, axis=1), -1)


def delay_law(p: np.ndarray, k0: int, k1: int) -> np.ndarray:
    """``Pr(T <= d)`` for ``d = 0 .. k1 - k0 - 1``: first alarm of independent trials ``p[k0:k1]``."""
    q = np.asarray(p[k0:k1], float)
    with np.errstate(divide="ignore"):
        return 1.0 - np.exp(np.cumsum(np.log1p(-np.clip(q, 0.0, 1.0))))


def delay_claim(id_: str, kind: str, what: str, alarms: np.ndarray, p: np.ndarray, k0: int, k1: int,
                dt: float) -> Claim:
    """Runs whose first alarm after ``k0`` comes within the predicted median delay, vs its probability."""
    if k1 <= k0:
        return claim_failed(id_, kind, f"{what}: empty onset window")
    cdf = delay_law(p, k0, k1)
    d_star = int(np.searchsorted(cdf, 0.5)) if cdf[-1] >= 0.5 else cdf.size - 1
    q = float(cdf[d_star])
    d = first_alarm(alarms, k0, k1)
    runs = d.size
    hits = int(np.count_nonzero((d >= 0) & (d <= d_star)))
    measured = np.where(d >= 0, d * dt, math.inf)
    med = float(np.median(measured))
    if q >= 1.0 - 1e-15 or q <= 1e-15:  # a rounding-level tail: the exact one-sided tail toward the unlikely side
        pv = float(st.binom.cdf(hits, runs, q)) if q > 0.5 else float(st.binom.sf(hits - 1, runs, q))
    else:
        pv = stats.binomial_test(hits, runs, q)
    return statistical_claim(
        id_, kind, f"{what}: first alarm within the predicted median delay {d_star * dt:.4g} s in {hits} of "
        f"{runs} runs (predicted probability {q:.4g}); measured median delay {med:.4g} s",
        hits / runs, q, pv, k=hits, n=runs, details=delay_details(med, d_star * dt))


def pooled_delay_claim(id_: str, kind: str, what: str, alarms: np.ndarray, p: np.ndarray,
                       onsets: list[tuple[int, int]], dt: float) -> Claim:
    """:func:`delay_claim` pooled over several onsets (e.g. the on-phases of periodic attacks).

    Each onset has its own predicted median; the hits over runs x onsets are a sum of binomials,
    tested by the conservative Poisson-binomial bound.
    """
    hits_total, qs, counts = 0, [], []
    runs = alarms.shape[0]
    meds, measured = [], []
    for k0, k1 in onsets:
        cdf = delay_law(p, k0, k1)
        d_star = int(np.searchsorted(cdf, 0.5)) if cdf[-1] >= 0.5 else cdf.size - 1
        d = first_alarm(alarms, k0, k1)
        hits_total += int(np.count_nonzero((d >= 0) & (d <= d_star)))
        measured.append(np.where(d >= 0, d * dt, math.inf))
        qs.append(float(cdf[d_star]))
        counts.append(runs)
        meds.append(d_star * dt)
    n = runs * len(onsets)
    pv = stats.poisson_binomial_test(hits_total, np.array(qs), np.array(counts, dtype=np.int64))
    return statistical_claim(
        id_, kind, f"{what}: first alarm within the predicted median delay ({', '.join(f'{m:.3g}' for m in meds)} s) "
        f"in {hits_total} of {n} onsets x runs (predicted {float(np.mean(qs)):.4g})",
        hits_total / n, float(np.mean(qs)), pv, k=hits_total, n=n,
        details=delay_details(float(np.median(np.concatenate(measured))), float(np.median(meds))))


def delay_details(measured: float, predicted: float) -> dict[str, float]:
    """A delay claim's :attr:`~cpsdesign.verification.claims.Claim.details`: median delays in seconds.

    ``measured`` is the median over runs (and onsets) of the first alarm's delay, infinite when
    more than half the runs raise none; ``predicted`` the predicted median (over onsets: the
    median of their predicted medians).
    """
    return {"measured_median_delay_s": float(measured), "predicted_median_delay_s": float(predicted)}
