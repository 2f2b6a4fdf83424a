"""Independent optimality reference for the model-matching problems of ``eq16-21a`` / ``eq16-21b``.

Every parameter the tool synthesizes solves an H-infinity model-matching problem

    right:  gamma_opt = min_{Q in RH_inf} ||T1 + T2 Q||_inf,
    left:   gamma_opt = min_{Q in RH_inf} ||T1 + Q T2||_inf   (solved as the transposed right one),

by the bounded-real-lemma LMI of :mod:`cpsdesign.synthesis.lmi`. This module brackets ``gamma_opt`` by
routes that share nothing with that LMI:

* an **achievable level** ``gamma``: ``Q(z) = Theta_0 + sum_k Theta_k phi_k(z)`` in the span of
  orthonormal rational basis functions (Takenaka--Malmquist: FIR, Laguerre, Kautz) with poles
  from the data (:func:`cpsdesign.verification.orthobasis.basis_poles`), repeated to grow the family;
  ``max_i sigma_max((T1 + T2 Q)(z_i))`` is minimized on a frequency grid refined by exchange (a
  convex program, Clarabel), and the stable ``Q`` found is re-evaluated *exactly* by
  :func:`cpsdesign.lti.norms.hinf_norm`, so ``gamma_opt <= gamma``. When slycot is installed, the
  validated slycot Riccati design (:func:`cpsdesign.synthesis.lmi.riccati_hinf_bisection`) runs as a
  cross-check, recorded (``gamma_riccati``, ``references``) but never the reference: the bracket, and so
  every verdict built on it, does not depend on which optional packages are installed;
* a **lower bound**: the frequency-wise Parrott bound on the check grid (as
  :func:`cpsdesign.synthesis.resilient.parrott_lower_bound`) and a tangential Nevanlinna--Pick bound at
  points outside the unit circle (:func:`cpsdesign.verification.pick.pick_lower_bound`), which accounts for causality.

Problem instances of the paper: :func:`problem_56` (``eq16-21b`` in ``Q_r1``),
:func:`problem_traditional` (the traditional configuration) and :func:`problem_55`
(``eq16-21a`` through its Youla parameter, ``min ||I + Q Q_r2||_inf``).
"""

from __future__ import annotations

import importlib.util
import time
from dataclasses import dataclass
from types import MappingProxyType
from typing import Mapping, NamedTuple

import clarabel
import control as ct
import numpy as np
import scipy.sparse as sps
from scipy.optimize import minimize_scalar

from ..errors import DesignError, SolverError
from ..lti.factorization import CoprimeFactors
from ..lti.norms import hinf_norm
from ..lti.reduction import decide_rank, full_rank
from ..lti.systems import (
    Array, circle_grid, freqresp, inv_I_minus, is_schur, reduced_if_exact, spectral_radius, ss, ss_data, static_gain,
    transpose,
)
from ..lti.tolerances import VERIFY_RTOL
from ..synthesis.lmi import joint_realization, riccati_hinf_bisection
from .orthobasis import basis_poles, basis_values, orthonormal_basis, realize_expansion, transmission_zeros
from .pick import pick_lower_bound, pick_points

#: Relative improvement of the exact level below which growing the basis stops.
GROWTH_RTOL = 1e-6
#: A grid design is accepted when its peak on the check grid exceeds the grid level by less.
EXCHANGE_RTOL = 1e-6


class MatchingProblem(NamedTuple):
    """``min_Q ||T1 + T2 Q||_inf`` (``side="right"``) or ``min_Q ||T1 + Q T2||_inf`` (``"left"``)."""

    T1: ct.StateSpace
    T2: ct.StateSpace
    side: str
    name: str


@dataclass(frozen=True)
class Stage:
    """One basis size of the grid route: the pole set repeated ``reps`` times, ``n_terms`` functions."""

    reps: int
    n_terms: int
    n_grid: int
    grid_level: float
    gamma: float
    exchanges: int
    time: float


