"""The command line's application object and what its commands share."""

from __future__ import annotations

import inspect
import re
from pathlib import Path
from typing import Optional

import typer

from .. import __version__
from .ci import REPORTS, Format, is_terminal
from .output import EPILOG, EXIT_INVALID, EXIT_OK, clean, err

__all__ = ["app", "command", "default_bundle_path", "need_dask", "shown_format"]

app = typer.Typer(
    name="cpsdesign",
    help="Design and certify resilient, fault-tolerant cyber-physical control loops "
    "(the modified CPS configuration of Li, Ding, Zhou, Zhong and Peng).",
    epilog=EPILOG,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def command():
    """``app.command`` with the docstring's paragraphs unwrapped for the help (rich keeps its line breaks)."""
    def register(fn):
        text = inspect.cleandoc(fn.__doc__ or "")
        paragraphs = [" ".join(part.split()) for part in text.split("\n\n")]
        return app.command(help="\n\n".join(paragraphs))(fn)
    return register


def default_bundle_path(name: str) -> Path:
    """``bundle-<name>`` in the current directory: a plant name is text, not a path (``/`` or a
    leading ``..`` would write elsewhere), so every other character becomes ``_``."""
    return Path("bundle-" + re.sub(r"[^A-Za-z0-9._-]", "_", name).replace("..", "__"))


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"cpsdesign {__version__}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_show_version, is_eager=True,
                                 help="Print 'cpsdesign <version>' and exit."),
) -> None:
    """Design and certify resilient, fault-tolerant cyber-physical control loops."""


def shown_format(output_format: Optional[Format], stream) -> Format:
    """What verify and diff print for people: --format table, plain or github as given; else (no
    --format, or json/junit, which take standard output) table when ``stream`` is a terminal, else plain."""
    if output_format is not None and output_format not in REPORTS:
        return output_format
    return Format.table if is_terminal(stream) else Format.plain


def need_dask() -> None:
    """Exit 2 with the install command when dask[distributed] or pyarrow is missing."""
    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as exc:
        err.print(f"[bold red]error:[/] this needs dask[distributed] and pyarrow ({clean(str(exc))}); "
                  "install them with: pip install 'cpsdesign[sweep]'", soft_wrap=True)
        raise typer.Exit(EXIT_INVALID) from None
