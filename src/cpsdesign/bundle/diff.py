"""Comparison of two designs (``cpsdesign diff``).

Two designs agree when every number agrees within a relative tolerance and every system has
the same frequency response. The walk follows the typed model (:class:`cpsdesign.synthesis.pipeline.Design`)
field by field. Systems are compared by their responses on the unit circle, not by their
matrices, so two realizations of the same system agree (unstable systems, such as a plant with
poles on the unit circle, and realizations whose response cannot be evaluated are compared by
their matrices). Plant files are compared by their
parsed content (comments and layout do not matter).

Not compared: how a design was produced (solver certificates) and what follows from the
compared quantities (coprime factors, objective systems and their peak frequencies, residuals,
gains read off a stored realization). When the plants differ, only the plant is reported: the rest of two designs of
different plants differs as a consequence.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Iterator, Mapping

import control as ct
import numpy as np

from ..detectors import InnovationFilter
from ..lti.systems import SCHUR_MARGIN, freqresp, spectral_radius, ss_data, unit_circle
from ..synthesis.pipeline import Design

__all__ = ["DiffReport", "Difference", "IGNORED_FIELDS", "N_FREQUENCIES", "diff_designs"]

#: Fields that describe how a design was produced or follow from other fields. Peak frequencies
#: follow from the objective systems, and an optimal objective is flat at its level, so where its
#: peak lies moves with rounding (verify checks that the stored one attains the level).
IGNORED_FIELDS = frozenset({"certificates", "certificate", "factors", "objective_theta_a",
                            "objective_r_y", "objective", "dare_residual", "omega", "omega_theta_a",
                            "omega_r_y"})
#: Frequency grid of system comparisons (points on the upper unit half-circle).
N_FREQUENCIES = 200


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
    """

    path: str
    kind: str
    a: str
    b: str
    change: float
    within: bool


@dataclass(frozen=True)
class DiffReport:
    """All compared items of two designs; ``plants_differ`` when only the plants were compared."""

    rtol: float
    items: tuple[Difference, ...]
    plants_differ: bool = False

    @property
    def agree(self) -> bool:
        return all(d.within for d in self.items)

    @property
    def moved(self) -> tuple[Difference, ...]:
        return tuple(d for d in self.items if not d.within)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = max(float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0)))
    err = float(np.max(np.abs(a - b), initial=0.0))
    return 0.0 if err == 0.0 else err / scale


def _describe(G: ct.StateSpace) -> str:
    return f"{G.noutputs}x{G.ninputs}, {G.nstates} states"


def _systems(a: ct.StateSpace, b: ct.StateSpace, path: str, rtol: float) -> Iterator[Difference]:
    da, db = _describe(a), _describe(b)
    if (a.noutputs, a.ninputs) != (b.noutputs, b.ninputs) or not np.isclose(float(a.dt), float(b.dt)):
        yield Difference(path, "system", da, db, float("inf"), False)
        return
    stable = all(spectral_radius(ss_data(G)[0]) < 1.0 - SCHUR_MARGIN for G in (a, b))
    if stable:
        _, z = unit_circle(float(a.dt), N_FREQUENCIES)
        try:
            change = _rel(freqresp(a, z), freqresp(b, z))
        except np.linalg.LinAlgError:  # numerically singular zI - A (a tampered realization): matrices
            change = None
        if change is not None:
            yield Difference(path, "system", da, db, change, change <= rtol)
            return
    for name, Ma, Mb in zip("ABCD", ss_data(a), ss_data(b)):
        yield from _matrices(Ma, Mb, f"{path}.{name}", rtol)


def _matrices(a: np.ndarray, b: np.ndarray, path: str, rtol: float) -> Iterator[Difference]:
    if a.shape != b.shape:
        yield Difference(path, "matrix", f"{a.shape}", f"{b.shape}", float("inf"), False)
        return
    change = _rel(a, b)
    shape = "x".join(map(str, a.shape)) or "scalar"
    yield Difference(path, "matrix", shape, shape, change, change <= rtol)


def _fields(x: Any) -> dict[str, Any]:
    skip = IGNORED_FIELDS | ({"L", "W"} if isinstance(x, InnovationFilter) else set())
    return {f.name: getattr(x, f.name) for f in dataclasses.fields(x) if f.name not in skip}


def _walk(a: Any, b: Any, path: str, rtol: float) -> Iterator[Difference]:
    if isinstance(a, ct.StateSpace) and isinstance(b, ct.StateSpace):
        yield from _systems(a, b, path, rtol)
    elif dataclasses.is_dataclass(a) and type(a) is type(b):
        yield from _mapping(_fields(a), _fields(b), path, rtol)
    elif isinstance(a, Mapping) and isinstance(b, Mapping):
        yield from _mapping(a, b, path, rtol)
    elif isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        yield from _matrices(np.asarray(a, float), np.asarray(b, float), path, rtol)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        change = _rel(np.array(float(a)), np.array(float(b)))
        yield Difference(path, "number", f"{a:.9g}", f"{b:.9g}", change, change <= rtol)
    elif isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            yield Difference(path, "structure", f"{len(a)} items", f"{len(b)} items", float("inf"), False)
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                yield from _walk(x, y, f"{path}[{i}]", rtol)
    elif a is None or b is None:
        if (a is None) != (b is None):
            yield Difference(path, "structure", "missing" if a is None else "present",
                             "missing" if b is None else "present", float("inf"), False)
    else:
        same = a == b
        yield Difference(path, "text", repr(a)[:40], repr(b)[:40], 0.0 if same else float("inf"), bool(same))


def _mapping(a: Mapping, b: Mapping, path: str, rtol: float) -> Iterator[Difference]:
    for key in sorted(set(a) | set(b), key=str):
        sub = f"{path}.{key}" if path else str(key)
        if key not in a or key not in b:
            yield Difference(sub, "structure", "present" if key in a else "missing",
                             "present" if key in b else "missing", float("inf"), False)
        else:
            yield from _walk(a[key], b[key], sub, rtol)


def diff_designs(a: Design, b: Design, rtol: float = 1e-6) -> DiffReport:
    """Compare two designs (e.g. read by :func:`cpsdesign.bundle.io.read`).

    Parameters
    ----------
    a, b : Design
    rtol : float
        Relative tolerance: numbers by ``|a - b| / max(|a|, |b|)``, matrices and frequency
        responses by ``max |a - b| / max(max |a|, max |b|)``.

    Returns
    -------
    DiffReport
        When the plants (dimensions or matrices) differ beyond ``rtol``, only the plant's items
        and ``plants_differ = True``.
    """
    plant = tuple(_walk(a.plant, b.plant, "plant", rtol))
    if not all(d.within for d in plant):
        return DiffReport(float(rtol), plant, plants_differ=True)
    rest = {k: v for k, v in _fields(a).items() if k != "plant"}
    other = {k: v for k, v in _fields(b).items() if k != "plant"}
    rest["plant_file"], other["plant_file"] = dict(a.plant_file.raw), dict(b.plant_file.raw)
    return DiffReport(float(rtol), plant + tuple(_mapping(rest, other, "", rtol)))
