"""Output made for CI logs: plain lines, GitHub Actions workflow commands, a diff as JSON or JUnit.

Pure text: every function returns strings and prints nothing (:mod:`cpsdesign.cli.app` prints
them). ``plain`` is one line per failed claim or differing item with its comparison, then one
summary line in pytest's manner (``140 passed, 0 failed in 9.8 s``); ``github`` is the same as
workflow commands (``::error title=...::message`` per failure, ``::notice`` for the summary:
https://docs.github.com/actions/reference/workflow-commands-for-github-actions).
"""

from __future__ import annotations

import math
import sys
from enum import Enum
from typing import Any, TextIO


class Format(str, Enum):
    """``--format`` of ``verify`` and ``diff``."""

    table = "table"
    plain = "plain"
    json = "json"
    junit = "junit"
    github = "github"


#: Formats that are a report on standard output (the human output then goes to standard error).
REPORTS = (Format.json, Format.junit)


def is_terminal(stream: TextIO | None = None) -> bool:
    """Whether ``stream`` (standard output by default) is a terminal."""
    stream = sys.stdout if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed file
        return False


def one_line(text: str) -> str:
    """``text`` on one line (line breaks and tabs as spaces): a plain line is one item."""
    return " ".join(str(text).split())


def seconds(t: float) -> str:
    return f"{t:.1f} s"


# --------------------------------------------------------------------------- verify


def claim_comparison(c) -> str:
    return c.comparison() + (f" {c.unit}" if c.unit else "")


def claim_line(c, *, verbose: bool = False) -> str:
    """``FAILED <id> (<kind>): <value> <relation> <bound>`` (``passed`` for a passing claim);
    ``verbose`` adds the description and the seconds it took."""
    line = f"{'passed' if c.passed else 'FAILED'} {c.id} ({c.kind}): {claim_comparison(c)}"
    if verbose:
        line += f" -- {c.description} ({c.seconds or 0.0:.3f} s)"
    return one_line(line)


def verify_header(report) -> str:
    return one_line(f"verify {report.bundle}: seed {report.seed}, {report.runs} runs, "
                    f"family level {report.family_level:g}")


def verify_summary(report, elapsed: float) -> str:
    """``140 passed, 0 failed in 9.8 s``."""
    failed = len(report.failed)
    return f"{len(report.claims) - failed} passed, {failed} failed in {seconds(elapsed)}"


def verify_plain(report, elapsed: float, level: int) -> list[str]:
    """verify's plain lines: (not --quiet) a header; every failed claim (every claim with --verbose);
    (not --quiet) the summary."""
    lines = [] if level < 0 else [verify_header(report)]
    lines += [claim_line(c, verbose=level > 0) for c in report.claims if level > 0 or not c.passed]
    if level >= 0:
        lines.append(verify_summary(report, elapsed))
    return lines


def verify_github(report, elapsed: float, level: int) -> list[str]:
    """``::error`` per failed claim, then (not --quiet) the summary as ``::notice``."""
    lines = [workflow_command("error", f"{claim_comparison(c)} does not hold ({c.kind}): {c.description}",
                              title=f"cpsdesign verify: {c.id}") for c in report.failed]
    if level >= 0:
        lines.append(workflow_command("notice", f"{report.bundle}: {verify_summary(report, elapsed)}",
                                      title="cpsdesign verify"))
    return lines


# --------------------------------------------------------------------------- diff


def item_comparison(d) -> str:
    """``a <a>; b <b>; change <c> > tolerance <t> (<basis>)`` of a :class:`~cpsdesign.bundle.diff.Difference`."""
    op = "<=" if d.within else ">"
    return one_line(f"a {d.a}; b {d.b}; change {d.change:.3g} {op} tolerance {d.tolerance:.3g}"
                    + (f" ({d.basis})" if d.basis else ""))


def item_line(d) -> str:
    """``DIFFERS <path> (<kind>): a ...; b ...; change ... > tolerance ...`` (``agrees`` when within)."""
    return f"{'agrees' if d.within else 'DIFFERS'} {d.path} ({d.kind}): {item_comparison(d)}"


