"""Quantiles of the central and noncentral chi-square distributions, each confirmed twice.

Every detector threshold of the paper is a chi-square quantile: the central
``chi2_{1-alpha}(k_y)`` of the fault test (first ``eq15-55a``), of the attack test
(Algorithm 1, second ``eq15-55a``) and of the additive stealthy test (``eq-PFD3``), and
a noncentral ``chi2((s+1) k_y, L_u^2)`` quantile for the switch-off detector (the theorem
after ``eq16-16``).

The primary route is ``scipy.stats`` (``chi2.isf``/``chi2.ppf`` and the Boost-based
``ncx2.isf``/``ncx2.ppf``). scipy's ``ncx2`` has had tail accuracy problems, so every
quantile is recomputed by an independent route: the Poisson-mixture series

    Pr(X <= x) = sum_j  e^{-lambda/2} (lambda/2)^j / j!  P((k + 2 j)/2, x/2)

(``P`` the regularized lower incomplete gamma function, ``Q = 1 - P`` for the upper tail,
each tail summed directly so that neither suffers cancellation), evaluated in ``mpmath``
at 32 significant digits with a rigorous truncation bound. The scipy quantile ``x`` is
confirmed when the series tail at ``x / (1 + rtol)`` and ``x / (1 - rtol)`` brackets the
probability (the tail is monotone, so the series quantile is then within ``rtol`` of ``x``);
otherwise the series is inverted by a bracketing root finder on the logarithm of the tail,
and if the two routes disagree by more than ``rtol`` (relative) a
:class:`~cpsdesign.errors.DesignError` is raised naming both values.
"""

from __future__ import annotations

import math

import mpmath
import scipy.stats as st

from ..errors import DesignError

__all__ = ["QUANTILE_RTOL", "chi2_threshold", "ncx2_quantile", "ncx2_tail_mp"]

#: Relative tolerance between the scipy and the mpmath quantile.
QUANTILE_RTOL = 1e-8

_DPS = 32
_MAX_TERMS = 100_000


def _check_args(p: float, df: float, nc: float) -> None:
    if not (0.0 < p < 1.0):
        raise ValueError(f"probability must lie in (0, 1); got {p!r}")
    if not (df > 0 and math.isfinite(df)):
        raise ValueError(f"degrees of freedom must be positive; got {df!r}")
    if not (nc >= 0 and math.isfinite(nc)):
        raise ValueError(f"noncentrality must be >= 0; got {nc!r}")


def _mp_tail(x: mpmath.mpf, df: float, nc: float, upper: bool) -> mpmath.mpf:
    """``Pr(X > x)`` (``upper``) or ``Pr(X <= x)`` of ``chi2(df, nc)`` by the Poisson series.

    The sum runs over a window ``[j_lo, j_hi]`` of Poisson indices grown outwards from the
    mode ``floor(nc/2)`` until the rigorous bound on the omitted terms is below ``eps`` times
    the partial sum. The gamma factors ``P((df+2j)/2, x/2)`` decrease and ``Q`` increase in
    ``j`` and lie in ``[0, 1]``, so the omitted terms below ``j_lo`` are bounded by the
    Poisson mass below ``j_lo`` times 1 (lower tail) or times the ``j_lo`` term (upper tail),
    and symmetrically above ``j_hi``.
    """
    mp = mpmath.mp
    if x <= 0:
        return mp.mpf(1) if upper else mp.mpf(0)
    y, h, a0 = x / 2, mp.mpf(nc) / 2, mp.mpf(df) / 2

    def gamma_factor(j: int):
        if upper:
            return mp.gammainc(a0 + j, y, mp.inf, regularized=True)
        return mp.gammainc(a0 + j, 0, y, regularized=True)

    if h == 0:
        return gamma_factor(0)

    def weight(j: int):
        return mp.exp(-h + j * mp.log(h) - mp.loggamma(j + 1))

    def chernoff(m: int):
        # Chernoff bound exp(-h) (e h / m)^m on Pr(N <= m) for m <= h and Pr(N >= m) for m >= h.
        return mp.exp(-h + m * (1 + mp.log(h / m))) if m > 0 else mp.exp(-h)

    eps = mp.mpf(10) ** (-(_DPS - 8))
    j_lo = j_hi = int(mp.floor(h))
    g_lo = g_hi = gamma_factor(j_lo)
    total = weight(j_lo) * g_lo
    for _ in range(_MAX_TERMS):
        below = chernoff(j_lo - 1) if j_lo > 0 else mp.mpf(0)  # >= Pr(N <= j_lo - 1)
        above = chernoff(j_hi + 1)  # >= Pr(N >= j_hi + 1)
        err_below = below * (g_lo if upper else 1)
        err_above = above * (1 if upper else g_hi)
        if err_below + err_above <= eps * total:
            return total
        if err_below >= err_above:
            j_lo -= 1
            g_lo = gamma_factor(j_lo)
            total += weight(j_lo) * g_lo
        else:
            j_hi += 1
            g_hi = gamma_factor(j_hi)
            total += weight(j_hi) * g_hi
    raise DesignError(f"noncentral chi-square series did not converge (df={df}, nc={nc}, x={x})")


def ncx2_tail_mp(x: float, df: float, nc: float = 0.0, *, upper: bool = False) -> float:
    """Tail probability of ``chi2(df, nc)`` by the Poisson-mixture series in ``mpmath``.

    Parameters
    ----------
    x : float
        Point of evaluation.
    df, nc : float
        Degrees of freedom (> 0) and noncentrality (>= 0; 0 gives the central law).
    upper : bool
        ``True`` for ``Pr(X > x)``, ``False`` for ``Pr(X <= x)``.
    """
    with mpmath.workdps(_DPS):
        return float(_mp_tail(mpmath.mpf(x), df, nc, upper))


