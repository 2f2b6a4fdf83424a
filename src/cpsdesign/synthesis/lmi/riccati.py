"""Riccati reference for H-infinity synthesis (slycot SB10DD, gamma bisection) for cross-checks.

For tests and benchmarks only: it cross-checks the LMI routes of :mod:`cpsdesign.synthesis.lmi`, and
no design step depends on it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import control as ct

from ...lti.norms import hinf_norm
from ...lti.systems import is_schur, ss, ss_data
from ...lti.tolerances import VERIFY_RTOL

__all__ = ["RiccatiReference", "riccati_hinf_bisection"]


@dataclass(frozen=True)
class RiccatiReference:
    """Result of :func:`riccati_hinf_bisection`.

    Attributes
    ----------
    gamma : float or None
        Best *validated* level: the recomputed closed-loop norm of the best SB10DD controller
        that stabilizes the loop; ``None`` when no SB10DD controller validated.
    level : float or None
        The SB10DD ``gamma`` argument that produced it.
    K : control.StateSpace or None
    calls, rejected : int
        SB10DD calls, and controllers SB10DD returned that failed validation.
    time : float
        Seconds.
    """

    gamma: float | None
    level: float | None
    K: ct.StateSpace | None
    calls: int
    rejected: int
    time: float


def riccati_hinf_bisection(
    P: ct.StateSpace, n_u: int, n_y: int, *, rtol: float = 1e-7, gamma_max: float = 1e8,
    max_calls: int = 200,
) -> RiccatiReference:
    """Independent Riccati reference: slycot ``SB10DD`` with gamma bisection, every controller validated.

    A level counts as achieved only when SB10DD returns a controller whose closed loop
    (python-control's ``StateSpace.lft``) is stable and whose recomputed norm is at most
    ``level * (1 + VERIFY_RTOL)`` (:data:`cpsdesign.lti.tolerances.VERIFY_RTOL`). SB10DD is not a
    safe reference on singular problems (its admissibility test can accept destabilizing
    controllers), hence the validation.
    """
    import slycot

    t0 = time.perf_counter()
    A, B, C, D = ss_data(P)
    n, m = B.shape
    p = C.shape[0]
    calls = rejected = 0
    best: tuple[float, float, ct.StateSpace] | None = None

    def attempt(g: float) -> bool:
        nonlocal calls, rejected, best
        calls += 1
        try:
            # SB10DD may overwrite its array arguments: pass copies.
            out = slycot.sb10dd(n, m, p, int(n_u), int(n_y), g, A.copy(), B.copy(), C.copy(),
                                D.copy())
        except slycot.exceptions.SlycotError:  # SB10DD's INFO > 0: level not achieved
            return False
        Ak, Bk, Ck, Dk = out[1:5]
        K = ss(Ak, Bk, Ck, Dk, P.dt)
        cl = P.lft(K, nu=n_u, ny=n_y)
        if not is_schur(cl.A):
            rejected += 1
            return False
        g_ver = hinf_norm(cl).gamma
        if g_ver > g * (1.0 + VERIFY_RTOL):
            rejected += 1
            return False
        if best is None or g_ver < best[0]:
            best = (g_ver, g, K)
        return True

    hi = 1.0
    while not attempt(hi):
        hi *= 2.0
        if hi > gamma_max or calls >= max_calls:
            return RiccatiReference(None, None, None, calls, rejected, time.perf_counter() - t0)
    lo = 0.0
    while hi - lo > rtol * hi and calls < max_calls:
        mid = 0.5 * (lo + hi)
        if attempt(mid):
            hi = min(mid, best[0]) if best is not None else mid
        else:
            lo = mid
    assert best is not None  # attempt(hi) succeeded
    g_best, level, K = best
    return RiccatiReference(g_best, level, K, calls, rejected, time.perf_counter() - t0)
