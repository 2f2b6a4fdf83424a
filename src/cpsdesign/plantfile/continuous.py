"""Continuous-time plants and their sampling (``plant.continuous: true``; ``docs/plant-file.md``).

A continuous-time plant

    dx/dt = A_c x + B_c u + E_fc f + w_c,    y = C_c x + D_c u + F_fc f + nu

with ``w_c`` white of intensity ``W`` (``E[w_c(t) w_c(s)'] = W delta(t - s)``) is sampled with the
design's sample time ``T`` into the discrete plant of ``eq2-b`` that every algorithm works on:

* ``(A, [B E_f], C, [D F_f])`` is ``control.c2d`` of ``(A_c, [B_c E_fc], C_c, [D_c F_fc])``: the
  fault enters like an input and is discretized with it (held over a sample for ``zoh``);
* ``Sigma_w`` is the covariance of the sampled process noise, exactly (Van Loan, :func:`van_loan`):
  ``Q_d = int_0^T e^{A_c tau} W e^{A_c' tau} dtau``, mapped into the discrete realization's state
  coordinates (:func:`state_map`; the identity for ``zoh`` and ``foh``);
* ``Sigma_nu`` is the plant file's ``measurement_cov``: the covariance of one sampled measurement,
  given directly (``docs/decisions.md``, "Continuous-time plants").
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
from scipy.linalg import expm

from ..lti.systems import Array

__all__ = ["METHODS", "ContinuousPlant", "Sampled", "sample", "state_map", "van_loan"]

#: The discretization methods of ``design.discretization`` (names as ``control.c2d`` takes them).
METHODS = ("zoh", "foh", "tustin")


@dataclass(frozen=True, eq=False)
class ContinuousPlant:
    """The continuous-time source of a sampled plant, as the plant file gives it.

    Attributes
    ----------
    A, B, C, D, E_f, F_f : ndarray
        ``A_c (n_x x n_x), B_c (n_x x n_u), C_c (n_y x n_x), D_c (n_y x n_u), E_fc (n_x x n_f),
        F_fc (n_y x n_f)``.
    W : ndarray
        Intensity of the process noise ``w_c`` (``n_x x n_x``, ``plant.noise.process_intensity``).
    method : str
        The discretization, one of :data:`METHODS`.
    """

    A: Array
    B: Array
    C: Array
    D: Array
    E_f: Array
    F_f: Array
    W: Array
    method: str

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}; found {self.method!r}")
        for key in ("A", "B", "C", "D", "E_f", "F_f", "W"):
            object.__setattr__(self, key, np.array(getattr(self, key), dtype=float, ndmin=2))


@dataclass(frozen=True, eq=False)
class Sampled:
    """The discrete plant of ``eq2-b`` sampled from a :class:`ContinuousPlant` (see :func:`sample`)."""

    A: Array
    B: Array
    C: Array
    D: Array
    E_f: Array
    F_f: Array
    Sigma_w: Array


def van_loan(A: Array, W: Array, T: float) -> Array:
    """Covariance of continuous white noise of intensity ``W`` integrated over one sample.

    ``Q_d = int_0^T e^{A tau} W e^{A' tau} dtau``, computed exactly by Van Loan's method: with
    ``M = [[-A, W], [0, A']] T``, ``expm(M) = [[., F12], [0, F22]]`` and ``Q_d = F22' F12``
    (C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE Trans. Autom.
    Control 23(3), 1978).

    Parameters
    ----------
    A : (n, n) array
    W : (n, n) array, symmetric positive semidefinite
    T : float
        Sample time (s), positive.

    Returns
    -------
    (n, n) array
        ``Q_d``, symmetrized.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    M = np.block([[-A, np.asarray(W, dtype=float)], [np.zeros((n, n)), A.T]]) * float(T)
    E = expm(M)
    Q = E[n:, n:].T @ E[:n, n:]
    return 0.5 * (Q + Q.T)


def state_map(A: Array, T: float, method: str) -> Array:
    """``M`` with ``x_d = M x`` (input set to zero) between the sampled state and the state of the
    discrete realization :func:`control.c2d` returns: ``I`` for ``zoh`` and ``foh`` (whose realization
    keeps ``C``), ``I - (T/2) A`` for ``tustin`` (whose ``C_d = C (I - (T/2) A)^-1``)."""
    n = np.atleast_2d(A).shape[0]
    if method == "tustin":
        return np.eye(n) - 0.5 * float(T) * np.atleast_2d(A)
    return np.eye(n)


def sample(plant: ContinuousPlant, T: float) -> Sampled:
    """Sample a continuous-time plant with sample time ``T`` by its method (module docstring).

    Parameters
    ----------
    plant : ContinuousPlant
    T : float
        Sample time (s), positive.

    Returns
    -------
    Sampled
        ``A, B, C, D`` and the fault matrices ``E_f, F_f`` from ``control.c2d`` of the plant with
        ``[u; f]`` as its input, and ``Sigma_w = M Q_d M'`` (:func:`van_loan`, :func:`state_map`).
    """
    n_u = plant.B.shape[1]
    sys = ct.StateSpace(plant.A, np.hstack([plant.B, plant.E_f]), plant.C, np.hstack([plant.D, plant.F_f]))
    d = ct.c2d(sys, float(T), method=plant.method)
    Ad, Bd, Cd, Dd = (np.asarray(x, dtype=float) for x in (d.A, d.B, d.C, d.D))
    M = state_map(plant.A, T, plant.method)
    Sigma_w = M @ van_loan(plant.A, plant.W, T) @ M.T
    return Sampled(Ad, Bd[:, :n_u], Cd, Dd[:, :n_u], Bd[:, n_u:], Dd[:, n_u:], 0.5 * (Sigma_w + Sigma_w.T))
