"""The simulator's input records: plant side, modes and post-filters of both configurations, scenario."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Mapping, Sequence

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from ..detectors import DetectorSchedule
from ..errors import SimulationError
from ..lti.factorization import CoprimeFactors, coprime_factors, feedforward
from ..lti.systems import Array
from ..plantfile.read import Plant
from ..synthesis.kalman import kalman_predictor

if TYPE_CHECKING:
    from ..synthesis.pipeline import Design

__all__ = [
    "DetectionSwitch", "J_REL", "Mode", "ModifiedConfig", "PSI_DETECTORS", "PlantSide",
    "PostFilter", "Scenario", "TraditionalConfig", "TraditionalMode", "check_like_model", "psi_events",
]


def _arr(a, shape=None, name="array") -> Array:
    """``a`` as a float array (2-D unless ``shape`` says otherwise), checked against ``shape``."""
    a = np.atleast_2d(np.asarray(a, dtype=float)) if shape is None or len(shape) == 2 else np.asarray(a, float)
    if shape is not None and a.shape != shape:
        raise SimulationError(f"{name} has shape {a.shape}; expected {shape}")
    return a


@dataclass(frozen=True, eq=False)
class PlantSide:
    """The plant (``eq2-b``) with what its computing unit runs: ``F`` and the Kalman predictor.

    Attributes
    ----------
    plant : cpsdesign.plantfile.read.Plant
        The design model: the plant side's observer (``x_hat+ = A x_hat + B u + L r_y``,
        ``r_y = y - C x_hat - D u``) and every filter designed for it use its arrays, which are
        also reachable here (``side.A``, ``side.n_u``).
    F, L : arrays
        State feedback and Kalman predictor gain (``eq-observer-ka``).
    Sigma_ry : array
        Residual covariance used by ``J_rel`` (``eq15-55a``) and the MC-side chi-square test.
    process : cpsdesign.plantfile.read.Plant, optional
        The true process the loop runs on: its ``A, B, C, D, E_f, F_f`` drive the process block
        (``x+ = A x + B u + E_f f + w``, ``y = C x + D u + F_f f + nu``) and its ``Sigma_w``,
        ``Sigma_nu`` the noise, while the observer, ``F``, ``L``, ``Sigma_ry`` and every mode's
        filters stay those of the design (a design evaluated on a member of a plant family,
        :mod:`cpsdesign.verification.robust`). Default (``None``): the design model itself (``process`` is
        then ``plant``). It needs the model's ``n_x, n_u, n_y``, sample time and feedthrough
        ``D`` (a different ``D`` would close an algebraic loop ``r_y -> Q_r1 -> u_MC -> u -> r_y``
        that the simulator does not solve; the case studies have ``D = 0``).

    :meth:`from_design` builds it from a design; :meth:`kalman` computes ``L`` and
    ``Sigma_ry`` for a plant and an ``F``.
    """

    plant: Plant
    F: Array
    L: Array
    Sigma_ry: Array
    process: Plant | None = None

    def __post_init__(self) -> None:
        p = self.plant
        if not isinstance(p, Plant):
            raise SimulationError(f"plant must be a cpsdesign.plantfile.read.Plant; found {type(p).__name__}")
        object.__setattr__(self, "F", _arr(self.F, (p.n_u, p.n_x), "F"))
        object.__setattr__(self, "L", _arr(self.L, (p.n_x, p.n_y), "L"))
        object.__setattr__(self, "Sigma_ry", _arr(self.Sigma_ry, (p.n_y, p.n_y), "Sigma_ry"))
        if self.process is None:
            object.__setattr__(self, "process", p)
        else:
            _check_process(self.process, p)

    @property
    def true_process(self) -> Plant:
        """The process the loop runs on: :attr:`process`, which ``__post_init__`` sets (default the model)."""
        assert self.process is not None
        return self.process

    @classmethod
    def kalman(cls, plant: Plant, F) -> "PlantSide":
        """``plant`` with ``F`` and the steady-state Kalman gain and ``Sigma_ry`` of ``eq-observer-ka``."""
        kp = kalman_predictor(plant.A, plant.C, plant.Sigma_w, plant.Sigma_nu)
        return cls(plant, F, kp.L, kp.Sigma_ry)

    @classmethod
    def from_design(cls, design: Design, process: Plant | None = None) -> "PlantSide":
        """The plant side of a :class:`cpsdesign.synthesis.pipeline.Design` (on ``process``, default its own plant)."""
        return cls(design.plant, design.F, design.kalman.L, design.kalman.Sigma_ry, process)

    def __getattr__(self, name: str):
        # The model's arrays and dimensions (A, B, C, D, dt, Sigma_w, Sigma_nu, E_f, F_f, n_x, ...).
        if name in _PLANT_ATTRS:
            return getattr(self.plant, name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @cached_property
    def factors(self) -> CoprimeFactors:
        """Coprime factors ``eq-TF-MN`` for this ``F``, ``L`` (``W = V = I``) of the design model."""
        return coprime_factors(self.A, self.B, self.C, self.D, self.F, self.L, self.dt)


def check_like_model(q, p: Plant, what: str = "process") -> None:
    """``q`` must be a :class:`Plant` with ``p``'s ``n_x, n_u, n_y`` and sample time (``what`` names it)."""
    if not isinstance(q, Plant):
        raise SimulationError(f"{what} must be a cpsdesign.plantfile.read.Plant; found {type(q).__name__}")
    if (q.n_x, q.n_u, q.n_y) != (p.n_x, p.n_u, p.n_y):
        raise SimulationError(f"{what} has (n_x, n_u, n_y) = {(q.n_x, q.n_u, q.n_y)}; the design model has "
                              f"{(p.n_x, p.n_u, p.n_y)}")
    if not np.isclose(q.dt, p.dt, rtol=1e-12, atol=0.0):
        raise SimulationError(f"{what} has sample time {q.dt}; the design model has {p.dt}")


