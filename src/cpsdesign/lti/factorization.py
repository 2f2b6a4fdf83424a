"""Coprime factorizations, the Bezout identity and the Youla controller.

State-space formulas of ``eq-TF-MN`` for ``G = (A, B, C, D) = N M^{-1} = M_hat^{-1} N_hat``
with ``A + B F`` and ``A - L C`` Schur and invertible ``W`` (output side) and ``V``
(input side)::

    M_hat = (A-LC, -L, W C, W)          N_hat = (A-LC, B-LD, W C, W D)
    M     = (A+BF, B V, F, V)           N     = (A+BF, B V, C+DF, D V)
    X_hat = (A+BF, L W^-1, C+DF, W^-1)  Y_hat = (A+BF, -L W^-1, F, 0)
    X     = (A-LC, -(B-LD), V^-1 F, V^-1)
    Y     = (A-LC, -L, V^-1 F, 0)

They satisfy the Bezout identity ``eq-3a``::

    [ X      Y     ] [ M  -Y_hat ]
    [ -N_hat M_hat ] [ N   X_hat ]  = I.

Note on the paper: ``eq-TF-MN`` prints ``X = (A-LC, -(B-LD), F, I)``, ``Y = (A-LC, -L, F, 0)``
and ``X_hat = (A+BF, L, C+DF, W^-1)``, which is right only for ``V = I`` and ``W = I``; with a
general ``V`` the left factor needs ``V^-1`` (the feedthrough of ``X M`` is otherwise ``V``),
and with a general ``W`` the input matrix of ``X_hat`` is ``L W^-1`` (as in ``Y_hat``).
The formulas above hold for every invertible ``W``, ``V`` (checked by
``tests/test_factorization.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from .systems import Array, circle_grid, freqresp, ss, ss_data

__all__ = [
    "CoprimeFactors", "bezout_residual", "coprime_factors", "feedforward", "youla_controller",
]


@dataclass(frozen=True)
class CoprimeFactors:
    """The eight factors of ``eq-TF-MN`` (python-control ``StateSpace`` objects)."""

    M: ct.StateSpace
    N: ct.StateSpace
    M_hat: ct.StateSpace
    N_hat: ct.StateSpace
    X: ct.StateSpace
    Y: ct.StateSpace
    X_hat: ct.StateSpace
    Y_hat: ct.StateSpace

    @property
    def MN(self) -> ct.StateSpace:
        """``[M; N]``, the image representation of the plant (``eq-SIR``), shared states."""
        A, B, Cm, Dm = ss_data(self.M)
        _, _, Cn, Dn = ss_data(self.N)
        return ss(A, B, np.vstack([Cm, Cn]), np.vstack([Dm, Dn]), self.M.dt)

    @property
    def T1(self) -> ct.StateSpace:
        """``[-Y_hat; X_hat]``, the response of ``[u; y]`` to ``r_y`` (``eq16-20``), shared states."""
        A, B_y, Cy, Dy = ss_data(self.Y_hat)
        _, B_x, Cx, Dx = ss_data(self.X_hat)
        # Y_hat and X_hat share (A+BF) and differ only in the sign of the input matrix.
        assert np.allclose(B_y, -B_x)
        return ss(A, B_x, np.vstack([Cy, Cx]), np.vstack([-Dy, Dx]), self.M.dt)


def coprime_factors(
    A: Array,
    B: Array,
    C: Array,
    D: Array,
    F: Array,
    L: Array,
    dt: float,
    W: Array | None = None,
    V: Array | None = None,
) -> CoprimeFactors:
    """The coprime factors of ``eq-TF-MN`` (see the module docstring for the formulas).

    Parameters
    ----------
    A, B, C, D : arrays
        Plant realization, ``n_x, n_u, n_y`` from their shapes.
    F, L : arrays
        State feedback (``A + B F`` Schur) and observer gain (``A - L C`` Schur).
    dt : float
        Sample time.
    W, V : arrays, optional
        Invertible weights, ``n_y x n_y`` and ``n_u x n_u``; identity by default.
    """
    n_y, n_u = D.shape
    W = np.eye(n_y) if W is None else np.asarray(W, float)
    V = np.eye(n_u) if V is None else np.asarray(V, float)
    Wi, Vi = np.linalg.inv(W), np.linalg.inv(V)
    A_F, A_L = A + B @ F, A - L @ C
    C_F, B_L = C + D @ F, B - L @ D
    return CoprimeFactors(
        M=ss(A_F, B @ V, F, V, dt),
        N=ss(A_F, B @ V, C_F, D @ V, dt),
        M_hat=ss(A_L, -L, W @ C, W, dt),
        N_hat=ss(A_L, B_L, W @ C, W @ D, dt),
        X=ss(A_L, -B_L, Vi @ F, Vi, dt),
        Y=ss(A_L, -L, Vi @ F, np.zeros((n_u, n_y)), dt),
        X_hat=ss(A_F, L @ Wi, C_F, Wi, dt),
        Y_hat=ss(A_F, -L @ Wi, F, np.zeros((n_u, n_y)), dt),
    )


def bezout_residual(factors: CoprimeFactors, n_points: int = 200) -> float:
    """Largest entry modulus of ``[X Y; -N_hat M_hat][M -Y_hat; N X_hat] - I`` on the unit circle.

    The grid has ``n_points`` points ``z = exp(j theta)``, ``theta`` in ``[0, pi]``.
    """
    _, z = circle_grid(n_points)
    f = {name: freqresp(getattr(factors, name), z) for name in
         ("M", "N", "M_hat", "N_hat", "X", "Y", "X_hat", "Y_hat")}
    left = np.block([[f["X"], f["Y"]], [-f["N_hat"], f["M_hat"]]])
    right = np.block([[f["M"], -f["Y_hat"]], [f["N"], f["X_hat"]]])
    eye = np.eye(left.shape[1])
    return float(np.max(np.abs(left @ right - eye)))


def youla_controller(
    A: Array, B: Array, C: Array, D: Array, F: Array, L: Array, Q: ct.StateSpace
) -> ct.StateSpace:
    """The Youla controller ``K = -(X + Q N_hat)^{-1} (Y - Q M_hat)`` of ``eq-Youla`` in observer form.

    With ``W = V = I`` the controller is::

        x_hat(k+1) = A x_hat + B u + L r_y,   r_y = y - C x_hat - D u,
        u = F x_hat + Q r_y,

    (``X u + Y y = u - F x_hat = Q r_y``). The returned system maps ``y`` to ``u``; its state
    is ``[x_hat; x_Q]``. The algebraic loop through ``D`` and ``D_Q`` is solved exactly.
    """
    A_Q, B_Q, C_Q, D_Q = ss_data(Q)
    n_x, n_q = A.shape[0], A_Q.shape[0]
    n_u = B.shape[1]
    # u = F x_hat + C_Q x_Q + D_Q (y - C x_hat - D u)  =>  S u = (F - D_Q C) x_hat + C_Q x_Q + D_Q y
    S = np.eye(n_u) + D_Q @ D
    Cu = np.linalg.solve(S, np.hstack([F - D_Q @ C, C_Q]))
    Du = np.linalg.solve(S, D_Q)
    # r_y = y - C x_hat - D u
    Cr = np.hstack([-C, np.zeros((C.shape[0], n_q))]) - D @ Cu
    Dr = np.eye(C.shape[0]) - D @ Du
    Ak = np.block([[A, np.zeros((n_x, n_q))], [np.zeros((n_q, n_x)), A_Q]])
    Ak = Ak + np.vstack([B, np.zeros((n_q, n_u))]) @ Cu + np.vstack([L, B_Q]) @ Cr
    Bk = np.vstack([B, np.zeros((n_q, n_u))]) @ Du + np.vstack([L, B_Q]) @ Dr
    return ss(Ak, Bk, Cu, Du, Q.dt)


def feedforward(A: Array, B: Array, C: Array, D: Array, F: Array) -> Array:
    """Static reference feedforward ``T`` with unit DC gain from ``v`` to ``y`` (case study).

    With ``u = F x_hat + T v`` the DC gain from ``v`` to ``y`` is ``N(1) T``, with
    ``N(1) = (C + D F)(I - A - B F)^{-1} B + D`` the DC gain of ``N`` (``eq-TF-MN``); so
    ``T = N(1)^{-1}``, the least-squares (pseudo-)inverse when ``n_u != n_y``. The case study's
    ``(C (I - A - B F)^{-1} B + D)^{-1}`` agrees for ``D = 0`` only (``docs/paper-errors.md``).
    """
    n = A.shape[0]
    N1 = (C + D @ F) @ np.linalg.solve(np.eye(n) - A - B @ F, B) + D
    T = np.linalg.inv(N1) if N1.shape[0] == N1.shape[1] else np.linalg.pinv(N1)
    return np.asarray(T, dtype=np.float64)  # the same array: inv and pinv of a float64 matrix are float64
