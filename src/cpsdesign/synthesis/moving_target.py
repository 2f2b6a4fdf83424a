"""Theorem ``th1`` (``eq-observera``): a plant side with other gains ``(F_i, L_i)`` that realizes the nominal controller exactly.

The nominal plant side (``eq-observera0``) runs the observer with ``L`` and ``u = F x_hat + v_bar``,
``v_bar = X v``; from ``y`` and ``v`` to ``u`` it is the controller ``u = K y + v``, ``K = -X^{-1} Y``.
With the coprime factors ``X_i, Y_i, M_hat_i, N_hat_i`` of ``eq-TF-MN`` for ``(F_i, L_i)`` every
controller is ``-(X_i + Q N_hat_i)^{-1} (Y_i - Q M_hat_i)`` for a stable Youla parameter ``Q``; it equals
``K`` (right factors ``K = -Y_hat X_hat^{-1}``) exactly when::

    Q_i = R_bar_i0 R_i0^{-1},   R_bar_i0 = [X_i  Y_i] [-Y_hat; X_hat],   R_i0 = [-N_hat_i  M_hat_i] [-Y_hat; X_hat].

Theorem ``th1`` gives ``R_i0^{-1}`` in closed form, ``R_0i = I - C (zI - A_L)^{-1} (L - L_i)`` with the
nominal ``A_L = A - L C``; it is stable, so ``Q_i`` is stable whenever ``A + B F_i`` and ``A - L_i C`` are
Schur. The plant side with ``(F_i, L_i)`` then runs (``eq-observera``)::

    x_hat+ = A x_hat + B u + L_i r_y_i,   r_y_i = y - C x_hat - D u,
    u = F_i x_hat + Q_i r_y_i + v_bar_i,  v_bar_i = (X_i + Q_i N_hat_i) v,

and from ``(X_i + Q_i N_hat_i) u = (Q_i M_hat_i - Y_i) y + v_bar_i`` its map from ``(y, v)`` to ``u`` is
``[K  I]``: the same as the nominal plant side, whatever ``(F_i, L_i)``. The theorem prints the post-filter
once as ``r_Q_i = M_i Q_i r_y_i`` and once as ``r_Q_i = Q_i r_y_i``; only the second realizes ``K``
(``docs/paper-errors.md``).

The identity holds for the transfer functions, i.e. from zero initial states. The switched plant side, the
MC station's reconstruction and what holds exactly across a switch (all modes run in parallel: exact; a reset
mode: a transient) are in :mod:`cpsdesign.simulation.moving_target` and ``docs/moving-target.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from ..errors import DesignError
from ..lti.factorization import CoprimeFactors, coprime_factors
from ..lti.systems import Array, circle_grid, freqresp, is_schur, spectral_radius, ss, ss_data, static_gain
from ..lti.tolerances import COND_MAX, MOVING_TARGET_RTOL
from ..plantfile.moving_target import GainSpec, MovingTargetSpec, SwitchingRule
from .kalman import LqCheck, check_gain_conditioning, kalman_predictor, lq_check, lq_gain

__all__ = ["MOVING_TARGET_RTOL", "MovingTargetDesign", "MovingTargetMode", "design_moving_target",
           "mode_gain_checks", "mode_gains", "moving_target_mode", "nominal_plant_side", "plant_side_system"]



@dataclass(frozen=True, eq=False)
class MovingTargetMode:
    """One pair ``(F_i, L_i)`` of the moving-target set and the filters of Theorem ``th1``.

    Attributes
    ----------
    F_i, L_i : arrays
        The mode's state feedback and observer gains (``A + B F_i``, ``A - L_i C`` Schur).
    factors : CoprimeFactors
        ``eq-TF-MN`` for ``(F_i, L_i)``.
    Q_i : control.StateSpace
        ``n_u x n_y`` post-filter on the mode's residual: ``r_Q_i = Q_i r_y_i``.
    prefilter : control.StateSpace
        ``X_i + Q_i N_hat_i`` (``n_u x n_u``): ``v_bar_i = prefilter v``.
    V_0i : control.StateSpace
        ``[X_i  Y_i] [M; N] = I + (F - F_i)(zI - A - B F)^{-1} B``, the same prefilter on ``v_bar = X v``
        (``V_0i X = X_i + Q_i N_hat_i``): the unit that maps the nominal ``v_bar`` to the mode's.
    error : float
        Largest difference of the mode's map ``(y, v) -> u`` from the nominal one on the grid, relative to
        the nominal map's peak.
    """

    F_i: Array
    L_i: Array
    factors: CoprimeFactors
    Q_i: ct.StateSpace
    prefilter: ct.StateSpace
    V_0i: ct.StateSpace
    error: float


def plant_side_system(A: Array, B: Array, C: Array, D: Array, F: Array, L: Array, Q: ct.StateSpace,
                      prefilter: ct.StateSpace, dt: float) -> ct.StateSpace:
    """The plant side of ``eq-observera`` as a system from ``[y; v]`` to ``u`` (states ``x_hat``, ``Q``'s, the prefilter's).

    Built from its equations (module docstring), not from the coprime factors: ``u`` solves
    ``(I + D_Q D) u = (F - D_Q C) x_hat + C_Q x_Q + D_Q y + C_P x_P + D_P v``.

    Raises
    ------
    DesignError
        If ``I + D_Q D`` is singular (the loop through the residual is not well posed).
    """
    n, (n_y, n_u) = A.shape[0], D.shape
    AQ, BQ, CQ, DQ = ss_data(Q)
    AP, BP, CP, DP = ss_data(prefilter)
    S = np.eye(n_u) + DQ @ D
    if np.linalg.cond(S) > COND_MAX:
        raise DesignError("moving-target mode: I + D_Q D is singular, the plant side is not well posed")
    Si = np.linalg.inv(S)
    nq, npf = AQ.shape[0], AP.shape[0]
    # u = Cu x + Du [y; v] with x = [x_hat; x_Q; x_P]
    Cu = Si @ np.hstack([F - DQ @ C, CQ, CP])
    Du = Si @ np.hstack([DQ, DP])
    # r = y - C x_hat - D u
    Cr = np.hstack([-C, np.zeros((n_y, nq + npf))]) - D @ Cu
    Dr = np.hstack([np.eye(n_y), np.zeros((n_y, n_u))]) - D @ Du
    Ax = np.vstack([
        np.hstack([A, np.zeros((n, nq + npf))]) + B @ Cu + L @ Cr,
        np.hstack([np.zeros((nq, n)), AQ, np.zeros((nq, npf))]) + BQ @ Cr,
        np.hstack([np.zeros((npf, n + nq)), AP]),
    ])
    Bx = np.vstack([B @ Du + L @ Dr, BQ @ Dr, np.hstack([np.zeros((npf, n_y)), BP])])
    return ss(Ax, Bx, Cu, Du, dt)


def nominal_plant_side(A: Array, B: Array, C: Array, D: Array, F: Array, L: Array, factors: CoprimeFactors,
                       dt: float) -> ct.StateSpace:
    """The nominal plant side of ``eq-observera0`` (``Q = 0``, ``v_bar = X v``) as :func:`plant_side_system`."""
    return plant_side_system(A, B, C, D, F, L, static_gain(np.zeros((B.shape[1], C.shape[0])), dt), factors.X, dt)


def moving_target_mode(A: Array, B: Array, C: Array, D: Array, F: Array, L: Array, F_i: Array, L_i: Array,
                       dt: float, *, n_points: int = 200, rtol: float = MOVING_TARGET_RTOL) -> MovingTargetMode:
    """The filters of Theorem ``th1`` for the mode ``(F_i, L_i)`` of the nominal design ``(F, L)``, checked.

    Parameters
    ----------
    A, B, C, D : arrays
        The plant.
    F, L : arrays
        The nominal gains.
    F_i, L_i : arrays
        The mode's gains.
    dt : float
    n_points : int
        Grid of the realization check.
    rtol : float
        :data:`MOVING_TARGET_RTOL`.

    Raises
    ------
    DesignError
        If ``A + B F_i`` or ``A - L_i C`` is not Schur (``docs/paper-errors.md``: the theorem states only the
        first), or the mode's plant side does not realize the nominal one within ``rtol``.
    """
    A, B, C, D, F, L, F_i, L_i = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D, F, L, F_i, L_i))
    for name, M in (("A + B F_i", A + B @ F_i), ("A - L_i C", A - L_i @ C)):
        if not is_schur(M):
            raise DesignError(f"moving-target mode: {name} is not Schur (spectral radius "
                              f"{spectral_radius(M):.9g}); Theorem th1 needs both A + B F_i and A - L_i C stable")
    f, fi = coprime_factors(A, B, C, D, F, L, dt), coprime_factors(A, B, C, D, F_i, L_i, dt)
    R_bar = ct.parallel(ct.series(-f.Y_hat, fi.X), ct.series(f.X_hat, fi.Y))
    R_0i = ss(A - L @ C, L - L_i, -C, np.eye(C.shape[0]), dt)
    Q_i = ct.series(R_0i, R_bar)
    prefilter = ct.parallel(fi.X, ct.series(fi.N_hat, Q_i))
    nominal = nominal_plant_side(A, B, C, D, F, L, f, dt)
    mode = plant_side_system(A, B, C, D, F_i, L_i, Q_i, prefilter, dt)
    _, z = circle_grid(n_points)
    G0 = freqresp(nominal, z)
    error = float(np.abs(freqresp(mode, z) - G0).max() / max(np.abs(G0).max(), 1e-300))
    V_0i = ss(A + B @ F, B, F - F_i, np.eye(B.shape[1]), dt)
    P0 = freqresp(prefilter, z)
    error = max(error, float(np.abs(freqresp(V_0i * f.X, z) - P0).max() / max(np.abs(P0).max(), 1e-300)))
    if not error <= rtol:
        raise DesignError(f"moving-target mode: its plant side differs from the nominal one by {error:.3g} "
                          f"(relative; at most {rtol:g} allowed)")
    return MovingTargetMode(F_i, L_i, fi, Q_i, prefilter, V_0i, error)


@dataclass(frozen=True, eq=False)
class MovingTargetDesign:
    """The moving-target set ``Gamma`` (one :class:`MovingTargetMode` per pair) and its switching rule."""

    modes: tuple[MovingTargetMode, ...]
    switching: SwitchingRule

    @property
    def kappa(self) -> int:
        return len(self.modes)

    @property
    def error(self) -> float:
        """Largest realization error of the modes (relative, :data:`MOVING_TARGET_RTOL`)."""
        return max(m.error for m in self.modes)


def mode_gains(A: Array, B: Array, C: Array, Sigma_w: Array, Sigma_nu: Array, spec: GainSpec) -> tuple[Array, Array]:
    """``(F_i, L_i)`` of a mode spec: given, the LQ gain of its weights, the Kalman predictor of its scaled
    covariances; its pole region (``max_radius``) checked.

    Raises
    ------
    DesignError
        If a pole of ``A + B F_i`` or ``A - L_i C`` lies outside the spec's ``max_radius``.
    """
    if spec.F is not None:
        F_i = spec.F
    else:
        assert spec.lqr is not None  # a GainSpec holds F or its LQ weights
        F_i = lq_gain(A, B, *spec.lqr)
    if spec.L is not None:
        L_i = spec.L
    else:
        assert spec.kalman_scales is not None  # a GainSpec holds L or its covariance scales
        ws, ms = spec.kalman_scales
        L_i = kalman_predictor(A, C, ws * Sigma_w, ms * Sigma_nu).L
    if spec.max_radius is not None:
        for name, M in (("A + B F_i", A + B @ F_i), ("A - L_i C", A - L_i @ C)):
            rho = spectral_radius(M)
            if rho > spec.max_radius:
                raise DesignError(f"{name} has a pole of radius {rho:.6g} outside max_radius {spec.max_radius:g}")
    return np.asarray(F_i, float), np.asarray(L_i, float)


def mode_gain_checks(A: Array, B: Array, C: Array, Sigma_w: Array, Sigma_nu: Array, spec: GainSpec,
                     F_i: Array, L_i: Array) -> dict[str, LqCheck]:
    """The optimality check (:func:`cpsdesign.synthesis.kalman.lq_check`) of each gain of a mode that its spec
    derives.

    Returns
    -------
    dict
        ``"F.lqr"``: ``F_i`` against the LQ weights; ``"L.kalman"``: ``L_i`` against the scaled covariances
        (``eq-observer-ka``, by duality). A given gain has no entry. The keys are YAML paths below the mode.
    """
    out = {}
    if spec.F is None:
        assert spec.lqr is not None  # a GainSpec holds F or its LQ weights
        out["F.lqr"] = lq_check(A, B, *spec.lqr, F_i)
    if spec.L is None:
        assert spec.kalman_scales is not None  # a GainSpec holds L or its covariance scales
        ws, ms = spec.kalman_scales
        out["L.kalman"] = lq_check(np.asarray(A).T, np.asarray(C).T, ws * Sigma_w, ms * Sigma_nu,
                                   -np.asarray(L_i).T)
    return out


def design_moving_target(A: Array, B: Array, C: Array, D: Array, Sigma_w: Array, Sigma_nu: Array, F: Array,
                         L: Array, spec: MovingTargetSpec, dt: float) -> MovingTargetDesign:
    """Every mode of ``design.moving_target``: its gains (:func:`mode_gains`) and Theorem ``th1``'s filters, checked.

    Raises
    ------
    DesignError
        Prefixed with the mode's YAML path, from :func:`mode_gains`, :func:`moving_target_mode` or
        :func:`~cpsdesign.synthesis.kalman.check_gain_conditioning` (a derived gain's Riccati problem
        ill-conditioned), or when a mode's ``F_i`` equals ``F`` (then ``V_0i = I`` and the mode does not move the
        transmitted signal).

    Warns
    -----
    DesignWarning
        Naming the YAML path of the weights, when a derived gain's condition number exceeds
        :data:`~cpsdesign.lti.tolerances.LQ_COND_WARN`.
    """
    modes = []
    for i, g in enumerate(spec.modes):
        where = "design.moving_target.modes" + ("" if spec.generated else f"[{i}]")
        try:
            F_i, L_i = mode_gains(A, B, C, Sigma_w, Sigma_nu, g)
            checks = mode_gain_checks(A, B, C, Sigma_w, Sigma_nu, g, F_i, L_i)
            check_gain_conditioning({(f"{where} (mode {i}: {k})" if spec.generated else f"{where}.{k}"): c
                                     for k, c in checks.items()})
            if np.allclose(F_i, F, rtol=0, atol=1e-12 * max(1.0, np.abs(F).max())):
                raise DesignError("F_i equals the nominal F: the mode does not move the transmitted r_yu")
            modes.append(moving_target_mode(A, B, C, D, F, L, F_i, L_i, dt))
        except DesignError as exc:
            raise DesignError(f"{where} (mode {i}): {exc}") from exc
    return MovingTargetDesign(tuple(modes), spec.switching)
