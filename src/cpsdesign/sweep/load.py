"""Reading a sweep file: its schema (:mod:`.spec`), then its paths and first point against the base plant file.

Every problem is an :class:`~cpsdesign.errors.InputError` with its YAML path in the sweep file; paths
into the plant file are checked against the base plant file before anything runs.
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from ..errors import InputError, Problem
from ..plantfile import limits, yamlio
from ..plantfile.schema import problems_from_validation, validate_document
from .paths import PathError, get_path, parse_path, set_path
from .points import apply_point, column_names, first_point
from .spec import MAX_POINTS, Sweep, SweepDocument, robust_options

__all__ = ["load_sweep", "parse_sweep"]


def _problems(exc: ValidationError) -> list[Problem]:
    """Problems by YAML path; the cross-field checks (``value_error``) say what they expected."""
    problems = []
    for err, problem in zip(exc.errors(include_url=False), problems_from_validation(exc, None)):
        if err["type"] == "value_error":
            expected, _, found = str(err["ctx"]["error"]).partition("; found ")
            problem = Problem(problem.path, expected, found or problem.found)
        problems.append(problem)
    return problems


def _check_path(problems: list[Problem], where: str, base: dict, path: str, *, leaf_may_be_missing: bool,
                numeric: bool) -> None:
    try:
        parts = parse_path(path)
        value = get_path(base, parts, missing_ok=leaf_may_be_missing)
    except PathError as exc:
        problems.append(Problem(where, "a YAML path in the base plant file", f"'{path}' ({exc})"))
        return
    if numeric and not _is_numeric(value):
        problems.append(Problem(where, "the path of a number or a matrix of numbers in the base plant file",
                                f"'{path}' holding {type(value).__name__}"))


def _is_numeric(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, (int, float)):
        return True
    return isinstance(value, list) and len(value) > 0 and all(_is_numeric(v) for v in value)


def _apply_unset(problems: list[Problem], base: dict, paths: list[str]) -> None:
    for i, path in enumerate(paths):
        try:
            parts = parse_path(path)
            parent = get_path(base, parts[:-1]) if len(parts) > 1 else base
            if not isinstance(parts[-1], str) or not isinstance(parent, dict) or parts[-1] not in parent:
                raise PathError(f"no key '{parts[-1]}' at '{path.rpartition('.')[0] or '<document>'}'")
            del parent[parts[-1]]
        except PathError as exc:
            problems.append(Problem(f"unset[{i}]", "the path of a key in the base plant file", f"'{path}' ({exc})"))


def _apply_set(problems: list[Problem], base: dict, values: dict[str, Any]) -> None:
    for path, value in values.items():
        try:
            set_path(base, parse_path(path), value)
        except PathError as exc:
            problems.append(Problem(f"set.{path}", "a YAML path in the base plant file", str(exc)))


def _check_paths(doc: SweepDocument, base: dict) -> list[Problem]:
    problems: list[Problem] = []
    for i, axis in enumerate(doc.grid or ()):
        _check_path(problems, f"grid[{i}].path", base, axis.path, leaf_may_be_missing=axis.scale is None,
                    numeric=axis.scale is not None)
    for i, draw in enumerate(doc.family.draws if doc.family else ()):
        if doc.fixed_design and not draw.path.startswith("plant."):
            problems.append(Problem(f"family.draws[{i}].path", "a path under plant (a fixed design varies the "
                                    "plant only)", f"'{draw.path}'"))
            continue
        _check_path(problems, f"family.draws[{i}].path", base, draw.path,
                    leaf_may_be_missing=draw.perturb is None, numeric=draw.perturb is not None)
    if doc.search is not None:
        _check_path(problems, "search.path", base, doc.search.path, leaf_may_be_missing=doc.search.scale is None,
                    numeric=doc.search.scale is not None)
    return problems


def _read_yaml(path: Path, what: str) -> Any:
    """The YAML document of ``path``: a regular file (never a FIFO or device) of at most
    :data:`~cpsdesign.plantfile.limits.MAX_PLANT_BYTES`, as ``synth`` reads a plant file."""
    try:
        data = yamlio.read_regular(path, limits.MAX_PLANT_BYTES)
        if len(data) > limits.MAX_PLANT_BYTES:
            raise InputError([Problem("", f"a {what} of at most {limits.MAX_PLANT_BYTES // 2 ** 20} MiB",
                                      "a larger file")], str(path))
        return yamlio.load(yamlio.decode(data))
    except FileNotFoundError:
        raise InputError([Problem("", f"an existing {what}", "no such file")], str(path)) from None
    except yamlio.NotARegularFile as exc:
        raise InputError([Problem("", f"a regular {what}", exc.kind)], str(path)) from None
    except InputError:
        raise
    except OSError as exc:
        raise InputError([Problem("", f"a readable {what}", exc.strerror or str(exc))], str(path)) from None
    except yamlio.EncodingError as exc:
        raise InputError([Problem("", "UTF-8 text", str(exc))], str(path)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise InputError([Problem("", "valid YAML", f"{getattr(exc, 'problem', exc)}{where}")], str(path)) from None


def point_count(doc: SweepDocument) -> int:
    """The number of points of a grid and/or family sweep (1 for a search, whose rounds are bounded
    by ``search.max_rounds``): checked against :data:`~.spec.MAX_POINTS` before anything runs."""
    n = 1
    for a in doc.grid or ():
        span = a.linspace or a.logspace
        n *= len(a.values or a.scale or ()) or (span.num if span is not None else 1)
    return n * (doc.family.members if doc.family is not None else 1)


def parse_sweep(data: Any, source: str = "", root: Path | None = None) -> Sweep:
    """Validate a parsed sweep document; ``base`` is read relative to ``root`` (default: cwd).

    Raises
    ------
    InputError
        One problem per error, by YAML path in the sweep file; the base plant file's own problems
        carry its path as their source.
    """
    if not isinstance(data, dict):
        raise InputError([Problem("", "a mapping with keys base and grid, family or search",
                                  type(data).__name__)], source)
    try:
        doc = SweepDocument.model_validate(data)
    except ValidationError as exc:
        raise InputError(_problems(exc), source) from None
    n = point_count(doc)
    if n > MAX_POINTS:
        raise InputError([Problem("grid" if doc.grid else "family", f"at most {MAX_POINTS:,} points in all (the "
                                  "product of the grid axes' lengths times family.members)", f"{n:.3g} points")],
                         source)
    base_path = (root or Path.cwd()) / doc.base
    base = _read_yaml(base_path, "base plant file")
    if not isinstance(base, dict) or not isinstance(base.get("design"), dict) \
            or not isinstance(base["design"].get("modes"), dict):
        raise InputError([Problem("base", "a plant file with design.modes", f"'{doc.base}'")], source)
    base = copy.deepcopy(base)
    problems: list[Problem] = []
    _apply_unset(problems, base, doc.unset or [])
    _apply_set(problems, base, doc.set or {})
    problems += _check_paths(doc, base)
    if problems:
        raise InputError(problems, source)
    names = column_names(doc)
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError([Problem("", "distinct column labels of the varied values (give a label)",
                                  "the labels " + ", ".join(dup) + " more than once")], source)
    sweep = Sweep(doc, base, source, "", "")
    unknown = _unknown_keys(sweep)
    if unknown:
        raise InputError(unknown, source)
    what = {"base": base, "verify": doc.verify if doc.verify is False else doc.verify.model_dump(),
            "keep": doc.keep.model_dump()}
    if doc.fixed_design:
        what["robust"] = robust_options(doc).model_dump()
    fingerprint = hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode()).hexdigest()
    return Sweep(doc, base, source, str(base_path), fingerprint)


def _where(doc: SweepDocument, plant_path: str) -> str:
    """The sweep-file location of the path that reaches ``plant_path`` (``set`` if none does)."""
    items = [(f"grid[{i}].path", a.path) for i, a in enumerate(doc.grid or ())]
    items += [(f"family.draws[{i}].path", d.path) for i, d in enumerate(doc.family.draws if doc.family else ())]
    items += [("search.path", doc.search.path)] if doc.search is not None else []
    return next((where for where, path in items if path == plant_path or path.startswith(plant_path + ".")), "set")


def _unknown_keys(sweep: Sweep) -> list[Problem]:
    """Keys the plant schema does not know in the first point's plant document (a misspelt last key
    of a path that may add a value the base file leaves to its default: ``design.farr``)."""
    try:
        validate_document(apply_point(sweep, first_point(sweep)))
    except InputError as exc:
        out = []
        for p in exc.problems:
            if p.found.startswith("unknown key '"):
                key = p.found[len("unknown key '"):-1]
                full = f"{p.path}.{key}" if p.path else key
                out.append(Problem(_where(sweep.doc, full), "a path the plant file's schema knows",
                                   f"'{full}' ({p.found} at '{p.path or '<document>'}')"))
        return out
    return []


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (:func:`parse_sweep`; ``base`` relative to the file)."""
    path = Path(path)
    return parse_sweep(_read_yaml(path, "sweep file"), str(path), path.parent)
