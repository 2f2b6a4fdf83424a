"""``cpsdesign report``, ``export`` and ``schema``: documents made from a bundle or the plant file's format."""

from __future__ import annotations

import json
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import typer

from ..plantfile import limits
from .base import command
from .output import (
    EXIT_CLAIM_FAILED, STDOUT, clean, err, escape, level_of, out, quiet_option, status_spinner, translate_errors,
    verbose_option,
)

if TYPE_CHECKING:
    pass


@command()
def report(
    bundle: Path = typer.Argument(..., help="Bundle directory written by 'cpsdesign synth'.",
                                  show_default=False),
    output: Path = typer.Option(..., "--output", "-o", help="Report directory (created if missing).",
                                show_default=False),
    seed: int = typer.Option(0, "--seed", help="Seed of every Monte Carlo stream (claims and figures)."),
    runs: Optional[int] = typer.Option(None, "--runs", min=1, max=limits.MAX_RUNS, show_default=False,
                                       help="Monte Carlo runs per scenario arm \\[default: the plant file's "
                                       "scenarios.runs, else 100]; the figures show the same runs."),
    force: bool = typer.Option(False, "--force",
                               help="Write into an existing non-empty directory that holds no report."),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("every step of the report as it runs"),
) -> None:
    """Report of BUNDLE: report.md and a self-contained report.html.

    Runs every claim of 'cpsdesign verify', draws one figure per scenario suite from the same
    seeded runs and one of the objective systems' singular values (PNG, 1000 px wide, with a PDF
    beside each), and, where the plant file asks for it (report.paper_comparison), the table of
    every number the paper reports beside ours. Only the report's own files are written into
    the directory.
    """
    from ..report.document import make_report

    level = level_of(quiet, verbose)
    with translate_errors():
        with status_spinner(level, "report") as say:
            md, html, failed = make_report(bundle, output, seed=seed, runs=runs, force=force, progress=say)
    if level >= 0:
        out.print(clean(f"report written: {md} and {html}"), soft_wrap=True)
    if failed:
        err.print(f"[bold red]{len(failed)} claim(s) failed[/] (the report shows them): " + clean(", ".join(failed)),
                  soft_wrap=True)
        raise typer.Exit(EXIT_CLAIM_FAILED)


class ExportFormat(str, Enum):
    """File formats of ``cpsdesign export``."""

    mat = "mat"


@command()
def export(
    bundle: Path = typer.Argument(..., help="Bundle directory written by 'cpsdesign synth'.",
                                  show_default=False),
    fmt: ExportFormat = typer.Option(ExportFormat.mat, "--format", "-f",
                                     help="File format: mat (MATLAB/Octave, MATLAB 5 .mat)."),
    output: Optional[Path] = typer.Option(None, "--output", "-o", show_default=False,
                                          help="File to write \\[default: <bundle directory name>.mat]."),
    force: bool = typer.Option(False, "--force", help="Replace an existing file."),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("each step as it runs and the variables written"),
) -> None:
    """Export the design of BUNDLE for MATLAB or Octave (written atomically).

    Every system becomes a struct with A, B, C, D, Ts and the cell arrays InputName and
    OutputName; thresholds and gamma levels are scalars (layout: docs/matlab.md). In
    MATLAB or Octave: s = load('design.mat'); q = s.modes.nominal.Q_uMC;
    ss(q.A, q.B, q.C, q.D, q.Ts).
    """
    from ..bundle import export as exporter
    from ..bundle.io import read

    level = level_of(quiet, verbose)
    target = output if output is not None else Path(f"{bundle.resolve().name}.{fmt.value}")
    with translate_errors():
        with status_spinner(level, "exporting") as say:
            say(f"reading {bundle}")
            d = read(bundle)
            say(f"writing {target}")
            variables = exporter.write_mat(d, target, force=force)
    if level > 0:
        out.print(escape("variables: " + ", ".join(variables)), soft_wrap=True)
    if level >= 0:
        out.print(escape(f"{d.name}: {fmt.value} file written to {target}"), soft_wrap=True)


@command()
def schema(
    output: Optional[Path] = typer.Option(None, "--output", "-o", show_default=False,
                                          help="File to write ('-': standard output) \\[default: -]."),
    force: bool = typer.Option(False, "--force", help="Replace an existing file (never a directory or a "
                               "special file)."),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("the schema's dialect and number of definitions"),
) -> None:
    """Print the JSON Schema of the plant file (for editors: docs/plant-file.md).

    The schema checks the structure (keys, numbers, the forms of an LTI parameter); 'synth'
    also checks the meaning (dimensions, definiteness, stability).
    """
    from ..bundle.export import plant_json_schema
    from ..bundle.outpath import replace_file

    level = level_of(quiet, verbose)
    doc = plant_json_schema()
    text = json.dumps(doc, indent=2) + "\n"
    with translate_errors():
        if output is None or str(output) == STDOUT:
            typer.echo(text, nl=False)
        else:
            replace_file(output, lambda tmp: tmp.write_text(text, encoding="utf-8"), force=force)
    if level > 0:
        err.print(f"JSON Schema {doc['$schema']} with {len(doc['definitions'])} definitions",
                  markup=False, highlight=False)
    if level >= 0 and output is not None and str(output) != STDOUT:
        out.print(escape(f"schema written to {output}"), soft_wrap=True)
