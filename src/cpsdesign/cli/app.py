"""The ``cpsdesign`` command line (typer + rich): one function a command.

With :mod:`cpsdesign.cli.output` (the exit-code table, error translation, lazy rich consoles)
the only module that prints or exits. A command imports the library modules it runs inside its
function: ``synth -q`` loads no rich, and no command but ``synth`` loads cvxpy. Every command
takes ``--quiet`` (only errors and failures) and ``--verbose`` (each step as it runs).
"""

from __future__ import annotations

import inspect
import json
import re
import sys
import time
from contextlib import contextmanager
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator, Optional

import typer

from .. import __version__
from ..plantfile import limits
from ..threads import single_blas_thread
from .ci import REPORTS, Format, is_terminal, one_line
from .output import (  # noqa: F401 -- the exit codes are part of this module's interface
    EPILOG,
    EXIT_CLAIM_FAILED,
    EXIT_CODES,
    EXIT_DESIGN,
    EXIT_INFEASIBLE,
    EXIT_INTERNAL,
    EXIT_INVALID,
    EXIT_IO,
    EXIT_MEANINGS,
    EXIT_OK,
    EXIT_SOLVER,
    STDOUT,
    clean,
    design_warnings,
    err,
    escape,
    fmt,
    level_of,
    new_table,
    out,
    point_exit_code,
    quiet_option,
    status_spinner,
    translate_errors,
    verbose_option,
)

if TYPE_CHECKING:
    from rich.table import Table

