"""The report of a design (``cpsdesign report``): claims, scenario figures, objective systems, and for the
paper's case study its numbers beside ours.

:func:`make_report` reads a bundle, runs :func:`cpsdesign.verification.pipeline.verify_bundle` (every claim, with the
family-wise adjusted statistical ones: the measured numbers of the report), simulates each scenario
suite's traces on the same seeds (:mod:`cpsdesign.verification.montecarlo.traces`), draws one figure per suite and
one of the objective systems' singular values (:mod:`cpsdesign.report.figures`) and writes ``report.md`` and
a self-contained ``report.html`` (figures embedded as base64 PNG). The table "paper vs cpsdesign"
(:func:`paper_comparison`) appears only when the plant file's ``report.paper_comparison`` is true.

Output directory: the output rule of :mod:`cpsdesign.bundle.outpath`. An existing ``out`` is refused
unless ``force`` is given, and ``force`` replaces only an empty directory or a previous report: a
directory holding nothing but the files its ``manifest.json`` (``{"format": "cpsdesign-report/1",
"files": {name: sha256}}``) lists. A directory with any other file (the user's own ``report.md``,
notes, figures) is never replaced. Everything is rendered in a temporary directory beside ``out`` and
renamed onto it when complete (:func:`~cpsdesign.bundle.outpath.install_directory`), so a failure leaves
``out`` as it was and of two concurrent reports into one directory one wins and the other is refused.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple, Sequence

import numpy as np

from ..bundle import outpath
from ..detectors import switch_off_threshold
from ..errors import BundleError, CpsDesignError, SimulationError
from ..verification.claims import Claim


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


class ReportFiles(NamedTuple):
    """What :func:`make_report` wrote, and the ids of the claims that failed (the report shows them)."""

    md: Path
    html: Path
    failed: tuple[str, ...] = ()


@dataclass(frozen=True)
class Figure:
    """A figure of the report: its PNG, its vector file (or None) and its caption."""

    path: Path
    caption: str
    vector: Path | None = None


def agrees_to_printed_digits(printed: str, value: float) -> bool:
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
    ok = agrees_to_printed_digits(printed, value)
    return PaperNumber(quantity, printed, format(value, fmt), ok, "" if ok else note_if_differs)


COVARIANCE_NOTE = ("the paper does not publish its noise covariances; ours (docs/paper-errors.md, item 24) "
                   "reproduce its nominal gamma_r_y but not this number")


def paper_comparison(design, measured: dict[str, float] | None = None) -> list[PaperNumber]:
    """Every number the paper reports for its Robotino case study, beside the design's and the measured ones.

    Parameters
    ----------
    design : cpsdesign.synthesis.pipeline.Design
        A design of ``designs/robotino.yaml`` (modes ``nominal`` and ``reconfigured``).
    measured : dict, optional
        Values measured by simulation: ``switch_off_delay`` (s), ``regular_rate_additive`` (with
        ``regular_rate_additive_passed``), ``regular_rate_multiplicative`` (with
        ``regular_rate_multiplicative_predicted``).

    Raises
    ------
    BundleError
        If the design lacks the case study's modes.
    """
    missing = [m for m in ("nominal", "reconfigured") if m not in design.modes]
    if missing:
        raise BundleError(f"report.paper_comparison is set, but the design has no mode(s) {missing} of the "
                          "paper's case study")
    return _design_rows(design) + _measured_rows(design, measured or {})


def _design_rows(design) -> list[PaperNumber]:
    nom, rec = design.modes["nominal"], design.modes["reconfigured"]
    b, t = nom.switch_off.bounds, nom.switch_off.threshold
    so = {"s": b.s, "tau": b.tau, "L_l": t.L_l, "L_u": t.L_u, "far": t.far, "convention": t.convention,
          "r2_threshold": t.r2_threshold}
    # The paper's own bounds through our threshold code: checks the formulas, not the design.
    paper_thr = switch_off_threshold(0.1433, 1.0474, so["s"], design.plant.n_y, so["far"], "paper")
    rows = [
        _num("gamma_theta_a, nominal (55)", "0.4000", nom.gamma_theta_a, ""),
        _num("gamma_theta_a, reconfigured (55)", "1.1099e-3", rec.gamma_theta_a, ""),
        _num("gamma_r_y, nominal (56)", "6.2406", nom.gamma_r_y, COVARIANCE_NOTE),
        _num("gamma_r_y, reconfigured (56), Q_r1 synthesized", "1.0997", rec.gamma_r_y,
             "optimum for our covariances is 1.188022 (Riccati bisection); the paper's 1.0997 "
             "came from unpublished covariances and MATLAB hinfsyn (docs/paper-errors.md, item 24)"),
        _num("J_rel,th fault detector, FAR 0.01", "11.3450", design.fault_detector.threshold,
             "chi2_0.99(3) = 11.3449 (the paper rounds up)"),
        _num("J_th attack detector, FAR 0.01", "11.3450", nom.attack.threshold,
             "chi2_0.99(3) = 11.3449 (the paper rounds up)"),
        _num("L_l switch-off (s=30, gamma=500, L0=1e-4)", "0.1433", so["L_l"],
             f"{COVARIANCE_NOTE}; tau = {so['tau']:g} here (paper 530)"),
        _num("L_u switch-off", "1.0474", so["L_u"], f"{COVARIANCE_NOTE}; tau = {so['tau']:g}"),
        _num("||r_s||^2 threshold, FAR 0.01 (from the paper's L_l, L_u)", "129.15",
             paper_thr.r2_threshold, "the exact upper 0.99-quantile of ncx2(93, 1.0474^2) is "
             "129.135; 'paper' convention (docs/paper-errors.md, item 14)"),
        *[_num(f"J_th switch-off, branch {i + 1} (from the paper's L_l, L_u)", printed, value,
               "the paper evaluated J at its rounded 129.15")
          for i, (printed, value) in enumerate(zip(("53.2207", "-9.7366", "-62.9573"), paper_thr.J_th))],
        _num(f"||r_s||^2 threshold, ours ({so['convention']} convention)", "129.15",
             so["r2_threshold"], "from our L_l, L_u"),
    ]
    if nom.stealthy_additive is not None and nom.stealthy_multiplicative is not None:
        rows.append(_num("J_th additive stealthy detector", "11.3450",
                         nom.stealthy_additive.threshold, "chi2_0.99(3) = 11.3449"))
        sm = nom.stealthy_multiplicative
        rows.append(_num(f"J_th multiplicative stealthy (GLR, window {sm.window})", "180",
                         sm.threshold, "the paper's statistic and window are unstated; on a "
                         "whitened residual no window gives 180 (its 0.99-quantile is 8.4-12.8 "
                         "for windows 4-1000)"))
    return rows


#: The paper's "around 3 s" switch-off delay, read as 3 +- this many seconds.
SWITCH_OFF_TOLERANCE = 1.0


def _measured_rows(design, measured: dict[str, float]) -> list[PaperNumber]:
    rows = []
    if "switch_off_delay" in measured:
        d = measured["switch_off_delay"]
        ok = abs(d - 3.0) <= SWITCH_OFF_TOLERANCE
        w = design.modes["nominal"].switch_off.bounds.s + 1
        rows.append(PaperNumber(
            "switch-off detection delay [s] (median over runs x switch-offs, suite 'switch')", "about 3",
            f"{d:.3g}", ok,
            f"the paper says 'around 3 s', read as 3 +- {SWITCH_OFF_TOLERANCE:g} s; 3 s is the window of s + 1 = "
            f"{w} samples, and rho^2 can fall below c before the window has fully cleared the attack; the claim "
            "switch.off.delay compares the delays with the residual model eq16-19"
            + ("" if ok else "; ours is outside that reading")))
    if "regular_rate_additive" in measured:
        rate = measured["regular_rate_additive"]
        ok = bool(measured.get("regular_rate_additive_passed", False))
        rows.append(PaperNumber(
            "regular detector's alarm rate under the additive stealthy attack (suite 'stealthy')",
            "invisible (rate alpha = 0.01)", f"{rate:.4g}", ok,
            "" if ok else "the claim stealthy.additive.regular rejects rate alpha"))
    if "regular_rate_multiplicative" in measured:
        rate = measured["regular_rate_multiplicative"]
        pred = measured.get("regular_rate_multiplicative_predicted", math.nan)
        rows.append(PaperNumber(
            "regular detector's alarm rate under the multiplicative stealthy attack Pi_a = -I (suite 'stealthy')",
            "invisible (rate alpha = 0.01)", f"{rate:.4g}", False,
            f"not reproduced: in closed loop r_yu^a - Q_r2 v = -(I + Q_r2 Q_uMC)^-1 Q_r1 r_y (eq-sa-fd) instead "
            f"of (I - Q_r2 Q_uMC)^-1 Q_r1 r_y; the case study's Q_r2 Q_uMC = -1.5 I scales the whitened "
            f"residual by -5 and J by 25, so the predicted rate is {pred:.4g} (claim "
            "stealthy.multiplicative.regular). The paper's proof uses the attack-free law of r_yu; it holds only "
            "if Q_r2 Q_uMC = 0"))
    return rows


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _md_table(rows: Sequence[PaperNumber]) -> str:
    lines = ["| quantity | paper | cpsdesign | note |", "| --- | --- | --- | --- |"]
    for r in rows:
        mark = "" if r.agrees else " ≠"
        lines.append(f"| {_md_cell(r.quantity)} | {r.paper} | {r.ours}{mark} | {_md_cell(r.note)} |")
    return "\n".join(lines)


def _html_table(rows: Sequence[PaperNumber]) -> str:
    head = "<tr><th>quantity</th><th>paper</th><th>cpsdesign</th><th>note</th></tr>"
    body = "".join(
        f"<tr class='{'ok' if r.agrees else 'differs'}'><td>{html.escape(r.quantity)}</td>"
        f"<td>{html.escape(r.paper)}</td><td>{html.escape(r.ours)}</td>"
        f"<td>{html.escape(r.note)}</td></tr>" for r in rows)
    return f"<table>{head}{body}</table>"


def _g(x) -> str:
    return "" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.3g}"


def claim_cells(c: Claim) -> list[str]:
    """The claims table's cells of one claim: id, kind, comparison, p-value, level, k / n, result, description."""
    kn = f"{c.k} / {c.n}" if c.k is not None and c.n is not None else ""
    return [c.id, c.kind, c.comparison(), _g(c.p_value), _g(c.level), kn, "pass" if c.passed else "FAIL",
            c.description]