def rtol_text(report) -> str:
    """``rtol 1e-06`` for an --rtol override, else ``per-item tolerances``."""
    return "per-item tolerances" if report.rtol is None else f"rtol {report.rtol:g}"


def diff_header(report, a, b) -> str:
    return one_line(f"diff {a} vs {b} ({rtol_text(report)})")


def diff_summary(report, elapsed: float) -> str:
    """``441 items agree, 0 differ in 0.4 s`` (``..., the plants differ`` when only the plants were compared)."""
    moved = len(report.moved)
    tail = "; the plants differ (only the plants were compared)" if report.plants_differ else ""
    return f"{len(report.items) - moved} items agree, {moved} differ in {seconds(elapsed)}{tail}"


def diff_plain(report, a, b, elapsed: float, level: int) -> list[str]:
    """diff's plain lines: a header, every differing item (every item with --verbose/--all), the summary.
    Nothing with --quiet (the failure summary goes to standard error, as in table form)."""
    if level < 0:
        return []
    rows = report.items if level > 0 else report.moved
    return [diff_header(report, a, b), *(item_line(d) for d in rows), diff_summary(report, elapsed)]


def diff_github(report, elapsed: float, level: int) -> list[str]:
    lines = [workflow_command("error", f"{item_comparison(d)} ({d.kind})",
                              title=f"cpsdesign diff: {d.path}") for d in report.moved]
    if level >= 0:
        lines.append(workflow_command("notice", diff_summary(report, elapsed), title="cpsdesign diff"))
    return lines


def diff_dict(report, a, b) -> dict[str, Any]:
    """The diff report as JSON data (``DiffReport.to_dict()``) with the compared bundles' paths first."""
    return {"a": str(a), "b": str(b), **report.to_dict()}


def diff_junit(report, a, b, elapsed: float) -> str:
    """JUnit XML of a diff: one test case per compared item, a failure for each that differs."""
    from xml.etree import ElementTree as ET

    suite = ET.Element("testsuite", name=f"cpsdesign diff {a} {b}", tests=str(len(report.items)),
                       failures=str(len(report.moved)), errors="0", skipped="0", time=f"{elapsed:.6f}")
    props = ET.SubElement(suite, "properties")
    for key, val in (("a", a), ("b", b), ("tolerance", rtol_text(report)), ("plants_differ", report.plants_differ)):
        ET.SubElement(props, "property", name=key, value=str(val))
    for d in report.items:
        case = ET.SubElement(suite, "testcase", classname=f"cpsdesign.diff.{d.kind}", name=d.path, time="0")
        if not d.within:
            failure = ET.SubElement(case, "failure", type=d.kind, message=f"{d.path}: {item_comparison(d)}")
            failure.text = f"a: {d.a}\nb: {d.b}\nchange: {d.change}\ntolerance: {d.tolerance}\nbasis: {d.basis}"
    return ET.tostring(suite, encoding="unicode", xml_declaration=True)


# --------------------------------------------------------------------------- GitHub Actions


def _escape_data(text: str) -> str:
    return str(text).replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _escape_property(text: str) -> str:
    return _escape_data(text).replace(":", "%3A").replace(",", "%2C")


def workflow_command(command: str, message: str, **properties: str) -> str:
    """``::command key=value,...::message`` with GitHub's escaping of data and properties."""
    props = ",".join(f"{k}={_escape_property(v)}" for k, v in properties.items())
    return f"::{command}{' ' + props if props else ''}::{_escape_data(message)}"


# --------------------------------------------------------------------------- progress


class ProgressLines:
    """Progress as plain lines (for a log, not a terminal): a line when the message changes to one
    not said before or the fraction passes another tenth; ``emit(line)`` prints it."""

    def __init__(self, what: str, emit) -> None:
        self.what, self.emit = what, emit
        self.said: set[str] = set()
        self.tenth = -1

    def __call__(self, message: str, fraction: float | None = None) -> None:
        tenth = -1 if fraction is None else int(math.floor(10 * fraction + 1e-9))
        if message in self.said and tenth <= self.tenth:
            return
        self.said.add(message)
        self.tenth = max(self.tenth, tenth)
        self.emit(f"{self.what}: {one_line(message)}" + ("" if fraction is None else f" ({100 * fraction:.0f}%)"))
