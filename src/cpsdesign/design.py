"""The integrated design of the modified CPS configuration (paper, section ``sec4``).

:func:`design` runs every design step on a validated :class:`~cpsdesign.model.PlantFile`
and checks each result numerically before going on (SPEC §5): state feedback ``F`` (given or
LQ), the Kalman residual generator (``eq-observer-ka``), the coprime factors and their Bezout
residual (``eq-TF-MN``, ``eq-3a``), then every mode's ``Q_r1, Q_r2, Q_uMC`` with their H-infinity levels
(``eq16-21a``, ``eq16-21b``; synthesized by LMI where the plant file says ``synthesize``) and
the traditional configuration's resilient ``Q`` for the comparison study, and every
detector of each mode (:mod:`cpsdesign.detectors`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Mapping

import control as ct
import numpy as np
from . import detectors as det
from . import resilient
from .errors import DesignError
from .factorization import CoprimeFactors, bezout_residual, coprime_factors
from .kalman import KalmanPredictor, kalman_predictor, lq_gain
from .lmi import Certificate
from .lti import Array, is_schur, spectral_radius
from .model import ModeSpec, PlantFile, Synthesize

#: Bezout identity tolerance (max entry modulus on the 200-point grid).
BEZOUT_TOL = 1e-10
#: Relative tolerance of the filtering DARE residual.
DARE_TOL = 1e-10
#: Whiteness of R Q_r1 r_y: covariance and lag 1-10 autocovariance errors (Lyapunov solve).
WHITENESS_TOL = 1e-8
#: Seed of the Monte Carlo calibration of the GLR threshold.
GLR_SEED = 20240601

Progress = Callable[[str], None]


@dataclass(frozen=True)
class ModeDesign:
    """One designed mode: the three parameters, their H-infinity levels and how they were obtained.

    Attributes
    ----------
    gamma_theta_a : float
        ``||(I - Q_uMC Q_r2)^{-1}||_inf`` (``eq16-21a``), recomputed independently.
    gamma_r_y : float
        ``||[-Y_hat; X_hat] + [M; N] Q_uMC Q_bar_r1||_inf`` (``eq16-21b``), recomputed independently.
    origin : mapping
        ``"given"`` or ``"synthesized"`` for each parameter.
    certificates : mapping
        Solver certificates (:class:`cpsdesign.lmi.Certificate`) of synthesized parameters.
    """

    name: str
    Q_r1: ct.StateSpace
    Q_r2: ct.StateSpace
    Q_uMC: ct.StateSpace
    gamma_theta_a: float
    gamma_r_y: float
    origin: Mapping[str, str]
    certificates: Mapping[str, Certificate]
    attack: det.AttackDetector
    switch_off: det.SwitchOffDetector
    stealthy_additive: det.StealthyAdditiveDetector | None
    stealthy_multiplicative: det.StealthyMultiplicativeDetector | None


@dataclass(frozen=True)
class TraditionalDesign:
    """The traditional configuration's resilient ``Q`` (SPEC §2.10), for the comparison study."""

    Q: ct.StateSpace
    gamma: float
    gamma_zero: float
    certificate: Certificate


@dataclass(frozen=True)
class Design:
    """Everything ``synth`` designs; :mod:`cpsdesign.bundle` writes it out."""

    source: PlantFile
    F: Array
    kalman: KalmanPredictor
    factors: CoprimeFactors
    bezout_residual: float
    fault_detector: det.FaultDetector
    modes: Mapping[str, ModeDesign]
    traditional: TraditionalDesign
    schedule: det.DetectorSchedule
    checks: Mapping[str, float] = field(default_factory=dict)

    @property
    def plant(self):
        return self.source.plant


def _state_feedback(pf: PlantFile) -> Array:
    p, d = pf.plant, pf.design
    if d.F is not None:
        return d.F
    return lq_gain(p.A, p.B, d.lqr_Q, d.lqr_R)


