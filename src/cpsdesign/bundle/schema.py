"""The strict schema of ``bundle.json`` (format ``cpsdesign-bundle/2``).

Every mapping forbids unknown keys; numbers are finite; matrices are lists of rows. A system
(``SS``) is ``{A, B, C, D, dt}`` with ``A = []`` for a static gain. ``plant`` is the discrete
plant designed for; ``plant.continuous`` (only for a plant file with ``plant.continuous: true``)
its continuous-time source. Sizes are bounded by
:mod:`cpsdesign.plantfile.limits` (switch-off ``s`` and ``horizon``, GLR window, dimensions). The layout is documented
for users in ``docs/bundle-format.md``; :mod:`cpsdesign.bundle.io` converts between this document
and a :class:`cpsdesign.synthesis.pipeline.Design`.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, Strict

from ..plantfile import limits

__all__ = [
    "AttackDoc", "BundleDoc", "CertificateDoc", "ChiSquareDoc", "ContinuousPlantDoc", "DetectorsDoc", "EnvironmentDoc",
    "FORMAT", "GLRDoc",
    "GainsDoc", "ModeDetectorsDoc", "ModeDoc", "MovingTargetDoc", "MovingTargetModeDoc", "PlantDoc", "PlantFileDoc", "RETIRED_FORMATS", "SeedSourceDoc", "SwitchingDoc",
    "SSDoc", "ScheduleDoc", "StealthyAdditiveDoc", "StealthyDoc", "SwitchOffDoc", "TraditionalDoc",
]

FORMAT = "cpsdesign-bundle/2"
#: Formats this version recognizes but no longer reads (with the reason shown to the user).
RETIRED_FORMATS = {
    "cpsdesign-bundle/1": "it does not carry its plant file, which verify needs to check the "
                          "design against what was asked for",
}

#: A stored number: finite, of magnitude at most limits.MAX_STORED_MAGNITUDE (no product in reading or
#: verifying a design overflows).
Num = Annotated[float, Strict(), AllowInfNan(False),
                Field(ge=-limits.MAX_STORED_MAGNITUDE, le=limits.MAX_STORED_MAGNITUDE)]
PosNum = Annotated[Num, Field(gt=0)]
Int = Annotated[int, Strict()]
Matrix = list[list[Num]]
Origin = Literal["given", "synthesized"]
#: The phases of the detector schedule (``cpsdesign.detectors.DetectorSchedule``).
Phase = Literal["regular", "additive", "multiplicative"]
Window = Annotated[Int, Field(ge=2, le=limits.MAX_GLR_WINDOW)]


class _Doc(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SSDoc(_Doc):
    A: list[list[Num]]
    B: list[list[Num]]
    C: list[list[Num]]
    D: Matrix
    dt: PosNum


class PlantFileDoc(_Doc):
    source: str
    text: str


class ContinuousPlantDoc(_Doc):
    """The continuous-time source of the plant (``plant.continuous: true``), sampled with ``plant.dt``."""

    method: Literal["zoh", "foh", "tustin"]
    A: Matrix
    B: Matrix
    C: Matrix
    D: Matrix
    process_intensity: Matrix
    E_f: list[list[Num]]
    F_f: list[list[Num]]


class PlantDoc(_Doc):
    name: Annotated[str, Field(min_length=1)]
    dt: PosNum
    A: Matrix
    B: Matrix
    C: Matrix
    D: Matrix
    Sigma_w: Matrix
    Sigma_nu: Matrix
    E_f: list[list[Num]]
    F_f: list[list[Num]]
    #: Absent (not null) for a plant given in discrete time.
    continuous: ContinuousPlantDoc | None = None


class GainsDoc(_Doc):
    F: Matrix
    L: Matrix
    P: Matrix
    Sigma_ry: Matrix


class ChiSquareDoc(_Doc):
    threshold: PosNum
    dof: Annotated[Int, Field(ge=1)]
    far: Annotated[Num, Field(gt=0, lt=1)]


class ScheduleDoc(_Doc):
    phases: Annotated[list[tuple[Phase, PosNum]], Field(min_length=1, max_length=3)]
    start: Num


class DetectorsDoc(_Doc):
    fault: ChiSquareDoc
    schedule: ScheduleDoc


class StealthyDoc(_Doc):
    Psi: SSDoc
    window: Window


class CertificateDoc(_Doc):
    problem: str
    solver: str
    status: str
    iterations: Int
    solves: Int
    tol_gap_abs: Num
    tol_gap_rel: Num
    tol_feas: Num
    margin: Num
    backoff: Num
    gamma_lmi: Num
    gamma_backoff: Num
    gamma_verified: Num
    spectral_radius: Num
    cond: dict[str, Num]
    setup_time: Num
    solve_time: Num
    total_time: Num
    formulation: str
    notes: list[str]


class AttackDoc(ChiSquareDoc):
    R: SSDoc
    P: list[list[Num]]
    Sigma_r1: Matrix
    post_filter: SSDoc


class SwitchOffDoc(_Doc):
    s: Annotated[Int, Field(ge=0, le=limits.MAX_S)]
    horizon: Annotated[Int, Field(ge=1, le=limits.MAX_HORIZON)]
    L0: PosNum
    tau: PosNum
    sigma_min: PosNum
    sigma_max: PosNum
    L_l: PosNum
    L_u: PosNum
    dof: Annotated[Int, Field(ge=1)]
    far: Annotated[Num, Field(gt=0, lt=1)]
    convention: Literal["stated", "paper"]
    r2_threshold: PosNum
    J_th: Annotated[list[Num], Field(min_length=3, max_length=3)]


class StealthyAdditiveDoc(ChiSquareDoc):
    Q_Psi: SSDoc
    Gamma: SSDoc
    post_filter: SSDoc
    P: list[list[Num]]
    Sigma: Matrix
    #: Margin (decades) of the rank decision that fixed Gamma's states (cpsdesign.lti.reduction.gap_rank);
    #: absent when no reduction was accepted or the margin is infinite.
    Gamma_rank_margin: Num | None = None


class GLRDoc(_Doc):
    k: Annotated[Int, Field(ge=1, le=limits.MAX_CHANNELS)]
    window: Window
    far: Annotated[Num, Field(gt=0, lt=1)]
    threshold: PosNum
    standard_error: Num
    ci95: Annotated[list[Num], Field(min_length=2, max_length=2)]
    n_samples: Annotated[Int, Field(ge=1)]
    seed: Int
    wilks_threshold: PosNum
    bartlett_threshold: PosNum


class ModeDetectorsDoc(_Doc):
    attack: AttackDoc
    switch_off: SwitchOffDoc
    stealthy_additive: StealthyAdditiveDoc | None = None
    stealthy_multiplicative: GLRDoc | None = None


class ModeDoc(_Doc):
    Q_r1: SSDoc
    Q_r2: SSDoc
    Q_uMC: SSDoc
    gamma_theta_a: PosNum
    omega_theta_a: Num
    gamma_r_y: PosNum
    omega_r_y: Num
    origin: dict[Literal["Q_r1", "Q_r2", "Q_uMC"], Origin]
    certificates: dict[Literal["Q_r1", "Q_uMC"], CertificateDoc]
    detectors: ModeDetectorsDoc


class TraditionalDoc(_Doc):
    Q: SSDoc
    gamma: PosNum
    omega: Num
    gamma_zero: PosNum
    certificate: CertificateDoc


class SeedSourceDoc(_Doc):
    env: Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]{0,127}$")]
    derivation: str


class SwitchingDoc(_Doc):
    rule: Literal["random", "periodic"]
    dwell: Annotated[Int, Field(ge=1, le=limits.MAX_HORIZON)]
    seed_source: SeedSourceDoc | None


class MovingTargetModeDoc(_Doc):
    F_i: Matrix
    L_i: Matrix
    Q_i: SSDoc
    prefilter: SSDoc
    V_0i: SSDoc
    error: Annotated[Num, Field(ge=0)]


class MovingTargetDoc(_Doc):
    modes: Annotated[list[MovingTargetModeDoc], Field(min_length=2, max_length=limits.MAX_MODES)]
    switching: SwitchingDoc


Version = Annotated[str, Field(max_length=200)]


class EnvironmentDoc(_Doc):
    """The software the design was synthesized with (:mod:`cpsdesign.bundle.environment`); a package that was
    not installed is absent."""

    python: Version | None = None
    machine: Version | None = None
    numpy: Version | None = None
    scipy: Version | None = None
    control: Version | None = None
    cvxpy: Version | None = None
    clarabel: Version | None = None
    slycot: Version | None = None
    numpy_blas: Version | None = None
    scipy_blas: Version | None = None


class BundleDoc(_Doc):
    """The whole ``bundle.json``."""

    format: Literal["cpsdesign-bundle/2"]
    generator: str
    plant_file: PlantFileDoc
    plant: PlantDoc
    gains: GainsDoc
    detectors: DetectorsDoc
    stealthy: StealthyDoc | None
    modes: dict[str, ModeDoc]
    traditional: TraditionalDoc
    moving_target: MovingTargetDoc | None = None
    #: Absent in bundles written before it was recorded.
    environment: EnvironmentDoc | None = None
