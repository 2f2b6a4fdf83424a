"""``cpsdesign synth``: validate a plant file, design, write the bundle and its summary."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import typer

from .base import command, default_bundle_path
from .ci import is_terminal, one_line
from .output import (
    design_warnings, escape, fmt, level_of, new_table, out, quiet_option, status_spinner, translate_errors,
    verbose_option,
)

if TYPE_CHECKING:
    from rich.table import Table


@command()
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
