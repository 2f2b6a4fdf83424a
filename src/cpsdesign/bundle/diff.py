"""Comparison of two designs (``cpsdesign diff``): what a design is, at the accuracy it was computed to.

Two designs agree when every compared item agrees within its own tolerance (:func:`item_tolerance`,
recorded with the item as :attr:`Difference.tolerance` and :attr:`Difference.basis`):

* given data (plant, plant file) and closed forms (Kalman and LQ gains, chi-square thresholds, detectors of
  given parameters, moving-target filters): relative :data:`~cpsdesign.lti.tolerances.ROUNDING_RTOL`
  ("closed form 1e-9"); integers exactly;
* outputs of an SDP (a synthesized ``Q_r1`` / ``Q_uMC``, the traditional ``Q``): at the accuracy its
  certificate states, :func:`sdp_tolerance` (``sqrt`` of the solver tolerance plus the back-off, the looser
  of the two designs' certificates); what a mode computes from a synthesized parameter (its detectors,
  post-filters, switch-off bounds) at :data:`DERIVED_FACTOR` times that; the certified levels
  (``gamma_r_y``, ``gamma_theta_a``, ``traditional.gamma``) at the back-off plus
  :data:`~cpsdesign.lti.tolerances.VERIFY_RTOL`;
* Monte Carlo calibrations (the GLR threshold): by their 95 % interval when the two were drawn differently,
  at rounding level when both used the same seed and sample count (the same draw);
* residuals that are zero up to rounding (``moving_target.modes[i].error``): with an absolute floor, the
  bound verify checks them against.

``rtol`` of :func:`diff_designs` overrides all of them with one relative tolerance.

The walk follows the typed model (:class:`cpsdesign.synthesis.pipeline.Design`) field by field. Systems are
compared by their responses on the unit circle, not by their matrices, so two realizations of the same system
agree (unstable systems, such as a plant with poles on the unit circle, and realizations whose response cannot
be evaluated are compared by their matrices). An innovation filter is compared by what does not depend on its
realization, its response ``R`` and innovation covariance ``Sigma``; its state covariance ``P`` (whose size is
the realization's, decided by a rank cut) and ``L``, ``W`` read off ``R`` are not. Plant files are compared by
their parsed content (comments and layout do not matter).

Not compared: how a design was produced (solver certificates) and what follows from the
compared quantities (coprime factors, objective systems and their peak frequencies, residuals,
gains read off a stored realization). When the plants differ, only the plant is reported: the rest of two designs of
different plants differs as a consequence.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np

from ..detectors import InnovationFilter
from ..lti.systems import SCHUR_MARGIN, freqresp, spectral_radius, ss_data, unit_circle
from ..lti.tolerances import MOVING_TARGET_RTOL, ROUNDING_RTOL, VERIFY_RTOL
from ..synthesis.lmi import Certificate
from ..synthesis.pipeline import Design
from .environment import environment_changes

__all__ = [
    "DERIVED_FACTOR",
    "IGNORED_FIELDS",
    "N_FREQUENCIES",
    "DiffReport",
    "Difference",
    "Tolerance",
    "diff_designs",
    "item_tolerance",
    "sdp_tolerance",
]

#: Fields that describe how a design was produced (certificates, the environment: reported apart, see
#: :attr:`DiffReport.environments`) or follow from other fields. Peak frequencies
#: follow from the objective systems, and an optimal objective is flat at its level, so where its
#: peak lies moves with rounding (verify checks that the stored one attains the level).
IGNORED_FIELDS = frozenset({"certificates", "certificate", "environment", "factors", "objective_theta_a",
                            "objective_r_y", "objective", "dare_residual", "omega", "omega_theta_a",
                            "omega_r_y", "rank_margin"})
#: Frequency grid of system comparisons (points on the upper unit half-circle).
N_FREQUENCIES = 200
#: What a mode computes from a synthesized parameter (innovation and post-filters by spectral factorization,
#: the switch-off bounds from the post-filter's impulse response over the horizon) may move by this many times
#: the parameter's own tolerance: on robotino with every plant matrix perturbed at 1e-13 (7 seeds) the
#: reconfigured post-filter moved up to 12 times as much as ``Q_r1`` and ``sigma_max`` up to 22 times, at most
#: 1.3e-4 in all.
DERIVED_FACTOR = 10.0


@dataclass(frozen=True)
class Tolerance:
    """How one item is compared: ``|a - b| <= max(rtol * scale, atol)``, ``scale = max(|a|, |b|)``."""

    rtol: float
    basis: str
    atol: float = 0.0
    #: The override of :func:`diff_designs` (it applies to integers too).
    override: bool = False

    def effective(self, scale: float) -> float:
        """The relative tolerance at ``scale`` (the absolute floor divided by the scale, when larger)."""
        if self.atol > 0.0:
            return max(self.rtol, self.atol / scale) if scale > 0.0 else math.inf
        return self.rtol


CLOSED_FORM = Tolerance(ROUNDING_RTOL, f"closed form {ROUNDING_RTOL:g}")
EXACT = Tolerance(0.0, "exact")


@dataclass(frozen=True)
class Difference:
    """One compared item.

    Attributes
    ----------
    path : str
        Location in the design (``modes.nominal.gamma_r_y``).
    kind : {"number", "matrix", "system", "text", "structure"}
    a, b : str
        Short descriptions of the two values.
    change : float
        Relative change (``inf`` for structural differences).
    within : bool
        Whether the change is within the tolerance.
    tolerance : float
        The relative tolerance the change was compared with (an absolute floor divided by the item's scale
        where that is larger; 0: exact).
    basis : str
        Why that tolerance (``"closed form 1e-09"``, ``"SDP certificate ..."``, ``"MC interval ..."``, ``"rtol"``).
    """

    path: str
    kind: str
    a: str
    b: str
    change: float
    within: bool
    tolerance: float = 0.0
    basis: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON (``change`` and ``tolerance`` ``None`` when infinite)."""
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None
        return {"path": self.path, "kind": self.kind, "a": self.a, "b": self.b, "change": num(self.change),
                "tolerance": num(self.tolerance), "basis": self.basis, "within": self.within}


