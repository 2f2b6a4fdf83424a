"""``cpsdesign sweep``: design campaigns on Dask."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Optional

import typer

from .base import command, need_dask
from .output import clean, err, level_of, out, point_exit_code, quiet_option, translate_errors, verbose_option

if TYPE_CHECKING:
    pass


@command()
def sweep(
    sweep_file: Path = typer.Argument(..., help="Sweep file in YAML (reference: docs/sweep.md).", show_default=False),
    output: Path = typer.Option(..., "--output", "-o", show_default=False,
                                help="Results directory: sweep.json, points/*.parquet, summary.md, pareto.png."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", show_default=False,
                                            help="Address of a running Dask scheduler (tcp://host:8786) "
                                            "\\[default: a local cluster]."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, show_default=False,
                                          help="Worker processes of the local cluster \\[default: one per CPU]."),
    resume: bool = typer.Option(False, "--resume", help="Continue the sweep in the results directory: "
                                "points already in its table are skipped."),
    force: bool = typer.Option(False, "--force", help="Replace an existing results directory (never anything else)."),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("every point as it finishes"),
) -> None:
    """Run SWEEP_FILE: synth + verify of every point of a grid, a random plant family or a 1-D search, as Dask tasks.

    Each point's parameters, outcome (its exit code and message), gamma levels, thresholds, claims
    and times go to a Parquet table; a failed point is recorded and the sweep goes on (the command
    exits 0 when the sweep ran). Each point's Monte Carlo seed is derived from its parameters, so
    its result does not depend on the worker or the sweep's size. summary.md lists the best
    feasible points and the Pareto front, pareto.png plots it.
    """
    level = level_of(quiet, verbose)
    if scheduler and workers:
        raise typer.BadParameter("--workers sizes the local cluster; --scheduler names another",
                                 param_hint="'--workers'")
    if resume and force:
        raise typer.BadParameter("--resume and --force exclude each other", param_hint="'--resume'")
    need_dask()
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from ..sweep import load_sweep, run_sweep, summarize

    with translate_errors():
        sw = load_sweep(sweep_file)
        columns = (TextColumn("sweep"), BarColumn(), TextColumn("{task.description}"), TimeElapsedColumn())
        with Progress(*columns, console=err.console, transient=True, disable=level < 0) as bar:
            task = bar.add_task("", total=1.0)

            def progress(message: str, fraction: float | None = None) -> None:
                bar.update(task, completed=fraction or 0.0, description=message.split(" ", 1)[0])
                if level > 0:
                    err.print(clean(message), highlight=False)

            result = run_sweep(sw, output, scheduler=scheduler, workers=workers, resume=resume, force=force,
                               progress=progress, exit_code=point_exit_code)
        summary = summarize(sw, result.out, result.search)
    if level >= 0:
        for line in _sweep_lines(result, summary):
            out.print(clean(line), soft_wrap=True, highlight=False)


def _sweep_lines(result, summary) -> list[str]:
    """What 'sweep' prints: the counts, the search's bracket, the best points and the files."""
    codes = ", ".join(f"{n} with exit code {c}" for c, n in sorted(summary.exit_codes.items(), key=str))
    lines = [f"{result.points} points ({result.evaluated} evaluated, {result.skipped} already in the table, "
             f"{result.failed} failed) in {result.seconds:.1f} s: {codes}"]
    s = result.search
    if s is not None:
        lines.append(f"search: {s.column} = {s.target:g} for a value in [{s.lower:.9g}, {s.upper:.9g}] "
                     f"(interpolated {s.estimate:.9g})")
    cols = [o.column for o in summary.objectives]
    for r in summary.best[:5]:
        lines.append(f"best: point {r['point_id']}: " + ", ".join(f"{c} = {r[c]:.6g}" for c in cols))
    for r in summary.worst[:5]:
        num = ", ".join(f"{c} = {r[c]:.6g}" for c in ("member.radius_max", "member.far_factor_max")
                        if r.get(c) is not None)
        lines.append(f"worst: member {r.get('family.member')} (point {r['point_id']}): {r['outcome']}"
                     + (f", {num}" if num else "") + (f" ({r['message']})" if r["outcome"] == "error" else ""))
    lines.append("written: " + ", ".join(str(f) for f in summary.files) + f" and {result.out / 'points'}")
    return lines
