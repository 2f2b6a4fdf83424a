"""The one progress callback of the library: ``progress(message, fraction)``, called as long work goes on.

Every long-running function (:func:`cpsdesign.design`, :func:`cpsdesign.verify`,
:func:`cpsdesign.sweep.run_sweep`) takes an optional ``progress`` of this shape: ``message`` says what
runs now, ``fraction`` (in ``[0, 1]``, or ``None`` where the share of the work is unknown) how much of
it is done. The library never prints; the command line draws these calls as a bar or as log lines.
"""

from __future__ import annotations

from typing import Protocol

__all__ = ["Progress", "silent"]


class Progress(Protocol):
    """``progress(message, fraction=None)``: what runs now and, if known, the share of the work done."""

    def __call__(self, message: str, fraction: float | None = None, /) -> None: ...


def silent(message: str, fraction: float | None = None, /) -> None:
    """The :class:`Progress` that reports nothing (where a caller gives none)."""
