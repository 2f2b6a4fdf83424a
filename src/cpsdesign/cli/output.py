"""The command line's output: the exit-code table, library errors translated to it, and rich.

:data:`EXIT_MEANINGS` is the one table of exit codes (the help's epilog; README.md shows it);
library exceptions map to them by :data:`EXIT_CODES` (:func:`translate_errors` prints each as one
line). rich is imported when something is printed (:class:`LazyConsole`), so ``synth -q`` loads
none. With :mod:`cpsdesign.cli.app` the only module that prints or exits.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from typing import TYPE_CHECKING, Iterator

import typer

from ..errors import (
    BundleError, CpsDesignError, DesignError, InfeasibleError, InputError, OutputError, OutputExistsError, SolverError,
)
from ..progress import Progress
from .ci import is_terminal, one_line

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

#: Exit codes of every command.
EXIT_OK = 0
EXIT_CLAIM_FAILED = 1
EXIT_INVALID = 2
EXIT_DESIGN = 3
EXIT_SOLVER = 4
EXIT_INFEASIBLE = 5
EXIT_INTERNAL = 70
EXIT_IO = 74

#: The one table of exit codes: code -> meaning (the help's epilog; README.md shows the same table).
EXIT_MEANINGS: dict[int, str] = {
    EXIT_OK: "success",
    EXIT_CLAIM_FAILED: "verify: a claim failed; diff: the bundles differ; report: written, and a claim failed",
    EXIT_INVALID: "invalid input, bundle or usage (including an existing output without --force, or one "
                  "--force does not replace)",
    EXIT_DESIGN: "a design step failed its numerical check",
    EXIT_SOLVER: "the SDP solver did not reach an optimal solution",
    EXIT_INFEASIBLE: "a requested performance level is infeasible",
    EXIT_INTERNAL: "internal error (a bug; CPSDESIGN_DEBUG=1 shows the traceback)",
    EXIT_IO: "the output could not be written (permission denied, read-only, a parent that is a file, disk full)",
}

#: Library exceptions -> exit codes.
EXIT_CODES: dict[type[CpsDesignError], int] = {
    InputError: EXIT_INVALID,
    BundleError: EXIT_INVALID,
    OutputExistsError: EXIT_INVALID,
    OutputError: EXIT_IO,
    DesignError: EXIT_DESIGN,
    SolverError: EXIT_SOLVER,
    InfeasibleError: EXIT_INFEASIBLE,
}

EPILOG = "Exit codes: " + "; ".join(f"{code} {text}" for code, text in EXIT_MEANINGS.items()) + "."

#: The file name that means standard output (``--json -``, ``--junit -``).
STDOUT = "-"


class LazyConsole:
    """A ``rich.console.Console`` created (and rich imported) on first use."""

    def __init__(self, stderr: bool) -> None:
        self._stderr = stderr
        self._console: Console | None = None

    @property
    def console(self) -> Console:
        """The ``rich.console.Console`` itself (for rich objects that take one)."""
        if self._console is None:
            from rich.console import Console

            self._console = Console(stderr=self._stderr)
        return self._console

    def __getattr__(self, name: str):
        return getattr(self.console, name)


out = LazyConsole(stderr=False)
err = LazyConsole(stderr=True)


def escape(text: str) -> str:
    """``rich.markup.escape`` (rich imported on first use)."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


def new_table(**kwargs) -> Table:
    from rich.table import Table

    return Table(**kwargs)


#: Longest text echoed in one message (longer text from the input is cut with an ellipsis).
MAX_ECHO = 2000
_CONTROL = {c: f"\\x{c:02x}" for c in (*range(0x20), *range(0x7f, 0xa0))}


def clean(text: str) -> str:
    """``text`` safe to print with rich markup on: control characters shown as ``\\xNN`` (no terminal
    escapes from the input), cut to :data:`MAX_ECHO` characters with an ellipsis, markup escaped."""
    text = str(text).translate(_CONTROL)
    if len(text) > MAX_ECHO:
        text = text[:MAX_ECHO] + f"… ({len(text) - MAX_ECHO} more characters)"
    return escape(text)