@dataclass(frozen=True)
class IndependentDesign:
    """Result of :func:`independent_model_matching`: ``lower_bound <= gamma_opt <= gamma``.

    ``gamma`` is the level of the returned stable ``Q`` by :func:`cpsdesign.lti.norms.hinf_norm`
    (relative accuracy ``2e-10``), always from the grid ``route`` (numpy, scipy, Clarabel: installed
    with cpsdesign); ``lower_bound = max(parrott_bound, pick_bound)``. ``gamma_grid`` is the exact level of
    the best grid design, ``grid_level`` the grid program's optimum behind it; ``gamma_riccati``
    that of the validated slycot Riccati design, a cross-check only (``None``: not run, slycot not
    installed, not applicable or not validated). ``method`` names basis, terms, grid and solver;
    ``references`` every reference that ran, with its result; ``times`` the seconds spent on ``"lower"``
    (both bounds), ``"riccati"``, ``"grid"`` and ``"total"``.
    """

    gamma: float
    lower_bound: float
    Q: ct.StateSpace
    route: str
    gamma_grid: float
    grid_level: float
    gamma_riccati: float | None
    parrott_bound: float
    pick_bound: float
    method: str
    stages: tuple[Stage, ...]
    times: Mapping[str, float]
    references: tuple[str, ...] = ()

    @property
    def relative_gap(self) -> float:
        """``(gamma - lower_bound) / gamma``: how far from proven optimal the reference may be."""
        return (self.gamma - self.lower_bound) / self.gamma if self.gamma > 0 else 0.0

    def within(self, gamma_claimed: float, rtol: float = 1e-3) -> bool:
        """``gamma_claimed <= gamma (1 + rtol)``: the claim is near-optimal against this reference."""
        return gamma_claimed <= self.gamma * (1.0 + rtol)


# ----------------------------------------------------------------------------- problems

def _stable(sys: ct.StateSpace, what: str) -> None:
    A = ss_data(sys)[0]
    if not is_schur(A):
        raise DesignError(f"{what} is not stable (spectral radius {spectral_radius(A):.12g})")


def problem_56(factors: CoprimeFactors, Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace) -> MatchingProblem:
    """``eq16-21b`` ("(56)") in ``Q = Q_r1``: ``T1 = [-Y_hat; X_hat]``, ``T2 = [M; N] H``.

    ``H = Q_uMC (I - Q_r2 Q_uMC)^{-1}`` (minimal when that is exact): the closed loop of
    ``eq16-20`` from ``r_y`` is ``T1 + T2 Q_r1``. Raises :class:`DesignError` if ``Q_r2``,
    ``Q_uMC`` or ``(I - Q_r2 Q_uMC)^{-1}`` is unstable, or the inverse improper.
    """
    _stable(Q_r2, "Q_r2")
    _stable(Q_uMC, "Q_uMC")
    try:
        W = inv_I_minus(ss(*ss_data(ct.series(Q_uMC, Q_r2)), Q_r2.dt))
    except np.linalg.LinAlgError as exc:
        raise DesignError("(I - Q_r2 Q_uMC)^{-1} is not proper: I - D is singular") from exc
    _stable(W, "(I - Q_r2 Q_uMC)^{-1}")
    H = reduced_if_exact(ss(*ss_data(ct.series(W, Q_uMC)), Q_r2.dt))
    T2 = ss(*ss_data(ct.series(H, factors.MN)), Q_r2.dt)
    return MatchingProblem(factors.T1, T2, "right", "problem (56): Q_r1")


def problem_traditional(factors: CoprimeFactors) -> MatchingProblem:
    """The traditional configuration: ``min_Q ||[-Y_hat; X_hat] + [M; N] Q||_inf``."""
    return MatchingProblem(factors.T1, factors.MN, "right", "traditional configuration: Q")


def problem_55(Q_r2: ct.StateSpace) -> MatchingProblem:
    """``eq16-21a`` ("(55)") in its Youla parameter: ``min_Q ||I + Q Q_r2||_inf``.

    ``(I - Q_uMC Q_r2)^{-1} = I + Q Q_r2`` for ``Q_uMC = Q (I + Q_r2 Q)^{-1}`` (see
    :mod:`cpsdesign.synthesis.resilient`): the optimum of this left problem is the best ``gamma_theta_a``.
    """
    _stable(Q_r2, "Q_r2")
    return MatchingProblem(static_gain(np.eye(Q_r2.ninputs), Q_r2.dt), Q_r2, "left",
                           "problem (55): Youla parameter of Q_uMC")