def _mode(name: str, spec: ModeSpec, pf: PlantFile, factors: CoprimeFactors, Sigma_ry: Array,
          glr: det.GLRCalibration | None, say: Progress) -> ModeDesign:
    """Sequential design of the remark after ``eq16-21b``: Q_r2 given, then Q_uMC, then Q_r1."""
    origin = {"Q_r2": "given"}
    certificates: dict[str, Certificate] = {}
    if isinstance(spec.Q_uMC, Synthesize):
        say(f"mode '{name}': Q_uMC by problem (55)")
        qd = resilient.synthesize_Q_uMC(spec.Q_r2, spec.Q_uMC.target_gamma)
        Q_uMC, origin["Q_uMC"] = qd.Q_uMC, "synthesized"
        if qd.certificate is not None:
            certificates["Q_uMC"] = qd.certificate
    else:
        Q_uMC, origin["Q_uMC"] = spec.Q_uMC, "given"
    g_theta = resilient.gamma_theta_a(spec.Q_r2, Q_uMC).gamma
    if isinstance(spec.Q_r1, Synthesize):
        say(f"mode '{name}': Q_r1 by problem (56)")
        rd = resilient.synthesize_Q_r1(factors, spec.Q_r2, Q_uMC)
        Q_r1, origin["Q_r1"] = rd.Q_r1, "synthesized"
        certificates["Q_r1"] = rd.certificate
    else:
        Q_r1, origin["Q_r1"] = spec.Q_r1, "given"
    g_ry = resilient.gamma_r_y(factors, Q_r1, spec.Q_r2, Q_uMC).gamma

    say(f"mode '{name}': detectors")
    far, so = pf.design.far, pf.design.switch_off
    attack = det.attack_detector(Q_r1, spec.Q_r2, Q_uMC, Sigma_ry, far)
    white = det.whiteness_check(Q_r1, attack.R, Sigma_ry)
    if white.max_error > WHITENESS_TOL:
        raise DesignError(f"mode '{name}': R Q_r1 r_y is not white with identity covariance "
                          f"(error {white.max_error:.3g})")
    switch_off = det.switch_off_detector(attack.R, so.s, so.horizon, so.L0, far, so.convention)
    additive = multiplicative = None
    if pf.design.stealthy is not None:
        pdd = det.pdd_filter(factors, Q_r1, spec.Q_r2, Q_uMC, pf.design.stealthy.Psi, Sigma_ry)
        additive = det.stealthy_additive_detector(pdd, far)
        multiplicative = det.StealthyMultiplicativeDetector(pdd=pdd, calibration=glr)
    return ModeDesign(name, Q_r1, spec.Q_r2, Q_uMC, g_theta, g_ry,
                      MappingProxyType({q: origin[q] for q in ("Q_r1", "Q_r2", "Q_uMC")}),
                      MappingProxyType(certificates), attack, switch_off, additive, multiplicative)


def design(pf: PlantFile, progress: Progress | None = None) -> Design:
    """Design the modified CPS configuration for a validated plant file.

    Parameters
    ----------
    pf : PlantFile
        Output of :func:`cpsdesign.model.load_plant`.
    progress : callable, optional
        Called with a short description before each design step.

    Raises
    ------
    DesignError
        When a step's result fails its numerical check (stability margin, DARE residual,
        Bezout residual).
    """
    say = progress or (lambda _msg: None)
    p = pf.plant

    say("state feedback F")
    F = _state_feedback(pf)
    if not is_schur(p.A + p.B @ F):
        raise DesignError(f"A + B F is not Schur (spectral radius {spectral_radius(p.A + p.B @ F):.6g})")

    say("Kalman residual generator (eq-observer-ka)")
    kp = kalman_predictor(p.A, p.C, p.Sigma_w, p.Sigma_nu)
    if kp.dare_residual > DARE_TOL:
        raise DesignError(f"filtering DARE residual {kp.dare_residual:.3g} exceeds {DARE_TOL:g}")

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
            modes[name] = _mode(name, spec, pf, factors, kp.Sigma_ry, glr, say)
        except DesignError as exc:
            raise type(exc)(f"design.modes.{name}: {exc}") from exc

    say("traditional configuration: resilient Q (comparison study)")
    td = resilient.traditional_Q(factors)
    traditional = TraditionalDesign(td.Q, td.gamma, td.gamma_zero, td.certificate)

    return Design(
        source=pf, F=F, kalman=kp, factors=factors, bezout_residual=bez,
        fault_detector=fault, modes=MappingProxyType(modes), traditional=traditional,
        schedule=det.DetectorSchedule(),
        checks=MappingProxyType({
            "rho(A+BF)": spectral_radius(p.A + p.B @ F),
            "rho(A-LC)": spectral_radius(p.A - kp.L @ p.C),
            "dare_residual": kp.dare_residual,
            "bezout_residual": bez,
        }),
    )
