"""The integrated design of the modified CPS configuration (paper, section ``sec4``), and its typed model.

:func:`design` runs every design step on a validated :class:`~cpsdesign.plantfile.read.PlantFile`
and checks each result numerically before going on: state feedback ``F`` (given or LQ), the
Kalman residual generator (``eq-observer-ka``), the coprime factors and their Bezout residual
(``eq-TF-MN``, ``eq-3a``), then every mode's ``Q_r1, Q_r2, Q_uMC`` with their H-infinity levels
(``eq16-21a``, ``eq16-21b``; synthesized by LMI where the plant file says ``synthesize``), the
traditional configuration's resilient ``Q`` for the comparison study, and every detector of
each mode (:mod:`cpsdesign.detectors`).

The result is a :class:`Design`: the one model of a design that every consumer uses. The
bundle (:mod:`cpsdesign.bundle.io`) writes it and reads it back losslessly; the simulator,
``verify``, ``report`` and ``diff`` take it. Its systems carry signal names (``r_y[i]``,
``r_u[i]``, ``r_yu[i]``, ``u_MC[i]``, ...), so they can be wired with ``control.interconnect``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import Callable, Mapping

import control as ct
import numpy as np

from .. import detectors as det
from ..errors import DesignError, DesignWarning
from ..lti.factorization import CoprimeFactors, bezout_residual, coprime_factors
from ..lti.systems import Array, is_schur, named, settle_samples, spectral_radius, ss_data
from ..lti.tolerances import BEZOUT_TOL, DARE_TOL, INVERSE_COND_WARN, LQ_COND_WARN, REDUCTION_MARGIN_WARN, WHITENESS_TOL
from ..plantfile.read import ModeSpec, Plant, PlantFile, StealthySpec, Synthesize
from ..progress import Progress, silent
from . import resilient
from .kalman import KalmanPredictor, check_gain_conditioning, kalman_predictor, lq_check, lq_gain
from .lmi import Certificate
from .moving_target import MovingTargetDesign, design_moving_target

__all__ = [
    "BEZOUT_TOL", "DARE_TOL", "Design", "GLR_SEED", "ModeDesign", "PHASE_SETTLE_DECAY", "Progress",
    "TraditionalDesign", "WHITENESS_TOL", "design", "detector_schedule", "mode_design",
    "named_parameters", "traditional_design",
]

# BEZOUT_TOL (Bezout identity, max entry modulus on the 200-point grid), DARE_TOL (relative
# residual of the filtering DARE) and WHITENESS_TOL (covariance and lag 1-10 autocovariance errors
# of R Q_r1 r_y) are defined in cpsdesign.lti.tolerances and re-exported here.
#: Seed of the Monte Carlo calibration of the GLR threshold.
GLR_SEED = 20240601



@dataclass(frozen=True, eq=False)
class ModeDesign:
    """One designed mode: the three parameters, their H-infinity levels and detectors.

    Attributes
    ----------
    name : str
    Q_r1, Q_r2, Q_uMC : control.StateSpace
        ``r_y -> r_yu``, ``r_u -> r_yu``, ``r_yu -> u_MC`` (``eq15-38``, ``eq15-38c``).
    gamma_theta_a, omega_theta_a : float
        ``||(I - Q_uMC Q_r2)^{-1}||_inf`` (``eq16-21a``) and its peak frequency (rad/s).
    gamma_r_y, omega_r_y : float
        ``||[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1||_inf`` (``eq16-21b``) and its peak frequency.
    objective_theta_a, objective_r_y : control.StateSpace or None
        The two objective systems (``theta_a -> r_u`` and ``r_y -> [u; y]``, ``eq16-20``);
        ``None`` where a parameter or the loop ``(I - Q_uMC Q_r2)^{-1}`` is unstable or not
        proper (possible only for a bundle edited after design, which ``verify`` then rejects).
    origin : mapping
        ``"given"`` or ``"synthesized"`` for each parameter.
    certificates : mapping
        Solver certificates (:class:`cpsdesign.synthesis.lmi.Certificate`) of synthesized parameters.
    attack, switch_off, stealthy_additive, stealthy_multiplicative
        The mode's detectors (the stealthy ones ``None`` without ``design.stealthy``).
    """

    name: str
    Q_r1: ct.StateSpace
    Q_r2: ct.StateSpace
    Q_uMC: ct.StateSpace
    gamma_theta_a: float
    omega_theta_a: float
    gamma_r_y: float
    omega_r_y: float
    objective_theta_a: ct.StateSpace | None
    objective_r_y: ct.StateSpace | None
    origin: Mapping[str, str]
    certificates: Mapping[str, Certificate]
    attack: det.AttackDetector
    switch_off: det.SwitchOffDetector
    stealthy_additive: det.StealthyAdditiveDetector | None
    stealthy_multiplicative: det.StealthyMultiplicativeDetector | None


@dataclass(frozen=True, eq=False)
class TraditionalDesign:
    """The traditional configuration's resilient ``Q`` (``min_Q ||[-Y_hat; X_hat] + [M; N] Q||_inf``).

    ``gamma_zero`` is the level of ``Q = 0``; ``objective`` the closed loop ``r_y -> [u; y]``
    (``None`` for an unstable ``Q``).
    """

    Q: ct.StateSpace
    gamma: float
    omega: float
    gamma_zero: float
    certificate: Certificate
    objective: ct.StateSpace | None


@dataclass(frozen=True, eq=False)
class Design:
    """Everything ``synth`` designs: the one model of a design.

    Attributes
    ----------
    plant_file : PlantFile
        What was asked for (the validated plant file, with its text).
    plant : Plant
        The plant designed for (equal to ``plant_file.plant`` for a fresh design; read from the
        bundle's own record otherwise, so that ``verify`` can compare the two).
    F : array
        State feedback gain (``A + B F`` Schur).
    kalman : KalmanPredictor
        ``L``, ``P``, ``Sigma_ry`` of ``eq-observer-ka``.
    factors : CoprimeFactors
        ``eq-TF-MN`` for ``F``, ``L`` (derived; recomputed when a bundle is read).
    fault_detector : FaultDetector
    modes : mapping of str to ModeDesign
    traditional : TraditionalDesign
    schedule : DetectorSchedule
    stealthy : StealthySpec or None
        ``Psi`` and the GLR window of the stealthy-attack detectors.
    moving_target : MovingTargetDesign or None
        The moving-target modes of Theorem ``th1`` and their switching rule (``design.moving_target``).
    environment : mapping or None
        The software a bundle's design was synthesized with (:mod:`cpsdesign.bundle.environment`), as read from
        the bundle; ``None`` for a design not read from one (a bundle writes the running environment).
    """

    plant_file: PlantFile
    plant: Plant
    F: Array
    kalman: KalmanPredictor
    factors: CoprimeFactors
    fault_detector: det.FaultDetector
    modes: Mapping[str, ModeDesign]
    traditional: TraditionalDesign
    schedule: det.DetectorSchedule
    stealthy: StealthySpec | None
    moving_target: MovingTargetDesign | None = None
    environment: Mapping[str, str] | None = None

    @property
    def name(self) -> str:
        return self.plant.name

    @cached_property
    def bezout_residual(self) -> float:
        """``max |[X Y; -N_hat M_hat][M -Y_hat; N X_hat] - I|`` on the unit circle (``eq-3a``)."""
        return bezout_residual(self.factors)

    @property
    def checks(self) -> Mapping[str, float]:
        """The numerical checks of the design steps (stability radii and residuals)."""
        p = self.plant
        return MappingProxyType({
            "rho(A+BF)": spectral_radius(p.A + p.B @ self.F),
            "rho(A-LC)": spectral_radius(p.A - self.kalman.L @ p.C),
            "dare_residual": self.kalman.dare_residual,
            "bezout_residual": self.bezout_residual,
        })


# ---------------------------------------------------------------------------------------
# Assembling the model (shared by design() and cpsdesign.bundle.io.read)


def named_parameters(Q_r1: ct.StateSpace, Q_r2: ct.StateSpace,
                     Q_uMC: ct.StateSpace) -> tuple[ct.StateSpace, ct.StateSpace, ct.StateSpace]:
    """``Q_r1, Q_r2, Q_uMC`` with the signal names of ``eq15-38`` and ``eq15-38c``.

    ``Q_r1: r_y -> r_yu``, ``Q_r2: r_u -> r_yu`` (their outputs add up to ``r_yu``) and
    ``Q_uMC: r_yu -> u_MC`` (it acts on ``r_yu^a - Q_r2 v``).
    """
    return (named(Q_r1, "r_y", "r_yu", "Q_r1"), named(Q_r2, "r_u", "r_yu", "Q_r2"),
            named(Q_uMC, "r_yu", "u_MC", "Q_uMC"))


def mode_design(name: str, Q_r1: ct.StateSpace, Q_r2: ct.StateSpace, Q_uMC: ct.StateSpace, *,
                factors: CoprimeFactors, levels: Mapping[str, float], origin: Mapping[str, str],
                certificates: Mapping[str, Certificate], attack: det.AttackDetector,
                switch_off: det.SwitchOffDetector,
                stealthy_additive: det.StealthyAdditiveDetector | None = None,
                stealthy_multiplicative: det.StealthyMultiplicativeDetector | None = None) -> ModeDesign:
    """A :class:`ModeDesign` with named systems and its two objective systems built from the ``Q``'s.

    ``levels`` holds ``gamma_theta_a``, ``omega_theta_a``, ``gamma_r_y``, ``omega_r_y`` (as
    designed, or as stored in a bundle: they are not recomputed here).
    """
    Q_r1, Q_r2, Q_uMC = named_parameters(Q_r1, Q_r2, Q_uMC)
    return ModeDesign(
        name=name, Q_r1=Q_r1, Q_r2=Q_r2, Q_uMC=Q_uMC,
        gamma_theta_a=float(levels["gamma_theta_a"]), omega_theta_a=float(levels["omega_theta_a"]),
        gamma_r_y=float(levels["gamma_r_y"]), omega_r_y=float(levels["omega_r_y"]),
        objective_theta_a=_or_none(lambda: resilient.objective_theta_a(Q_r2, Q_uMC)),
        objective_r_y=_or_none(lambda: resilient.objective_r_y(factors, Q_r1, Q_r2, Q_uMC)),
        origin=MappingProxyType({q: origin[q] for q in ("Q_r1", "Q_r2", "Q_uMC")}),
        certificates=MappingProxyType(dict(certificates)), attack=attack, switch_off=switch_off,
        stealthy_additive=stealthy_additive, stealthy_multiplicative=stealthy_multiplicative)


def _or_none(build: Callable[[], ct.StateSpace]) -> ct.StateSpace | None:
    try:
        return build()
    except DesignError:
        return None


def traditional_design(factors: CoprimeFactors, Q: ct.StateSpace, *, gamma: float, omega: float,
                       gamma_zero: float, certificate: Certificate) -> TraditionalDesign:
    """A :class:`TraditionalDesign` with ``Q: r_y -> u`` named and its objective system."""
    Q = named(Q, "r_y", "u", "Q")
    return TraditionalDesign(Q, float(gamma), float(omega), float(gamma_zero), certificate,
                             _or_none(lambda: resilient.objective_traditional(factors, Q)))


# ---------------------------------------------------------------------------------------
# The design pipeline


def _state_feedback(pf: PlantFile) -> Array:
    p, d = pf.plant, pf.design
    if d.F is not None:
        return d.F
    # Without F a parsed DesignSpec has the LQ weights; a hand-built one without either fails in lq_gain (kept).
    F = lq_gain(p.A, p.B, d.lqr_Q, d.lqr_R)  # type: ignore[arg-type]
    check_gain_conditioning({"design.state_feedback.lqr":
                             lq_check(p.A, p.B, d.lqr_Q, d.lqr_R, F)})  # type: ignore[arg-type]
    return F


def _parameters(name: str, spec: ModeSpec, factors: CoprimeFactors, say: Progress):
    """Sequential design of the remark after ``eq16-21b``: Q_r2 given, then Q_uMC, then Q_r1."""
    origin = {"Q_r2": "given"}
    certificates: dict[str, Certificate] = {}
    if isinstance(spec.Q_uMC, Synthesize):
        say(f"mode '{name}': Q_uMC by problem (55)")
        qd = resilient.synthesize_Q_uMC(spec.Q_r2, spec.Q_uMC.target_gamma, where=f"design.modes.{name}")
        Q_uMC, origin["Q_uMC"] = qd.Q_uMC, "synthesized"
        if qd.certificate is not None:
            certificates["Q_uMC"] = qd.certificate
    else:
        Q_uMC, origin["Q_uMC"] = spec.Q_uMC, "given"
    if isinstance(spec.Q_r1, Synthesize):
        say(f"mode '{name}': Q_r1 by problem (56)")
        rd = resilient.synthesize_Q_r1(factors, spec.Q_r2, Q_uMC, where=f"design.modes.{name}")
        Q_r1, origin["Q_r1"] = rd.Q_r1, "synthesized"
        certificates["Q_r1"] = rd.certificate
    else:
        Q_r1, origin["Q_r1"] = spec.Q_r1, "given"
    return Q_r1, Q_uMC, origin, certificates


def design_mode(name: str, spec: ModeSpec, pf: PlantFile, factors: CoprimeFactors, Sigma_ry: Array,
                glr: det.GLRCalibration | None, say: Progress | None = None) -> ModeDesign:
    """Parameters, levels and detectors of one mode (a step of :func:`design`).

    ``spec`` says which parameters are given and which are synthesized; ``glr`` is the GLR
    calibration shared by the modes (``None`` without ``design.stealthy``).
    """
    say = say or silent
    Q_r1, Q_uMC, origin, certificates = _parameters(name, spec, factors, say)
    g_theta = resilient.gamma_theta_a(spec.Q_r2, Q_uMC)
    g_ry = resilient.gamma_r_y(factors, Q_r1, spec.Q_r2, Q_uMC)

    say(f"mode '{name}': detectors")
    far, so = pf.design.far, pf.design.switch_off
    attack = det.attack_detector(Q_r1, spec.Q_r2, Q_uMC, Sigma_ry, far)
    white = det.whiteness_check(Q_r1, attack.R, Sigma_ry)
    if white.max_error > WHITENESS_TOL:
        raise DesignError(f"mode '{name}': R Q_r1 r_y is not white with identity covariance "
                          f"(error {white.max_error:.3g})")
    horizon = switch_off_horizon(so.horizon, attack.R)
    if so.horizon is None:
        say(f"mode '{name}': switch-off horizon {horizon} (smallest with ||A_R^h|| <= {det.HORIZON_TOL:g})")
    switch_off = det.switch_off_detector(attack.R, so.s, horizon, so.L0, far, so.convention)
    at = f"design.modes.{name}"
    warn_inverse(f"{at}.Q_r2, {at}.Q_uMC", "the loop's feedthrough I - D_uMC D_r2 (inverted in (I - Q_uMC Q_r2)^-1)",
                 np.eye(ss_data(Q_uMC)[3].shape[0]) - ss_data(Q_uMC)[3] @ ss_data(spec.Q_r2)[3])
    warn_inverse(f"{at}.Q_r1", "the post-filter's Sigma_r,1 (inverted as Sigma_r,1^-1/2)", attack.innovation.Sigma)
    additive = multiplicative = None
    if pf.design.stealthy is not None:
        pdd = det.pdd_filter(factors, Q_r1, spec.Q_r2, Q_uMC, pf.design.stealthy.Psi, Sigma_ry)
        additive = det.stealthy_additive_detector(pdd, far)
        # design() calibrates glr whenever design.stealthy is set; a direct call without it stores None (kept).
        multiplicative = det.StealthyMultiplicativeDetector(pdd=pdd, calibration=glr)  # type: ignore[arg-type]
        warn_inverse(f"design.stealthy.Psi ({at})", "the PDD post-filter's Sigma_r,1 (inverted as Sigma_r,1^-1/2)",
                     pdd.innovation.Sigma)
        if pdd.rank_margin is not None and pdd.rank_margin < REDUCTION_MARGIN_WARN:
            warnings.warn(DesignWarning(
                f"design.stealthy.Psi ({at}): the reduction of Gamma is decided with a margin of only "
                f"{pdd.rank_margin:.3g} decades (< {REDUCTION_MARGIN_WARN:g}; docs/decisions.md 'Rank decisions')"),
                stacklevel=2)
    levels = {"gamma_theta_a": g_theta.gamma, "omega_theta_a": g_theta.omega,
              "gamma_r_y": g_ry.gamma, "omega_r_y": g_ry.omega}
    return mode_design(name, Q_r1, spec.Q_r2, Q_uMC, factors=factors, levels=levels, origin=origin,
                       certificates=certificates, attack=attack, switch_off=switch_off,
                       stealthy_additive=additive, stealthy_multiplicative=multiplicative)


def warn_inverse(at: str, what: str, S: Array) -> float:
    """Warn (:class:`~cpsdesign.errors.DesignWarning` naming ``at``) if ``S``, inverted by a design step, has a
    2-norm condition number above :data:`~cpsdesign.lti.tolerances.INVERSE_COND_WARN`; return the estimate."""
    S = np.atleast_2d(np.asarray(S, dtype=float))
    c = float(np.linalg.cond(S)) if S.size else 1.0
    if not c <= INVERSE_COND_WARN:
        warnings.warn(DesignWarning(f"{at}: {what} is ill-conditioned (condition number {c:.3g} > "
                                    f"{INVERSE_COND_WARN:g}: its inverse loses about {np.log10(c):.0f} of 16 "
                                    "digits)"), stacklevel=2)
    return c


def warn_kalman(at: str, A: Array, C: Array, Sigma_w: Array, Sigma_nu: Array, L: Array) -> float:
    """Warn (naming ``at``) if the Kalman gain ``L`` of the filter DARE has a relative condition number above
    :data:`~cpsdesign.lti.tolerances.LQ_COND_WARN` (the dual LQ problem, :func:`lq_check`); return it."""
    c = lq_check(np.asarray(A).T, np.asarray(C).T, Sigma_w, Sigma_nu, -np.asarray(L).T).cond
    if not c <= LQ_COND_WARN:
        warnings.warn(DesignWarning(f"{at}: the filter DARE of the Kalman residual generator is ill-conditioned "
                                    f"(relative condition number of the gain {c:.3g} > {LQ_COND_WARN:g})"),
                      stacklevel=2)
    return c


def switch_off_horizon(given: int | None, R: ct.StateSpace) -> int:
    """The switch-off horizon of a mode: ``given``, else the smallest ``h`` with
    ``||A_R^h||_2 <= HORIZON_TOL`` for the mode's post-filter ``R`` (:func:`detectors.smallest_horizon`).

    Raises
    ------
    DesignError
        If no horizon up to :data:`detectors.HORIZON_LIMIT` works.
    """
    if given is not None:
        return int(given)
    A = ss_data(R)[0]
    h = det.smallest_horizon(A)
    if h is None:
        rho = spectral_radius(A)
        raise DesignError(f"no switch-off horizon up to {det.HORIZON_LIMIT} gives "
                          f"||A_R^h|| <= {det.HORIZON_TOL:g} (the post-filter's spectral radius is {rho:.6g})")
    return h


#: A post-filter's transient after its detector's phase starts is allowed to decay to this.
PHASE_SETTLE_DECAY = 1e-3


def detector_schedule(pf: PlantFile, modes: Mapping[str, ModeDesign], dt: float) -> det.DetectorSchedule:
    """The detector schedule: the plant file's phases, or :meth:`DetectorSchedule.for_detectors` with the
    settling of the modes' regular and ``r_PDD`` post-filters (:data:`PHASE_SETTLE_DECAY`)."""
    st = pf.design.stealthy
    if st is not None and st.schedule is not None:
        return det.DetectorSchedule(st.schedule)
    window = st.window if st is not None else det.DEFAULT_WINDOW
    regular = [m.attack.post_filter for m in modes.values()]
    pdd = [m.stealthy_additive.post_filter for m in modes.values() if m.stealthy_additive is not None]
    return det.DetectorSchedule.for_detectors(window, dt, settle_samples(regular, PHASE_SETTLE_DECAY),
                                              settle_samples(pdd, PHASE_SETTLE_DECAY))


def design(pf: PlantFile, progress: Progress | None = None) -> Design:
    """Design the modified CPS configuration for a validated plant file.

    Parameters
    ----------
    pf : PlantFile
        Output of :func:`cpsdesign.plantfile.read.load_plant`.
    progress : callable, optional
        Called with a short description before each design step.

    Raises
    ------
    DesignError
        When a step's result fails its numerical check (stability margin, DARE residual,
        Bezout residual, whiteness of a post-filter).
    SolverError, InfeasibleError
        From the LMI syntheses.

    Examples
    --------
    >>> import cpsdesign as cd
    >>> d = cd.design(cd.load_plant("designs/robotino.yaml"))
    >>> m = d.modes["nominal"]
    >>> round(m.gamma_theta_a, 4), round(m.gamma_r_y, 4)    # the paper's levels of (55) and (56)
    (0.4, 6.2406)
    >>> round(d.modes["reconfigured"].gamma_r_y, 4)         # Q_r1 synthesized by (56)
    1.188
    """
    say = progress or silent
    p = pf.plant

    say("state feedback F")
    F = _state_feedback(pf)
    if not is_schur(p.A + p.B @ F):
        raise DesignError(f"A + B F is not Schur (spectral radius {spectral_radius(p.A + p.B @ F):.6g})")

    say("Kalman residual generator (eq-observer-ka)")
    kp = kalman_predictor(p.A, p.C, p.Sigma_w, p.Sigma_nu)
    if kp.dare_residual > DARE_TOL:
        raise DesignError(f"filtering DARE residual {kp.dare_residual:.3g} exceeds {DARE_TOL:g}")
    warn_kalman("plant.noise", p.A, p.C, p.Sigma_w, p.Sigma_nu, kp.L)
    warn_inverse("plant.noise", "the residual covariance Sigma_ry (inverted by the fault and attack detectors)",
                 kp.Sigma_ry)

    say("coprime factorizations (eq-TF-MN)")
    factors = coprime_factors(p.A, p.B, p.C, p.D, F, kp.L, p.dt)
    bez = bezout_residual(factors)
    if not bez < BEZOUT_TOL:
        raise DesignError(f"Bezout residual {bez:.3g} exceeds {BEZOUT_TOL:g}; the factorization is "
                          "ill-conditioned (check the scaling of A, B, C, F, L)")

    fault = det.fault_detector(kp.Sigma_ry, pf.design.far)
    glr = None
    if pf.design.stealthy is not None:
        say("GLR threshold calibration (Monte Carlo)")
        glr = det.calibrate_glr(p.n_y, pf.design.stealthy.window, pf.design.far, seed=GLR_SEED)

    modes = {}
    for name, spec in pf.design.modes.items():
        say(f"mode '{name}'")
        try:
            modes[name] = design_mode(name, spec, pf, factors, kp.Sigma_ry, glr, say)
        except DesignError as exc:
            raise type(exc)(f"design.modes.{name}: {exc}") from exc

    schedule = detector_schedule(pf, modes, p.dt)
    say("traditional configuration: resilient Q (comparison study)")
    td = resilient.traditional_Q(factors)
    traditional = traditional_design(factors, td.Q, gamma=td.gamma, omega=td.omega,
                                     gamma_zero=td.gamma_zero, certificate=td.certificate)
    moving = None
    if pf.design.moving_target is not None:
        say("moving-target modes (Theorem th1)")
        moving = design_moving_target(p.A, p.B, p.C, p.D, p.Sigma_w, p.Sigma_nu, np.asarray(F, float), kp.L,
                                      pf.design.moving_target, p.dt)
    return Design(plant_file=pf, plant=p, F=np.asarray(F, float), kalman=kp, factors=factors,
                  fault_detector=fault, modes=MappingProxyType(modes), traditional=traditional,
                  schedule=schedule, stealthy=pf.design.stealthy, moving_target=moving)
