"""Small helpers on discrete-time LTI systems (python-control ``StateSpace``).

These are the shared vocabulary of every algorithm module: building state-space
objects from matrices, reading them back, Schur tests, frequency responses on the
unit circle and the bundle's ``SS`` dictionary form ``{A, B, C, D, dt}``.
"""

from __future__ import annotations

import control as ct
import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Default stability margin: a system counts as stable when its spectral radius is
#: at most ``1 - SCHUR_MARGIN``.
SCHUR_MARGIN = 1e-9


def ss(A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike, dt: float) -> ct.StateSpace:
    """Build a discrete ``StateSpace`` from matrices, allowing zero states.

    Parameters
    ----------
    A, B, C, D : array_like
        Realization; ``A`` may be empty (``0 x 0``) for a static gain, in which case
        ``B`` and ``C`` may be given as empty lists.
    dt : float
        Sample time in seconds.
    """
    D = np.atleast_2d(np.asarray(D, dtype=float))
    p, m = D.shape
    A = np.asarray(A, dtype=float)
    n = A.shape[0] if A.size else 0
    A = A.reshape(n, n)
    B = np.asarray(B, dtype=float).reshape(n, m)
    C = np.asarray(C, dtype=float).reshape(p, n)
    return ct.StateSpace(A, B, C, D, dt, remove_useless_states=False)


def ss_data(sys: ct.StateSpace) -> tuple[Array, Array, Array, Array]:
    """Return ``(A, B, C, D)`` of a state-space system as float arrays."""
    return (
        np.asarray(sys.A, dtype=float),
        np.asarray(sys.B, dtype=float),
        np.asarray(sys.C, dtype=float),
        np.asarray(sys.D, dtype=float),
    )


def spectral_radius(A: ArrayLike) -> float:
    """Largest eigenvalue modulus of ``A`` (0 for an empty matrix)."""
    A = np.asarray(A, dtype=float)
    if A.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def is_schur(A: ArrayLike, margin: float = SCHUR_MARGIN) -> bool:
    """True when every eigenvalue of ``A`` lies in the disc ``|z| <= 1 - margin``."""
    return spectral_radius(A) <= 1.0 - margin


def unit_circle(dt: float, n_points: int = 200, *, include_nyquist: bool = True) -> tuple[Array, NDArray[np.complex128]]:
    """A frequency grid ``omega`` in rad/s on ``[0, pi/dt]`` and the points ``z = exp(j omega dt)``."""
    theta = np.linspace(0.0, np.pi, n_points, endpoint=include_nyquist)
    return theta / dt, np.exp(1j * theta)


def freqresp(sys: ct.StateSpace, z: ArrayLike) -> NDArray[np.complex128]:
    """Evaluate ``C (zI - A)^{-1} B + D`` at the points ``z``; shape ``(len(z), p, m)``."""
    A, B, C, D = ss_data(sys)
    z = np.atleast_1d(np.asarray(z, dtype=complex))
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D.astype(complex), (z.size, *D.shape)).copy()
    pencil = z[:, None, None] * np.eye(n) - A[None, :, :]
    return C[None] @ np.linalg.solve(pencil, np.broadcast_to(B, (z.size, *B.shape))) + D[None]


def ss_to_dict(sys: ct.StateSpace) -> dict:
    """The bundle's ``SS`` form: ``{A, B, C, D, dt}`` as lists of rows (``A = []`` if static)."""
    A, B, C, D = ss_data(sys)
    return {
        "A": A.tolist(),
        "B": B.tolist(),
        "C": C.tolist(),
        "D": D.tolist(),
        "dt": float(sys.dt),
    }


def ss_from_dict(d: dict) -> ct.StateSpace:
    """Inverse of :func:`ss_to_dict`."""
    return ss(d["A"], d["B"], d["C"], d["D"], d["dt"])


def static_gain(K: ArrayLike, dt: float) -> ct.StateSpace:
    """A static gain ``K`` as a zero-state ``StateSpace``."""
    K = np.atleast_2d(np.asarray(K, dtype=float))
    return ss(np.zeros((0, 0)), np.zeros((0, K.shape[1])), np.zeros((K.shape[0], 0)), K, dt)


def siso_tf_to_ss(num: ArrayLike, den: ArrayLike, dt: float) -> ct.StateSpace:
    """A proper SISO transfer function (descending powers of ``z``) in state space."""
    return ct.tf2ss(ct.tf(np.asarray(num, float), np.asarray(den, float), dt))


def block_diag(systems: list[ct.StateSpace]) -> ct.StateSpace:
    """Block-diagonal interconnection (``control.append``) of several systems."""
    return ct.append(*systems) if len(systems) > 1 else systems[0]
