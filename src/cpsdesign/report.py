"""Case-study report (``cpsdesign report``): the paper's numbers beside ours, and figures.

:func:`paper_comparison` lists every number the paper reports for its Robotino case study
next to the value in a bundle, with a note wherever they differ and why (SPEC §3).
:func:`write_report` renders ``report.md`` and a self-contained ``report.html`` (figures
embedded as base64 PNG) into a directory.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from .detectors import switch_off_threshold


@dataclass(frozen=True)
class PaperNumber:
    """One number of the paper beside ours.

    Attributes
    ----------
    quantity : str
        What it is, with the paper's symbol.
    paper : str
        As printed in the paper.
    ours : str
        Our value (formatted).
    agrees : bool
        Whether ours reproduces the printed value to its printed precision.
    note : str
        Why they differ, where they do.
    """

    quantity: str
    paper: str
    ours: str
    agrees: bool
    note: str = ""


@dataclass(frozen=True)
class Figure:
    """A figure of the report: a PNG file and its caption."""

    path: Path
    caption: str


def _agrees(printed: str, value: float) -> bool:
    """``value`` rounds to ``printed`` at the printed number of significant digits."""
    p = float(printed)
    mantissa = printed.lower().split("e")[0].lstrip("-").replace(".", "").lstrip("0")
    digits = max(len(mantissa), 1)
    if p == 0:
        return abs(value) < 10 ** -digits
    return float(f"{value:.{digits - 1}e}") == float(f"{p:.{digits - 1}e}")


def _num(quantity: str, printed: str, value: float | None, note_if_differs: str,
         fmt: str = ".6g") -> PaperNumber:
    if value is None or not math.isfinite(value):
        return PaperNumber(quantity, printed, "n/a", False, note_if_differs)
    ok = _agrees(printed, value)
    return PaperNumber(quantity, printed, format(value, fmt), ok, "" if ok else note_if_differs)


COVARIANCE_NOTE = ("the paper does not publish its noise covariances; ours (SPEC §3.12) "
                   "reproduce its nominal gamma_r_y but not this number")


def paper_comparison(doc: dict[str, Any], measured: dict[str, float] | None = None) -> list[PaperNumber]:
    """Every number the paper reports for the Robotino case study, beside the bundle's.

    Parameters
    ----------
    doc : dict
        A bundle of ``designs/robotino.yaml`` (modes ``nominal`` and ``reconfigured``).
    measured : dict, optional
        Values measured by simulation (e.g. ``{"switch_off_delay": 2.7}`` in seconds).
    """
    measured = measured or {}
    nom, rec = doc["modes"]["nominal"], doc["modes"]["reconfigured"]
    dn, dr = nom["detectors"], rec["detectors"]
    so = dn["switch_off"]
    # The paper's own bounds through our threshold code: checks the formulas, not the design.
    paper_thr = switch_off_threshold(0.1433, 1.0474, so["s"], len(doc["plant"]["C"]),
                                     so["far"], "paper")
    rows = [
        _num("gamma_theta_a, nominal (55)", "0.4000", nom["gamma_theta_a"], ""),
        _num("gamma_theta_a, reconfigured (55)", "1.1099e-3", rec["gamma_theta_a"], ""),
        _num("gamma_r_y, nominal (56)", "6.2406", nom["gamma_r_y"], COVARIANCE_NOTE),
        _num("gamma_r_y, reconfigured (56), Q_r1 synthesized", "1.0997", rec["gamma_r_y"],
             "optimum for our covariances is 1.188022 (Riccati bisection); the paper's 1.0997 "
             "came from unpublished covariances and MATLAB hinfsyn (SPEC §3.12)"),
        _num("J_rel,th fault detector, FAR 0.01", "11.3450", doc["detectors"]["fault"]["threshold"],
             "chi2_0.99(3) = 11.3449 (the paper rounds up)"),
        _num("J_th attack detector, FAR 0.01", "11.3450", dn["attack"]["threshold"],
             "chi2_0.99(3) = 11.3449 (the paper rounds up)"),
        _num("L_l switch-off (s=30, gamma=500, L0=1e-4)", "0.1433", so["L_l"],
             f"{COVARIANCE_NOTE}; tau = {so['tau']:g} here (paper 530)"),
        _num("L_u switch-off", "1.0474", so["L_u"], f"{COVARIANCE_NOTE}; tau = {so['tau']:g}"),
        _num("||r_s||^2 threshold, FAR 0.01 (from the paper's L_l, L_u)", "129.15",
             paper_thr.r2_threshold, "the exact upper 0.99-quantile of ncx2(93, 1.0474^2) is "
             "129.135; 'paper' convention (SPEC §3.8)"),
        *[_num(f"J_th switch-off, branch {i + 1} (from the paper's L_l, L_u)", printed, value,
               "the paper evaluated J at its rounded 129.15")
          for i, (printed, value) in enumerate(zip(("53.2207", "-9.7366", "-62.9573"), paper_thr.J_th))],
        _num(f"||r_s||^2 threshold, ours ({so['convention']} convention)", "129.15",
             so["r2_threshold"], "from our L_l, L_u"),
    ]
    if "stealthy_additive" in dn:
        rows.append(_num("J_th additive stealthy detector", "11.3450",
                         dn["stealthy_additive"]["threshold"], "chi2_0.99(3) = 11.3449"))
        sm = dn["stealthy_multiplicative"]
        rows.append(_num(f"J_th multiplicative stealthy (GLR, window {sm['window']})", "180",
                         sm["threshold"], "the paper's statistic and window are unstated; on a "
                         "whitened residual no window gives 180 (its 0.99-quantile is 8.4-12.8 "
                         "for windows 4-1000)"))
    if "switch_off_delay" in measured:
        rows.append(_num("switch-off detection delay [s]", "3", measured["switch_off_delay"],
                         "measured in scenario (c) of our simulation", fmt=".3g"))
    return rows


def _md_table(rows: Sequence[PaperNumber]) -> str:
    lines = ["| quantity | paper | cpsdesign | note |", "| --- | --- | --- | --- |"]
    for r in rows:
        mark = "" if r.agrees else " ≠"
        lines.append(f"| {r.quantity} | {r.paper} | {r.ours}{mark} | {r.note} |")
    return "\n".join(lines)


def _html_table(rows: Sequence[PaperNumber]) -> str:
    head = "<tr><th>quantity</th><th>paper</th><th>cpsdesign</th><th>note</th></tr>"
    body = "".join(
        f"<tr class='{'ok' if r.agrees else 'differs'}'><td>{html.escape(r.quantity)}</td>"
        f"<td>{html.escape(r.paper)}</td><td>{html.escape(r.ours)}</td>"
        f"<td>{html.escape(r.note)}</td></tr>" for r in rows)
    return f"<table>{head}{body}</table>"


def write_report(out: str | Path, title: str, rows: Sequence[PaperNumber],
                 figures: Sequence[Figure] = (), intro: str = "") -> tuple[Path, Path]:
    """Write ``report.md`` and a self-contained ``report.html`` into ``out``.

    Figures are referenced by relative path from the Markdown file and embedded as base64
    in the HTML file.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = [f"# {title}", "", intro, "", "## Paper vs cpsdesign", "", _md_table(rows), ""]
    parts = [f"<h1>{html.escape(title)}</h1>", f"<p>{html.escape(intro)}</p>",
             "<h2>Paper vs cpsdesign</h2>", _html_table(rows)]
    if figures:
        md += ["## Scenarios", ""]
        parts.append("<h2>Scenarios</h2>")
    for f in figures:
        rel = f.path.relative_to(out) if f.path.is_relative_to(out) else f.path
        md += [f"![{f.caption}]({rel})", "", f"*{f.caption}*", ""]
        data = base64.b64encode(f.path.read_bytes()).decode("ascii")
        parts.append(f"<figure><img src='data:image/png;base64,{data}' alt='{html.escape(f.caption)}'>"
                     f"<figcaption>{html.escape(f.caption)}</figcaption></figure>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #bbb;padding:4px 8px}tr.differs td:nth-child(3){color:#a40}"
             "img{max-width:100%}")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{style}</style></head><body>{''.join(parts)}</body></html>\n")
    md_path, html_path = out / "report.md", out / "report.html"
    md_path.write_text("\n".join(md), encoding="utf-8")
    html_path.write_text(page, encoding="utf-8")
    return md_path, html_path