def _mp_quantile(p: float, df: float, nc: float, upper: bool) -> float:
    """Invert the series tail by a bracketing root finder on ``log(tail) - log(p)``."""
    mp = mpmath.mp
    with mpmath.workdps(_DPS):
        log_p = mp.log(p)

        def f(x):
            t = _mp_tail(x, df, nc, upper)
            return (mp.log(t) if t > 0 else -mp.inf) - log_p

        # f decreases in x for the upper tail and increases for the lower one.
        sign = -1 if upper else 1
        mean, sd = df + nc, math.sqrt(2.0 * (df + 2.0 * nc))
        lo, hi = max(mean - 4 * sd, mean / 64), mean + 4 * sd
        while sign * f(mp.mpf(lo)) > 0:
            lo /= 4
            if lo < 1e-300:
                raise DesignError(f"cannot bracket the chi-square quantile (p={p}, df={df}, nc={nc})")
        while sign * f(mp.mpf(hi)) < 0:
            hi = 2 * hi + sd
        a, b = mp.mpf(lo), mp.mpf(hi)
        # Bisection to a tight bracket, then the Anderson-Bjorck bracketing secant.
        for _ in range(8):
            m = (a + b) / 2
            if sign * f(m) < 0:
                a = m
            else:
                b = m
        root = mp.findroot(f, (a, b), solver="anderson")
        return float(root)


def _brackets(x: float, p: float, df: float, nc: float, upper: bool, rtol: float) -> bool:
    """Whether the series quantile lies in ``[x / (1 + rtol), x / (1 - rtol)]``.

    That interval is exactly the set of ``x_mp`` with ``|x - x_mp| <= rtol x_mp``, and the tail
    is monotone in its argument, so two series evaluations decide the confirmation that
    :func:`_mp_quantile` (about twenty evaluations) would: ``Pr(X <= a) <= p <= Pr(X <= b)``
    for the lower tail, ``Pr(X > a) >= p >= Pr(X > b)`` for the upper one.
    """
    with mpmath.workdps(_DPS):
        a, b = mpmath.mpf(x) / (1 + rtol), mpmath.mpf(x) / (1 - rtol)
        t_a, t_b, pm = _mp_tail(a, df, nc, upper), _mp_tail(b, df, nc, upper), mpmath.mpf(p)
        return bool(t_a >= pm >= t_b) if upper else bool(t_a <= pm <= t_b)


def ncx2_quantile(p: float, df: float, nc: float = 0.0, *, upper: bool = False,
                  rtol: float = QUANTILE_RTOL) -> float:
    """Quantile of the (noncentral) chi-square law, confirmed by an independent route.

    Parameters
    ----------
    p : float
        Tail probability in ``(0, 1)``.
    df, nc : float
        Degrees of freedom and noncentrality ``lambda`` (``chi2(df, lambda)`` is the law of
        ``||z||^2`` with ``z ~ N(mu, I_df)``, ``||mu||^2 = lambda``).
    upper : bool
        ``False``: the lower quantile ``x`` with ``Pr(X <= x) = p``;
        ``True``: the upper quantile ``x`` with ``Pr(X > x) = p``.
    rtol : float
        Largest accepted relative difference between the two routes.

    Returns
    -------
    float
        The scipy quantile, after the mpmath series has confirmed it: the series tail at
        ``x / (1 + rtol)`` and ``x / (1 - rtol)`` brackets ``p`` (:func:`_brackets`); only
        when it does not is the series quantile computed, for the comparison and the message.

    Raises
    ------
    DesignError
        If scipy and the series disagree by more than ``rtol`` (or scipy is not finite).
    """
    _check_args(p, df, nc)
    if nc == 0.0:
        x_sp = st.chi2.isf(p, df) if upper else st.chi2.ppf(p, df)
        route = "scipy.stats.chi2"
    else:
        x_sp = st.ncx2.isf(p, df, nc) if upper else st.ncx2.ppf(p, df, nc)
        route = "scipy.stats.ncx2"
    x_sp = float(x_sp)
    if math.isfinite(x_sp) and x_sp > 0.0 and _brackets(x_sp, p, df, nc, upper, rtol):
        return x_sp
    x_mp = _mp_quantile(p, df, nc, upper)
    if not math.isfinite(x_sp) or abs(x_sp - x_mp) > rtol * abs(x_mp):
        tail = "upper" if upper else "lower"
        raise DesignError(
            f"chi-square quantile disagreement ({tail} tail p={p:g}, df={df:g}, nc={nc:g}): "
            f"{route} gives {x_sp!r}, the mpmath Poisson-series route gives {x_mp!r} "
            f"(relative tolerance {rtol:g})"
        )
    return x_sp


def chi2_threshold(dof: int, far: float) -> float:
    """Threshold ``chi2_{1-alpha}(dof)`` of a chi-square test with false-alarm rate ``far``.

    This is the upper ``far``-quantile, ``Pr(chi2(dof) > J_th) = far``, as used by the fault
    detector (first ``eq15-55a``: ``J_rel,th = X_alpha^2(k_y)``), the attack detector
    (Algorithm 1) and the additive stealthy test (``eq-PFD3``). For ``dof = 3``,
    ``far = 0.01`` it is 11.3449 (the paper prints 11.3450). Confirmed by
    :func:`ncx2_quantile`'s independent mpmath route.
    """
    if int(dof) != dof or dof < 1:
        raise ValueError(f"dof must be a positive integer; got {dof!r}")
    return ncx2_quantile(far, int(dof), 0.0, upper=True)