CLAIM_COLUMNS = ("claim", "kind", "value relation bound", "p-value", "level", "k / n", "result", "description")


def _md_claims(claims: Sequence[Claim]) -> str:
    lines = ["| " + " | ".join(CLAIM_COLUMNS) + " |", "|" + " --- |" * len(CLAIM_COLUMNS)]
    lines += ["| " + " | ".join(_md_cell(x) for x in claim_cells(c)) + " |" for c in claims]
    return "\n".join(lines)


def _html_claims(claims: Sequence[Claim]) -> str:
    head = "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in CLAIM_COLUMNS) + "</tr>"
    body = "".join(f"<tr class='{'ok' if c.passed else 'differs'}'>"
                   + "".join(f"<td>{html.escape(x)}</td>" for x in claim_cells(c)) + "</tr>" for c in claims)
    return f"<table class='claims'>{head}{body}</table>"


def _html_text(text: str) -> str:
    """Escape ``text`` and render its Markdown code spans (`...`) as ``<code>``."""
    parts = html.escape(text).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
         "td,th{border:1px solid #bbb;padding:4px 8px;vertical-align:top}"
         "tr.differs td:nth-child(3){color:#a40}table.claims{font-size:80%}"
         "table.claims tr.differs td:nth-child(7){color:#a40;font-weight:bold}"
         "figure{margin:2em 0}figcaption{font-size:90%}img{max-width:100%}")