app = typer.Typer(
    name="cpsdesign",
    help="Design and certify resilient, fault-tolerant cyber-physical control loops "
    "(the modified CPS configuration of Li, Ding, Zhou, Zhong and Peng).",
    epilog=EPILOG,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _command():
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




@_command()
def synth(
    plant: Path = typer.Argument(..., help="Plant description in YAML (reference: docs/plant-file.md).",
                                 show_default=False),
    output: Path = typer.Option(None, "--output", "-o", show_default=False,
                                help="Bundle directory to write \\[default: bundle-<plant name> in the current directory, "
                                "with characters other than letters, digits, '.', '-' and '_' as '_']."),
    force: bool = typer.Option(False, "--force", help="Replace an existing bundle directory (never anything "
                               "else: a file or a directory holding other files is refused)."),
    quiet: bool = quiet_option(),
    verbose: bool = verbose_option("every design step as it runs and the numerical check of each"),
) -> None:
    """Validate PLANT, design the modified CPS configuration and write a design bundle.

    The bundle is written atomically: a failed or interrupted run leaves nothing behind, and an
    existing bundle is replaced only with --force. The summary has one column per mode.
    """
    from ..bundle import io as bundle
    from ..plantfile.read import load_plant
    from ..synthesis.pipeline import design

    level = level_of(quiet, verbose)
    start = time.perf_counter()
    with translate_errors():
        pf = load_plant(plant)
        target = output if output is not None else default_bundle_path(pf.plant.name)
        bundle.check_target(target, force)
        with design_warnings(level), status_spinner(level, "designing") as say:
            d = design(pf, progress=say)
        bundle.write(d, target, force=force)
    if level >= 0 and is_terminal():
        for table in _synth_tables(d, target, checks=level > 0):
            out.print(table)
    elif level >= 0:
        for line in _synth_lines(d, target, checks=level > 0, elapsed=time.perf_counter() - start):
            typer.echo(line)


def _synth_tables(d, target: Path, *, checks: bool = False) -> list[str | Table]:
    """The summary of ``synth``: where the bundle went, the design-wide numbers, one column per
    mode, and (``checks``) the numerical check of every design step."""
    p = d.plant
    head = new_table()
    head.add_column("design")
    head.add_column("value", justify="right")
    for label, value in _design_rows(d):
        head.add_row(label, value)
    modes = new_table()
    modes.add_column("per mode")
    for name in d.modes:
        modes.add_column(name, justify="right")
    for label, cell in _mode_rows(d):
        modes.add_row(label, *(cell(m) for m in d.modes.values()))
    tables: list[str | Table] = [escape(f"{p.name}: bundle written to {target}"), head, modes]
    if checks:
        t = new_table()
        t.add_column("numerical check of a design step")
        t.add_column("value", justify="right")
        for key, val in d.checks.items():
            t.add_row(key, fmt(val))
        tables.append(t)
    return tables


def _synth_lines(d, target: Path, *, checks: bool, elapsed: float) -> list[str]:
    """The summary of ``synth`` as plain lines (stdout not a terminal): ``label: value`` for the
    design-wide numbers, ``label: mode value; mode value`` per mode, (``checks``) each design step's
    numerical check, and last ``<plant>: bundle written to <target> in <t> s``."""
    lines = [f"{label}: {value}" for label, value in _design_rows(d)]
    lines += [f"{label}: " + "; ".join(f"{name} {cell(m)}" for name, m in d.modes.items())
              for label, cell in _mode_rows(d)]
    if checks:
        lines += [f"numerical check {key}: {fmt(val)}" for key, val in d.checks.items()]
    lines.append(f"{d.plant.name}: bundle written to {target} in {elapsed:.1f} s")
    return [one_line(line) for line in lines]


def _design_rows(d) -> list[tuple[str, str]]:
    """(label, value) of the design-wide numbers of the ``synth`` summary."""
    p = d.plant
    return [("n_x, n_u, n_y", f"{p.n_x}, {p.n_u}, {p.n_y}"),
            ("dt (s)", fmt(p.dt) + ("" if p.continuous is None else f" (sampled: {p.continuous.method})")),
            ("fault threshold (chi2)", fmt(d.fault_detector.threshold)),
            ("traditional: min_Q gamma", fmt(d.traditional.gamma))]


def _mode_rows(d) -> list[tuple[str, Callable]]:
    """(row label, cell of a mode) of the per-mode summary."""
    conventions = sorted({m.switch_off.threshold.convention for m in d.modes.values()})
    chosen = " (chosen)" if d.plant_file.design.switch_off.horizon is None else ""

    def stealthy(which: str) -> Callable:
        return lambda m: "-" if getattr(m, which) is None else fmt(getattr(m, which).threshold)

    return [
        ("synthesized", lambda m: ", ".join(q for q, o in m.origin.items() if o == "synthesized") or "-"),
        ("gamma_theta_a (55)", lambda m: fmt(m.gamma_theta_a)),
        ("gamma_r_y (56)", lambda m: fmt(m.gamma_r_y)),
        ("attack threshold (chi2)", lambda m: fmt(m.attack.threshold)),
        (f"switch-off horizon{chosen}", lambda m: str(m.switch_off.bounds.horizon)),
        ("switch-off L_l", lambda m: fmt(m.switch_off.bounds.L_l)),
        ("switch-off L_u", lambda m: fmt(m.switch_off.bounds.L_u)),
        (f"switch-off rho^2 threshold ({', '.join(conventions)})",
         lambda m: fmt(m.switch_off.threshold.r2_threshold)),
        ("stealthy threshold (chi2)", stealthy("stealthy_additive")),
        ("stealthy threshold (GLR)", stealthy("stealthy_multiplicative")),
    ]


@_command()
def verify(
    bundle: Path = typer.Argument(..., help="Bundle directory written by 'cpsdesign synth'.",
                                  show_default=False),
    json_out: Optional[Path] = typer.Option(None, "--json", show_default=False,
                                            help="Also write the claims as JSON to this file ('-': "
                                            "standard output) \\[default: none]."),
    junit_out: Optional[Path] = typer.Option(None, "--junit", show_default=False,
                                             help="Also write the claims as JUnit XML to this file "
                                             "('-': standard output) \\[default: none]."),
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
                                              help="Samples per detector of the false-alarm claims, for rare "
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
    line; progress on a stderr that is not a terminal is plain lines as well. With --scheduler or --workers the Monte Carlo batches run as Dask tasks (independent
    seeded batches: the same claims as in one process); --far-samples lengthens the false-alarm claims
    for rare alarm rates.
    """
    from ..bundle.outpath import check_file_target
    from ..errors import SimulationError
    from ..verification.montecarlo import parse_suites

    level = level_of(quiet, verbose)
    to_stdout = [o for o, taken in (("--json", str(json_out) == STDOUT), ("--junit", str(junit_out) == STDOUT),
                                    ("--format", output_format in REPORTS)) if taken]
    if len(to_stdout) > 1:
        raise typer.BadParameter(f"only one of {' and '.join(to_stdout)} can write to standard output",
                                 param_hint=f"'{to_stdout[-1]}'")
    human_stream = sys.stderr if to_stdout else sys.stdout
    shown = _shown_format(output_format, human_stream)
    try:
        parse_suites(scenarios)
    except SimulationError as exc:
        raise typer.BadParameter(str(exc), param_hint="--scenarios") from None
    if scheduler and workers:
        raise typer.BadParameter("--workers sizes a local cluster; --scheduler names another", param_hint="'--workers'")
    files = [t for t in (json_out, junit_out) if t is not None and str(t) != STDOUT]
    with translate_errors():
        for target in files:
            check_file_target(target)
        start = time.perf_counter()
        with _executor(scheduler, workers) as executor:
            report = _run_verify(bundle, level, seed=seed, runs=runs, scenarios=scenarios, far_samples=far_samples,
                                 executor=executor)
        elapsed = time.perf_counter() - start
        _write_reports(report, json_out, junit_out)
        if output_format in REPORTS:
            _write_reports(report, *((STDOUT, None) if output_format is Format.json else (None, STDOUT)))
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


def _shown_format(output_format: Optional[Format], stream) -> Format:
    """What verify and diff print for people: --format table, plain or github as given; else (no
    --format, or json/junit, which take standard output) table when ``stream`` is a terminal, else plain."""
    if output_format is not None and output_format not in REPORTS:
        return output_format
    return Format.table if is_terminal(stream) else Format.plain


def _print_ci_lines(report, elapsed: float, level: int, shown: Format, *, to_stderr: bool) -> None:
    """verify's plain or github lines; with --quiet, a failure's summary on standard error."""
    from . import ci

    lines = (ci.verify_github if shown is Format.github else ci.verify_plain)(report, elapsed, level)
    for line in lines:
        typer.echo(line, err=to_stderr)
    if level < 0 and report.failed and shown is Format.plain:
        typer.echo(ci.verify_summary(report, elapsed), err=True)


def _write_reports(report, json_out: Optional[Path], junit_out: Optional[Path]) -> None:
    """verify's --json and --junit: to standard output for '-', else each file replaced atomically."""
    from ..bundle.outpath import replace_file

    for target, text in ((json_out, json.dumps(report.as_dict(), indent=1)), (junit_out, report.as_junit())):
        if target is None:
            continue
        if str(target) == STDOUT:
            typer.echo(text)
        else:
            replace_file(target, lambda tmp, text=text: tmp.write_text(text + "\n", encoding="utf-8"), force=True)


@contextmanager
def _executor(scheduler: Optional[str], workers: Optional[int]) -> Iterator[object]:
    """A Dask executor for verify's Monte Carlo batches (``None`` without --scheduler or --workers)."""
    if not (scheduler or workers):
        yield None
        return
    _need_dask()
    from ..sweep import connect

    with connect(scheduler, workers) as client:
        yield client.get_executor(pure=False)


def _need_dask() -> None:
    """Exit 2 with the install command when dask[distributed] or pyarrow is missing."""
    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401
    except ImportError as exc:
        err.print(f"[bold red]error:[/] this needs dask[distributed] and pyarrow ({clean(str(exc))}); "
                  "install them with: pip install 'cpsdesign[sweep]'", soft_wrap=True)
        raise typer.Exit(EXIT_INVALID) from None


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

        def progress(message: str, fraction: float | None) -> None:
            bar.update(task, description=message, **({} if fraction is None else {"completed": fraction}))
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


@_command()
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
    shown = _shown_format(output_format, sys.stderr if to_stdout else sys.stdout)
    with translate_errors():
        if json_out is not None and str(json_out) != STDOUT:
            check_file_target(json_out)
        start = time.perf_counter()
        design_a, design_b = read(a), read(b)
        report = diff_designs(design_a, design_b, rtol)
        elapsed = time.perf_counter() - start
        _write_diff_reports(report, a, b, elapsed, json_out, output_format)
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
                        output_format: Optional[Format]) -> None:
    """diff's --json (a file replaced atomically, or standard output for '-') and --format json|junit."""
    from ..bundle.outpath import replace_file
    from . import ci

    if json_out is not None:
        text = json.dumps(ci.diff_dict(report, a, b), indent=1)
        if str(json_out) == STDOUT:
            typer.echo(text)
        else:
            replace_file(json_out, lambda tmp: tmp.write_text(text + "\n", encoding="utf-8"), force=True)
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


@_command()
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


@_command()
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


@_command()
def schema(
    output: Optional[Path] = typer.Option(None, "--output", "-o", show_default=False,
                                          help="File to write, replaced if it exists ('-': standard output) "
                                          "\\[default: -]."),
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
            replace_file(output, lambda tmp: tmp.write_text(text, encoding="utf-8"), force=True)
    if level > 0:
        err.print(f"JSON Schema {doc['$schema']} with {len(doc['definitions'])} definitions",
                  markup=False, highlight=False)
    if level >= 0 and output is not None and str(output) != STDOUT:
        out.print(escape(f"schema written to {output}"), soft_wrap=True)


@_command()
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
        raise typer.BadParameter("--workers sizes the local cluster; --scheduler names another", param_hint="'--workers'")
    if resume and force:
        raise typer.BadParameter("--resume and --force exclude each other", param_hint="'--resume'")
    _need_dask()
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..sweep import load_sweep, run_sweep, summarize

    with translate_errors():
        sw = load_sweep(sweep_file)
        columns = (TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
        with Progress(*columns, console=err.console, transient=True, disable=level < 0) as bar:
            task = bar.add_task("points", total=None)

            def progress(done: int, total: int, message: str) -> None:
                bar.update(task, completed=done, total=total)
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


def main() -> None:
    """Console-script entry point (one BLAS thread unless the environment sets one: :mod:`cpsdesign.threads`)."""
    single_blas_thread()
    app(prog_name="cpsdesign")


if __name__ == "__main__":
    sys.exit(main())
