"""Full-information H-infinity: the LMI in ``R = P^{-1}`` with the gains eliminated, and the gains.

The gains follow in closed form from any feasible ``R``.

Used by :mod:`cpsdesign.synthesis.lmi.matching`: model matching measures ``y = w``, so it is
full-information control, and the projection lemma (Gahinet & Apkarian 1994) removes the
gains from the bounded-real lemma of the closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import control as ct
import numpy as np
import scipy.linalg as sla

from ...lti.systems import Array, ss, ss_data

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["Elimination", "FIData", "duplication", "fi_gain", "joint_realization"]


@dataclass(frozen=True)
class FIData:
    """Full-information data ``x+ = A x + B1 w + B2 u``, ``z = C1 x + D11 w + D12 u``."""

    A: Array
    B1: Array
    B2: Array
    C1: Array
    D11: Array
    D12: Array

    def arrays(self) -> tuple[Array, ...]:
        return self.A, self.B1, self.B2, self.C1, self.D11, self.D12


def duplication(n: int) -> Array:
    """``Dm`` with ``vec(R) = Dm @ x`` (column-major ``vec``) for ``x`` the lower-triangular entries of a symmetric ``R``."""
    i, j = np.tril_indices(n)
    Dm = np.zeros((n * n, i.size))
    k = np.arange(i.size)
    Dm[i + n * j, k] = 1.0
    Dm[j + n * i, k] = 1.0
    return Dm


class Elimination:
    """The full-information H-infinity condition with the gains eliminated, on fixed data.

    Data: ``x+ = A x + B1 w + B2 u``, ``z = C1 x + D11 w + D12 u`` with ``[B2; D12]``
    orthonormal columns (normalized decision input) and ``z`` scaled so that ``u = 0`` gives
    a level ``<= 1``. With ``W`` an orthonormal basis of ``ker [B2' D12']`` the projection
    lemma removes ``(Kx, Kw)`` from the dual bounded-real lemma of the closed loop
    (Gahinet & Apkarian 1994, state-feedback case): the level ``gamma`` is achievable iff
    some symmetric ``R >> 0`` (``R = P^{-1}``) satisfies::

        L(R, gamma) = [ W' ([A; C1] R [A; C1]' - [I; 0] R [I; 0]' - gamma [0; I][0; I]') W   W' [B1; D11] ]
                      [ [B1; D11]' W                                                       -gamma I     ] << 0 .

    ``L`` is assembled in numpy as one dense affine map of the ``n (n + 1) / 2`` free entries
    of ``R`` (and ``gamma``), so cvxpy compiles a single matrix product instead of many
    block expressions. The LMI has size ``n + p - q + m`` instead of the ``2 n + p + m`` of
    the BRL with the gains kept, and no gain variables.

    Two problems on the same data, each compiled on first use:

    * ``opt``: ``min gamma`` s.t. ``L(R, gamma) << -eps I``, ``eps I << R << b I``
      (``b`` a Parameter: on singular problems ``R`` grows without bound towards the
      infimum, and the bound keeps the SDP bounded);
    * ``center``: at the level ``gamma_b`` (Parameter) ``max t`` s.t.
      ``L(R, gamma_b) << -t I``, ``t I << R << x_max I``: an interior ``R`` with the
      smallest spread the level allows. Small eigenvalues of ``R`` (large ``P``) are what
      make the gains large, so this is the conditioning objective of the back-off.
    """

    def __init__(self, data: FIData, eps: float):
        A, B1, B2, C1, D11, D12 = data.arrays()
        n, m = A.shape[0], B1.shape[1]
        self.n, self.eps = n, eps
        W = sla.null_space(np.hstack([B2.T, D12.T]))
        k1 = W.shape[1]
        k = k1 + m
        self.k = k
        U = W.T @ np.vstack([A, C1])                    # k1 x n
        V = W[:n].T                                      # k1 x n
        Ez = W[n:].T                                     # k1 x p
        Bw = W.T @ np.vstack([B1, D11])                  # k1 x m
        Dm = duplication(n)
        F = np.zeros((k * k, Dm.shape[1]))
        tl = (np.arange(k1)[:, None] + k * np.arange(k1)[None, :]).ravel(order="F")
        F[tl] = (np.kron(U, U) - np.kron(V, V)) @ Dm
        Gg = np.zeros((k, k))
        Gg[:k1, :k1] = -Ez @ Ez.T
        Gg[k1:, k1:] = -np.eye(m)
        G0 = np.zeros((k, k))
        G0[:k1, k1:] = Bw
        G0[k1:, :k1] = Bw.T
        self._F, self._Fg, self._F0, self._Dm = F, Gg.ravel(order="F"), G0.ravel(order="F"), Dm
        # variables and parameters
        import cvxpy as cp

        self.x = cp.Variable(Dm.shape[1], name="R_entries")
        self.gamma = cp.Variable(name="gamma")
        self.t = cp.Variable(name="t")
        self.b = cp.Parameter(nonneg=True, name="b_opt")
        self.gamma_b = cp.Parameter(nonneg=True, name="gamma_b")
        self.x_max = cp.Parameter(nonneg=True, name="x_max")
        self._opt: cp.Problem | None = None
        self._center: cp.Problem | None = None

    def _L(self, g):
        import cvxpy as cp

        return cp.reshape(self._F @ self.x + self._Fg * g + self._F0, (self.k, self.k), order="F")

    def _R(self):
        import cvxpy as cp

        return cp.reshape(self._Dm @ self.x, (self.n, self.n), order="F")

    @property
    def opt(self) -> cp.Problem:
        import cvxpy as cp

        if self._opt is None:
            I_k, I_n, R = np.eye(self.k), np.eye(self.n), self._R()
            self._opt = cp.Problem(cp.Minimize(self.gamma), [
                -self._L(self.gamma) >> self.eps * I_k,
                R >> self.eps * I_n,
                R << self.b * I_n,
            ])
        return self._opt

    @property
    def center(self) -> cp.Problem:
        import cvxpy as cp

        if self._center is None:
            I_k, I_n, R = np.eye(self.k), np.eye(self.n), self._R()
            self._center = cp.Problem(cp.Maximize(self.t), [
                -self._L(self.gamma_b) >> self.t * I_k,
                R >> self.t * I_n,
                R << self.x_max * I_n,
            ])
        return self._center

    def R_solved(self) -> Array:
        """:meth:`R_value` of a solved problem."""
        R = self.R_value()
        assert R is not None, "R of an unsolved problem"
        return R

    def R_value(self) -> Array | None:
        if self.x.value is None:
            return None
        R = (self._Dm @ self.x.value).reshape(self.n, self.n, order="F")
        return 0.5 * (R + R.T)




def fi_gain(data: FIData, R: Array, g: float) -> tuple[Array, Array]:
    """Gains of ``u = Kx x + Kw w`` minimizing ``|x+|_P^2 + |z|^2 / g`` pointwise, ``P = R^{-1}``.

    The BRL of the closed loop at level ``g`` is ``|x+|_P^2 - |x|_P^2 + |z|^2/g - g |w|^2 < 0``
    for all ``(x, w) != 0``; it holds for some gains iff it holds for the pointwise minimizer
    over ``u`` (a convex quadratic, ``[B2; D12]`` of full column rank), and the elimination
    LMI at ``R`` is exactly that condition. So this is a certified controller for every
    ``R`` feasible in :class:`Elimination`, with no further SDP.
    """
    A, B1, B2, C1, D11, D12 = data.arrays()
    c = sla.cho_factor(R)
    n = A.shape[0]
    PB2 = sla.cho_solve(c, B2)                       # P B2
    Muu = B2.T @ PB2 + D12.T @ D12 / g
    Mux = PB2.T @ np.hstack([A, B1]) + D12.T @ np.hstack([C1, D11]) / g
    K = -np.linalg.solve(0.5 * (Muu + Muu.T), Mux)
    return K[:, :n], K[:, n:]


def joint_realization(T1: ct.StateSpace, T2: ct.StateSpace) -> ct.StateSpace:
    """Block realization of ``[T1 T2]`` (states of ``T1`` then ``T2``)."""
    A1, B1, C1, D1 = ss_data(T1)
    A2, B2, C2, D2 = ss_data(T2)
    if D1.shape[0] != D2.shape[0]:
        raise ValueError(f"T1 has {D1.shape[0]} outputs, T2 has {D2.shape[0]}")
    return ss(sla.block_diag(A1, A2), sla.block_diag(B1, B2), np.hstack([C1, C2]),
              np.hstack([D1, D2]), T1.dt)
