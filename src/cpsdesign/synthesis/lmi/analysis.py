"""H-infinity norm of a stable discrete system by the bounded-real lemma (LMI in P, gamma).

The discrete bounded-real lemma in Schur-complement form, linear in ``P`` and ``gamma``::

    ||(A, B, C, D)||_inf < gamma  and A Schur   <=>   exists P > 0:
    [ -P    P A    P B     0   ]
    [ A'P   -P     0       C'  ]  < 0 .
    [ B'P   0    -gamma I  D'  ]
    [ 0     C      D    -gamma I]

The result is compared in its certificate with :func:`cpsdesign.lti.norms.hinf_norm`
(level-set method, no LMI).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import control as ct
import numpy as np

from ...lti.norms import hinf_norm
from ...lti.systems import balanced_minimal, ss_data
from .solver import (
    ANALYSIS_SETTINGS, Certificate, SolverSettings, Timer, certificate, condition_number, require_stable, solve, solved,
    sym,
)

__all__ = ["NormLMI", "hinf_norm_lmi"]


@dataclass(frozen=True)
class NormLMI:
    """Result of :func:`hinf_norm_lmi`: ``gamma`` is the LMI value, ``certificate`` the check."""

    gamma: float
    certificate: Certificate


def hinf_norm_lmi(sys: ct.StateSpace, settings: SolverSettings = ANALYSIS_SETTINGS) -> NormLMI:
    """``||G||_inf`` of a stable discrete system by the bounded-real lemma.

    Solves ``min gamma`` subject to the BRL (module docstring) with ``P >> eps * I`` on a
    balanced realization of ``G`` scaled so that ``||G||_inf <= 1``; the result is compared
    with :func:`cpsdesign.lti.norms.hinf_norm` in the certificate.

    Raises
    ------
    DesignError
        If ``G`` is unstable.
    SolverError
        If Clarabel does not return 'optimal'.
    """
    import cvxpy as cp

    timer = Timer()
    require_stable(sys, "the system whose norm is requested")
    ref = hinf_norm(sys)
    Gb, _ = balanced_minimal(sys)
    A, B, C, D = ss_data(Gb)
    n, m = B.shape
    p = C.shape[0]
    if n == 0 or ref.gamma <= 0.0:
        g = float(np.linalg.norm(D, 2)) if D.size else 0.0
        cert = certificate("H-infinity norm (BRL)", timer, settings, backoff=0.0, gamma_lmi=g,
                           gamma_backoff=g, gamma_verified=ref.gamma,
                           spectral_radius=ref.spectral_radius, cond={})
        return NormLMI(g, cert)
    # Normalize the output so that gamma is O(1): the margin eps is then relative.
    s = 1.0 / ref.gamma
    C, D = s * C, s * D
    eps = settings.eps

    P = cp.Variable((n, n), symmetric=True, name="P")
    gamma = cp.Variable(name="gamma")
    t = time.perf_counter()
    Z = np.zeros
    brl = cp.bmat([
        [-P, P @ A, P @ B, Z((n, p))],
        [A.T @ P, -P, Z((n, m)), C.T],
        [B.T @ P, Z((m, n)), -gamma * np.eye(m), D.T],
        [Z((p, n)), C, D, -gamma * np.eye(p)],
    ])
    k = brl.shape[0]
    cons = [sym(brl) << -eps * np.eye(k), P >> eps * np.eye(n)]
    prob = cp.Problem(cp.Minimize(gamma), cons)
    timer.setup += time.perf_counter() - t
    solve(prob, "H-infinity norm by the bounded-real lemma", settings, timer,
          "check that the system is stable and well scaled, or relax tol_feas")
    g = float(solved(gamma)) / s
    cert = certificate("H-infinity norm (BRL)", timer, settings, backoff=0.0, gamma_lmi=g,
                       gamma_backoff=g, gamma_verified=ref.gamma,
                       spectral_radius=ref.spectral_radius, cond={"P": condition_number(solved(P))})
    return NormLMI(g, cert)