def exit_code(exc: CpsDesignError) -> int:
    """The exit code of a library error (its nearest class in :data:`EXIT_CODES`)."""
    return next((EXIT_CODES[c] for c in type(exc).__mro__ if c in EXIT_CODES), EXIT_DESIGN)


def point_exit_code(error: type | None, passed: bool | None) -> int:
    """The exit code recorded for a sweep point: what 'synth' + 'verify' of it would have exited with."""
    if error is None:
        return EXIT_CLAIM_FAILED if passed is False else EXIT_OK
    if not issubclass(error, CpsDesignError):
        return EXIT_INTERNAL
    return next((EXIT_CODES[c] for c in error.__mro__ if c in EXIT_CODES), EXIT_DESIGN)


@contextmanager
def translate_errors() -> Iterator[None]:
    """Print library errors one line each (no traceback) and exit with the table's code."""
    try:
        yield
    except InputError as exc:
        prefix = f"{exc.source}: " if exc.source else ""
        for problem in exc.problems:
            err.print(f"[bold red]error:[/] {clean(prefix + str(problem))}", markup=True, highlight=False,
                      soft_wrap=True)
        raise typer.Exit(EXIT_INVALID) from None
    except CpsDesignError as exc:
        err.print(f"[bold red]error:[/] {clean(str(exc))}", markup=True, highlight=False, soft_wrap=True)
        raise typer.Exit(exit_code(exc)) from None
    except (typer.Exit, typer.Abort, typer.BadParameter):
        raise
    except Exception as exc:  # noqa: BLE001 -- the last line of defence of the command line
        if os.environ.get("CPSDESIGN_DEBUG"):
            raise
        err.print(f"[bold red]internal error:[/] {type(exc).__name__}: {clean(str(exc))} -- this is a bug in "
                  "cpsdesign; please report it (CPSDESIGN_DEBUG=1 shows the traceback)",
                  markup=True, highlight=False, soft_wrap=True)
        raise typer.Exit(EXIT_INTERNAL) from None


def fmt(x: float) -> str:
    return f"{x:.6g}"


def quiet_option():
    return typer.Option(False, "--quiet", "-q",
                        help="Print only errors and failures (no tables, no progress).")


def verbose_option(more: str):
    return typer.Option(False, "--verbose", "-v", help=f"Print more: {more}.")


def level_of(quiet: bool, verbose: bool) -> int:
    """-1 for --quiet, 1 for --verbose, 0 otherwise; both together are a usage error (exit 2)."""
    if quiet and verbose:
        raise typer.BadParameter("--quiet and --verbose exclude each other", param_hint="'--quiet'")
    return -1 if quiet else (1 if verbose else 0)


@contextmanager
def status_spinner(level: int, what: str) -> Iterator[Progress]:
    """A spinner on stderr (none with --quiet); the returned ``say(msg)`` (a
    :class:`~cpsdesign.progress.Progress`; a fraction, if given, is not shown) updates it and, with
    --verbose, also prints ``msg`` as a line of its own. When stderr is not a terminal (a CI log),
    each ``msg`` is a plain line ``what: msg`` instead of a redrawn spinner."""
    if level < 0:
        yield lambda _msg, _fraction=None: None
        return
    if not is_terminal(sys.stderr):
        yield lambda msg, _fraction=None: typer.echo(f"{what}: {one_line(msg)}", err=True)
        return
    with err.status(what, spinner="dots") as status:
        def say(msg: str, _fraction: float | None = None) -> None:
            status.update(f"{what}: {msg}")
            if level > 0:
                err.print(f"{what}: {msg}", markup=False, highlight=False)
        yield say


@contextmanager
def design_warnings(level: int) -> Iterator[None]:
    """Print each :class:`~cpsdesign.errors.DesignWarning` issued in the block as one line ``warning: ...`` on
    stderr when the block ends, also when it fails (none with --quiet); other warnings pass through."""
    import warnings

    from ..errors import DesignWarning

    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", DesignWarning)
            yield
    finally:
        for w in caught:
            if not issubclass(w.category, DesignWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            elif level >= 0:
                err.print(f"[bold yellow]warning:[/] {clean(str(w.message))}", markup=True, highlight=False,
                          soft_wrap=True)
