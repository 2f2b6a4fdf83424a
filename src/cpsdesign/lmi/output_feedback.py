"""Full-order discrete H-infinity output-feedback synthesis by LMIs, and its closed loop.

:func:`hinf_syn` solves the elimination LMIs of Gahinet & Apkarian (1994, Thm. 5.1,
discrete case) in ``(R, S)``, rebuilds a closed-loop Lyapunov matrix from ``(R, S)`` and the
controller from one more LMI (``D22 != 0`` by loop shifting); :func:`lft_closed_loop` forms
the lower LFT the result is verified on (stability and :func:`cpsdesign.norms.hinf_norm`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import control as ct
import numpy as np
import scipy.linalg as sla

from .. import tolerances
from ..errors import DesignError, SolverError
from ..lti import SCHUR_MARGIN, Array, spectral_radius, ss, ss_data, static_gain
from ..norms import hinf_norm
from .solver import (
    OUTPUT_FEEDBACK_SETTINGS, Certificate, SolverSettings, Timer, certificate, condition_number,
    solve, sym,
)

__all__ = [
    "HinfSynthesis", "LOOP_SHIFT_COND_MAX", "RS_BOUND", "RS_BOUND_RAISES", "VERIFY_RTOL",
    "hinf_syn", "lft_closed_loop",
]

#: A controller counts as verified when its recomputed closed-loop norm is at most the LMI
#: level times ``1 + VERIFY_RTOL`` (:data:`cpsdesign.tolerances.VERIFY_RTOL`).
VERIFY_RTOL = tolerances.VERIFY_RTOL
#: Loop shifting ``K = K0 (I + D22 K0)^{-1}`` is refused when ``cond(I + Dk D22)`` exceeds this
#: (:data:`cpsdesign.tolerances.COND_MAX`).
LOOP_SHIFT_COND_MAX = tolerances.COND_MAX
#: Initial bound of ``R`` and ``S`` in the optimal-level SDP; raised 100x (at most
#: ``RS_BOUND_RAISES`` times) while the solution reaches 90 % of it.
RS_BOUND = 1e4
RS_BOUND_RAISES = 4


@dataclass(frozen=True)
class HinfSynthesis:
    """Result of :func:`hinf_syn` (controller ``u = K y``, negative sign absorbed in ``K``)."""

    K: ct.StateSpace
    gamma: float
    closed_loop: ct.StateSpace
    certificate: Certificate


@dataclass(frozen=True)
class _Partition:
    """Blocks of a generalized plant: inputs ``[w; u]``, outputs ``[z; y]``."""

    A: Array
    B1: Array
    B2: Array
    C1: Array
    C2: Array
    D11: Array
    D12: Array
    D21: Array
    D22: Array


def _partition(P: ct.StateSpace, n_u: int, n_y: int) -> _Partition:
    A, B, C, D = ss_data(P)
    m1, p1 = B.shape[1] - n_u, C.shape[0] - n_y
    if m1 < 0 or p1 < 0:
        raise ValueError(f"plant has {B.shape[1]} inputs / {C.shape[0]} outputs; "
                         f"n_u={n_u}, n_y={n_y} do not fit")
    return _Partition(A, B[:, :m1], B[:, m1:], C[:p1], C[p1:], D[:p1, :m1], D[:p1, m1:],
                      D[p1:, :m1], D[p1:, m1:])


def lft_closed_loop(P: ct.StateSpace, K: ct.StateSpace, n_u: int, n_y: int) -> ct.StateSpace:
    """Lower LFT ``w -> z`` of the plant ``P`` and the controller ``u = K y``.

    ``P`` has inputs ``[w; u]`` and outputs ``[z; y]``.

    The algebraic loop ``y = ... + D22 u``, ``u = ... + Dk y`` is solved exactly
    (``I - D22 Dk`` must be invertible). States: plant's, then controller's.
    """
    g = _partition(P, n_u, n_y)
    Ak, Bk, Ck, Dk = ss_data(K)
    n, nk = g.A.shape[0], Ak.shape[0]
    E = np.linalg.inv(np.eye(n_y) - g.D22 @ Dk)
    # y = E (C2 x + D22 Ck xk + D21 w);  u = Ck xk + Dk y
    Yx, Yk, Yw = E @ g.C2, E @ g.D22 @ Ck, E @ g.D21
    Ux, Uk, Uw = Dk @ Yx, Ck + Dk @ Yk, Dk @ Yw
    Acl = np.block([[g.A + g.B2 @ Ux, g.B2 @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    Bcl = np.vstack([g.B1 + g.B2 @ Uw, Bk @ Yw])
    Ccl = np.hstack([g.C1 + g.D12 @ Ux, g.D12 @ Uk])
    Dcl = g.D11 + g.D12 @ Uw
    return ss(Acl.reshape(n + nk, n + nk), Bcl.reshape(n + nk, -1),
              Ccl.reshape(g.C1.shape[0], n + nk), Dcl, P.dt)


def _null(M: Array) -> Array:
    return sla.null_space(M) if M.size else np.eye(M.shape[1])


def _scaled(g: _Partition) -> tuple[_Partition, float]:
    """Diagonal state balancing of ``A``, and ``z``, ``w`` scaled to unit data norms.

    Returns the scaled blocks and ``s`` with ``gamma_scaled = s * gamma``; ``u``, ``y`` are
    not scaled, so a controller of the scaled plant is one of the original plant.
    """
    _, (scl, _perm) = sla.matrix_balance(g.A, permute=False, separate=True)
    T, Ti = np.diag(scl), np.diag(1.0 / scl)
    A, B1, B2, C1, C2 = Ti @ g.A @ T, Ti @ g.B1, Ti @ g.B2, g.C1 @ T, g.C2 @ T
    D11, D12, D21 = g.D11, g.D12, g.D21
    s_z = 1.0 / max(np.linalg.norm(np.hstack([C1, D11, D12]), 2), 1e-300)
    s_w = 1.0 / max(np.linalg.norm(np.vstack([B1, D11, D21]), 2), 1e-300)
    C1, D11, D12 = s_z * C1, s_z * D11, s_z * D12
    B1, D11, D21 = s_w * B1, s_w * D11, s_w * D21
    return replace(g, A=A, B1=B1, B2=B2, C1=C1, C2=C2, D11=D11, D12=D12, D21=D21), s_z * s_w


class _OutputFeedbackLMIs:
    """The three SDPs of :func:`hinf_syn` on fixed scaled data (see its docstring).

    ``opt``: optimal level with ``R, S << rho1 I``; ``center``: largest margin ``t`` at the
    level ``gamma_b`` with ``R, S << rho I``; ``ctrl``: controller matrices for fixed
    ``(X, Y) = (R, S)`` at ``gamma_b``.
    """

    def __init__(self, g: _Partition, n_u: int, n_y: int, eps: float) -> None:
        import cvxpy as cp

        n, m1, p1 = g.A.shape[0], g.B1.shape[1], g.C1.shape[0]
        self.g, self.n, self.n_u, self.n_y, self.eps = g, n, n_u, n_y, eps
        self.N_R = sla.block_diag(_null(np.hstack([g.B2.T, g.D12.T])), np.eye(m1))
        self.N_S = sla.block_diag(_null(np.hstack([g.C2, g.D21])), np.eye(p1))
        self.R = cp.Variable((n, n), symmetric=True, name="R")
        self.S = cp.Variable((n, n), symmetric=True, name="S")
        self.gamma = cp.Variable(name="gamma")
        self.gamma_b = cp.Parameter(nonneg=True, name="gamma_b")
        self.rho = cp.Parameter(nonneg=True, name="rho")
        self.tm = cp.Variable(name="t")
        self._level_problems()
        self._controller_problem()

    def lmi_R(self, gm):
        import cvxpy as cp

        g, R, p1, m1 = self.g, self.R, self.g.C1.shape[0], self.g.B1.shape[1]
        inner = cp.bmat([
            [g.A @ R @ g.A.T - R, g.A @ R @ g.C1.T, g.B1],
            [g.C1 @ R @ g.A.T, -gm * np.eye(p1) + g.C1 @ R @ g.C1.T, g.D11],
            [g.B1.T, g.D11.T, -gm * np.eye(m1)],
        ])
        return sym(self.N_R.T @ inner @ self.N_R)

    def lmi_S(self, gm):
        import cvxpy as cp

        g, S, p1, m1 = self.g, self.S, self.g.C1.shape[0], self.g.B1.shape[1]
        inner = cp.bmat([
            [g.A.T @ S @ g.A - S, g.A.T @ S @ g.B1, g.C1.T],
            [g.B1.T @ S @ g.A, -gm * np.eye(m1) + g.B1.T @ S @ g.B1, g.D11.T],
            [g.C1, g.D11, -gm * np.eye(p1)],
        ])
        return sym(self.N_S.T @ inner @ self.N_S)

    def _level_problems(self) -> None:
        import cvxpy as cp

        n, R, S, eps = self.n, self.R, self.S, self.eps
        coupling = cp.bmat([[R, np.eye(n)], [np.eye(n), S]])
        I_R, I_S, I_2n = np.eye(self.N_R.shape[1]), np.eye(self.N_S.shape[1]), np.eye(2 * n)
        self.rho1 = cp.Parameter(nonneg=True, name="rho_1")
        # (1) optimal level; R, S bounded (the central path otherwise drifts to huge R, S along
        # directions that do not improve gamma); the bound is raised if it is active
        self.opt = cp.Problem(cp.Minimize(self.gamma), [
            self.lmi_R(self.gamma) << -eps * I_R, self.lmi_S(self.gamma) << -eps * I_S,
            sym(coupling) >> eps * I_2n,
            R << self.rho1 * np.eye(n), S << self.rho1 * np.eye(n),
        ])
        # (2) centered (R, S) at the backed-off level: one margin t for the two projected
        # LMIs and for R - t I >= S^{-1}; a solution at margin ~eps would leave the
        # reconstruction LMI (3) with margin ~eps, and a small R - S^{-1} makes I - X Y singular
        tm = self.tm
        coupling_t = cp.bmat([[R - tm * np.eye(n), np.eye(n)], [np.eye(n), S]])
        self.center = cp.Problem(cp.Maximize(tm), [
            self.lmi_R(self.gamma_b) << -tm * I_R, self.lmi_S(self.gamma_b) << -tm * I_S,
            sym(coupling_t) >> eps * I_2n,
            R << self.rho * np.eye(n), S << self.rho * np.eye(n),
        ])

    def _controller_problem(self) -> None:
        import cvxpy as cp

        # (3) controller for fixed (X, Y) = (R, S): the change-of-variables form of the
        # closed-loop BRL (congruence with diag(Pi, Pi, I, I), X_cl Pi = [I Y; 0 N']),
        # affine in (A_h, B_h, C_h, D_h) and conditioned like R and S, not like X_cl
        g, n, n_u, n_y = self.g, self.n, self.n_u, self.n_y
        m1, p1 = g.B1.shape[1], g.C1.shape[0]
        Xp = self.Xp = cp.Parameter((n, n), symmetric=True, name="X")
        Yp = self.Yp = cp.Parameter((n, n), symmetric=True, name="Y")
        self.Ah = cp.Variable((n, n), name="A_hat")
        self.Bh = cp.Variable((n, n_y), name="B_hat")
        self.Ch = cp.Variable((n_u, n), name="C_hat")
        self.Dh = cp.Variable((n_u, n_y), name="D_hat")
        t_cl = cp.Variable(name="t_cl")
        I_n = np.eye(n)
        XY = cp.bmat([[Xp, I_n], [I_n, Yp]])
        AA = cp.bmat([[g.A @ Xp + g.B2 @ self.Ch, g.A + g.B2 @ self.Dh @ g.C2],
                      [self.Ah, Yp @ g.A + self.Bh @ g.C2]])
        BB = cp.vstack([g.B1 + g.B2 @ self.Dh @ g.D21, Yp @ g.B1 + self.Bh @ g.D21])
        CC = cp.hstack([g.C1 @ Xp + g.D12 @ self.Ch, g.C1 + g.D12 @ self.Dh @ g.C2])
        DD = g.D11 + g.D12 @ self.Dh @ g.D21
        Zr = np.zeros
        brl_cv = cp.bmat([
            [XY, AA, BB, Zr((2 * n, p1))],
            [AA.T, XY, Zr((2 * n, m1)), CC.T],
            [BB.T, Zr((m1, 2 * n)), self.gamma_b * np.eye(m1), DD.T],
            [Zr((p1, 2 * n)), CC, DD, self.gamma_b * np.eye(p1)],
        ])
        # at the level gamma_b, maximize the margin t of the LMI (minimizing the level instead is
        # degenerate: the optimum sits on the boundary where the controller is not unique)
        k_cv = brl_cv.shape[0]
        self.ctrl = cp.Problem(cp.Maximize(t_cl), [sym(brl_cv) >> t_cl * np.eye(k_cv),
                                                   t_cl <= 1.0])

    def controller(self, Rv: Array, Sv: Array, dt) -> tuple[ct.StateSpace, dict]:
        """Controller ``K0`` (for ``D22 = 0``) from the solved ``ctrl`` at ``(X, Y) = (Rv, Sv)``."""
        g, n = self.g, self.n
        # M N' = I - X Y, balanced split by the SVD
        U, sig, Vt = np.linalg.svd(np.eye(n) - Rv @ Sv)
        Mm, Nm = U * np.sqrt(sig), Vt.T * np.sqrt(sig)
        cond = {"I-XY": condition_number(np.eye(n) - Rv @ Sv), "X": condition_number(Rv),
                "Y": condition_number(Sv)}
        Dk = self.Dh.value
        Ck = np.linalg.solve(Mm, (self.Ch.value - Dk @ g.C2 @ Rv).T).T    # (C_h - Dk C2 X) M^-T
        Bk = np.linalg.solve(Nm, self.Bh.value - Sv @ g.B2 @ Dk)
        rest = (self.Ah.value - Nm @ Bk @ g.C2 @ Rv - Sv @ g.B2 @ Ck @ Mm.T
                - Sv @ (g.A + g.B2 @ Dk @ g.C2) @ Rv)
        Ak = np.linalg.solve(Nm, np.linalg.solve(Mm, rest.T).T)
        cond["|Omega|"] = float(np.linalg.norm(np.block([[Ak, Bk], [Ck, Dk]]), 2))
        # the controller state is its own and u, y are unscaled: (Ak, Bk, Ck, Dk) need no
        # change for the unscaled plant
        return ss(Ak, Bk, Ck, Dk, dt), cond


def _optimal_level(lmis: _OutputFeedbackLMIs, settings: SolverSettings, timer: Timer,
                   what: str, hint: str) -> tuple[float, float]:
    """``min gamma``, the bound of ``R, S`` raised while active; ``(gamma, max eig of R, S)``."""
    lmis.rho1.value = RS_BOUND
    for _ in range(RS_BOUND_RAISES):
        solve(lmis.opt, what, settings, timer, hint)
        rho_opt = max(float(np.linalg.eigvalsh(lmis.R.value).max()),
                      float(np.linalg.eigvalsh(lmis.S.value).max()))
        if rho_opt < 0.9 * lmis.rho1.value:
            break
        lmis.rho1.value *= 100.0
    return float(lmis.gamma.value), rho_opt


def _loop_shifted(K0: ct.StateSpace, D22: Array, n_u: int, dt) -> ct.StateSpace | None:
    """``K = K0 (I + D22 K0)^{-1}``, ``K0`` itself if ``D22 = 0``, None if ill-posed."""
    if not np.any(D22):
        return K0
    Sd = np.eye(n_u) + ss_data(K0)[3] @ D22
    if np.linalg.cond(Sd) > LOOP_SHIFT_COND_MAX:
        return None
    K = ct.feedback(K0, static_gain(D22, dt), sign=-1)
    return ss(*ss_data(K), dt)


def hinf_syn(
    P: ct.StateSpace,
    n_u: int,
    n_y: int,
    *,
    settings: SolverSettings = OUTPUT_FEEDBACK_SETTINGS,
    problem: str = "H-infinity output-feedback synthesis",
) -> HinfSynthesis:
    """Full-order discrete H-infinity output-feedback controller ``u = K y`` by elimination LMIs.

    Plant ``P``: ``x+ = A x + B1 w + B2 u``, ``z = C1 x + D11 w + D12 u``,
    ``y = C2 x + D21 w + D22 u`` (last ``n_u`` inputs, last ``n_y`` outputs). With
    ``N_R`` a basis of ``ker [B2' D12']`` and ``N_S`` of ``ker [C2 D21]`` the level
    ``gamma`` is achievable iff there are symmetric ``R, S`` with (Gahinet & Apkarian 1994)::

        diag(N_R, I)' [ A R A' - R   A R C1'              B1  ]
                      [ C1 R A'      -gamma I + C1 R C1'  D11 ] diag(N_R, I) << 0,
                      [ B1'          D11'                 -gamma I ]

        diag(N_S, I)' [ A' S A - S   A' S B1              C1' ]
                      [ B1' S A      -gamma I + B1' S B1  D11'] diag(N_S, I) << 0,
                      [ C1           D11                  -gamma I ]

        [ R  I ; I  S ] >> 0 .

    Steps: (1) minimize ``gamma``; (2) at ``gamma_b = gamma_opt (1 + backoff)`` maximize the
    margin ``t`` of ``[R I; I S] >> t I`` with ``R, S`` bounded (well-conditioned
    ``I - S R``); (3) rebuild the closed-loop Lyapunov matrix ``X_cl = [S N; N' X22]``
    (``N M' = I - S R``) and solve the BRL, now an LMI in the controller matrices
    ``[Ak Bk; Ck Dk]``, for the least level. ``D22 != 0`` by loop shifting:
    ``K = K0 (I + D22 K0)^{-1}`` for the controller ``K0`` of the plant with ``D22 = 0``.
    The closed loop is re-formed from ``P`` and ``K`` (:func:`lft_closed_loop`), tested
    for stability and its norm recomputed by :func:`cpsdesign.norms.hinf_norm`.
    The back-off starts at ``10 * settings.backoff`` and grows 10x per failed try.

    Raises
    ------
    DesignError
        If no backed-off controller passes the checks.
    SolverError
        If Clarabel does not return 'optimal' for the optimal level.
    """
    timer = Timer()
    g, s = _scaled(_partition(P, n_u, n_y))
    t0 = time.perf_counter()
    lmis = _OutputFeedbackLMIs(g, n_u, n_y, settings.eps)
    timer.setup += time.perf_counter() - t0
    hint = ("check stabilizability of (A, B2) and detectability of (C2, A); try a larger "
            "backoff or relax tol_feas")
    g_opt, rho_opt = _optimal_level(lmis, settings, timer, f"{problem} (optimal level)", hint)

    # The reconstruction needs more room than model matching: start at 10x the back-off.
    backoff, failures = 10.0 * settings.backoff, []
    ctx = _Attempt(P, g, n_u, n_y, s, g_opt, rho_opt, settings, timer, problem, hint)
    for _ in range(settings.backoff_tries + 1):
        out = _attempt(lmis, ctx, backoff)
        if isinstance(out, HinfSynthesis):
            return out
        failures.append(f"backoff {backoff:g}: {out}")
        backoff *= 10.0
    raise DesignError(f"{problem}: no reconstructed controller passed its checks "
                      f"({'; '.join(failures)})")


@dataclass(frozen=True)
class _Attempt:
    """What every back-off attempt of :func:`hinf_syn` shares: the plant, its scaling and the optimal level."""

    P: ct.StateSpace
    g: _Partition
    n_u: int
    n_y: int
    s: float
    g_opt: float
    rho_opt: float
    settings: SolverSettings
    timer: Timer
    problem: str
    hint: str


def _attempt(lmis: _OutputFeedbackLMIs, ctx: _Attempt, backoff: float) -> HinfSynthesis | str:
    """The controller at ``gamma_opt (1 + backoff)`` if it passes its checks, else why it failed."""
    problem, settings, timer = ctx.problem, ctx.settings, ctx.timer
    lmis.gamma_b.value = ctx.g_opt * (1.0 + backoff)
    lmis.rho.value = 2.0 * max(ctx.rho_opt, 1.0)
    g_b = float(lmis.gamma_b.value) / ctx.s
    try:
        solve(lmis.center, f"{problem} (centered R, S)", settings, timer, ctx.hint)
        Rv, Sv = 0.5 * (lmis.R.value + lmis.R.value.T), 0.5 * (lmis.S.value + lmis.S.value.T)
        lmis.Xp.value, lmis.Yp.value = Rv, Sv
        solve(lmis.ctrl, f"{problem} (controller reconstruction)", settings, timer, ctx.hint)
    except SolverError as exc:
        # near the optimum the reconstruction SDPs are nearly infeasible: back off more
        return str(exc.status)
    K0, cond = lmis.controller(Rv, Sv, ctx.P.dt)
    K = _loop_shifted(K0, ctx.g.D22, ctx.n_u, ctx.P.dt)
    if K is None:
        return "loop shift ill-posed"
    cl = lft_closed_loop(ctx.P, K, ctx.n_u, ctx.n_y)
    rho_cl = spectral_radius(cl.A)
    if rho_cl > 1.0 - SCHUR_MARGIN:
        return f"closed loop spectral radius {rho_cl:.12g}"
    g_ver = hinf_norm(cl).gamma
    if g_ver > g_b * (1.0 + VERIFY_RTOL):
        return f"verified gamma {g_ver:.9g} > LMI level {g_b:.9g}"
    cert = certificate(problem, timer, settings, backoff=backoff, gamma_lmi=ctx.g_opt / ctx.s,
                       gamma_backoff=g_b, gamma_verified=g_ver, spectral_radius=rho_cl, cond=cond)
    return HinfSynthesis(K, g_ver, cl, cert)