def write_report(out: str | Path, title: str, rows: Sequence[PaperNumber] | None = None,
                 figures: Sequence[Figure] = (), intro: str = "", claims: Sequence[Claim] = (),
                 sections: Sequence[tuple[str, str]] = ()) -> tuple[Path, Path]:
    """Write ``report.md`` and a self-contained ``report.html`` into ``out``.

    Figures are linked by relative path from the Markdown file (PNG, and the vector file beside it) and
    embedded as base64 PNG in the HTML file.

    Parameters
    ----------
    out : path
        Directory (created if missing).
    title, intro : str
        Heading and first paragraph (Markdown code spans are rendered in HTML).
    rows : sequence of PaperNumber, optional
        The "paper vs cpsdesign" table (left out when None).
    figures : sequence of Figure
    claims : sequence of Claim, optional
        The table "Claims" after the figures.
    sections : sequence of (heading, Markdown text)
        Further sections before the figures (paragraphs separated by blank lines).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md = [f"# {title}", "", intro, ""]
    parts = [f"<h1>{html.escape(title)}</h1>", f"<p>{_html_text(intro)}</p>"]
    if rows is not None:
        md += ["## Paper vs cpsdesign", "", _md_table(rows), ""]
        parts += ["<h2>Paper vs cpsdesign</h2>", _html_table(rows)]
    for heading, text in sections:
        md += [f"## {heading}", "", text, ""]
        parts += [f"<h2>{html.escape(heading)}</h2>"] + [f"<p>{_html_text(p)}</p>" for p in text.split("\n\n")]
    if figures:
        md += ["## Figures", ""]
        parts.append("<h2>Figures</h2>")
    for f in figures:
        rel = f.path.relative_to(out) if f.path.is_relative_to(out) else f.path
        link = ""
        if f.vector is not None:
            vrel = f.vector.relative_to(out) if f.vector.is_relative_to(out) else f.vector
            link = f" (vector: [{vrel.name}]({vrel.as_posix()}))"
        md += [f"![{_md_cell(f.caption.split(':')[0])}]({rel.as_posix()})", "", f"*{f.caption}*{link}", ""]
        data = base64.b64encode(f.path.read_bytes()).decode("ascii")
        parts.append(f"<figure><img src='data:image/png;base64,{data}' alt='{html.escape(f.caption)}'>"
                     f"<figcaption>{_html_text(f.caption)}</figcaption></figure>")
    if claims:
        md += ["## Claims", "", _md_claims(claims), ""]
        parts += ["<h2>Claims</h2>", _html_claims(claims)]
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{STYLE}</style></head><body>{''.join(parts)}</body></html>\n")
    md_path, html_path = out / "report.md", out / "report.html"
    md_path.write_text("\n".join(md), encoding="utf-8")
    html_path.write_text(page, encoding="utf-8")
    return md_path, html_path


# ------------------------------------------------------------------------------------------
# The report of a bundle

#: The report's own files besides the figures.
REPORT_FILES = ("report.md", "report.html")

#: What each figure shows.
PANELS = {
    "fault": "Top: J_rel of run 0 against its threshold (the detection arm). Middle: the fraction of runs alarming "
             "at each sample beside the predicted per-sample alarm probability of the law N(signature, I + C) of "
             "cpsdesign.verification.predict (eq15-55a); the yellow bar marks the samples the rate and delay claims compare. "
             "Bottom: moving RMS of each output's noise-free fault-induced deviation y - F_f f, in the nominal mode "
             "throughout and switched to the reconfigured mode, beside the prediction of the closed-loop maps "
             "(eq16-20).",
    "attack": "Top: the nominal mode's attack statistic J of run 0 against J_th (the detection arm). Middle: the "
              "fraction of runs alarming beside the predicted per-sample alarm probability (Theorem th4a). Bottom: "
              "moving RMS of each output's noise-free attack-induced deviation, in the nominal mode throughout and "
              "switched to the resilient mode, beside the prediction of the closed-loop maps (eq16-20).",
    "switch": "From the top: J of run 0 (switch-on); the fraction of runs with J > J_th beside the predicted "
              "probability; rho^2 over the last s + 1 samples of run 0 against c (eq16-16); the fraction of runs "
              "with rho^2 < c beside Pr(chi2((s+1) n_y, lambda) < c) of the residual model eq16-19, lambda the "
              "energy of the predicted attack signature in the window.",
    "traditional": "Top: the traditional configuration's MC-side Kalman chi2 statistic of run 0 under all attacks "
                   "(a_ryu sent as a_y). Middle: alarm rates of that detector under all attacks and under a_uMC "
                   "alone, and of the modified configuration's attack detector under a_uMC alone, each beside its "
                   "prediction. Bottom: attack-induced deviations with the resilient modes of both configurations "
                   "(modified: the reconfigured mode; traditional: its min-Q resilient Q, Theorem th3) beside their "
                   "predictions.",
    "stealthy": "Top: the detector schedule and the attacker's intervals. Then each detector's statistic of run 0 "
                "where it is active (grey: the attack-free pass with the same noise) against its threshold. "
                "Bottom: each detector's alarm rate per active phase, and the predicted rate on the samples a claim "
                "compares (regular detector: alpha under the additive attack, the closed-loop law eq-sa-fd under "
                "Pi_a; r_PDD test: eq-PFD3).",
    "objectives": "Singular values over frequency of each mode's objective systems of problems (55) (theta_a -> "
                  "r_u, eq16-21a) and (56) (r_y -> [u; y], eq16-21b), and of the traditional configuration's "
                  "objective with its resilient Q (Theorem th3); dashed: the design's gamma; marker: its peak "
                  "frequency. Bottom right: the largest singular values of every r_y -> [u; y] objective.",
}
HEADINGS = {"fault": "Fault detection and fault-tolerant control", "attack": "Attack detection and resilient control",
            "switch": "Switch-on and switch-off of periodic attacks",
            "traditional": "Comparison with the traditional configuration",
            "stealthy": "Stealthy attacks under the detector schedule",
            "objectives": "Objective systems of problems (55) and (56)"}
CLAIM_PREFIXES = {"objectives": ("gamma_theta_a.", "gamma_r_y.", "gamma.traditional")}


#: The report directory's manifest: the files this tool wrote (``--force`` replaces nothing else).
REPORT_MANIFEST, REPORT_FORMAT = "manifest.json", "cpsdesign-report/1"
#: What ``report --force`` replaces, for messages.
REPORT_WHAT = f"an empty directory or a cpsdesign report (a directory holding only the files its {REPORT_MANIFEST} lists)"


def not_a_report(path: Path) -> str | None:
    """``None`` when the directory ``path`` is a report this tool wrote (only the files its manifest
    lists, and the manifest), else why not."""
    try:
        doc = json.loads((path / REPORT_MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return f"it holds no readable {REPORT_MANIFEST} of a cpsdesign report"
    listed = doc.get("files") if isinstance(doc, dict) and doc.get("format") == REPORT_FORMAT else None
    if not isinstance(listed, dict):
        return f"its {REPORT_MANIFEST} is not one of a cpsdesign report"
    others = sorted(p.name for p in path.iterdir() if p.name != REPORT_MANIFEST and p.name not in listed)
    if others:
        shown = ", ".join(repr(n)[:60] for n in others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
        return f"it holds {shown}, which the report did not write"
    return None


def _write_manifest(tmp: Path) -> None:
    files = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(tmp.iterdir()) if p.is_file()}
    text = json.dumps({"format": REPORT_FORMAT, "files": files}, indent=1) + "\n"
    outpath.write_file(tmp / REPORT_MANIFEST, text.encode("utf-8"))


def _vec(v) -> str:
    v = [float(x) + 0.0 for x in np.ravel(v)]
    return f"{v[0]:.4g}" if len(set(v)) == 1 else "[" + ", ".join(f"{x:.4g}" for x in v) + "]"


def _matrix(P) -> str:
    P = np.asarray(P, float)
    if np.allclose(P, P[0, 0] * np.eye(P.shape[0])):
        return f"{P[0, 0] + 0.0:g} I"
    return "[" + "; ".join(", ".join(f"{x + 0.0:.4g}" for x in row) for row in P) + "]"


def injection_text(inj, interval: bool = True) -> str:
    """``channel: signal over [start, end) s`` of a fault or an attack (sinusoids ``offset + a sin(omega k + phase)``,
    ``k`` the sample index)."""
    s = inj.signal
    offset = f"{_vec(s.offset)} + " if np.any(s.offset) else ""
    phase = f" + {s.phase:.4g}" if s.phase else ""
    form = {"constant": lambda: f"constant {_vec(s.offset)}",
            "ramp": lambda: f"{offset}{_vec(s.slope)} (t - start)",
            "sinusoid": lambda: f"{offset}{_vec(s.amplitude)} sin({s.omega:.4g} k{phase})",
            "gaussian": lambda: f"N({_vec(s.offset)}, {_vec(s.var)})"}[s.form]()
    return f"{inj.channel}: {form}" + (f" over [{inj.start:g}, {inj.end:g}) s" if interval else "")


def _reconf_text(r) -> str:
    if r is None:
        return "no reconfiguration"
    return f"mode '{r.mode}' over [{r.start:g}, {r.end:g}) s"


def case_text(cases, suite: str) -> str:
    """The resolved set-up of ``suite``: what is simulated, and what was derived from the design."""
    c = getattr(cases, suite)
    if suite == "fault":
        text = (f"fault on {c.input.label}, {injection_text(c.fault)}; detection over [{c.detection[0]:g}, "
                f"{c.detection[1]:g}) s; {_reconf_text(c.reconfiguration)}")
    elif suite == "attack":
        text = (f"{'; '.join(injection_text(a) for a in c.attacks)}; detection over [{c.detection[0]:g}, "
                f"{c.detection[1]:g}) s; {_reconf_text(c.reconfiguration)}")
    elif suite == "switch":
        start, end, on, off = c.pattern
        text = (f"{'; '.join(injection_text(a, False) for a in c.attacks)}, gated {on:g} s on / {off:g} s off over "
                f"[{start:g}, {end:g}) s")
    elif suite == "traditional":
        w = c.reconfiguration
        text = ("the attack suite's attacks on both configurations (a_ryu sent as a_y to the traditional one); "
                + (f"resilient modes over [{w[0]:g}, {w[1]:g}) s" if w else "no resilient modes"))
    else:
        if c.kalman is None:
            pi = f"Pi_a = {_matrix(c.Pi)}"
        else:
            pi = (f"the attacker's Kalman design (eq-sa-de1, U = {_matrix(c.kalman.U)}"
                  + ("" if c.kalman.W_Pi is None else f", W_Pi = {_matrix(c.kalman.W_Pi)}") + ")")
        text = (f"eavesdropping r_yu over [{c.eavesdrop[0]:g}, {c.eavesdrop[1]:g}) s; {pi} over "
                f"[{c.multiplicative[0]:g}, {c.multiplicative[1]:g}) s; additive stealthy "
                f"{injection_text(c.additive)}")
    origin = "from the plant file" if suite in cases.given else "derived from the design"
    return f"{text} ({origin}{'; derived: ' + c.derived if c.derived else ''})"


def _claims_text(claims: Sequence[Claim], suite: str) -> str:
    prefixes = CLAIM_PREFIXES.get(suite, (f"{suite}.",))
    own = [c for c in claims if c.id.startswith(prefixes)]
    return "; ".join(f"`{c.id}` {c.comparison()} {'pass' if c.passed else 'FAIL'}" for c in own) or "none"


def _caption(suite: str, cases, claims: Sequence[Claim], runs: int, seed: int) -> str:
    setup = f" Set-up: {case_text(cases, suite)}." if suite != "objectives" else ""
    shown = (f" The figure shows the claims' own {runs} seeded runs (seed {seed})." if suite != "objectives" else "")
    return f"{HEADINGS[suite]}: {PANELS[suite]}{setup}{shown} Claims: {_claims_text(claims, suite)}."


def _measured(claims: Sequence[Claim], switch) -> dict[str, float]:
    """The measured numbers of the paper-comparison table: from the claims and the switch suite's traces."""
    from .figures.suites import median_delays, switch_phases

    by = {c.id: c for c in claims}
    out: dict[str, float] = {}
    if switch is not None:
        out["switch_off_delay"] = median_delays(switch.alarms["rho2"], switch_phases(switch)[1], switch.dt)[0]
    if "stealthy.additive.regular" in by:
        c = by["stealthy.additive.regular"]
        out["regular_rate_additive"], out["regular_rate_additive_passed"] = c.value, float(c.passed)
    if "stealthy.multiplicative.regular" in by:
        c = by["stealthy.multiplicative.regular"]
        out["regular_rate_multiplicative"], out["regular_rate_multiplicative_predicted"] = c.value, c.bound
    return out


