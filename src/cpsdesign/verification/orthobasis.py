"""Orthonormal rational bases (Takenaka--Malmquist) with poles from the data, and transmission zeros.

The achievable level of :func:`cpsdesign.verification.optimality.independent_model_matching` searches
``Q(z) = Theta_0 + sum_k Theta_k phi_k(z)`` in the span of the functions built here.
"""

from __future__ import annotations

import control as ct
import numpy as np
import scipy.linalg as sla

from ..lti.reduction import full_rank
from ..lti.systems import Array, balanced_minimal, freqresp, reduced_if_exact, ss, ss_data


def transmission_zeros(T2: ct.StateSpace, tol: float = 1e-6) -> np.ndarray:
    """Finite zeros of a tall ``T2`` of full column normal rank: the ``z`` where ``T2(z)`` loses rank.

    They are the finite generalized eigenvalues of the Rosenbrock pencil of ``R T2`` for a
    random (seeded) ``R`` of ``q x p``, kept only if they are also zeros for a second ``R``
    (the zeros of ``R T2`` contain those of ``T2``; the others move with ``R``).
    """
    A, B, C, D = ss_data(T2)
    n, (p, q) = A.shape[0], D.shape
    if n == 0 or p < q or not full_rank(freqresp(T2, [1.3 + 0.7j])[0]):
        return np.zeros(0, complex)
    rng = np.random.default_rng(0)
    found = []
    for R in ([np.eye(q)] if p == q else [rng.standard_normal((q, p)) for _ in range(2)]):
        alpha, beta = sla.eigvals(np.block([[A, B], [R @ C, R @ D]]),
                                  sla.block_diag(np.eye(n), np.zeros((q, q))),
                                  homogeneous_eigvals=True)
        finite = np.abs(beta) > 1e-12 * np.abs(alpha)
        found.append(alpha[finite] / beta[finite])
    return np.array([z for z in found[0] if np.min(np.abs(found[-1] - z), initial=np.inf)
                     < tol * max(1.0, abs(z))], complex)


def basis_poles(T1: ct.StateSpace, T2: ct.StateSpace, tol: float = 1e-6) -> tuple[complex, ...]:
    """``0``, the poles of ``T1``, ``T2``, and each zero ``z`` of ``T2`` (``1/conj(z)`` if ``|z| > 1``).

    An optimal ``Q`` cancels the stable zeros of ``T2``; the unstable ones are interpolation
    points whose all-pass (Blaschke) factors put poles at their mirror images. One pole of each
    conjugate pair (``Im >= 0``), duplicates within ``tol`` removed.
    """
    cands: list[complex] = [0.0]
    for S in (T1, T2):
        cands.extend(np.linalg.eigvals(ss_data(reduced_if_exact(S))[0]) if S.nstates else [])
    cands.extend(z if abs(z) < 1.0 else 1.0 / np.conj(z) for z in transmission_zeros(T2)
                 if abs(abs(z) - 1.0) > 1e-6)
    out: list[complex] = []
    for c in map(complex, cands):
        if c.imag >= -tol and abs(c) < 1.0 - 1e-9:
            c = complex(c.real, 0.0) if abs(c.imag) <= tol else c
            if all(abs(c - o) > tol for o in out):
                out.append(c)
    return tuple(out)


def _allpass_section(xi: complex, dt: float) -> ct.StateSpace:
    """Orthogonal realization of ``(1 - conj(xi) z)/(z - xi)`` (times the conjugate factor if complex)."""
    if xi.imag == 0.0:
        a, s = xi.real, np.sqrt(1.0 - xi.real ** 2)
        return ss([[a]], [[s]], [[s]], [[-a]], dt)
    a1, a2 = -2.0 * xi.real, abs(xi) ** 2
    G = ct.tf2ss(ct.tf([a2, a1, 1.0], [1.0, a1, a2], dt))
    # The balanced realization of an all-pass has identity Gramians: [A B; C D] is orthogonal.
    return balanced_minimal(ss(*ss_data(G), dt), rtol=1e-14)[0]


def orthonormal_basis(poles: tuple[complex, ...], reps: int, dt: float) -> tuple[Array, Array]:
    """``(A_b, b_b)``: ``phi(z) = (z I - A_b)^{-1} b_b`` is orthonormal in ``H_2`` (Takenaka--Malmquist).

    ``phi`` is the state of the cascade of ``reps`` copies of the inner function
    ``prod_k (1 - conj(xi_k) z)/(z - xi_k)`` over ``poles`` and their conjugates, each section
    with an orthogonal realization matrix, so the controllability Gramian of the cascade is ``I``
    (the generalized orthonormal basis of Heuberger, Van den Hof and Bosgra).
    """
    sections = [_allpass_section(p, dt) for p in poles] * reps
    sys = sections[0]
    for sec in sections[1:]:
        sys = ct.series(sys, sec)
    return ss_data(sys)[0], ss_data(sys)[1][:, 0]


def basis_values(A_b: Array, b_b: Array, z: np.ndarray) -> np.ndarray:
    """``[1, phi_1(z), ..., phi_n(z)]`` at the points ``z``: shape ``(len(z), n + 1)``."""
    n = A_b.shape[0]
    phi = np.linalg.solve(z[:, None, None] * np.eye(n) - A_b[None],
                          np.broadcast_to(b_b.reshape(n, 1), (z.size, n, 1)))[..., 0]
    return np.hstack([np.ones((z.size, 1)), phi])


def realize_expansion(Theta: Array, A_b: Array, b_b: Array, dt: float) -> ct.StateSpace:
    """State space of ``Q(z) = Theta_0 + sum_k Theta_k phi_k(z)`` (``Theta`` of shape ``(n + 1, q, m)``),
    one basis bank per input channel."""
    _, q, m = Theta.shape
    n = A_b.shape[0]
    C = np.hstack([Theta[1:, :, j].T for j in range(m)]) if n else np.zeros((q, 0))
    return ss(np.kron(np.eye(m), A_b), np.kron(np.eye(m), b_b.reshape(n, 1)), C, Theta[0], dt)
