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

:class:`Loader` also refuses what a hostile document could do to the reader (each a
``yaml.MarkedYAMLError`` carrying the line and column): a key repeated in one mapping (YAML
requires unique keys; PyYAML keeps the last one silently), nesting deeper than
:data:`MAX_DEPTH` levels (PyYAML's composer recurses once per level), a document whose aliases
expand to more than :data:`MAX_NODES` nodes ("billion laughs") and a recursive alias. Integers
of more than :data:`MAX_INT_DIGITS` digits are refused too. :func:`decode` turns bytes into text
and names the line and column of the first byte that is not UTF-8.
"""

from __future__ import annotations

import math
import os
import re
import stat
from typing import Any, TypeVar

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

__all__ = ["Dumper", "EncodingError", "Loader", "MAX_DEPTH", "MAX_INT_DIGITS", "MAX_NODES", "NotARegularFile",
           "decode", "dump", "load", "read_regular"]

_INT_TAG = "tag:yaml.org,2002:int"
_FLOAT_TAG = "tag:yaml.org,2002:float"

_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")
_INT_FIRST = "-+0123456789"
_MERGE_TAG = "tag:yaml.org,2002:merge"

#: Deepest nesting of collections read (a plant file needs about 10 levels).
MAX_DEPTH = 64
#: Most nodes a document may hold with every alias expanded (a plant file of 100 states holds
#: about 10^5).
MAX_NODES = 1_000_000
#: Most digits of an integer (Python refuses to convert beyond 4300; no plant number needs 20).
MAX_INT_DIGITS = 100
_FLOAT_FIRST = "-+.0123456789"
#: A Loader or Dumper class (yaml has no annotations: ``type[Any]``).
_Cls = TypeVar("_Cls", bound="type[Any]")


def _core_numbers(cls: _Cls) -> _Cls:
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
    if len(text) > MAX_INT_DIGITS:
        raise ConstructorError(None, None, f"an integer of {len(text)} digits (at most {MAX_INT_DIGITS} are read)",
                               node.start_mark)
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


def _children(node: Node) -> list[Node]:
    if isinstance(node, SequenceNode):
        return list(node.value)
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _where(mark) -> str:
    return f"line {mark.line + 1}, column {mark.column + 1}"


@_core_numbers
class Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with the YAML 1.2 core schema's integers and floats, unique keys and
    bounded depth and alias expansion (module docstring)."""

    def __init__(self, stream) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        """Compose one node, refusing nesting deeper than :data:`MAX_DEPTH` before it recurses."""
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise ComposerError(None, None, f"collections nested deeper than {MAX_DEPTH} levels",
                                    self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def compose_document(self):
        """Compose the document and check its size and depth with every alias expanded."""
        node = super().compose_document()
        if node is not None:
            _expanded_size(node, 1, {}, set())
        return node

    def construct_mapping(self, node, deep=False):
        """A mapping whose keys are unique (merge keys ``<<`` may be overridden, as YAML allows)."""
        if isinstance(node, MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, ScalarNode) or key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)  # a scalar: hashable
                first = seen.setdefault(key, key_node.start_mark)
                if first is not key_node.start_mark:
                    raise ConstructorError("while reading a mapping", node.start_mark,
                                           f"the key {key!r} a second time (first at {_where(first)}; "
                                           "keys must be unique)", key_node.start_mark)
        return super().construct_mapping(node, deep=deep)


def _expanded_size(node: Node, depth: int, memo: dict[int, tuple[int, int]], path: set[int]) -> tuple[int, int]:
    """``(nodes, height)`` of ``node`` with aliases expanded; raises on a recursive alias, depth
    beyond :data:`MAX_DEPTH` or more than :data:`MAX_NODES` nodes (the recursion is at most
    :data:`MAX_DEPTH` deep: it stops there)."""
    key = id(node)
    if key in path:
        raise ComposerError(None, None, "a recursive alias (a collection that contains itself)", node.start_mark)
    if key not in memo:
        if depth > MAX_DEPTH:
            raise ComposerError(None, None, f"collections nested deeper than {MAX_DEPTH} levels (with "
                                "aliases expanded)", node.start_mark)
        path.add(key)
        size, height = 1, 0
        for child in _children(node):
            n, h = _expanded_size(child, depth + 1, memo, path)
            size, height = size + n, max(height, h)
            if size > MAX_NODES:
                raise ComposerError(None, None, f"aliases that expand to more than {MAX_NODES} nodes",
                                    node.start_mark)
        path.discard(key)
        memo[key] = (size, height + 1)
    size, height = memo[key]
    if depth + height - 1 > MAX_DEPTH:
        raise ComposerError(None, None, f"collections nested deeper than {MAX_DEPTH} levels (with aliases "
                            "expanded)", node.start_mark)
    return memo[key]


Loader.add_constructor(_INT_TAG, _construct_int)
Loader.add_constructor(_FLOAT_TAG, _construct_float)


@_core_numbers
class Dumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that quotes every string :class:`Loader` would read as a number."""


class EncodingError(ValueError):
    """Bytes that are not UTF-8; ``line`` and ``column`` (from 1) locate the first bad byte."""

    def __init__(self, byte: int, line: int, column: int):
        self.byte, self.line, self.column = byte, line, column
        super().__init__(f"byte 0x{byte:02x} (not UTF-8) at line {line}, column {column}")


class NotARegularFile(OSError):
    """A path to read that is a directory, FIFO, socket or device; ``kind`` says which."""

    def __init__(self, kind: str):
        self.kind = kind
        super().__init__(kind)


def read_regular(path: str | os.PathLike, limit: int) -> bytes:
    """The first ``limit + 1`` bytes of the regular file ``path`` (more than ``limit`` means too large).

    A FIFO or device is refused from ``os.stat`` before it is opened (opening a FIFO blocks until a
    writer comes; ``/dev/zero`` never ends), and checked again on the descriptor, which is opened
    without blocking.

    Raises
    ------
    NotARegularFile
        ``path`` is a directory or a special file.
    OSError
        ``path`` is missing (``FileNotFoundError``) or cannot be read.
    """
    def kind(mode: int) -> str | None:
        if stat.S_ISREG(mode):
            return None
        return "a directory" if stat.S_ISDIR(mode) else "a special file (FIFO, socket or device)"

    found = kind(os.stat(path).st_mode)
    if found:
        raise NotARegularFile(found)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as f:
        found = kind(os.fstat(fd).st_mode)
        if found:
            raise NotARegularFile(found)
        return f.read(limit + 1)


def decode(data: bytes) -> str:
    """``data`` as UTF-8 text (a leading byte-order mark dropped).

    Raises
    ------
    EncodingError
        At the first byte that is not UTF-8.
    """
    bom = b"\xef\xbb\xbf"
    body = data[len(bom):] if data.startswith(bom) else data
    try:
        return body.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = body[:exc.start].decode("utf-8")  # valid up to the bad byte
        line = before.count("\n") + 1
        column = len(before) - (before.rfind("\n") + 1) + 1
        raise EncodingError(body[exc.start], line, column) from None


def load(text: str) -> Any:
    """Parse one YAML document with :class:`Loader` (raises ``yaml.YAMLError`` on bad YAML)."""
    return yaml.load(text, Loader=Loader)  # noqa: S506 -- Loader is a SafeLoader subclass


def dump(data: Any) -> str:
    """Write ``data`` as YAML that :func:`load` reads back to equal values (keys in order)."""
    return yaml.dump(data, Dumper=Dumper, sort_keys=False)
