"""``cpsdesign verify`` and ``cpsdesign diff``: the design-regression checks, with output for terminals and CI logs."""

from __future__ import annotations

import json
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Iterator, Optional

import typer

from ..plantfile import limits
from .base import command, need_dask, shown_format
from .ci import REPORTS, Format, is_terminal, one_line
from .output import (
    EXIT_CLAIM_FAILED, STDOUT, clean, err, level_of, new_table, out, quiet_option, translate_errors, verbose_option,
)

if TYPE_CHECKING:
    from rich.table import Table


@command()
def verify(
    bundle: Path = typer.Argument(..., help="Bundle directory written by 'cpsdesign synth'.",
                                  show_default=False),
    json_out: Optional[Path] = typer.Option(None, "--json", show_default=False,
                                            help="Also write the claims as JSON to this file ('-': "
                                            "standard output) \\[default: none]."),
    junit_out: Optional[Path] = typer.Option(None, "--junit", show_default=False,
                                             help="Also write the claims as JUnit XML to this file "
                                             "('-': standard output) \\[default: none]."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --json or --junit file (never a "
                               "directory or a special file)."),
    output_format: Optional[Format] = typer.Option(
        None, "--format", show_default=False,
        help="What to print: table (rich tables), plain (a line per failed claim, then '140 passed, 0 failed "
        "in 9.8 s'), json or junit (the report on standard output), github (GitHub Actions annotations) "
        "\\[default: table on a terminal, plain otherwise]."),
    runs: Optional[int] = typer.Option(None, "--runs", min=1, max=limits.MAX_RUNS, show_default=False,
                                       help="Monte Carlo runs per scenario arm \\[default: the plant file's "
                                       "scenarios.runs, else 100]; the false-alarm runs lengthen to keep "
                                       ">= 1e5 samples per detector."),
    seed: int = typer.Option(0, "--seed", help="Seed of every Monte Carlo stream (numpy default_rng)."),
    scenarios: Optional[list[str]] = typer.Option(
        None, "--scenarios", show_default=False,
        help="Monte Carlo suites to run, comma-separated or repeated: far, fault, attack, switch, "
        "traditional, stealthy, moving_target; 'all' or 'none' (structural claims only) \\[default: all]."),
    far_samples: Optional[int] = typer.Option(None, "--far-samples", min=1, show_default=False,
                                              help="Samples per detector of the false-alarm claims (at most 1e9), for rare "
                                              "alarm rates (alpha = 1e-4 needs about 1e7) \\[default: 1e5]."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", show_default=False,
                                            help="Simulate the Monte Carlo batches on the Dask cluster of this "
                                            "scheduler (tcp://host:8786); the claims are the same \\[default: "
                                            "in this process]."),
    workers: Optional[int] = typer.Option(None, "--workers", min=1, show_default=False,
                                          help="Simulate the Monte Carlo batches on a local Dask cluster of N "
                                          "worker processes \\[default: in this process]."),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("each claim's description and the seconds it took"),
) -> None:
    """Re-check every claim of BUNDLE independently; exit 1 if any claim fails.

    Nothing stored is trusted: stability, the Bezout identity, the Kalman DARE and every
    threshold are recomputed from the stored plant and systems; false-alarm rates and the
    scenarios of the plant file (fault, attack, switch, traditional, stealthy; derived from the
    design where the plant file gives none) and, with design.moving_target, the switched loop of
    Theorem th1 are measured by seeded Monte Carlo simulation of
    the stored design and compared with predictions of the paper's theorems (progress on
    stderr). With --json - or --junit - (or --format json|junit) the report goes to standard output
    and the table or lines to standard error. When standard output is not a terminal (a CI log) the
    output is plain lines (--format plain): each failed claim with its comparison and a summary
    line; progress on a stderr that is not a terminal is plain lines as well. With --scheduler or
    --workers the Monte Carlo batches run as Dask tasks (independent seeded batches: the same claims
    as in one process); --far-samples lengthens the false-alarm claims for rare alarm rates.
    """
    from ..bundle.outpath import check_file_target

    level = level_of(quiet, verbose)
    to_stdout = _verify_usage(json_out, junit_out, output_format, scenarios, scheduler, workers, far_samples)
    shown = shown_format(output_format, sys.stderr if to_stdout else sys.stdout)
    files = [t for t in (json_out, junit_out) if t is not None and str(t) != STDOUT]
    with translate_errors():
        for target in files:
            check_file_target(target, force)
        start = time.perf_counter()
        with _executor(scheduler, workers) as executor:
            report = _run_verify(bundle, level, seed=seed, runs=runs, scenarios=scenarios, far_samples=far_samples,
                                 executor=executor)
        elapsed = time.perf_counter() - start
        _write_reports(report, json_out, junit_out, force)
        if output_format in REPORTS:
            to_json = output_format is Format.json
            _write_reports(report, STDOUT if to_json else None, None if to_json else STDOUT, False)
    failed = report.failed
    if report.environment and level >= 0:  # information, not a claim
        typer.echo(one_line("environment differs from the bundle's: " + "; ".join(report.environment)), err=True)
    if shown is not Format.table:
        _print_ci_lines(report, elapsed, level, shown, to_stderr=bool(to_stdout))
        if failed:
            raise typer.Exit(EXIT_CLAIM_FAILED)
        return
    human = err if to_stdout else out
    table = _claims_table(report, bundle, level)
    if table.row_count:
        human.print(table)
    if failed:
        err.print(f"[bold red]{len(failed)} claim(s) failed:[/] " + clean(", ".join(c.id for c in failed)),
                  soft_wrap=True)
        raise typer.Exit(EXIT_CLAIM_FAILED)
    if level >= 0:
        human.print(f"all {len(report.claims)} claims passed")


def _verify_usage(json_out: Optional[Path], junit_out: Optional[Path], output_format: Optional[Format],
                  scenarios: Optional[list[str]], scheduler: Optional[str], workers: Optional[int],
                  far_samples: Optional[int] = None) -> list[str]:
    """verify's option checks before any work (a usage error, exit 2); the options that take standard output."""
    from ..errors import SimulationError
    from ..verification.montecarlo import parse_suites

    to_stdout = [o for o, taken in (("--json", str(json_out) == STDOUT), ("--junit", str(junit_out) == STDOUT),
                                    ("--format", output_format in REPORTS)) if taken]
    if len(to_stdout) > 1:
        raise typer.BadParameter(f"only one of {' and '.join(to_stdout)} can write to standard output",
                                 param_hint=f"'{to_stdout[-1]}'")
    try:
        parse_suites(scenarios)
    except SimulationError as exc:
        raise typer.BadParameter(str(exc), param_hint="--scenarios") from None
    if scheduler and workers:
        raise typer.BadParameter("--workers sizes a local cluster; --scheduler names another",
                                 param_hint="'--workers'")
    if far_samples is not None and far_samples > limits.MAX_FAR_SAMPLES:
        hours = far_samples / limits.FAR_SAMPLES_PER_SECOND / 3600
        raise typer.BadParameter(f"at most {limits.MAX_FAR_SAMPLES:.0e} samples per detector; {far_samples:.3g} would "
                                 f"simulate about {hours:.3g} hours per detector", param_hint="'--far-samples'")
    return to_stdout


def _print_ci_lines(report, elapsed: float, level: int, shown: Format, *, to_stderr: bool) -> None:
    """verify's plain or github lines; with --quiet, a failure's summary on standard error."""
    from . import ci

    lines = (ci.verify_github if shown is Format.github else ci.verify_plain)(report, elapsed, level)
    for line in lines:
        typer.echo(line, err=to_stderr)
    if level < 0 and report.failed and shown is Format.plain:
        typer.echo(ci.verify_summary(report, elapsed), err=True)


def _write_reports(report, json_out: Optional[Path | str], junit_out: Optional[Path | str], force: bool) -> None:
    """verify's --json and --junit: to standard output for '-', else each file written atomically
    (an existing one replaced only with ``force``)."""
    from ..bundle.outpath import replace_file

    for target, text in ((json_out, json.dumps(report.as_dict(), indent=1)), (junit_out, report.as_junit())):
        if target is None:
            continue
        if str(target) == STDOUT:
            typer.echo(text)
        else:
            # replace_file calls the writer before it returns, so the lambda sees this iteration's text.
            replace_file(target, lambda tmp: tmp.write_text(text + "\n", encoding="utf-8"), force=force)


@contextmanager
def _executor(scheduler: Optional[str], workers: Optional[int]) -> Iterator[object]:
    """A Dask executor for verify's Monte Carlo batches (``None`` without --scheduler or --workers)."""
    if not (scheduler or workers):
        yield None
        return
    need_dask()
    from ..sweep import connect

    with connect(scheduler, workers) as client:
        yield client.get_executor(pure=False)


def _run_verify(bundle: Path, level: int, **options):
    """:func:`cpsdesign.verification.pipeline.verify_bundle` with a progress bar on stderr (none with
    --quiet; plain lines when stderr is not a terminal)."""
    from ..verification.pipeline import verify_bundle

    if level < 0:
        return verify_bundle(bundle, **options)
    if not is_terminal(sys.stderr):
        from .ci import ProgressLines

        return verify_bundle(bundle, progress=ProgressLines("verifying", lambda line: typer.echo(line, err=True)),
                             **options)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    columns = (TextColumn("verifying: {task.description}"), BarColumn(),
               TextColumn("{task.percentage:>3.0f}%"), TimeElapsedColumn())
    with Progress(*columns, console=err.console, transient=True, disable=level < 0) as bar:
        task = bar.add_task("structural claims", total=1.0)

        said: list[str] = []

        def progress(message: str, fraction: float | None = None) -> None:
            if fraction is None:
                bar.update(task, description=message)
            else:
                bar.update(task, description=message, completed=fraction)
            if level > 0 and message not in said[-1:]:
                said.append(message)
                err.print(f"verifying: {message}", markup=False, highlight=False)

        return verify_bundle(bundle, progress=progress, **options)


def _claims_table(report, bundle: Path, level: int) -> Table:
    """Every claim (only the failing ones with --quiet; with --verbose each claim's description
    under its id and the seconds it took)."""
    t = new_table(title=f"claims of {clean(str(bundle))} (seed {report.seed}, {report.runs} runs, family level "
                    f"{report.family_level:g})")
    t.add_column("id", overflow="fold")
    for col in ("kind", "claim", "result"):
        t.add_column(col, justify="right" if col == "claim" else "left", no_wrap=True)
    if level > 0:
        t.add_column("s", justify="right", no_wrap=True)
    for c in report.claims:
        if level < 0 and c.passed:
            continue
        row = [clean(c.id) + (f"\n[dim]{clean(c.description)}[/]" if level > 0 else ""), c.kind,
               c.comparison() + (f" {c.unit}" if c.unit else ""),
               "[green]pass[/]" if c.passed else "[bold red]FAIL[/]"]
        t.add_row(*row, *([f"{c.seconds or 0.0:.3f}"] if level > 0 else []))
    return t


@command()
def diff(
    a: Path = typer.Argument(..., help="First bundle directory.", show_default=False),
    b: Path = typer.Argument(..., help="Second bundle directory.", show_default=False),
    rtol: Optional[float] = typer.Option(None, "--rtol", min=0.0, show_default=False,
                                         help="One relative tolerance for every number, matrix and frequency "
                                         "response, overriding each item's own \\[default: each item's "
                                         "tolerance, as the library chooses it]."),
    show_all: bool = typer.Option(False, "--all", help="List every compared item, not only those that "
                                  "moved (as --verbose)."),
    json_out: Optional[Path] = typer.Option(None, "--json", show_default=False,
                                            help="Also write the compared items as JSON to this file ('-': "
                                            "standard output) \\[default: none]."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --json file (never a directory or "
                               "a special file)."),
    output_format: Optional[Format] = typer.Option(
        None, "--format", show_default=False,
        help="What to print: table (a rich table), plain (a line per differing item, then '441 items agree, "
        "0 differ in 0.4 s'), json or junit (the items on standard output), github (GitHub Actions "
        "annotations) \\[default: table on a terminal, plain otherwise]."),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("every compared item, not only those that moved"),
) -> None:
    """Compare bundles A and B claim by claim and by the frequency responses of every stored system.

    Exits 0 when they agree within their tolerances (or --rtol) and 1 otherwise. Bundles of
    different plants are said to be so first; then only their plants are compared. When standard
    output is not a terminal (a CI log) the output is plain lines (--format plain): each differing
    item with A, B, the change and the tolerance, and a summary line.
    """
    from ..bundle.diff import diff_designs
    from ..bundle.io import read
    from ..bundle.outpath import check_file_target

    level = level_of(quiet, verbose)
    if str(json_out) == STDOUT and output_format in REPORTS:
        raise typer.BadParameter("only one of --json and --format can write to standard output",
                                 param_hint="'--format'")
    to_stdout = str(json_out) == STDOUT or output_format in REPORTS
    shown = shown_format(output_format, sys.stderr if to_stdout else sys.stdout)
    with translate_errors():
        if json_out is not None and str(json_out) != STDOUT:
            check_file_target(json_out, force)
        start = time.perf_counter()
        design_a, design_b = read(a), read(b)
        report = diff_designs(design_a, design_b, rtol)
        elapsed = time.perf_counter() - start
        _write_diff_reports(report, a, b, elapsed, json_out, output_format, force)
    if report.environments and level >= 0:  # information, not an item
        typer.echo(one_line("environments differ: " + "; ".join(report.environments)), err=True)
    if report.plants_differ:
        if shown is Format.table:
            err.print("[bold red]the plants differ[/]: the bundles design different plants; "
                      "only the plants are compared", soft_wrap=True)
        else:
            typer.echo("the plants differ: the bundles design different plants; only the plants are compared",
                       err=True)
    if shown is not Format.table:
        _print_diff_lines(report, a, b, elapsed, level, shown, to_stderr=to_stdout)
    else:
        _print_diff_table(report, a, b, level, show_all, to_stderr=to_stdout)
    if not report.agree or report.plants_differ:
        raise typer.Exit(EXIT_CLAIM_FAILED)


def _write_diff_reports(report, a: Path, b: Path, elapsed: float, json_out: Optional[Path],
                        output_format: Optional[Format], force: bool = False) -> None:
    """diff's --json (a file replaced atomically, or standard output for '-') and --format json|junit."""
    from ..bundle.outpath import replace_file
    from . import ci

    if json_out is not None:
        text = json.dumps(ci.diff_dict(report, a, b), indent=1)
        if str(json_out) == STDOUT:
            typer.echo(text)
        else:
            replace_file(json_out, lambda tmp: tmp.write_text(text + "\n", encoding="utf-8"), force=force)
    if output_format is Format.json:
        typer.echo(json.dumps(ci.diff_dict(report, a, b), indent=1))
    elif output_format is Format.junit:
        typer.echo(ci.diff_junit(report, a, b, elapsed))


def _print_diff_lines(report, a: Path, b: Path, elapsed: float, level: int, shown: Format, *,
                      to_stderr: bool) -> None:
    """diff's plain or github lines; with --quiet, a difference's summary on standard error."""
    from . import ci

    if shown is Format.github:
        lines = ci.diff_github(report, elapsed, level)
    else:
        lines = ci.diff_plain(report, a, b, elapsed, level)
    for line in lines:
        typer.echo(line, err=to_stderr)
    if level < 0 and not report.agree and shown is Format.plain:
        typer.echo(ci.diff_summary(report, elapsed), err=True)


def _print_diff_table(report, a: Path, b: Path, level: int, show_all: bool, *, to_stderr: bool) -> None:
    """diff's rich table (the items that moved; every item with --all or --verbose) and its summary."""
    from . import ci

    human = err if to_stderr else out
    rows = report.items if (show_all or level > 0) else report.moved
    if rows and level >= 0:
        t = new_table(title=clean(f"{a} vs {b} ({ci.rtol_text(report)})"))
        t.add_column("path", overflow="fold")
        for col in ("kind", "A", "B", "change", "tolerance"):
            t.add_column(col, justify="right" if col in ("change", "tolerance") else "left")
        for d in rows:
            t.add_row(clean(d.path), d.kind, clean(d.a), clean(d.b),
                      ("[green]" if d.within else "[bold red]") + f"{d.change:.3g}[/]", f"{d.tolerance:.3g}")
        human.print(t)
    if report.plants_differ:
        return
    if not report.agree:
        err.print(f"[bold red]{len(report.moved)} of {len(report.items)} items differ[/] beyond their tolerances "
                  f"({ci.rtol_text(report)})", soft_wrap=True)
    elif level >= 0:
        human.print(f"bundles agree: {len(report.items)} items within their tolerances ({ci.rtol_text(report)})")