def _check_problem(T1: ct.StateSpace, T2: ct.StateSpace, side: str) -> None:
    if side not in ("right", "left"):
        raise DesignError(f"model matching: side must be 'right' or 'left', not {side!r}")
    rows = (T1.noutputs, T2.noutputs) if side == "right" else (T1.ninputs, T2.ninputs)
    if rows[0] != rows[1]:
        what = "outputs" if side == "right" else "inputs"
        raise DesignError(f"model matching ({side}): T1 has {rows[0]} {what}, T2 has {rows[1]}")
    _stable(T1, "T1")
    _stable(T2, "T2")


#: Singular values of ``[B; D]`` of ``T2`` at most this times the largest (below a gap) are compressed away.
COMPRESSION_RTOL = 1e-12


def _column_compression(T2: ct.StateSpace) -> tuple[ct.StateSpace, Array]:
    """``T2 = T2c W`` exactly, ``W`` of full row rank (from ``[B; D] = [B_c; D_c] W``), and ``W^+``.

    ``T2 W^+ Q_c = T2c Q_c``, so a design ``Q_c`` of the compressed problem is ``Q = W^+ Q_c``.
    """
    A, B, C, D = ss_data(T2)
    U, s, Vh = np.linalg.svd(np.vstack([B, D]), full_matrices=False)
    r = max(1, decide_rank(s, COMPRESSION_RTOL, what="the reference's column compression of T2 ([B; D])",
                           fix="T2's inputs are neither clearly independent nor clearly dependent").rank)
    BD, n = U[:, :r] * s[:r], A.shape[0]
    return ss(A, BD[:n], C, BD[n:], T2.dt), Vh[:r].T


# ----------------------------------------------------------------------------- grid program

class _GridData(NamedTuple):
    """Per point: ``A0 = U_r^H E1``, ``W = U_r^H E2``, ``CC = (U_perp^H E1)^H (U_perp^H E1)``."""

    A0: np.ndarray      # (N, r, m)
    W: np.ndarray       # (N, r, q)
    CC: np.ndarray      # (N, m, m)


def _rotate(E1: np.ndarray, E2: np.ndarray) -> _GridData:
    """Split ``E = E1 + E2 Q`` by the left singular vectors ``[U_r U_perp]`` of ``E2`` at each point.

    ``sigma_max(E)^2 = lambda_max(CC + A^H A)``, ``A = A0 + W Q``, so ``sigma_max(E)^2 <= s`` is
    the LMI ``[[s I - CC, A^H], [A, I_r]] >= 0`` of size ``m + r`` (``r = min(p, q)``).
    """
    (N, p, m), r = E1.shape, E2.shape[2]
    if r >= p:
        return _GridData(E1, E2, np.zeros((N, m, m), complex))
    Uh = np.conj(np.swapaxes(np.linalg.svd(E2)[0], 1, 2))
    C = Uh[:, r:] @ E1
    return _GridData(Uh[:, :r] @ E1, Uh[:, :r] @ E2, np.conj(np.swapaxes(C, 1, 2)) @ C)


def _svec_real(M: np.ndarray) -> np.ndarray:
    """Clarabel's ``svec`` (upper triangle by columns, off-diagonals times sqrt 2) of the real
    embedding ``[[Re M, -Im M], [Im M, Re M]]`` of a Hermitian ``M``."""
    R = np.concatenate([np.concatenate([M.real, -M.imag], -1),
                        np.concatenate([M.imag, M.real], -1)], -2)
    n = R.shape[-1]
    cols = np.concatenate([np.full(c + 1, c) for c in range(n)])
    rows = np.concatenate([np.arange(c + 1) for c in range(n)])
    return R[..., rows, cols] * np.where(rows == cols, 1.0, np.sqrt(2.0))