def _figures(design, ctx, tmp: Path, claims, say) -> tuple[list[Figure], object]:
    """Simulate every suite's traces, draw and save its figure; then the objective systems. Returns the
    figures and the switch suite's traces."""
    from ..verification.montecarlo.traces import TRACE_SUITES, suite_traces
    from . import figures as fg

    figs, switch = [], None
    for suite in TRACE_SUITES + ("objectives",):
        say(f"figure: {HEADINGS[suite].lower()}")
        if suite == "objectives":
            fig = fg.objectives_figure(design)
        else:
            traces = suite_traces(ctx, suite)
            switch = traces if suite == "switch" else switch
            fig = fg.suite_figure(traces, design)
        png, vector = fg.save_figure(fig, tmp / fg.FIGURE_FILES[suite])
        figs.append(Figure(png, _caption(suite, ctx.cases, claims, ctx.runs, ctx.runner.seed), vector))
    if design.moving_target is not None:
        from ..verification.montecarlo.moving_target import moving_target_traces
        from .figures.moving_target import HEADING
        from .figures.moving_target import PANELS as MT_PANELS
        say("figure: moving-target defense")
        png, vector = fg.save_figure(fg.moving_target_figure(moving_target_traces(ctx), design),
                                     tmp / fg.FIGURE_FILES["moving_target"])
        figs.append(Figure(png, f"{HEADING}: {MT_PANELS} Claims: {_claims_text(claims, 'moving_target')}.", vector))
    return figs, switch


