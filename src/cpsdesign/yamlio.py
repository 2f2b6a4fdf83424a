"""YAML with the numbers of the YAML 1.2 core schema (the one YAML reader and writer of cpsdesign).

PyYAML resolves plain scalars by YAML 1.1, which reads ``1e-4``, ``1E-4``, ``-.5e3`` and
``+.5`` as *strings* (its float pattern needs a dot before an exponent), ``010`` as the octal
8, ``1:30`` as the sexagesimal 90 and ``1_000.5`` as 1000.5. :class:`Loader` and
:class:`Dumper` replace the integer and float resolvers (and only those) by the YAML 1.2 core
schema's:

- integers ``[-+]?[0-9]+`` (decimal, so ``010`` is 10), ``0o[0-7]+`` and ``0x[0-9a-fA-F]+``;
- floats ``[-+]?(\\.[0-9]+|[0-9]+(\\.[0-9]*)?)([eE][-+]?[0-9]+)?`` (``1e-4``, ``1E-4``,
  ``-.5e3``, ``+2.``, ``6.02e+23``), ``[-+]?\\.(inf|Inf|INF)`` and ``\\.(nan|NaN|NAN)``.

Underscores and sexagesimal digits are not part of YAML 1.2: ``1_000.5`` is the string
``'1_000.5'`` (rejected where a number is required). Booleans and null keep PyYAML's
resolution. ``yaml.SafeLoader`` and ``yaml.SafeDumper`` themselves are not changed.
"""

from __future__ import annotations

import math
import re
from typing import Any

import yaml

__all__ = ["Dumper", "Loader", "dump", "load"]

_INT_TAG = "tag:yaml.org,2002:int"
_FLOAT_TAG = "tag:yaml.org,2002:float"

_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")
_INT_FIRST = "-+0123456789"
_FLOAT_FIRST = "-+.0123456789"


def _core_numbers(cls: type) -> type:
    """Give ``cls`` (a Loader or Dumper subclass) the YAML 1.2 core integer and float resolvers."""
    cls.yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT_TAG, _FLOAT_TAG)]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    # Integers first: the float pattern also matches "10".
    cls.add_implicit_resolver(_INT_TAG, _INT, list(_INT_FIRST))
    cls.add_implicit_resolver(_FLOAT_TAG, _FLOAT, list(_FLOAT_FIRST))
    return cls


def _construct_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    text = loader.construct_scalar(node)
    if text.startswith("0o"):
        return int(text[2:], 8)
    if text.startswith("0x"):
        return int(text[2:], 16)
    return int(text, 10)


def _construct_float(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> float:
    text = loader.construct_scalar(node)
    lowered = text.lower()
    if lowered.endswith(".inf"):
        return -math.inf if text.startswith("-") else math.inf
    if lowered == ".nan":
        return math.nan
    return float(text)


@_core_numbers
class Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with the YAML 1.2 core schema's integers and floats."""


Loader.add_constructor(_INT_TAG, _construct_int)
Loader.add_constructor(_FLOAT_TAG, _construct_float)


@_core_numbers
class Dumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that quotes every string :class:`Loader` would read as a number."""


def load(text: str) -> Any:
    """Parse one YAML document with :class:`Loader` (raises ``yaml.YAMLError`` on bad YAML)."""
    return yaml.load(text, Loader=Loader)  # noqa: S506 -- Loader is a SafeLoader subclass


def dump(data: Any) -> str:
    """Write ``data`` as YAML that :func:`load` reads back to equal values (keys in order)."""
    return yaml.dump(data, Dumper=Dumper, sort_keys=False)
