"""The integrated design of the modified CPS configuration (paper, section ``sec4``).

:func:`design` runs every design step on a validated :class:`~cpsdesign.model.PlantFile`
and checks each result numerically before going on (SPEC §5): state feedback ``F`` (given or
LQ), the Kalman residual generator (``eq-observer-ka``), the coprime factors and their Bezout
residual (``eq-TF-MN``, ``eq-3a``), then every mode's ``Q_r1, Q_r2, Q_uMC``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Callable, Mapping

import control as ct
import numpy as np
import scipy.stats

from .errors import DesignError
from .factorization import CoprimeFactors, bezout_residual, coprime_factors
from .kalman import KalmanPredictor, kalman_predictor, lq_gain
from .lti import Array, is_schur, spectral_radius
from .model import ModeSpec, PlantFile, Synthesize

#: Bezout identity tolerance (max entry modulus on the 200-point grid).
BEZOUT_TOL = 1e-10
#: Relative tolerance of the filtering DARE residual.
DARE_TOL = 1e-10

Progress = Callable[[str], None]


@dataclass(frozen=True)
class FaultDetector:
    """Plant-side chi-square test ``J_rel = r_y^T Sigma_ry^{-1} r_y`` (first ``eq15-55a``)."""

    threshold: float
    dof: int
    far: float


@dataclass(frozen=True)
class ModeDesign:
    """One designed mode: the three parameters as state space and how they were obtained."""

    name: str
    Q_r1: ct.StateSpace
    Q_r2: ct.StateSpace
    Q_uMC: ct.StateSpace
    origin: Mapping[str, str]


@dataclass(frozen=True)
class Design:
    """Everything ``synth`` designs; :mod:`cpsdesign.bundle` writes it out."""

    source: PlantFile
    F: Array
    kalman: KalmanPredictor
    factors: CoprimeFactors
    bezout_residual: float
    fault_detector: FaultDetector
    modes: Mapping[str, ModeDesign]
    checks: Mapping[str, float] = field(default_factory=dict)

    @property
    def plant(self):
        return self.source.plant


def chi2_threshold(dof: int, far: float) -> float:
    """Upper ``(1 - far)`` quantile of the chi-square distribution with ``dof`` degrees of freedom."""
    return float(scipy.stats.chi2.isf(far, dof))


def _state_feedback(pf: PlantFile) -> Array:
    p, d = pf.plant, pf.design
    if d.F is not None:
        return d.F
    return lq_gain(p.A, p.B, d.lqr_Q, d.lqr_R)


def _mode(name: str, spec: ModeSpec) -> ModeDesign:
    for q in ("Q_r1", "Q_uMC"):
        if isinstance(getattr(spec, q), Synthesize):
            raise DesignError(
                f"design.modes.{name}.{q}: 'synthesize' needs the H-infinity LMI engine, which "
                "this version does not provide yet; give the parameter explicitly"
            )
    return ModeDesign(name, spec.Q_r1, spec.Q_r2, spec.Q_uMC,
                      MappingProxyType({"Q_r1": "given", "Q_r2": "given", "Q_uMC": "given"}))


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

    fault = FaultDetector(chi2_threshold(p.n_y, pf.design.far), p.n_y, pf.design.far)

    modes = {}
    for name, spec in pf.design.modes.items():
        say(f"mode '{name}'")
        modes[name] = _mode(name, spec)

    return Design(
        source=pf, F=F, kalman=kp, factors=factors, bezout_residual=bez,
        fault_detector=fault, modes=MappingProxyType(modes),
        checks=MappingProxyType({
            "rho(A+BF)": spectral_radius(p.A + p.B @ F),
            "rho(A-LC)": spectral_radius(p.A - kp.L @ p.C),
            "dare_residual": kp.dare_residual,
            "bezout_residual": bez,
        }),
    )


def feedforward(A: Array, B: Array, C: Array, D: Array, F: Array) -> Array:
    """Static feedforward ``T = (C (I - A - B F)^{-1} B + D)^{-1}`` (unit DC gain from ``v`` to ``y``)."""
    n = A.shape[0]
    G0 = (C + D @ F) @ np.linalg.solve(np.eye(n) - A - B @ F, B) + D
    return np.linalg.inv(G0)
