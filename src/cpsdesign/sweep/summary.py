"""The summary of a sweep's table: outcomes, the best feasible points and the Pareto front.

A point is *feasible* when its outcome is ``ok`` (designed, and every claim verified). The
objectives are the sweep file's ``summary.objectives`` (default: minimize ``gamma_theta_a`` and
``gamma_r_y`` of the first mode, problems ``eq16-21a`` and ``eq16-21b``). The best points are the
feasible ones sorted by the objectives in order; the Pareto front is the feasible points no other
feasible point dominates (at least as good in every objective, better in one). ``summary.md``
lists them (and, for a fixed-design sweep, the worst members: :func:`worst_members`; its default
objectives are the smallest ``member.far_factor_max`` and ``member.radius_max``); ``pareto.png`` plots
the first two objectives (the third, if any, as colour; an axis
whose positive values span more than two decades is logarithmic).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ..bundle.outpath import translated
from .points import column_types
from .run import SearchResult
from .spec import Objective, Sweep
from .table import read_results

__all__ = ["Summary", "objectives", "pareto_front", "summarize", "worst_members"]


@dataclass(frozen=True)
class Summary:
    """Counts by outcome and exit code, the best feasible points and the Pareto front (records)."""

    points: int
    outcomes: dict[str, int]
    exit_codes: dict[int | None, int]
    objectives: tuple[Objective, ...]
    best: tuple[dict[str, Any], ...]
    front: tuple[dict[str, Any], ...]
    files: tuple[Path, ...]
    worst: tuple[dict[str, Any], ...] = ()


def objectives(sweep: Sweep) -> tuple[Objective, ...]:
    """The sweep's objectives (module docstring for the default)."""
    given = sweep.doc.summary.objectives
    if given:
        return tuple(given)
    if sweep.fixed_design:
        return (Objective(column="member.far_factor_max"), Objective(column="member.radius_max"))
    first = sweep.mode_names[0]
    return (Objective(column=f"gamma_theta_a.{first}"), Objective(column=f"gamma_r_y.{first}"))


def _cost(r: dict, o: Objective) -> float:
    v = r[o.column]
    return v if o.sense == "min" else -v if o.sense == "max" else abs(v - o.target)


def _key(objs: tuple[Objective, ...]) -> Callable[[dict], tuple]:
    return lambda r: tuple(_cost(r, o) for o in objs)


def pareto_front(rows: list[dict], objs: tuple[Objective, ...]) -> list[dict]:
    """The rows no other row dominates in the objectives, sorted by them (module docstring)."""
    key = _key(objs)
    ranked = sorted(rows, key=key)
    front: list[dict] = []
    for r in ranked:
        kr = key(r)
        if not any(all(a <= b for a, b in zip(key(f), kr)) and key(f) != kr for f in front):
            front.append(r)
    return front


def _usable(r: dict, objs: tuple[Objective, ...]) -> bool:
    return r["outcome"] == "ok" and all(isinstance(r.get(o.column), (int, float)) and
                                        math.isfinite(r[o.column]) for o in objs)


def _write(path: Path, write: Callable[[str], object]) -> None:
    with translated(path):
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        try:
            write(tmp)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


