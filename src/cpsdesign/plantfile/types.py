"""The validated plant model's records: the plant of ``eq2-b`` and what a plant file asks to design.

:mod:`cpsdesign.plantfile.read` builds them from a plant YAML file (and re-exports them); the design, the
bundle and the simulator consume them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import control as ct
import numpy as np

from ..lti.systems import Array
from .continuous import ContinuousPlant
from .moving_target import MovingTargetSpec
from .scenarios import ReportSpec, ScenarioSpec

__all__ = ["DesignSpec", "ModeSpec", "Plant", "PlantFile", "StealthySpec", "SwitchOffSpec", "Synthesize"]


@dataclass(frozen=True, eq=False)
class Plant:
    """The plant of ``eq2-b``: ``x+ = A x + B u + E_f f + w``, ``y = C x + D u + F_f f + nu``.

    The one plant record of cpsdesign: the design, the bundle and the simulator all use it.
    ``w ~ (0, Sigma_w)`` and ``nu ~ (0, Sigma_nu)`` (Gaussian in the simulator); ``E_f``, ``F_f``
    default to no fault input (zero columns). Arrays are stored as float arrays of the
    checked shapes; records compare by identity. ``continuous`` is the continuous-time source the
    plant was sampled from with sample time ``dt`` (:mod:`cpsdesign.plantfile.continuous`), ``None`` for a
    plant given in discrete time.
    """

    name: str
    dt: float
    A: Array
    B: Array
    C: Array
    D: Array
    Sigma_w: Array
    Sigma_nu: Array
    E_f: Array | None = None
    F_f: Array | None = None
    continuous: ContinuousPlant | None = None

    def __post_init__(self):
        A = np.atleast_2d(np.asarray(self.A, dtype=float))
        n_x = A.shape[0]
        B = np.asarray(self.B, dtype=float).reshape(n_x, -1)
        C = np.asarray(self.C, dtype=float).reshape(-1, n_x)
        n_u, n_y = B.shape[1], C.shape[0]
        n_f = next((np.asarray(M).reshape(rows, -1).shape[1] for M, rows in
                    ((self.E_f, n_x), (self.F_f, n_y)) if M is not None), 0)
        fields = {
            "A": A, "B": B, "C": C,
            "D": np.asarray(self.D, dtype=float).reshape(n_y, n_u),
            "Sigma_w": np.asarray(self.Sigma_w, dtype=float).reshape(n_x, n_x),
            "Sigma_nu": np.asarray(self.Sigma_nu, dtype=float).reshape(n_y, n_y),
            "E_f": (np.zeros((n_x, n_f)) if self.E_f is None
                    else np.asarray(self.E_f, dtype=float).reshape(n_x, n_f)),
            "F_f": (np.zeros((n_y, n_f)) if self.F_f is None
                    else np.asarray(self.F_f, dtype=float).reshape(n_y, n_f)),
        }
        if A.shape != (n_x, n_x):
            raise ValueError(f"A must be square; found shape {A.shape}")
        if not float(self.dt) > 0:
            raise ValueError(f"dt must be positive; found {self.dt}")
        for key, value in fields.items():
            object.__setattr__(self, key, value)
        object.__setattr__(self, "dt", float(self.dt))

    @property
    def n_x(self) -> int:
        return self.A.shape[0]

    @property
    def n_u(self) -> int:
        return self.B.shape[1]

    @property
    def n_y(self) -> int:
        return self.C.shape[0]

    @property
    def n_f(self) -> int:
        assert self.F_f is not None  # __post_init__ replaces None by an (n_y, 0) array
        return self.F_f.shape[1]

    @property
    def G(self) -> ct.StateSpace:
        """``G = (A, B, C, D)`` with input names ``u[i]`` and output names ``y[i]``."""
        return ct.StateSpace(self.A, self.B, self.C, self.D, self.dt,
                             inputs=[f"u[{i}]" for i in range(self.n_u)],
                             outputs=[f"y[{i}]" for i in range(self.n_y)], name="G",
                             remove_useless_states=False)


@dataclass(frozen=True)
class Synthesize:
    """Marker: this parameter is to be synthesized (``target_gamma`` only for ``Q_uMC``)."""

    target_gamma: float | None = None


@dataclass(frozen=True)
class ModeSpec:
    """One operating mode: the three parameters of ``eq15-38``/``eq15-38c``."""

    Q_r1: ct.StateSpace | Synthesize
    Q_r2: ct.StateSpace
    Q_uMC: ct.StateSpace | Synthesize


@dataclass(frozen=True)
class SwitchOffSpec:
    """Switch-off detector settings (``eq16-17`` to ``eq16-16``): window ``s + 1`` samples, ``horizon``
    samples before the window (the paper's gamma, renamed because gamma also names H-infinity
    levels; ``None``: chosen per mode as the smallest with ``||A_R^horizon|| <= HORIZON_TOL``), RMS
    bound ``L0`` of ``eta_a`` and the threshold ``convention`` (``docs/paper-errors.md``)."""

    s: int
    horizon: int | None
    L0: float
    convention: str


@dataclass(frozen=True)
class StealthySpec:
    """Stealthy-attack detector settings (``eq16-32``): ``Psi`` acts on ``[u; y]``.

    ``schedule`` holds the phases ``(name, seconds)`` of the detector schedule when the plant
    file gives them (else the design derives them).
    """

    Psi: ct.StateSpace
    window: int
    schedule: tuple[tuple[str, float], ...] | None = None


@dataclass(frozen=True)
class DesignSpec:
    """What to design: state feedback (given ``F`` or LQ weights), FAR, modes, detectors."""

    F: Array | None
    lqr_Q: Array | None
    lqr_R: Array | None
    far: float
    modes: Mapping[str, ModeSpec]
    switch_off: SwitchOffSpec
    stealthy: StealthySpec | None
    moving_target: MovingTargetSpec | None = None


@dataclass(frozen=True)
class PlantFile:
    """A validated plant YAML document.

    Attributes
    ----------
    plant : Plant
    design : DesignSpec
    source : str
        Where it was read from (a path; ``""`` for a document built in memory).
    raw : mapping
        The parsed document.
    text : str
        The document's text: the file as read, or the YAML dump of ``raw``. A design bundle
        carries it, so that ``verify`` can check the design against what was asked for.
    scenarios : ScenarioSpec
        What ``verify`` simulates (:mod:`cpsdesign.plantfile.scenarios`; empty: derived from the design).
    report : ReportSpec
        The ``report`` section.
    """

    plant: Plant
    design: DesignSpec
    source: str = ""
    raw: Mapping = field(default_factory=dict, repr=False)
    text: str = field(default="", repr=False)
    scenarios: ScenarioSpec = field(default_factory=ScenarioSpec)
    report: ReportSpec = field(default_factory=ReportSpec)