def _intro(bundle: Path, design, report, mismatches: Sequence[str], runs: int, seed: int) -> str:
    ok = sum(c.passed for c in report.claims)
    src = design.plant_file.source
    again = (f"`cpsdesign synth {src} -o BUNDLE --force && cpsdesign report BUNDLE -o DIR --seed {seed} "
             f"--runs {runs}`" if src else f"`cpsdesign report BUNDLE -o DIR --seed {seed} --runs {runs}`")
    return (f"Report of the bundle `{bundle.name}` (design `{design.name}`; "
            + ("manifest ok" if not mismatches else "manifest MISMATCH: " + ", ".join(mismatches))
            + f") with seed {seed} and {runs} Monte Carlo runs per arm. {ok} of {len(report.claims)} claims of "
            f"`cpsdesign verify` pass (statistical claims adjusted together to the family level "
            f"{report.family_level:g}); the figures are drawn from the same seeded runs as the scenario claims. "
            + ("The table compares every number the paper reports for its case study with ours, with a note "
               "wherever they differ (≠). " if design.plant_file.report.paper_comparison else "")
            + f"Regenerate with {again}.")


def make_report(bundle: str | Path, out: str | Path, *, seed: int = 0, runs: int | None = None,
                force: bool = False, progress: Callable[[str], None] | None = None) -> ReportFiles:
    """Write the report of a bundle into ``out`` (module docstring).

    Parameters
    ----------
    bundle : path
        Bundle directory written by ``cpsdesign synth``.
    out : path
        Report directory.
    seed : int
        Root seed of every Monte Carlo stream (claims and figures).
    runs : int, optional
        Monte Carlo runs per scenario arm (default: the plant file's ``scenarios.runs``, else
        :data:`cpsdesign.verification.montecarlo.DEFAULT_RUNS`); the figures show the same runs.
    force : bool
        Replace an existing ``out`` that is empty or a report this tool wrote (never anything else).
    progress : callable, optional
        ``progress(message)`` before each step.

    Returns
    -------
    ReportFiles
        ``report.md``, ``report.html`` and the ids of the failed claims (``cpsdesign report`` exits 1
        when there are any, as ``verify`` does; the report is written all the same).

    Raises
    ------
    BundleError
        Unreadable bundle, scenarios that cannot be set up for its design, or ``report.paper_comparison``
        set for a design without the case study's modes.
    OutputExistsError
        ``out`` exists and ``force`` is false, or it is not an empty directory or a report this tool
        wrote (module docstring); also when another process wrote ``out`` meanwhile.
    SimulationError
        ``runs < 1``.
    """
    from ..bundle.io import manifest_mismatches, read
    from ..verification.montecarlo.traces import context
    from ..verification.pipeline import verify_bundle

    say = progress or (lambda _m: None)
    bundle, out = Path(bundle), Path(out)
    if runs is not None and int(runs) < 1:
        raise SimulationError(f"runs must be >= 1; found {runs}")
    outpath.check_directory_target(out, force, not_a_report, REPORT_WHAT)  # before any work
    design = read(bundle)
    try:
        ctx = context(design, runs=runs, seed=seed)
    except CpsDesignError as exc:
        raise BundleError(f"{bundle}: the scenarios cannot be set up: {exc}") from exc
    def claims_progress(m: str, f: float | None = None) -> None:
        say(f"claims: {m}" + (f" ({f:.0%})" if f is not None else ""))
    report = verify_bundle(bundle, claims_progress, seed=seed, runs=ctx.runs)
    rows_needed = design.plant_file.report.paper_comparison

    def fill(tmp: Path) -> None:
        figs, switch = _figures(design, ctx, tmp, report.claims, say)
        rows = paper_comparison(design, _measured(report.claims, switch)) if rows_needed else None
        sections = [("Scenarios", "\n\n".join(f"**{s}**: {case_text(ctx.cases, s)}." for s in
                                               ("fault", "attack", "switch", "traditional", "stealthy")))]
        say("writing the report")
        title = f"{design.name}: " + ("the paper's case study reproduced" if rows_needed else "cpsdesign report")
        write_report(tmp, title, rows, figs, _intro(bundle, design, report, manifest_mismatches(bundle), ctx.runs,
                                                    ctx.runner.seed), report.claims, sections)
        _write_manifest(tmp)

    outpath.install_directory(out, fill, force=force, owned=not_a_report, what=REPORT_WHAT)
    return ReportFiles(out / "report.md", out / "report.html", tuple(c.id for c in report.claims if not c.passed))
