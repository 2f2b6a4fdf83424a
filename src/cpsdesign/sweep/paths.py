"""YAML paths into a plant document: ``design.modes.nominal.Q_r2.diag[0].num``.

The spelling is that of :func:`cpsdesign.plantfile.schema.yaml_path`: mapping keys joined by ``.``, list
indices in brackets.
"""

from __future__ import annotations

import re
from typing import Any

__all__ = ["PathError", "get_path", "parse_path", "set_path"]

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


class PathError(ValueError):
    """A YAML path that is malformed or does not exist in the document."""


def parse_path(path: str) -> tuple[str | int, ...]:
    """``"a.b[1].c"`` -> ``("a", "b", 1, "c")``.

    Raises
    ------
    PathError
        For an empty path or one that is not keys joined by ``.`` with ``[i]`` indices.
    """
    parts: list[str | int] = []
    pos = 0
    while pos < len(path):
        if path[pos] == "." and parts and pos + 1 < len(path) and path[pos + 1] not in ".[":
            pos += 1
        m = _TOKEN.match(path, pos)
        if m is None or (m.group(1) is not None and parts and path[pos - 1] != "."):
            raise PathError(f"malformed at character {pos + 1}")
        parts.append(m.group(1) if m.group(1) is not None else int(m.group(2)))
        pos = m.end()
    if not parts or isinstance(parts[0], int):
        raise PathError("a path must start with a key")
    return tuple(parts)


def _spell(parts: tuple[str | int, ...]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else ("." if i else "") + p for i, p in enumerate(parts))


def _child(node: Any, part: str | int, parts: tuple[str | int, ...], i: int) -> Any:
    if isinstance(part, int):
        if not isinstance(node, list) or part >= len(node):
            raise PathError(f"no item [{part}] at '{_spell(parts[:i]) or '<document>'}'")
        return node[part]
    if not isinstance(node, dict) or part not in node:
        raise PathError(f"no key '{part}' at '{_spell(parts[:i]) or '<document>'}'")
    return node[part]


def get_path(doc: Any, parts: tuple[str | int, ...], *, missing_ok: bool = False) -> Any:
    """The value at ``parts``; with ``missing_ok``, ``None`` when only the last key is missing
    from an existing mapping (a value the plant file may leave to its default)."""
    node = doc
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if last and missing_ok and isinstance(node, dict) and isinstance(part, str) and part not in node:
            return None
        node = _child(node, part, parts, i)
    return node


def set_path(doc: Any, parts: tuple[str | int, ...], value: Any) -> None:
    """Replace (or add, for a missing last key of an existing mapping) the value at ``parts``."""
    parent = get_path(doc, parts[:-1]) if len(parts) > 1 else doc
    last = parts[-1]
    if isinstance(last, int):
        _child(parent, last, parts, len(parts) - 1)
    elif not isinstance(parent, dict):
        raise PathError(f"'{_spell(parts[:-1])}' is not a mapping")
    parent[last] = value