def _check_process(q, p: Plant) -> None:
    """``q`` must be like the model (:func:`check_like_model`) with its feedthrough ``D``."""
    check_like_model(q, p)
    if not np.array_equal(q.D, p.D):
        raise SimulationError("process feedthrough D differs from the design model's (not supported: it closes "
                              "an algebraic loop through Q_r1)")


_PLANT_ATTRS = frozenset(("A", "B", "C", "D", "dt", "Sigma_w", "Sigma_nu", "E_f", "F_f",
                          "n_x", "n_u", "n_y", "n_f", "name"))


@dataclass(frozen=True, eq=False)
class Mode:
    """One operating mode ``(Q_r1, Q_r2, Q_uMC)``, optionally with its attack post-filter.

    ``post_filter`` (e.g. ``R_bar = R (I - Q_r2 Q_uMC)`` of ``eq-post-filter``) acts on this
    mode's ``r_yu^a - Q_r2 v``; its output is reported under the mode's name.
    """

    name: str
    Q_r1: ct.StateSpace
    Q_r2: ct.StateSpace
    Q_uMC: ct.StateSpace
    post_filter: ct.StateSpace | None = None


@dataclass(frozen=True, eq=False)
class PostFilter:
    """An extra MC-side post-filter: ``system`` driven by the residual input of ``mode``.

    ``input="attack"``: ``r_yu^a - Q_r2 v`` (``eq-ad-post-filter``);
    ``input="pdd"``: ``r_PDD^a = r_yu^a - (Q_r2 + s Q_Psi) v`` (``eq-PFD2``, ``eq-PFD3``).
    """

    name: str
    system: ct.StateSpace
    mode: str
    input: str = "attack"

    def __post_init__(self) -> None:
        if self.input not in ("attack", "pdd"):
            raise SimulationError(f"post-filter '{self.name}': input must be 'attack' or 'pdd'")


