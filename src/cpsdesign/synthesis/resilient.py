"""Resilient and fault-tolerant design: the paper's problems (55) and (56).

Closed loop of the modified configuration (``eq16-20``)::

    [u; y] = [M; N] (v + (I - Q_uMC Q_r2)^{-1} theta_a) + ([-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1) r_y,
    Q_bar_r1 = (I - Q_r2 Q_uMC)^{-1} Q_r1 .

* ``eq16-21a`` ("(55)"): ``gamma_theta_a = ||(I - Q_uMC Q_r2)^{-1}||_inf`` with that inverse stable.
  For a stable ``G = Q_r2`` every ``Q_uMC = K`` that makes the positive-feedback loop
  ``(K, G)`` internally stable is ``K = Q (I + G Q)^{-1}`` with ``Q`` in ``RH_inf`` (Youla
  parameter of a stable plant), and then ``I - K G = I - Q G (I + Q G)^{-1} = (I + Q G)^{-1}``,
  so ``(I - Q_uMC Q_r2)^{-1} = I + Q Q_r2``: a left model-matching problem in ``Q``.
  The paper also requires ``Q_uMC`` itself in ``RH_inf``, which the parametrization does
  not guarantee (``(I + G Q)^{-1}`` may be unstable); it is checked and a failure reported.
* ``eq16-21b`` ("(56)"): ``gamma_r_y = ||T1 + [M; N] Q_uMC Q_bar_r1||_inf``, ``T1 = [-Y_hat; X_hat]``;
  with ``Q_r2, Q_uMC`` given it is the right model-matching problem in ``Q_r1`` with
  ``T2 = [M; N] Q_uMC (I - Q_r2 Q_uMC)^{-1}``.
* The traditional configuration (``eq15-1a``, ``eq-Youla``), for the comparison study:
  ``min_Q ||[-Y_hat; X_hat] + [M; N] Q||_inf``.

All syntheses use :func:`cpsdesign.synthesis.lmi.matching`; every returned gamma is recomputed
from the returned parameters on the paper's formula by :func:`cpsdesign.lti.norms.hinf_norm`.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from ..errors import DesignError
from ..lti.factorization import CoprimeFactors
from ..lti.norms import hinf_norm
from ..lti.reduction import RankDecision, decide_rank, gap_rank
from ..lti.systems import (
    circle_grid, freqresp, inv_I_minus, is_schur, named, reduced_if_exact, spectral_radius, ss, ss_data, static_gain,
)
from ..lti.tolerances import FEEDTHROUGH_COND_MAX, ROUNDING_RTOL, SYNTH_REDUCE_HSV_RTOL, SYNTH_REDUCE_MATCH_RTOL
from .lmi import DEFAULT_SETTINGS, Certificate, SolverSettings, model_matching

__all__ = [
    "Level", "QR1Design", "QuMCDesign", "Q_uMC_loop", "RANK_RTOL", "TraditionalQDesign", "gamma_r_y",
    "gamma_theta_a", "objective_r_y", "objective_theta_a", "objective_traditional",
    "parrott_lower_bound", "synthesize_Q_r1", "synthesize_Q_uMC", "traditional_Q",
]


@dataclass(frozen=True)
class Level:
    """An H-infinity level recomputed from given parameters.

    Attributes
    ----------
    gamma : float
        The norm (:func:`cpsdesign.lti.norms.hinf_norm`).
    omega : float
        Peak frequency, rad/s.
    spectral_radius : float
        Spectral radius of the realization whose norm was taken (``< 1``).
    system : control.StateSpace
        That realization (e.g. ``(I - Q_uMC Q_r2)^{-1}``).
    """

    gamma: float
    omega: float
    spectral_radius: float
    system: ct.StateSpace


@dataclass(frozen=True)
class QuMCDesign:
    """Result of :func:`synthesize_Q_uMC` (problem ``eq16-21a``).

    Attributes
    ----------
    Q_uMC : control.StateSpace
        Stable (checked), minimal realization of ``Q (I + Q_r2 Q)^{-1}``.
    gamma_theta_a : float
        ``||(I - Q_uMC Q_r2)^{-1}||_inf`` recomputed from ``Q_uMC`` and ``Q_r2``.
    Q : control.StateSpace
        The Youla parameter (``(I - Q_uMC Q_r2)^{-1} = I + Q Q_r2``).
    certificate : Certificate or None
        Of the model-matching solve in ``Q`` (``None`` for ``method="inverse"``).
    method : {"lmi", "inverse"}
        ``"inverse"``: ``Q_r2`` has a stable proper (left) inverse ``Q_r2^{-1}`` (``D`` of full
        column rank, ``A - B D^+ C`` Schur) and
        ``Q_uMC = (gamma - 1)/gamma Q_r2^{-1}`` meets the target exactly
        (``(I - Q_uMC Q_r2)^{-1} = gamma I``; the paper's case study is this design with
        ``gamma = 0.4``); ``"lmi"``: model matching.
    """

    Q_uMC: ct.StateSpace
    gamma_theta_a: float
    Q: ct.StateSpace
    certificate: Certificate | None
    method: str = "lmi"

    @property
    def gamma(self) -> float:
        return self.gamma_theta_a


@dataclass(frozen=True)
class QR1Design:
    """Result of :func:`synthesize_Q_r1` (problem ``eq16-21b``).

    Attributes
    ----------
    Q_r1 : control.StateSpace
        Stable (checked); full rank on the unit circle where that is free (``_complete_rank``).
    gamma_r_y : float
        ``||[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1||_inf`` recomputed by :func:`gamma_r_y`.
    gamma_zero : float
        The level of ``Q_r1 = 0``, ``||[-Y_hat; X_hat]||_inf`` (an upper bound of the optimum).
    certificate : Certificate
    """

    Q_r1: ct.StateSpace
    gamma_r_y: float
    gamma_zero: float
    certificate: Certificate

    @property
    def gamma(self) -> float:
        return self.gamma_r_y


@dataclass(frozen=True)
class TraditionalQDesign:
    """Result of :func:`traditional_Q`: ``Q`` stable and ``gamma = ||T1 + [M; N] Q||_inf`` recomputed.

    ``omega`` is the peak frequency (rad/s) of that norm.
    """

    Q: ct.StateSpace
    gamma: float
    gamma_zero: float
    certificate: Certificate
    omega: float = 0.0


def _stable(sys: ct.StateSpace, what: str) -> None:
    A = ss_data(sys)[0]
    if not is_schur(A):
        raise DesignError(f"{what} is not stable (spectral radius {spectral_radius(A):.12g})")


def _inverse(H: ct.StateSpace, what: str) -> ct.StateSpace:
    """``(I - H)^{-1}``, required proper and stable (as realized, i.e. internally)."""
    try:
        W = inv_I_minus(H)
    except np.linalg.LinAlgError as exc:
        raise DesignError(f"{what} is not proper: I - D is singular") from exc
    _stable(W, what)
    return W


def _level(sys: ct.StateSpace) -> Level:
    h = hinf_norm(sys)
    return Level(h.gamma, h.omega, h.spectral_radius, sys)


def objective_theta_a(Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace) -> ct.StateSpace:
    """The system ``(I - Q_uMC Q_r2)^{-1}`` of ``eq16-21a``, from ``theta_a`` to ``r_u`` (``eq16-20``).

    Raises
    ------
    DesignError
        If ``Q_r2``, ``Q_uMC`` or the realization of the inverse (the MC loop, hidden modes
        included) is unstable, or the inverse is not proper.
    """
    _stable(Q_r2, "Q_r2")
    _stable(Q_uMC, "Q_uMC")
    W = _inverse(ct.series(Q_r2, Q_uMC), "(I - Q_uMC Q_r2)^{-1}")
    return named(W, "theta_a", "r_u", "objective_55")


def gamma_theta_a(Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace) -> Level:
    """``||(I - Q_uMC Q_r2)^{-1}||_inf`` of ``eq16-21a`` (:func:`objective_theta_a`).

    Parameters
    ----------
    Q_r2 : (n_y, n_u) control.StateSpace
    Q_uMC : (n_u, n_y) control.StateSpace
    """
    return _level(objective_theta_a(Q_r2, Q_uMC))


def Q_uMC_loop(Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace) -> ct.StateSpace:
    """``Q_uMC (I - Q_r2 Q_uMC)^{-1}``, the factor of ``Q_r1`` in the (56) objective of ``eq16-21b`` (stability of the inverse checked)."""
    _stable(Q_r2, "Q_r2")
    _stable(Q_uMC, "Q_uMC")
    W = _inverse(ct.series(Q_uMC, Q_r2), "(I - Q_r2 Q_uMC)^{-1}")
    return ct.series(W, Q_uMC)


def objective_r_y(
    factors: CoprimeFactors, Q_r1: ct.StateSpace, Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace
) -> ct.StateSpace:
    """The system ``[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1`` of ``eq16-21b``, from ``r_y`` to ``[u; y]``.

    ``Q_bar_r1 = (I - Q_r2 Q_uMC)^{-1} Q_r1`` (``eq16-20``).

    Raises
    ------
    DesignError
        If any of ``Q_r1, Q_r2, Q_uMC, (I - Q_r2 Q_uMC)^{-1}`` is unstable.
    """
    _stable(Q_r1, "Q_r1")
    T = ct.parallel(factors.T1, ct.series(Q_r1, Q_uMC_loop(Q_r2, Q_uMC), factors.MN))
    n_u = factors.M.noutputs
    return named(T, "r_y", [f"u[{i}]" for i in range(n_u)]
                 + [f"y[{i}]" for i in range(T.noutputs - n_u)], "objective_56")


def gamma_r_y(
    factors: CoprimeFactors, Q_r1: ct.StateSpace, Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace
) -> Level:
    """``||[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1||_inf`` of ``eq16-21b`` (:func:`objective_r_y`)."""
    return _level(objective_r_y(factors, Q_r1, Q_r2, Q_uMC))


def _shared_joint(factors: CoprimeFactors, H: ct.StateSpace | None) -> tuple[ct.StateSpace, ct.StateSpace]:
    """``T2 = [M; N] H`` and a joint realization of ``[T1 T2]`` sharing the states of ``A + B F``.

    ``T1 = (A_F, L, [F; C_F], [0; I])`` and ``[M; N] = (A_F, B, [F; C_F], [I; D])`` have the same
    ``A`` and ``C``, so ``[T1  [M; N] H]`` needs only ``n_x + n_H`` states::

        x_F+ = A_F x_F + L w + B (C_H x_H + D_H v),   x_H+ = A_H x_H + B_H v,
        z    = [F; C_F] x_F + [0; I] w + [I; D] (C_H x_H + D_H v).
    """
    A_F, L, C_z, D_1 = ss_data(factors.T1)
    _, B, C_z2, D_MN = ss_data(factors.MN)
    assert np.allclose(C_z, C_z2)
    if H is None:
        T2 = factors.MN
        J = ss(A_F, np.hstack([L, B]), C_z, np.hstack([D_1, D_MN]), factors.M.dt)
        return T2, J
    A_H, B_H, C_H, D_H = ss_data(H)
    n, n_h = A_F.shape[0], A_H.shape[0]
    m = L.shape[1]
    A = np.block([[A_F, B @ C_H], [np.zeros((n_h, n)), A_H]])
    Bj = np.block([[L, B @ D_H], [np.zeros((n_h, m)), B_H]])
    Cj = np.hstack([C_z, D_MN @ C_H])
    Dj = np.hstack([D_1, D_MN @ D_H])
    T2 = ss(A, Bj[:, m:], Cj, Dj[:, m:], factors.M.dt)
    return T2, ss(A, Bj, Cj, Dj, factors.M.dt)


def synthesize_Q_r1(
    factors: CoprimeFactors,
    Q_r2: ct.StateSpace,
    Q_uMC: ct.StateSpace,
    *,
    settings: SolverSettings = DEFAULT_SETTINGS,
    where: str = "the mode",
) -> QR1Design:
    """``Q_r1 = argmin ||[-Y_hat; X_hat] + [M; N] Q_uMC (I - Q_r2 Q_uMC)^{-1} Q_r1||_inf`` (``eq16-21b``).

    Sequential design of the remark after ``eq16-21b``: ``Q_r2`` and ``Q_uMC`` are given.
    ``T2 = [M; N] H`` with ``H = Q_uMC (I - Q_r2 Q_uMC)^{-1}`` (realized minimally: the
    product of the paper's diagonal ``Q`` 's cancels exactly, e.g. ``Q_r2 Q_uMC = -900 I``),
    solved by :func:`cpsdesign.synthesis.lmi.matching` on the joint realization sharing
    ``A + B F``; the returned ``gamma_r_y`` is :func:`gamma_r_y` of the returned ``Q_r1``.
    ``where`` is the mode's YAML path (``design.modes.<name>``), named by errors of an undecided rank.

    Raises
    ------
    DesignError, SolverError
        From the checks and the solver.
    """
    H = reduced_if_exact(Q_uMC_loop(Q_r2, Q_uMC), SYNTH_REDUCE_HSV_RTOL, SYNTH_REDUCE_MATCH_RTOL)
    T2, J = _shared_joint(factors, H)
    res = model_matching(factors.T1, T2, joint=J, settings=settings,
                         problem="problem (56): Q_r1 by H-infinity model matching",
                         source=f"{where}.Q_r2 and {where}.Q_uMC")
    Q_r1 = _complete_rank(res.Q, H, where)
    _stable(Q_r1, "synthesized Q_r1")
    level = gamma_r_y(factors, Q_r1, Q_r2, Q_uMC)
    g0 = hinf_norm(factors.T1).gamma
    if level.gamma > g0 * (1.0 + ROUNDING_RTOL):
        raise DesignError(f"synthesized Q_r1 gives gamma_r_y {level.gamma:.9g} above that of "
                          f"Q_r1 = 0 ({g0:.9g})")
    return QR1Design(Q_r1, level.gamma, g0, res.certificate)


#: A synthesized Q_r1 counts as rank-deficient when, at the grid frequency of its smallest singular
#: value, the values relative to its peak have a cut below this (:func:`cpsdesign.lti.reduction.gap_rank`).
RANK_RTOL = 1e-6


def _min_relative_sv(G: ct.StateSpace, n_points: int = 400) -> float:
    return float(_worst_rank(G, n_points).values[-1])


def _worst_rank(G: ct.StateSpace, n_points: int = 400) -> RankDecision:
    """:func:`gap_rank` at the grid frequency of ``G``'s smallest singular value, on the singular values
    there relative to ``G``'s peak on the grid (the peak first, so that it is the reference; ``size``
    counts it, ``rank - 1`` of the frequency's values are kept)."""
    _, z = circle_grid(n_points)
    sv = np.linalg.svd(freqresp(G, z), compute_uv=False)
    k = int(np.argmin(sv[:, -1]))
    return gap_rank(np.concatenate([[sv[:, 0].max()], sv[k]]), RANK_RTOL)


def _complete_rank(Q_r1: ct.StateSpace, H: ct.StateSpace, where: str = "the mode") -> ct.StateSpace:
    """Make a synthesized ``Q_r1`` full rank on the unit circle without changing ``gamma_r_y``.

    ``gamma_r_y`` depends on ``Q_r1`` only through ``H Q_r1``, ``H = Q_uMC (I - Q_r2 Q_uMC)^{-1}``
    (``n_u x n_y``). With ``n_u < n_y`` the optimal ``Q_r1`` is therefore free in the
    ``n_y - n_u`` directions that ``H`` annihilates, and the solver returns one that is
    rank-deficient there; then ``Sigma_r1`` is singular and Theorem th6's post-filter does not
    exist. ``N = I - H^R H``, with ``H^R = (A - B D^+ C, B D^+, -D^+ C, D^+)`` a stable right
    inverse of ``H`` (``D`` of full row rank), satisfies ``H N = 0``; so
    ``Q_r1 + eps N`` with ``eps = ||Q_r1||_inf`` has the same closed loop (``eq16-20``) and the
    same ``gamma_r_y``, and is full rank wherever the two parts are complementary. Returns
    ``Q_r1`` unchanged when it is already full rank or no stable right inverse exists. Both rank
    tests (of ``Q_r1`` on the grid, of ``D``) are decided by a gap (:func:`cpsdesign.lti.reduction.decide_rank`).

    Raises
    ------
    DesignError
        Naming ``where``'s ``Q_r2`` and ``Q_uMC``, if a rank is undecided (no gap).
    """
    n_u, n_y = H.noutputs, H.ninputs
    if n_u >= n_y:
        return Q_r1
    d = _worst_rank(Q_r1)
    if d.undecided:
        decide_rank(d.values, RANK_RTOL, what=f"the synthesized Q_r1 of problem (56) (H set by {where}.Q_r2 "
                    f"and {where}.Q_uMC), at its smallest singular value on the unit circle",
                    fix=f"change {where}.Q_r2 or {where}.Q_uMC")
    if d.rank == d.size:
        return Q_r1
    A, B, C, D = ss_data(H)
    dD = decide_rank(np.linalg.svd(D, compute_uv=False), 1.0 / FEEDTHROUGH_COND_MAX,
                     what=f"the feedthrough of H = Q_uMC (I - Q_r2 Q_uMC)^-1 ({where}.Q_r2, {where}.Q_uMC)",
                     fix=f"change {where}.Q_r2 or {where}.Q_uMC")
    if dD.rank < n_u:
        return Q_r1
    Dp = np.linalg.pinv(D)
    H_R = ss(A - B @ Dp @ C, B @ Dp, -Dp @ C, Dp, H.dt)
    if not is_schur(ss_data(H_R)[0]):
        return Q_r1
    N = ct.parallel(static_gain(np.eye(n_y), H.dt), -ct.series(H, H_R))
    eps = hinf_norm(Q_r1).gamma
    completed = ct.parallel(Q_r1, ss(*ss_data(N)[:3], ss_data(N)[3], H.dt) * eps)
    return ss(*ss_data(completed), H.dt)


def traditional_Q(
    factors: CoprimeFactors, *, settings: SolverSettings = DEFAULT_SETTINGS
) -> TraditionalQDesign:
    """``Q = argmin_Q ||[-Y_hat; X_hat] + [M; N] Q||_inf``: the traditional configuration's resilient Q."""
    T2, J = _shared_joint(factors, None)
    res = model_matching(factors.T1, T2, joint=J, settings=settings,
                         problem="traditional configuration: Q by H-infinity model matching",
                         source="design.state_feedback and plant.noise (the factors M, N)")
    level = _level(objective_traditional(factors, res.Q))
    return TraditionalQDesign(res.Q, level.gamma, hinf_norm(factors.T1).gamma, res.certificate,
                              level.omega)


def objective_traditional(factors: CoprimeFactors, Q: ct.StateSpace) -> ct.StateSpace:
    """``[-Y_hat; X_hat] + [M; N] Q``: the traditional configuration's response of ``[u; y]`` to ``r_y``.

    The Youla controller ``eq-Youla`` with parameter ``Q`` gives this closed loop
    (``eq14-10`` with ``r_y`` as input); ``min_Q`` of its norm is the traditional resilient design.
    """
    _stable(Q, "the traditional Q")
    T = ct.parallel(factors.T1, ct.series(Q, factors.MN))
    n_u = factors.M.noutputs
    return named(T, "r_y", [f"u[{i}]" for i in range(n_u)]
                 + [f"y[{i}]" for i in range(T.noutputs - n_u)], "objective_traditional")


def synthesize_Q_uMC(
    Q_r2: ct.StateSpace,
    target_gamma: float | None = None,
    *,
    settings: SolverSettings = DEFAULT_SETTINGS,
    where: str = "the mode",
) -> QuMCDesign:
    """``Q_uMC`` in ``RH_inf`` with ``(I - Q_uMC Q_r2)^{-1}`` in ``RH_inf`` and a small ``gamma_theta_a`` (``eq16-21a``).

    ``Q_uMC = Q (I + Q_r2 Q)^{-1}`` with ``Q = argmin ||I + Q Q_r2||_inf`` (module docstring),
    or the centered ``Q`` with ``||I + Q Q_r2||_inf <= target_gamma``.

    Parameters
    ----------
    Q_r2 : (n_y, n_u) control.StateSpace
        Stable (the encoder, given).
    target_gamma : float, optional
        Required level; ``None`` minimizes.
    where : str
        YAML path of the mode (``design.modes.<name>``), named by errors of an undecided rank.

    Raises
    ------
    InfeasibleError
        If ``target_gamma`` is below the best achievable level (stated in the error).
    DesignError
        If the optimum is 0 and not attained (``Q_r2`` stably invertible: give a target), or
        the resulting ``Q_uMC`` is unstable.
    """
    _stable(Q_r2, "Q_r2")
    inverse = _inverse_design(Q_r2, target_gamma)
    if inverse is not None:
        return inverse
    n_u = ss_data(Q_r2)[3].shape[1]
    I = static_gain(np.eye(n_u), Q_r2.dt)
    res = model_matching(I, Q_r2, side="left", target_gamma=target_gamma, settings=settings,
                         problem="problem (55): Q_uMC by H-infinity model matching", source=f"{where}.Q_r2")
    if target_gamma is None and res.certificate.gamma_lmi < 1e-6:
        raise DesignError(
            "problem (55): the infimum of ||(I - Q_uMC Q_r2)^{-1}||_inf is 0 (Q_r2 has a stable "
            "inverse) and is not attained by a finite Q_uMC; give target_gamma"
        )
    K = _Q_uMC_of(res.Q, Q_r2)
    level = gamma_theta_a(Q_r2, K)
    return QuMCDesign(K, level.gamma, res.Q, res.certificate)


def _inverse_design(Q_r2: ct.StateSpace, target_gamma: float | None) -> QuMCDesign | None:
    """``Q_uMC = c Q_r2^{-L}`` when ``Q_r2`` has a stable left inverse (every level attained), else ``None``.

    With ``D_G`` of full column rank, ``G_inv = (A - B D^+ C, B D^+, -D^+ C, D^+)`` is a left
    inverse of ``Q_r2`` (``u = D^+ (y - C x)`` reconstructs the input), the inverse when
    ``n_y = n_u``; if it is stable, ``(I - c Q_r2^{-L} Q_r2)^{-1} = I / (1 - c)`` and the
    infimum 0 is not attained.
    """
    dt = Q_r2.dt
    A_G, B_G, C_G, D_G = ss_data(Q_r2)
    n_y, n_u = D_G.shape
    if n_y < n_u or np.linalg.cond(D_G) >= FEEDTHROUGH_COND_MAX:
        return None
    Di = np.linalg.pinv(D_G)
    G_inv = ss(A_G - B_G @ Di @ C_G, B_G @ Di, -Di @ C_G, Di, dt)
    if not is_schur(ss_data(G_inv)[0]):
        return None
    if target_gamma is None:
        raise DesignError(
            "problem (55): Q_r2 has a stable (left) inverse, so ||(I - Q_uMC Q_r2)^{-1}||_inf "
            "can be made arbitrarily small but 0 is not attained; give target_gamma"
        )
    c = (target_gamma - 1.0) / target_gamma
    K = ss(*ss_data(G_inv), dt)
    K = ss(ss_data(K)[0], ss_data(K)[1], c * ss_data(K)[2], c * ss_data(K)[3], dt)
    level = gamma_theta_a(Q_r2, K)
    Q = ss(*ss_data(ct.feedback(K, Q_r2, sign=1)), dt)       # Q = K (I - Q_r2 K)^{-1}
    return QuMCDesign(K, level.gamma, Q, None, "inverse")


def _Q_uMC_of(Q: ct.StateSpace, Q_r2: ct.StateSpace) -> ct.StateSpace:
    """``Q_uMC = Q (I + Q_r2 Q)^{-1}`` (negative feedback of ``Q`` around ``Q_r2``), reduced if exact, checked stable."""
    dt = Q_r2.dt
    S_inf = np.eye(ss_data(Q_r2)[3].shape[0]) + ss_data(Q_r2)[3] @ ss_data(Q)[3]
    if np.linalg.cond(S_inf) > FEEDTHROUGH_COND_MAX:
        raise DesignError(
            "problem (55): the model-matching solution makes I + Q_r2 Q singular at z = inf "
            f"(condition number {np.linalg.cond(S_inf):.3g}), so Q_uMC = Q (I + Q_r2 Q)^{{-1}} "
            "is not proper; try a larger target_gamma"
        )
    K = ct.feedback(Q, Q_r2, sign=-1)
    K = reduced_if_exact(ss(*ss_data(K), dt), match_rtol=SYNTH_REDUCE_MATCH_RTOL, method="minreal")
    if not is_schur(ss_data(K)[0]):
        raise DesignError(
            f"problem (55): the synthesized Q_uMC = Q (I + Q_r2 Q)^{{-1}} is unstable "
            f"(spectral radius {spectral_radius(ss_data(K)[0]):.9g}); the paper requires "
            "Q_uMC in RH_inf -- try a larger target_gamma"
        )
    return K


def parrott_lower_bound(
    T1: ct.StateSpace, T2: ct.StateSpace, n_points: int = 2000, *, side: str = "right"
) -> float:
    """Frequency-wise Parrott bound ``max_theta sigma_max((I - T2 T2^+) T1)`` on a grid (right side).

    For every ``Q``, ``(I - T2 T2^+)(T1 + T2 Q) = (I - T2 T2^+) T1`` at each frequency, and
    ``I - T2 T2^+`` is an orthogonal projector, so this is a lower bound of
    ``||T1 + T2 Q||_inf`` for all ``Q`` (left side: ``sigma_max(T1 (I - T2^+ T2))``).
    The grid has ``n_points`` points ``theta`` in ``[0, pi]``.
    """
    _, z = circle_grid(n_points)
    H1, H2 = freqresp(T1, z), freqresp(T2, z)
    best = 0.0
    for h1, h2 in zip(H1, H2):
        U, sv, Vh = np.linalg.svd(h2, full_matrices=False)
        r = decide_rank(sv, PARROTT_RANK_RTOL, what="parrott_lower_bound: T2 on the unit circle",
                        fix="T2 is nearly rank-deficient there; give a T2 of clear rank").rank
        if side == "right":
            e = h1 - U[:, :r] @ (U[:, :r].conj().T @ h1)     # (I - T2 T2^+) T1
        else:
            e = h1 - (h1 @ Vh[:r].conj().T) @ Vh[:r]         # T1 (I - T2^+ T2)
        best = max(best, float(np.linalg.norm(e, 2)))
    return best


#: Singular values of ``T2(z)`` at most this times the largest (below a gap) count as 0 in :func:`parrott_lower_bound`.
PARROTT_RANK_RTOL = 1e-10
