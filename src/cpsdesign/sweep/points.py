"""The points of a sweep: their parameters, identities, seeds and plant documents.

A point is its parameters: one value per column (``design.far = 0.01``, ``scale(plant.A) = 1.1``,
``family.member = 7``). Its id and its Monte Carlo seed are hashes of the canonical JSON of those
parameters (sorted keys; floats in Python's shortest round-trip spelling), so a point's result does
not depend on the worker that runs it, on the order of the points or on how many there are.
A family member's random draws use ``numpy.random.default_rng([family.seed, member, draw index])``:
member ``i`` is the same in a family of 10 and of 10 000.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Any, Iterator, Mapping

import numpy as np

from .paths import get_path, parse_path, set_path
from .spec import Draw, GridAxis, Search, Sweep, SweepDocument

__all__ = ["FAMILY_MEMBER", "FAMILY_SEED", "Point", "apply_point", "column_names", "column_types", "first_point",
           "grid_points", "make_point", "search_column"]

#: Columns of a family member's identity.
FAMILY_SEED = "family.seed"
FAMILY_MEMBER = "family.member"


@dataclass(frozen=True)
class Point:
    """One point: ``params`` (column -> value, in column order), its ``id`` and ``seed``."""

    params: Mapping[str, Any]
    id: str
    seed: int


def _label(item: GridAxis | Draw | Search) -> str:
    if item.label is not None:
        return item.label
    if getattr(item, "scale", None) is not None:
        return f"scale({item.path})"
    return item.path


def search_column(search: Search) -> str:
    """The column of the searched value (its label, else ``scale(path)`` or ``path``)."""
    return _label(search)


def column_names(doc: SweepDocument) -> list[str]:
    """The parameter columns, in order: grid axes, then the family's identity and scalar draws."""
    if doc.search is not None:
        return [search_column(doc.search)]
    names = [_label(a) for a in doc.grid or ()]
    if doc.family is not None:
        names += [FAMILY_SEED, FAMILY_MEMBER] + [_label(d) for d in doc.family.draws if d.perturb is None]
    return names


def _values_type(values: list[Any]) -> str:
    kinds = {"bool" if isinstance(v, bool) else "int" if isinstance(v, int) else
             "float" if isinstance(v, float) else "string" for v in values}
    if kinds <= {"int"}:
        return "int"
    if kinds <= {"int", "float"}:
        return "float"
    if len(kinds) == 1:
        return kinds.pop()
    raise ValueError("values of one type (numbers, strings or booleans)")


def column_types(doc: SweepDocument) -> dict[str, str]:
    """Column -> ``"int"``, ``"float"``, ``"string"`` or ``"bool"`` (the Parquet schema's types)."""
    if doc.search is not None:
        return {search_column(doc.search): "float"}
    types: dict[str, str] = {}
    for a in doc.grid or ():
        types[_label(a)] = _values_type(a.values) if a.values is not None else "float"
    if doc.family is not None:
        types[FAMILY_SEED] = types[FAMILY_MEMBER] = "int"
        for d in doc.family.draws:
            if d.perturb is None:
                types[_label(d)] = "float"
    return types


def _canonical(params: Mapping[str, Any]) -> bytes:
    return json.dumps(dict(params), sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def make_point(params: Mapping[str, Any], root_seed: int = 0) -> Point:
    """The point of ``params``: id = the first 16 hex digits of sha256 of their canonical JSON,
    seed = 63 bits of sha256 of ``root_seed`` and that JSON."""
    key = _canonical(params)
    pid = hashlib.sha256(key).hexdigest()[:16]
    digest = hashlib.sha256(f"seed:{int(root_seed)}:".encode() + key).digest()
    return Point(dict(params), pid, int.from_bytes(digest[:8], "big") >> 1)


def _axis_values(axis: GridAxis) -> list[Any]:
    if axis.values is not None:
        kind = _values_type(axis.values)
        return [float(v) if kind == "float" else v for v in axis.values]
    if axis.scale is not None:
        return [float(v) for v in axis.scale]
    span = axis.linspace or axis.logspace
    assert span is not None  # the schema: one of values, scale, linspace, logspace
    xs = np.linspace(span.start, span.stop, span.num)
    return [float(v) for v in (10.0 ** xs if axis.logspace is not None else xs)]


def _draw_value(draw: Draw, rng: np.random.Generator) -> float:
    bounds = draw.uniform if draw.uniform is not None else draw.loguniform
    assert bounds is not None  # the schema: one of uniform, loguniform (or perturb, drawn elsewhere)
    lo, hi = bounds
    if draw.uniform is not None:
        return float(rng.uniform(lo, hi))
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _member_rngs(seed: int, member: int, n: int) -> list[np.random.Generator]:
    return [np.random.default_rng([int(seed), int(member), i]) for i in range(n)]


def grid_points(sweep: Sweep) -> Iterator[dict[str, Any]]:
    """The parameters of every point of a grid and/or family sweep, grid-major."""
    doc = sweep.doc
    axes = [[(_label(a), v) for v in _axis_values(a)] for a in doc.grid or ()]
    fam = doc.family
    members = range(fam.members) if fam is not None else [None]
    for combo in itertools.product(*axes):
        for member in members:
            params = dict(combo)
            if member is not None and fam is not None:
                params[FAMILY_SEED], params[FAMILY_MEMBER] = fam.seed, member
                rngs = _member_rngs(fam.seed, member, len(fam.draws))
                for d, rng in zip(fam.draws, rngs):
                    if d.perturb is None:
                        params[_label(d)] = _draw_value(d, rng)
            yield params


def first_point(sweep: Sweep) -> dict[str, Any]:
    """The parameters of the sweep's first point (a search's: the bracket's lower end)."""
    s = sweep.doc.search
    if s is not None:
        return {search_column(s): float(s.bracket[0])}
    return next(grid_points(sweep))


def _scaled(value: Any, factor: float) -> Any:
    if isinstance(value, list):
        return [_scaled(v, factor) for v in value]
    return float(value) * factor


def _perturbed(value: Any, draw: Draw, rng: np.random.Generator) -> Any:
    x = np.asarray(value, dtype=float)
    u = rng.uniform(-1.0, 1.0, size=x.shape)
    p = draw.perturb
    assert p is not None  # a perturbing draw
    if p.relative is not None:
        out = x * (1.0 + p.relative * u)
    else:
        assert p.absolute is not None  # the schema: one of relative, absolute
        out = x + p.absolute * u
    return out.tolist() if isinstance(value, list) else float(out)


def apply_point(sweep: Sweep, params: Mapping[str, Any]) -> dict:
    """The plant document of a point: a copy of the sweep's base with the point's values applied."""
    doc, out = sweep.doc, copy.deepcopy(sweep.base)
    items: list[GridAxis | Search] = [doc.search] if doc.search is not None else list(doc.grid or ())
    for item in items:
        parts, v = parse_path(item.path), params[_label(item)]
        set_path(out, parts, _scaled(get_path(out, parts), v) if item.scale is not None else v)
    fam = doc.family
    if fam is not None:
        rngs = _member_rngs(fam.seed, params[FAMILY_MEMBER], len(fam.draws))
        for d, rng in zip(fam.draws, rngs):
            parts = parse_path(d.path)
            if d.perturb is None:
                set_path(out, parts, params[_label(d)])
            else:
                set_path(out, parts, _perturbed(get_path(out, parts), d, rng))
    return out