@dataclass(frozen=True, eq=False)
class ModifiedConfig:
    """The modified CPS configuration: plant side, modes, feedforward ``T`` (``Q_v``), optional ``Psi``.

    ``T`` (``n_u x n_ref``) is the static reference pre-filter ``Q_v`` of ``eq15-38c``
    (the case study's feedforward). ``Psi`` maps ``[u; y]`` to ``n_y`` (``eq16-32``).
    """

    plant: PlantSide
    modes: tuple[Mode, ...]
    T: Array
    Psi: ct.StateSpace | None = None
    post_filters: tuple[PostFilter, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "modes", tuple(self.modes))
        object.__setattr__(self, "post_filters", tuple(self.post_filters))
        object.__setattr__(self, "T", _arr(self.T, name="T"))
        if not self.modes:
            raise SimulationError("a configuration needs at least one mode")
        names = [m.name for m in self.modes]
        if len(set(names)) != len(names):
            raise SimulationError(f"mode names must be unique; found {names}")

    @classmethod
    def from_design(cls, design: Design, modes: Sequence[str] | None = None, *, T: ArrayLike | None = None,
                    stealthy: bool = False, post_filters: Sequence["PostFilter"] = (),
                    process: Plant | None = None) -> "ModifiedConfig":
        """The modified configuration of a :class:`cpsdesign.synthesis.pipeline.Design`.

        Parameters
        ----------
        design : Design
        modes : sequence of str, optional
            Mode names in order (the first is active at the start); default all, in design order.
            Each mode carries its attack post-filter ``R_bar`` (reported under the mode's name).
        T : array_like, optional
            Reference pre-filter; default the unit-DC-gain feedforward ``N(1)^{-1}`` (``eq-TF-MN``).
        stealthy : bool
            Include the design's ``Psi`` (``eq16-32``; it acts only while switched on by
            ``Scenario.psi_events``).
        post_filters : sequence of PostFilter
            Extra MC-side post-filters.
        process : Plant, optional
            The true process (:class:`PlantSide`); default the design's plant.
        """
        names = list(design.modes) if modes is None else list(modes)
        unknown = [n for n in names if n not in design.modes]
        if unknown:
            raise SimulationError(f"unknown mode(s) {unknown}; the design has {list(design.modes)}")
        side = PlantSide.from_design(design, process)
        ms = tuple(Mode(n, design.modes[n].Q_r1, design.modes[n].Q_r2, design.modes[n].Q_uMC,
                        post_filter=design.modes[n].attack.post_filter) for n in names)
        if stealthy and design.stealthy is None:
            raise SimulationError("the design has no stealthy-attack detectors (design.stealthy)")
        return cls(side, ms, _feedforward(side) if T is None else _arr(T, name="T"),
                   Psi=design.stealthy.Psi if stealthy and design.stealthy is not None else None,
                   post_filters=tuple(post_filters))


@dataclass(frozen=True, eq=False)
class TraditionalMode:
    """A mode of the traditional configuration: the Youla parameter ``Q`` of ``eq-Youla``."""

    name: str
    Q: ct.StateSpace


@dataclass(frozen=True, eq=False)
class TraditionalConfig:
    """Traditional configuration (``eq15-1a``, ``eq14-4b``); see the module docstring for ``reference``."""

    plant: PlantSide
    modes: tuple[TraditionalMode, ...]
    T: Array
    reference: str = "output"

    def __post_init__(self) -> None:
        object.__setattr__(self, "modes", tuple(self.modes))
        object.__setattr__(self, "T", _arr(self.T, name="T"))
        if self.reference not in ("output", "observer"):
            raise SimulationError("reference must be 'output' (eq15-1a) or 'observer'")
        if not self.modes:
            raise SimulationError("a configuration needs at least one mode")

    @classmethod
    def from_design(cls, design: Design, Q: Mapping[str, ct.StateSpace] | None = None, *,
                    T: ArrayLike | None = None, reference: str = "output") -> "TraditionalConfig":
        """The traditional configuration of a :class:`cpsdesign.synthesis.pipeline.Design`.

        ``Q`` maps mode names to Youla parameters; default ``{"default": Q_r1 of the first
        mode, "resilient": the design's min-Q}`` (the comparison study's choice).
        """
        if Q is None:
            first = next(iter(design.modes.values()))
            Q = {"default": first.Q_r1, "resilient": design.traditional.Q}
        side = PlantSide.from_design(design)
        return cls(side, tuple(TraditionalMode(n, q) for n, q in Q.items()),
                   _feedforward(side) if T is None else _arr(T, name="T"), reference=reference)


def _feedforward(side: PlantSide) -> Array:
    """``T = N(1)^{-1}``, ``N(1) = (C + D F)(I - A - B F)^{-1} B + D`` (pseudo-inverse when not square)."""
    return feedforward(side.A, side.B, side.C, side.D, side.F)


#: Statistic name of the plant-side fault detector in :class:`DetectionSwitch` (``eq15-55a``).
J_REL = "J_rel"