def summarize(sweep: Sweep, out: str | Path, search: SearchResult | None = None) -> Summary:
    """Summarize the table in ``out`` and write ``summary.md`` and (two objectives or more and a
    feasible point) ``pareto.png`` there.

    Raises
    ------
    InputError
        An objective names a column the table does not have.
    """
    from ..errors import InputError, Problem

    out = Path(out)
    table = read_results(out)
    rows = [] if table is None else table.drop_columns([c for c in ("claims",) if c in table.column_names]).to_pylist()
    objs = objectives(sweep)
    names = set(table.column_names) if table is not None else set()
    missing = [o.column for o in objs if table is not None and o.column not in names]
    if missing:
        raise InputError([Problem("summary.objectives", "columns of the results table",
                                  ", ".join(missing))], sweep.source)
    feasible = [r for r in rows if _usable(r, objs)]
    best = sorted(feasible, key=_key(objs))[: sweep.doc.summary.best]
    front = pareto_front(feasible, objs)
    worst = worst_members(rows)[: sweep.doc.summary.best] if sweep.fixed_design else []
    files = [out / "summary.md"]
    text = _markdown(sweep, rows, objs, best, front, search) + (_worst_markdown(sweep, rows, worst) if
                                                                 sweep.fixed_design else "")
    _write(files[0], lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    if len(objs) >= 2 and feasible:
        files.append(out / "pareto.png")
        _write(files[1], lambda tmp: _plot(tmp, feasible, front, objs))
    return Summary(len(rows), dict(Counter(r["outcome"] for r in rows)),
                   dict(Counter(r["exit_code"] for r in rows)), objs, tuple(best), tuple(front), tuple(files),
                   tuple(worst))


def _inf(v: Any) -> float:
    return math.inf if v is None else float(v)


def worst_members(rows: list[dict]) -> list[dict]:
    """The members of a fixed-design sweep, worst first: those that could not be evaluated, then those
    with an unstable loop (largest radius first), then by the largest factor between a predicted
    false-alarm rate and alpha (``member.far_factor_max``)."""
    def key(r: dict) -> tuple:
        radius = _inf(r.get("member.radius_max"))
        if r["outcome"] == "error":
            return (0, 0.0, r["point_id"])
        if radius >= 1.0:
            return (1, -radius, r["point_id"])
        return (2, -_inf(r.get("member.far_factor_max")), r["point_id"])
    return sorted(rows, key=key)


def _worst_markdown(sweep: Sweep, rows: list[dict], worst: list[dict]) -> str:
    params = list(column_types(sweep.doc))
    cols = ["point_id", *params, "outcome", "member.radius_max", "member.far_factor_max", "n_failed"]
    ok = sum(r["outcome"] == "ok" for r in rows)
    alpha = next((r["far.alpha"] for r in rows if r.get("far.alpha") is not None), None)
    lines = ["", "## Worst members (the design synthesized at the base plant, evaluated on each)", "",
             f"{ok} of {len(rows)} members pass every claim (every loop stable, every predicted false-alarm rate "
             f"in the nominal alpha's interval, every measured rate consistent with its prediction)"
             + (f"; alpha = {alpha:g}" if alpha is not None else "") + ".", "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_cell(r.get(c)) for c in cols) + " |" for r in worst]
    return "\n".join(lines) + "\n"


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return "" if v is None else str(v)


def _markdown(sweep: Sweep, rows: list[dict], objs, best, front, search: SearchResult | None) -> str:
    params = list(column_types(sweep.doc))
    cols = ["point_id", *params, *[o.column for o in objs]]
    lines = [f"# Sweep {sweep.source}", "", f"base plant file: {sweep.base_source}; {len(rows)} points", ""]
    lines += ["| outcome | exit code | points |", "|---|---|---|"]
    for (outcome, code), n in sorted(Counter((r["outcome"], r["exit_code"]) for r in rows).items(), key=str):
        lines.append(f"| {outcome} | {_cell(code)} | {n} |")
    if search is not None:
        lines += ["", f"search: {search.column} = {search.target:g} in [{search.lower:.9g}, {search.upper:.9g}] "
                  f"(width {search.upper - search.lower:.3g}, {search.rounds} rounds); linear interpolation "
                  f"{search.estimate:.9g}"]
    goal = ", ".join(_goal(o) for o in objs)
    for title, group in ((f"Best feasible points ({goal})", best), (f"Pareto front ({goal})", front)):
        lines += ["", f"## {title}", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        lines += ["| " + " | ".join(_cell(r.get(c)) for c in cols) + " |" for r in group]
    return "\n".join(lines) + "\n"


def _goal(o: Objective) -> str:
    return f"{o.column} nearest {o.target:g}" if o.sense == "target" else f"{o.sense} {o.column}"


def _plot(path: str, rows: list[dict], front: list[dict], objs) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x, y = objs[0].column, objs[1].column
    fig, ax = plt.subplots(figsize=(7, 5), dpi=143)
    colour = [r[objs[2].column] for r in rows] if len(objs) > 2 else None
    fx = sorted(front, key=lambda r: r[x])
    # the front's line and rings under and around the points, so that their colour stays visible
    ax.plot([r[x] for r in fx], [r[y] for r in fx], "r-", lw=1.0, zorder=1, label="Pareto front")
    ax.scatter([r[x] for r in fx], [r[y] for r in fx], s=70, facecolors="none", edgecolors="r", zorder=3)
    sc = ax.scatter([r[x] for r in rows], [r[y] for r in rows], c=colour, s=22, zorder=2, label="feasible points")
    if colour is not None:
        fig.colorbar(sc, ax=ax, label=objs[2].column)
    for set_scale, col in ((ax.set_xscale, x), (ax.set_yscale, y)):
        vals = [r[col] for r in rows]
        if min(vals) > 0 and max(vals) / min(vals) > 100:  # more than two decades: a log axis
            set_scale("log")
    ax.set_xlabel(_goal(objs[0]))
    ax.set_ylabel(_goal(objs[1]))
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)