def _solve_grid(gd: _GridData, PH: np.ndarray, vector: bool) -> tuple[np.ndarray, float, str]:
    """``min s`` s.t. ``sigma_max(E_i)^2 <= s`` at every point, with ``A_i = A0_i + W_i Q(z_i)``.

    The constraint is the LMI ``[[s I - CC_i, A_i^H], [A_i, I]] >= 0`` (real embedding), or, when
    ``E`` is a vector (``vector``: one row or one column), the rotated second-order cone
    ``||vec A_i||^2 <= s - CC_i``. ``Q(z_i) = sum_k Theta_k PH[i, k]``; returns ``Theta (K, q, m)``,
    ``s`` and Clarabel's status.
    """
    N, r, m = gd.A0.shape
    q, K, n = gd.W.shape[2], PH.shape[1], m + r
    G = np.transpose(PH[:, :, None, None] * gd.W[:, None], (0, 2, 1, 3))  # (N, r, K, q)
    coef: np.ndarray = np.zeros((N, r, m, K, q, m), complex)
    for j in range(m):
        coef[:, :, j, :, :, j] = G
    coef = coef.reshape(N, r * m, K * q * m)                             # vec A = vec A0 + coef Theta
    if vector:
        a0, cc = gd.A0.reshape(N, r * m), np.real(gd.CC[:, 0, 0]) if m == 1 else np.zeros(N)
        b = np.hstack([(1.0 - cc)[:, None], (-1.0 - cc)[:, None], 2 * a0.real, 2 * a0.imag])
        blocks = np.concatenate([np.zeros((N, 2, coef.shape[2])), 2 * coef.real, 2 * coef.imag], 1)
        s_col = np.zeros((N, b.shape[1], 1))
        s_col[:, :2] = 1.0
        cones = [clarabel.SecondOrderConeT(b.shape[1])] * N
    else:
        M0 = np.zeros((N, n, n), complex)
        M0[:, :m, :m] = -gd.CC
        M0[:, m:, :m] = gd.A0
        M0[:, :m, m:] = np.conj(np.swapaxes(gd.A0, 1, 2))
        M0[:, m:, m:] = np.eye(r)
        b = _svec_real(M0)
        S = np.zeros((n, n), complex)
        S[:m, :m] = np.eye(m)
        # svec of the embedding of [[0, A^H], [A, 0]] is linear in (Re A, Im A): probe unit entries.
        probes = np.zeros((2, r * m, n, n), complex)
        for e in range(r * m):
            for part, val in ((0, 1.0), (1, 1j)):
                probes[part, e, m + e // m, e % m] = val
                probes[part, e, e % m, m + e // m] = np.conj(val)
        L = _svec_real(probes)                                           # (2, r m, nsv)
        blocks = np.einsum("ev,nej->nvj", L[0], coef.real) + np.einsum("ev,nej->nvj", L[1], coef.imag)
        s_col = np.broadcast_to(_svec_real(S)[None, :, None], (N, b.shape[1], 1))
        cones = [clarabel.PSDTriangleConeT(2 * n)] * N
    A = sps.csc_matrix(-np.concatenate([blocks, s_col], axis=2).reshape(N * b.shape[1], -1))
    nvar = A.shape[1]
    c = np.eye(nvar)[-1]
    settings = clarabel.DefaultSettings()
    settings.verbose, settings.max_iter = False, 100
    sol = clarabel.DefaultSolver(sps.csc_matrix((nvar, nvar)), c, A, b.ravel(), cones,
                                 settings).solve()
    x = np.asarray(sol.x)
    return x[:-1].reshape(K, q, m), float(x[-1]), str(sol.status)


def _angles(poles: tuple[complex, ...], n_uniform: int, offsets: np.ndarray) -> np.ndarray:
    """``n_uniform`` angles in ``[0, pi]`` and ``arg xi + (1 - |xi|) offsets`` for each slow pole ``xi``."""
    theta = [circle_grid(n_uniform)[0]]
    theta += [abs(np.angle(xi)) + (1.0 - abs(xi)) * offsets for xi in poles if abs(xi) > 0.5]
    return np.unique(np.clip(np.concatenate(theta), 0.0, np.pi))


def _exact(T1: ct.StateSpace, T2: ct.StateSpace, Q: ct.StateSpace, side: str,
           n_grid: int = 0) -> tuple[float, float]:
    """``(||E||_inf, peak angle)`` of ``E = T1 + T2 Q`` (right) or ``T1 + Q T2`` (left).

    :func:`hinf_norm` with a unit-circle test of ``1e-5``: at the near-tangent crossings of a
    flat peak the pencil's eigenvalues leave the circle by more than its default ``1e-7``.
    With ``n_grid``, the polished maximum over ``n_grid`` angles guards against a missed
    crossing (both are attained values of ``sigma_max(E)``, so their maximum is the norm).
    """
    prod = ct.series(Q, T2) if side == "right" else ct.series(T2, Q)
    sys = ss(*ss_data(ct.parallel(T1, prod)), T1.dt)
    h = hinf_norm(sys, circle_tol=1e-5)
    if not n_grid:
        return h.gamma, h.theta
    th, z = circle_grid(n_grid)
    sigma = lambda t: np.linalg.svd(freqresp(sys, np.exp(1j * np.atleast_1d(t))),  # noqa: E731
                                    compute_uv=False)[:, 0]
    sig = np.linalg.svd(freqresp(sys, z), compute_uv=False)[:, 0]
    k = int(np.argmax(sig))
    res = minimize_scalar(lambda t: -sigma(t)[0], bounds=(th[max(k - 1, 0)], th[min(k + 1, n_grid - 1)]),
                          method="bounded", options={"xatol": 1e-12})
    return max((h.gamma, h.theta), (float(sig[k]), float(th[k])), (float(-res.fun), float(res.x)))


# ----------------------------------------------------------------------------- routes

class _Route(NamedTuple):
    """A design of one route: ``Q``, its exact level, the level it was designed for."""

    Q: ct.StateSpace
    gamma: float
    level: float
    stages: tuple[Stage, ...]
    method: str


class _Prepared(NamedTuple):
    """A right problem: compressed ``T2``, basis poles, scalings, and the check grid's data."""

    T1: ct.StateSpace
    T2: ct.StateSpace
    T2c: ct.StateSpace
    W_pinv: Array
    poles: tuple[complex, ...]
    g0: float
    g2: float
    theta: np.ndarray
    gd: _GridData

    def data(self, theta: np.ndarray) -> _GridData:
        """Rotated, scaled responses ``T1 / g0`` and ``T2c / g2`` at the angles ``theta``."""
        z = np.exp(1j * theta)
        return _rotate(freqresp(self.T1, z) / self.g0, freqresp(self.T2c, z) / self.g2)

    @property
    def parrott(self) -> float:
        """``max sigma_max(U_perp^H T1)`` on the check grid, ``U_perp`` orthogonal to the range of ``T2``."""
        lam = np.linalg.eigvalsh(self.gd.CC)[:, -1] if self.gd.CC.size else np.zeros(1)
        return self.g0 * float(np.sqrt(max(lam.max(), 0.0)))


def _prepare(T1: ct.StateSpace, T2: ct.StateSpace, n_check: int) -> _Prepared:
    T2c, W_pinv = _column_compression(T2)
    poles = basis_poles(T1, T2c)
    theta = _angles(poles, n_check, np.sinh(np.linspace(-4, 4, 61)))   # brackets every peak
    z = np.exp(1j * theta)
    g0 = float(np.linalg.svd(freqresp(T1, z), compute_uv=False)[:, 0].max())
    g2 = float(np.linalg.svd(freqresp(T2c, z), compute_uv=False)[:, 0].max())
    # gd needs the prepared data: None until _replace below.
    pr = _Prepared(T1, T2, T2c, W_pinv, poles, max(g0, 1e-300), max(g2, 1e-300), theta, None)  # type: ignore[arg-type]
    return pr._replace(gd=pr.data(theta))


def _sigma(gd: _GridData, PH: np.ndarray, Theta: np.ndarray) -> np.ndarray:
    """``sigma_max(E)`` from the rotated data: ``sqrt(lambda_max(CC + A^H A))``, ``A = A0 + W Q``."""
    A = gd.A0 + gd.W @ np.einsum("nk,kqm->nqm", PH, Theta)
    G = gd.CC + np.conj(np.swapaxes(A, 1, 2)) @ A
    return np.sqrt(np.maximum(np.linalg.eigvalsh(G)[:, -1], 0.0))


def _polish(pr: _Prepared, basis: tuple[Array, Array], Theta: np.ndarray, lo: np.ndarray,
            hi: np.ndarray, iterations: int = 45) -> tuple[np.ndarray, np.ndarray]:
    """Golden-section maximization of ``sigma_max(E(theta))`` in each bracket ``[lo, hi]`` (vectorized)."""
    g = (np.sqrt(5.0) - 1.0) / 2.0
    f = lambda t: _sigma(pr.data(t), basis_values(*basis, np.exp(1j * t)), Theta)  # noqa: E731
    a, b = lo.copy(), hi.copy()
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iterations):
        left = fc > fd                      # the maximum lies in [a, d], else in [c, b]
        a, b = np.where(left, a, c), np.where(left, d, b)
        c, d = np.where(left, b - g * (b - a), d), np.where(left, c, a + g * (b - a))
        fx = f(np.where(left, c, d))
        fc, fd = np.where(left, fx, fd), np.where(left, fc, fx)
    t = 0.5 * (a + b)
    return t, f(t)


def _exchange(pr: _Prepared, basis: tuple[Array, Array], pts: np.ndarray, max_rounds: int = 25):
    """Solve on the angles ``pts``; polish the check grid's local maxima near the level between
    their neighbours; those above the level by more than ``EXCHANGE_RTOL`` join ``pts``; repeat.

    Returns ``Theta`` (``None``: solver failed), the level ``sqrt(s)``, the largest polished peak
    (an attained value of the scaled ``sigma_max(E)``), ``pts``, rounds and status.
    """
    PHc = basis_values(*basis, np.exp(1j * pr.theta))
    gd = pr.data(pts)
    Theta, level, peak, status = None, np.inf, np.inf, "not run"
    for rounds in range(1, max_rounds + 1):
        Theta, s, status = _solve_grid(gd, basis_values(*basis, np.exp(1j * pts)),
                                       min(pr.T1.noutputs, pr.T1.ninputs) == 1)
        if status not in ("Solved", "AlmostSolved"):
            return None, np.inf, np.inf, pts, rounds, status
        level = np.sqrt(max(s, 0.0))
        sig = _sigma(pr.gd, PHc, Theta)
        pad = np.concatenate([[-np.inf], sig, [-np.inf]])
        k = np.flatnonzero((pad[1:-1] >= pad[:-2]) & (pad[1:-1] >= pad[2:])
                           & (sig > level * (1.0 - 1e-3)))
        k = k[np.argsort(-sig[k])][:40]
        lo, hi = pr.theta[np.maximum(k - 1, 0)], pr.theta[np.minimum(k + 1, sig.size - 1)]
        t, val = _polish(pr, basis, Theta, lo, hi)
        peak = float(val.max(initial=sig.max()))
        t = t[(val > level * (1.0 + EXCHANGE_RTOL)) & (np.abs(t[:, None] - pts).min(axis=1) > 1e-12)]
        if t.size == 0:
            break
        pts = np.concatenate([pts, t])
        gd = _GridData(*(np.concatenate([x, y]) for x, y in zip(gd, pr.data(t))))
    return Theta, level, peak, pts, rounds, status


def _stage(pr: _Prepared, pts: np.ndarray, basis: tuple[Array, Array]):
    """One basis: exchange, exact level, and up to two more exchanges if the exact peak was missed."""
    solves = 0
    for attempt in range(3):
        Theta, level, peak, pts, rounds, status = _exchange(pr, basis, pts)
        solves += rounds
        if Theta is None:
            return pts, None, status
        Theta_Q = (pr.g0 / pr.g2) * np.einsum("ac,kcm->kam", pr.W_pinv, Theta)
        Q = realize_expansion(Theta_Q, *basis, pr.T1.dt)
        gamma, theta = _exact(pr.T1, pr.T2, Q, "right")
        gamma = max(gamma, pr.g0 * peak)
        if gamma <= pr.g0 * level * (1.0 + EXCHANGE_RTOL) or attempt == 2:
            return pts, (Q, float(gamma), float(pr.g0 * level), solves, basis[0].shape[0] + 1), status
        pts = np.append(pts, theta)


def _grid_route(pr: _Prepared, enough: float, max_terms: int, max_solves: int,
                n_initial: int) -> _Route:
    """The basis/grid design, the basis grown until the level is ``<= enough``, improves by less
    than ``GROWTH_RTOL``, or ``max_terms`` functions or ``max_solves`` programs are used up.
    """
    dt = pr.T1.dt
    if min(pr.g0, pr.g2) <= 1e-300:
        Q = static_gain(np.zeros((pr.T2.ninputs, pr.T1.ninputs)), dt)
        return _Route(Q, _exact(pr.T1, pr.T2, Q, "right")[0], 0.0, (), "Q = 0 (T1 or T2 is 0)")
    pts = _angles(pr.poles, n_initial, np.array([-4, -2, -1, 0, 1, 2, 4.0]))
    stages: list[Stage] = []
    best, solves = None, 0
    per_rep = sum(1 if p.imag == 0 else 2 for p in pr.poles)
    for reps in range(1, max(1, (max_terms - 1) // per_rep) + 1):
        t0 = time.perf_counter()
        pts, res, status = _stage(pr, pts, orthonormal_basis(pr.poles, reps, dt))
        if res is None:
            if best is None:
                raise SolverError("independent model matching (frequency-grid program)", "CLARABEL",
                                  status, "check the scaling and stability margins of T1 and T2")
            break
        Q, gamma, level, rounds, n_terms = res
        solves += rounds
        stages.append(Stage(reps, n_terms, int(pts.size), level, gamma, rounds,
                            time.perf_counter() - t0))
        improved = best is None or gamma < best[0] * (1.0 - GROWTH_RTOL)
        if best is None or gamma < best[0]:
            best = (gamma, level, Q, len(stages) - 1)
        if not improved or gamma <= enough or solves >= max_solves:
            break
    assert best is not None  # the first stage sets it or raises
    gamma, level, Q, k = best
    st = stages[k]
    poles = ", ".join(f"{p:.4g}".strip("()").replace("+0j", "") for p in pr.poles)
    method = (f"Q = sum_k Theta_k phi_k(z), Takenaka-Malmquist basis, poles [{poles}] x{st.reps} "
              f"({st.n_terms} terms of {Q.noutputs}x{Q.ninputs}); max sigma_max on {st.n_grid} "
              f"angles, peaks polished on {pr.theta.size} (CLARABEL, exchange); hinf_norm level")
    return _Route(Q, gamma, level, tuple(stages), method)


def _riccati_route(pr: _Prepared) -> _Route | None:
    """Validated slycot SB10DD design on the generalized plant of model matching (``y = w``);
    ``None`` without slycot, for singular ``D`` of the compressed ``T2``, or if none validated."""
    A, B, C, D = ss_data(joint_realization(pr.T1, pr.T2c))
    m, q, n = pr.T1.ninputs, pr.T2c.ninputs, A.shape[0]
    D2 = ss_data(pr.T2c)[3]
    if D2.shape[0] < q or not full_rank(D2):          # D of full column rank, decided by a gap
        return None
    P = ss(A, B, np.vstack([C, np.zeros((m, n))]),
           np.block([[D], [np.eye(m), np.zeros((m, q))]]), pr.T1.dt)
    try:
        ref = riccati_hinf_bisection(P, q, m)
    except ImportError:
        return None
    if ref.K is None or not is_schur(ss_data(ref.K)[0]):
        return None
    assert ref.level is not None  # set with ref.K
    Ak, Bk, Ck, Dk = ss_data(ref.K)
    Q = ss(Ak, Bk, pr.W_pinv @ Ck, pr.W_pinv @ Dk, pr.T1.dt)
    return _Route(Q, _exact(pr.T1, pr.T2, Q, "right", 1001)[0], ref.level, (),
                  f"slycot SB10DD with gamma bisection ({ref.calls} calls, {ref.rejected} "
                  "rejected), controller validated; level recomputed by hinf_norm")


# ----------------------------------------------------------------------------- the reference

def independent_model_matching(
    T1: ct.StateSpace, T2: ct.StateSpace, *, side: str = "right", rtol: float = 1e-4,
    riccati: bool = True, max_terms: int = 64, max_solves: int = 30, n_initial: int = 48,
    n_check: int = 4001,
) -> IndependentDesign:
    """Bracket ``gamma_opt = min_{Q in RH_inf} ||T1 + T2 Q||_inf`` (or ``||T1 + Q T2||_inf``) without LMIs.

    Parameters
    ----------
    T1, T2 : control.StateSpace
        Stable. Right: ``T1`` ``p x m``, ``T2`` ``p x q``, ``Q`` ``q x m``. Left: ``T1`` ``p x m``,
        ``T2`` ``q x m``, ``Q`` ``p x q`` (solved as the transposed right problem).
    side : {"right", "left"}
    rtol : float
        The grid route stops growing its basis once ``gamma <= lower_bound (1 + rtol)``.
    riccati : bool
        Also run the validated slycot Riccati design as a cross-check (when slycot is installed): recorded in
        ``gamma_riccati`` and ``references``, never changing ``gamma``, ``Q`` or ``lower_bound``.
    max_terms, max_solves : int
        Most basis functions (the pole set is repeated while it fits), and most grid programs.
    n_initial, n_check : int
        Uniform points of the first grid and of the check grid (angles in ``[0, pi]``).

    Returns
    -------
    IndependentDesign
        Deterministic: no wall-clock limits, the only random choice is seeded
        (:func:`cpsdesign.verification.orthobasis.transmission_zeros`).

    Raises
    ------
    DesignError
        Unstable or mismatched data, or bounds that contradict each other.
    SolverError
        If the first grid program fails.
    """
    t_start = time.perf_counter()
    _check_problem(T1, T2, side)
    R1, R2 = (T1, T2) if side == "right" else (transpose(T1), transpose(T2))
    pr = _prepare(R1, R2, n_check)
    parrott = pr.parrott
    pick = pick_lower_bound(R1, pr.T2c, pick_points(pr.poles, transmission_zeros(pr.T2c)))
    lower = max(parrott, pick)
    time_lower = time.perf_counter() - t_start
    t0 = time.perf_counter()
    has_slycot = importlib.util.find_spec("slycot") is not None
    ric = _riccati_route(pr) if riccati and has_slycot else None  # a cross-check only: never the reference
    time_riccati = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid = _grid_route(pr, lower * (1.0 + rtol), max_terms, max_solves, n_initial)
    time_grid = time.perf_counter() - t0
    best, route = grid, "grid"
    Q = best.Q if side == "right" else transpose(best.Q)
    gamma = _exact(T1, T2, Q, side, 1001)[0]
    if lower > gamma * (1.0 + VERIFY_RTOL):
        raise DesignError(f"independent model matching: lower bound {lower:.12g} above the exact "
                          f"level {gamma:.12g} of a stable design (numerical trouble in the data)")
    return IndependentDesign(
        gamma=gamma, lower_bound=lower, Q=Q, route=route, gamma_grid=grid.gamma,
        grid_level=grid.level, gamma_riccati=None if ric is None else ric.gamma,
        parrott_bound=parrott, pick_bound=pick,
        method=best.method + ("" if side == "right" else " (left problem, transposed)"),
        stages=grid.stages, times=MappingProxyType({
            "lower": time_lower, "riccati": time_riccati, "grid": time_grid,
            "total": time.perf_counter() - t_start}),
        references=(f"grid design (exact level {gamma:.9g})", f"Parrott bound {parrott:.9g}",
                    f"Nevanlinna-Pick bound {pick:.9g}",
                    "slycot Riccati cross-check: " + (
                        "not asked" if not riccati else "slycot not installed" if not has_slycot
                        else "not applicable or not validated" if ric is None
                        else f"level {ric.gamma:.9g} (not used for the verdict)")),
    )


def independent_reference(problem: MatchingProblem, **options) -> IndependentDesign:
    """:func:`independent_model_matching` of a :class:`MatchingProblem` (:func:`problem_56` etc.)."""
    return independent_model_matching(problem.T1, problem.T2, side=problem.side, **options)