@dataclass(frozen=True)
class DiffReport:
    """All compared items of two designs; ``plants_differ`` when only the plants were compared.

    ``rtol`` is the override :func:`diff_designs` was given, ``None`` for per-item tolerances.
    ``environments``: what differs between the environments the two designs were synthesized in
    (:func:`cpsdesign.bundle.environment.environment_changes`, ``"numpy: 2.4.6 (a) vs 2.3.1 (b)"``), for
    information only; empty when they are equal or a bundle records none.
    """

    rtol: float | None
    items: tuple[Difference, ...]
    plants_differ: bool = False
    environments: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: ``rtol``, ``agree``, ``plants_differ``, counts, ``environments`` and every item."""
        return {"rtol": self.rtol, "agree": self.agree, "plants_differ": self.plants_differ,
                "n_items": len(self.items), "n_moved": len(self.moved), "environments": list(self.environments),
                "items": [d.to_dict() for d in self.items]}

    @property
    def agree(self) -> bool:
        return all(d.within for d in self.items)

    @property
    def moved(self) -> tuple[Difference, ...]:
        return tuple(d for d in self.items if not d.within)


def _scale(a: np.ndarray, b: np.ndarray) -> float:
    return max(float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0)))


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    err = float(np.max(np.abs(a - b), initial=0.0))
    return 0.0 if err == 0.0 else err / _scale(a, b)


def _item(path: str, kind: str, da: str, db: str, change: float, tol: Tolerance, scale: float) -> Difference:
    t = tol.effective(scale)
    return Difference(path, kind, da, db, change, change <= t, t, tol.basis)


def _structure(path: str, kind: str, da: str, db: str) -> Difference:
    return Difference(path, kind, da, db, math.inf, False, 0.0, "structure")


def _describe(G: ct.StateSpace) -> str:
    return f"{G.noutputs}x{G.ninputs}, {G.nstates} states"


TolOf = Callable[[str], Tolerance]


def _systems(a: ct.StateSpace, b: ct.StateSpace, path: str, tol_of: TolOf) -> Iterator[Difference]:
    da, db = _describe(a), _describe(b)
    if (a.noutputs, a.ninputs) != (b.noutputs, b.ninputs) or not np.isclose(float(a.dt), float(b.dt)):
        yield _structure(path, "system", da, db)
        return
    stable = all(spectral_radius(ss_data(G)[0]) < 1.0 - SCHUR_MARGIN for G in (a, b))
    if stable:
        _, z = unit_circle(float(a.dt), N_FREQUENCIES)
        try:
            Ga, Gb = freqresp(a, z), freqresp(b, z)
        except np.linalg.LinAlgError:  # numerically singular zI - A (a tampered realization): matrices
            pass
        else:
            yield _item(path, "system", da, db, _rel(Ga, Gb), tol_of(path), _scale(Ga, Gb))
            return
    for name, Ma, Mb in zip("ABCD", ss_data(a), ss_data(b)):
        yield from _matrices(Ma, Mb, f"{path}.{name}", tol_of)


def _matrices(a: np.ndarray, b: np.ndarray, path: str, tol_of: TolOf) -> Iterator[Difference]:
    if a.shape != b.shape:
        yield _structure(path, "matrix", f"{a.shape}", f"{b.shape}")
        return
    shape = "x".join(map(str, a.shape)) or "scalar"
    yield _item(path, "matrix", shape, shape, _rel(a, b), tol_of(path), _scale(a, b))


def _fields(x: Any) -> dict[str, Any]:
    # An innovation filter is its response R and innovation covariance Sigma; its state covariance P lives in
    # R's realization (whose order a rank cut decides) and L, W are read off R.
    skip = IGNORED_FIELDS | ({"L", "W", "P"} if isinstance(x, InnovationFilter) else set())
    return {f.name: getattr(x, f.name) for f in dataclasses.fields(x) if f.name not in skip}


def _walk(a: Any, b: Any, path: str, tol_of: TolOf) -> Iterator[Difference]:
    if isinstance(a, ct.StateSpace) and isinstance(b, ct.StateSpace):
        yield from _systems(a, b, path, tol_of)
    elif dataclasses.is_dataclass(a) and type(a) is type(b):
        yield from _mapping(_fields(a), _fields(b), path, tol_of)
    elif isinstance(a, Mapping) and isinstance(b, Mapping):
        yield from _mapping(a, b, path, tol_of)
    elif isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        yield from _matrices(np.asarray(a, float), np.asarray(b, float), path, tol_of)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        x, y = np.array(float(a)), np.array(float(b))
        tol = tol_of(path)
        if isinstance(a, int) and isinstance(b, int) and not tol.override:
            tol = EXACT
        yield _item(path, "number", f"{a:.9g}", f"{b:.9g}", _rel(x, y), tol, _scale(x, y))
    elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            yield _structure(path, "structure", f"{len(a)} items", f"{len(b)} items")
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                yield from _walk(x, y, f"{path}[{i}]", tol_of)
    elif a is None or b is None:
        if (a is None) != (b is None):
            yield _structure(path, "structure", "missing" if a is None else "present",
                             "missing" if b is None else "present")
    else:
        same = bool(a == b)
        yield Difference(path, "text", repr(a)[:40], repr(b)[:40], 0.0 if same else math.inf, same, 0.0, "exact")


def _mapping(a: Mapping, b: Mapping, path: str, tol_of: TolOf) -> Iterator[Difference]:
    for key in sorted(set(a) | set(b), key=str):
        sub = f"{path}.{key}" if path else str(key)
        if key not in a or key not in b:
            yield _structure(sub, "structure", "present" if key in a else "missing",
                             "present" if key in b else "missing")
        else:
            yield from _walk(a[key], b[key], sub, tol_of)


# ---------------------------------------------------------------------------------------------- tolerances

def sdp_tolerance(*certificates: Certificate) -> Tolerance:
    """The accuracy the certificates of an SDP output state, for its response: ``sqrt(max(tol_feas,
    tol_gap_rel)) + backoff``, the largest over the certificates (the looser of two designs decides).

    An interior-point solution is accurate to about the square root of the solver tolerance where the optimum is
    not strictly complementary, as at an optimal H-infinity level; the design is reconstructed at the backed-off
    level ``gamma_opt (1 + backoff)``, so designs of different back-offs differ by about that. A Riccati
    certificate (no SDP, status 'stabilizing') has zero solver tolerances and is counted at its back-off and
    :data:`~cpsdesign.lti.tolerances.VERIFY_RTOL`.
    """
    worst = max(certificates, key=lambda c: math.sqrt(max(c.tol_feas, c.tol_gap_rel, 0.0)) + max(c.backoff, 0.0))
    solver = max(worst.tol_feas, worst.tol_gap_rel, 0.0)
    tol = math.sqrt(solver) + max(worst.backoff, 0.0) if solver > 0 else VERIFY_RTOL + max(worst.backoff, 0.0)
    return Tolerance(tol, f"SDP certificate: sqrt(tol {solver:g}) + back-off {worst.backoff:g}")


def _level_tolerance(*certificates: Certificate) -> Tolerance:
    backoff = max(max(c.backoff, 0.0) for c in certificates)
    gap = max(max(c.tol_gap_rel, 0.0) for c in certificates)
    return Tolerance(backoff + VERIFY_RTOL + gap, f"SDP level: back-off {backoff:g} + verify {VERIFY_RTOL:g}")


def _derived(t: Tolerance) -> Tolerance:
    return Tolerance(DERIVED_FACTOR * t.rtol, f"derived from an SDP output: {DERIVED_FACTOR:g} x {t.rtol:.2g}")


#: Paths below a mode that are closed forms of given numbers even when the mode synthesizes a parameter.
_MODE_CLOSED = re.compile(r"\.(test\.(threshold|far|dof)|far|dof|L0|s|horizon|convention|name|origin\..*)$")
_MODE = re.compile(r"^modes\.([^.]+)\.(.*)$")
_GLR = re.compile(r"^modes\.[^.]+\.stealthy_multiplicative\.calibration\.(threshold|ci95\[\d\]|standard_error)$")


def _glr_tolerance(a: Design, b: Design, field: str) -> Tolerance:
    """The GLR calibration: the same draw (seed, samples, k, window, far) at rounding level; else its interval."""
    ca, cb = (next((m.stealthy_multiplicative.calibration for m in d.modes.values()
                    if m.stealthy_multiplicative is not None), None) for d in (a, b))
    if ca is None or cb is None:
        return CLOSED_FORM
    same = all(getattr(ca, k) == getattr(cb, k) for k in ("seed", "n_samples", "k", "window", "far"))
    if same:
        return Tolerance(ROUNDING_RTOL, f"MC same draw (seed {ca.seed}, {ca.n_samples} samples): {ROUNDING_RTOL:g}")
    if field == "standard_error":
        return Tolerance(0.1, "MC standard error: 10 %")
    half = max(abs(c.ci95[1] - c.ci95[0]) / 2 for c in (ca, cb))
    return Tolerance(0.0, f"MC interval +-{half:.2g}", atol=half)


def item_tolerance(a: Design, b: Design) -> TolOf:
    """The per-item tolerance of :func:`diff_designs` for designs ``a``, ``b`` of the same plant, as a function of
    the item's path (see the module docstring)."""
    modes: dict[str, dict[str, Tolerance]] = {}
    for name in set(a.modes) & set(b.modes):
        ma, mb = a.modes[name], b.modes[name]
        synthesized = [q for q in ("Q_r1", "Q_uMC") if "synthesized" in (ma.origin.get(q), mb.origin.get(q))
                       and q in ma.certificates and q in mb.certificates]
        rules = {q: sdp_tolerance(ma.certificates[q], mb.certificates[q]) for q in synthesized}
        if synthesized:
            rules["*"] = _derived(max((rules[q] for q in synthesized), key=lambda t: t.rtol))
        if "Q_r1" in synthesized:
            rules["gamma_r_y"] = _level_tolerance(ma.certificates["Q_r1"], mb.certificates["Q_r1"])
        if "Q_uMC" in synthesized:
            rules["gamma_theta_a"] = _level_tolerance(ma.certificates["Q_uMC"], mb.certificates["Q_uMC"])
            rules["gamma_r_y"] = rules["*"]  # depends on the synthesized Q_uMC without being its level
        modes[name] = rules
    tc = (a.traditional.certificate, b.traditional.certificate)
    traditional = {"traditional.Q": sdp_tolerance(*tc), "traditional.gamma": _level_tolerance(*tc)}
    floor = Tolerance(ROUNDING_RTOL, f"residual: absolute floor {MOVING_TARGET_RTOL:g}", atol=MOVING_TARGET_RTOL)

    def tol_of(path: str) -> Tolerance:
        if path in traditional:
            return traditional[path]
        if path.startswith("moving_target.modes[") and path.endswith(".error"):
            return floor
        glr = _GLR.match(path)
        if glr:
            return _glr_tolerance(a, b, glr.group(1))
        m = _MODE.match(path)
        if m and m.group(1) in modes:
            rules, rest = modes[m.group(1)], m.group(2)
            if rest in rules:
                return rules[rest]
            if "*" in rules and rest not in ("Q_r2", "gamma_theta_a", "gamma_r_y") and rest not in ("Q_r1", "Q_uMC") \
                    and not _MODE_CLOSED.search("." + rest):
                return rules["*"]
        return CLOSED_FORM

    return tol_of