@dataclass(frozen=True)
class DetectionSwitch:
    """Switch a run to ``mode`` when a detector fires (switching between modes at detection).

    Per Monte Carlo run, let ``k_d`` be the first sample in the arming window ``[t0, t1)`` with
    ``stat(k_d) > threshold`` (the detection logic of Algorithm 1 and of ``eq15-55a``: alarm when
    ``J > J_th``). The run is in ``mode`` from sample ``k_s = k_d + delay`` on. The statistic of
    sample ``k`` is known only after sample ``k`` has been processed (its ``r_y`` depends on the
    input ``u(k)``, i.e. on the mode active at ``k``), so ``delay >= 1``: with ``delay = 1`` the new
    mode acts from the next sample. A switch fires at most once per run.

    Attributes
    ----------
    statistic : str
        ``"J_rel"``: the plant-side fault detector ``J_rel = r_y^T Sigma_ry^{-1} r_y``
        (``eq15-55a``); or the name of a post-filter (a mode's own ``post_filter`` is named
        after the mode, a :class:`PostFilter` by its ``name``), whose chi-square statistic
        ``J = r^T r`` of its output ``r`` is the attack detector of Algorithm 1.
    threshold : float
        ``J_th``, e.g. ``chi2.ppf(1 - alpha, n)``; ``inf`` never fires.
    mode : str
        The mode to switch to.
    t0, t1 : float
        Arming window in seconds (events at ``t`` act from the first sample ``k dt >= t``).
    delay : int
        Samples from the detection to the first sample in the new mode (``>= 1``).
    """

    statistic: str
    threshold: float
    mode: str
    t0: float = 0.0
    t1: float = float("inf")
    delay: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.statistic, str) or not isinstance(self.mode, str):
            raise SimulationError("DetectionSwitch: statistic and mode must be names (str)")
        if np.isnan(float(self.threshold)):
            raise SimulationError("DetectionSwitch: threshold is NaN")
        if isinstance(self.delay, bool) or int(self.delay) != self.delay or self.delay < 1:
            raise SimulationError(f"DetectionSwitch: delay must be an integer >= 1 (samples); found {self.delay}")
        if not (float(self.t0) >= 0.0 and float(self.t1) >= float(self.t0)):
            raise SimulationError(f"DetectionSwitch: need 0 <= t0 <= t1; found t0={self.t0}, t1={self.t1}")
        object.__setattr__(self, "threshold", float(self.threshold))
        object.__setattr__(self, "delay", int(self.delay))
        object.__setattr__(self, "t0", float(self.t0))
        object.__setattr__(self, "t1", float(self.t1))


@dataclass(frozen=True, eq=False)
class Scenario:
    """What happens during one simulation.

    Attributes
    ----------
    duration : float
        Seconds; ``round(duration / dt)`` samples.
    v_bar : array_like
        Target reference, constant ``(n_ref,)`` or per sample ``(T, n_ref)``; ``v = T (v_bar - v_bar0)``.
    v_bar0 : array_like, optional
        Reference baseline embedded on the plant side (``v0 = T v_bar0``); zero by default.
    mode_events : sequence of (time, mode name)
        Mode switches; the first mode of the configuration is active until the first event.
    psi_events : sequence of (time, bool)
        Switch the ``Psi`` term of ``eq16-32`` on/off (off at the start).
    faults, attacks : sequences
        Objects of :mod:`cpsdesign.simulation.attacks`.
    noise : bool
        Draw ``w``, ``nu``; ``False`` gives the deterministic response.
    switch_on_detection : sequence of DetectionSwitch
        Per-run mode switches triggered by a detector (modified configuration only). Each run's
        mode at sample ``k`` is that of its latest event at or before ``k``, scheduled
        (``mode_events``) or detection-triggered; at equal samples the detection switches act
        after the scheduled events, in the given order.
    """

    duration: float
    v_bar: ArrayLike
    v_bar0: ArrayLike | None = None
    mode_events: tuple = ()
    psi_events: tuple = ()
    faults: tuple = ()
    attacks: tuple = ()
    noise: bool = True
    switch_on_detection: tuple = ()

    def __post_init__(self) -> None:
        for name in ("mode_events", "psi_events", "faults", "attacks", "switch_on_detection"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        for sw in self.switch_on_detection:
            if not isinstance(sw, DetectionSwitch):
                raise SimulationError(f"switch_on_detection holds DetectionSwitch objects; found {type(sw).__name__}")


#: Detectors during which the ``Psi`` term of ``eq16-32`` is switched on.
PSI_DETECTORS = ("additive", "multiplicative")


def psi_events(schedule: DetectorSchedule, duration: float,
               psi_detectors: tuple[str, ...] = PSI_DETECTORS) -> tuple[tuple[float, bool], ...]:
    """``Scenario.psi_events`` for ``[0, duration)``: ``Psi`` on while a stealthy detector is active.

    The dedicated stealthy-attack detectors (residuals ``eq-PFD2`` / ``eq-PFD3``) need the
    ``Psi [u; y]`` term of ``eq16-32``; the regular detector runs without it.
    """
    events: list[tuple[float, bool]] = []
    on = False
    for t, name in schedule.switch_times(duration):
        want = name in psi_detectors
        if want != on:
            events.append((t, want))
            on = want
    return tuple(events)

