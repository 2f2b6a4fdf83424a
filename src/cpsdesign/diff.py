"""Comparison of two design bundles (``cpsdesign diff``).

Two bundles agree when every stored number agrees within a relative tolerance and every
stored system has the same frequency response. Systems are compared by their responses on
the unit circle, not by their matrices, so two realizations of the same system agree
(unstable systems, such as a plant with poles on the unit circle, are compared by their
matrices).
Solver certificates (timings, iteration counts) and numerical residuals (``checks``) are
reports about a run, not part of the design, and are not compared.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

from .lti import SCHUR_MARGIN, freqresp, spectral_radius, ss_from_dict

#: Subtrees that describe how a bundle was produced, not what it designs.
IGNORED_KEYS = frozenset({"certificates", "certificate", "checks", "generator"})
#: Frequency grid of system comparisons (points on the upper unit half-circle).
N_FREQUENCIES = 200


@dataclass(frozen=True)
class Difference:
    """One compared item.

    Attributes
    ----------
    path : str
        Location in ``bundle.json`` (``modes.nominal.gamma_r_y``).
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
    """All compared items of two bundles."""

    rtol: float
    items: tuple[Difference, ...]

    @property
    def agree(self) -> bool:
        return all(d.within for d in self.items)

    @property
    def moved(self) -> tuple[Difference, ...]:
        return tuple(d for d in self.items if not d.within)


def _is_ss(x: Any) -> bool:
    return isinstance(x, dict) and {"A", "B", "C", "D", "dt"} <= set(x)


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_matrix(x: Any) -> bool:
    return isinstance(x, list) and all(isinstance(r, list) and all(map(_is_number, r)) for r in x)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    scale = max(float(np.max(np.abs(a), initial=0.0)), float(np.max(np.abs(b), initial=0.0)))
    err = float(np.max(np.abs(a - b), initial=0.0))
    return 0.0 if err == 0.0 else err / scale


def _system_change(a: dict, b: dict) -> tuple[float, str, str]:
    Ga, Gb = ss_from_dict(a), ss_from_dict(b)
    da = f"{Ga.noutputs}x{Ga.ninputs}, {Ga.nstates} states"
    db = f"{Gb.noutputs}x{Gb.ninputs}, {Gb.nstates} states"
    if (Ga.noutputs, Ga.ninputs) != (Gb.noutputs, Gb.ninputs) or Ga.dt != Gb.dt:
        return float("inf"), da, db
    z = np.exp(1j * np.linspace(0.0, np.pi, N_FREQUENCIES))
    return _rel(freqresp(Ga, z), freqresp(Gb, z)), da, db


def _stable(d: dict) -> bool:
    A = np.asarray(d["A"], dtype=float)
    return A.size == 0 or spectral_radius(A) < 1.0 - SCHUR_MARGIN


def _walk(a: Any, b: Any, path: str, rtol: float) -> Iterator[Difference]:
    # Frequency responses compare stable systems; an unstable one (the plant, say, with poles
    # on the unit circle) is compared by its matrices, which are then the design's input.
    if _is_ss(a) and _is_ss(b) and _stable(a) and _stable(b):
        change, da, db = _system_change(a, b)
        yield Difference(path, "system", da, db, change, change <= rtol)
    elif isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if key in IGNORED_KEYS:
                continue
            sub = f"{path}.{key}" if path else key
            if key not in a or key not in b:
                yield Difference(sub, "structure", "present" if key in a else "missing",
                                 "present" if key in b else "missing", float("inf"), False)
            else:
                yield from _walk(a[key], b[key], sub, rtol)
    elif _is_number(a) and _is_number(b):
        change = _rel(np.array(float(a)), np.array(float(b)))
        yield Difference(path, "number", f"{a:.9g}", f"{b:.9g}", change, change <= rtol)
    elif _is_matrix(a) and _is_matrix(b) and a and b:
        A, B = np.array(a, float), np.array(b, float)
        if A.shape != B.shape:
            yield Difference(path, "matrix", f"{A.shape}", f"{B.shape}", float("inf"), False)
        else:
            change = _rel(A, B)
            yield Difference(path, "matrix", f"{A.shape[0]}x{A.shape[1]}",
                             f"{B.shape[0]}x{B.shape[1]}", change, change <= rtol)
    elif isinstance(a, list) and isinstance(b, list) and not (_is_matrix(a) and _is_matrix(b)):
        if len(a) != len(b):
            yield Difference(path, "structure", f"{len(a)} items", f"{len(b)} items", float("inf"), False)
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                yield from _walk(x, y, f"{path}[{i}]", rtol)
    else:
        same = a == b
        yield Difference(path, "text", repr(a)[:40], repr(b)[:40], 0.0 if same else float("inf"), same)


def diff_bundles(a: dict[str, Any], b: dict[str, Any], rtol: float = 1e-6) -> DiffReport:
    """Compare two bundle documents (as returned by :func:`cpsdesign.bundle.read_bundle`).

    Parameters
    ----------
    a, b : dict
        The documents.
    rtol : float
        Relative tolerance: numbers by ``|a - b| / max(|a|, |b|)``, matrices and frequency
        responses by ``max |a - b| / max(max |a|, max |b|)``.
    """
    return DiffReport(float(rtol), tuple(_walk(a, b, "", rtol)))