def diff_designs(a: Design, b: Design, rtol: float | None = None) -> DiffReport:
    """Compare two designs (e.g. read by :func:`cpsdesign.bundle.io.read`).

    Parameters
    ----------
    a, b : Design
    rtol : float, optional
        One relative tolerance for every item, overriding the per-item ones (:func:`item_tolerance`): numbers
        by ``|a - b| / max(|a|, |b|)``, matrices and frequency responses by
        ``max |a - b| / max(max |a|, max |b|)``. Default: each item's own.

    Returns
    -------
    DiffReport
        When the plants (dimensions or matrices) differ beyond their tolerance, only the plant's items
        and ``plants_differ = True``.

    Examples
    --------
    A fresh design agrees with the committed golden bundle, item by item at its own tolerance:

    >>> import cpsdesign as cd
    >>> golden = cd.read_bundle("designs/golden/robotino")
    >>> report = cd.diff_designs(cd.design(cd.load_plant("designs/robotino.yaml")), golden)
    >>> report.agree, len(report.moved)
    (True, 0)
    >>> cd.diff_designs(golden, cd.read_bundle("designs/golden/cart_pendulum")).plants_differ
    True
    """
    if rtol is None:
        tol_of = item_tolerance(a, b)
    else:
        over = Tolerance(float(rtol), f"rtol {float(rtol):g}", override=True)

        def tol_of(path: str) -> Tolerance:
            return over
    report_rtol = None if rtol is None else float(rtol)
    plant = tuple(_walk(a.plant, b.plant, "plant", tol_of))
    envs = tuple(environment_changes(a.environment, b.environment))
    if not all(d.within for d in plant):
        return DiffReport(report_rtol, plant, plants_differ=True, environments=envs)
    rest = {k: v for k, v in _fields(a).items() if k != "plant"}
    other = {k: v for k, v in _fields(b).items() if k != "plant"}
    rest["plant_file"], other["plant_file"] = dict(a.plant_file.raw), dict(b.plant_file.raw)
    return DiffReport(report_rtol, plant + tuple(_mapping(rest, other, "", tol_of)), environments=envs)
