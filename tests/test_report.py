"""The report: the paper's numbers beside ours, the figures drawn from the claims' own runs, the ``report`` command.

Sources of expected values: the printed numbers are those of the paper's section "An experimental
study"; the PNG width bound (600 px) is the report's figure width; the PNG header layout (width and height as
big-endian uint32 at bytes 16-24, colour type at byte 25, 3 = palette) is the PNG specification's;
a PDF starts with ``%PDF`` (ISO 32000). Claim counts and deviations are compared with the claims of
:func:`cpsdesign.verification.montecarlo.monte_carlo_claims` on the same seed, and deviations with the predictions
of :mod:`cpsdesign.verification.predict` at the claims' tolerance ``DEVIATION_RTOL``.

The command tests shrink the fixed sample sizes of verify's false-alarm suite (1e5 samples per
detector whatever ``--runs``) so that a report takes seconds: they test the report, not those rates
(tests/test_scenarios.py does).
"""

from __future__ import annotations

import base64
import hashlib
import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, edited
from typer.testing import CliRunner

from cpsdesign.bundle import io as bundle
from cpsdesign.cli.app import EXIT_INVALID, app
from cpsdesign.errors import BundleError
from cpsdesign.report import figures as fg
from cpsdesign.report.document import Figure, agrees_to_printed_digits, make_report, paper_comparison, write_report
from cpsdesign.verification.claims import Report
from cpsdesign.verification.montecarlo import monte_carlo_claims
from cpsdesign.verification.montecarlo import traces as tr
from cpsdesign.verification.montecarlo.context import DEVIATION_RTOL

GOLDEN = ROOT / "designs" / "golden"
runner = CliRunner()


@pytest.fixture(scope="module")
def doc(robotino_design):
    return robotino_design


@pytest.fixture(scope="module")
def rows(doc):
    return paper_comparison(doc, {"switch_off_delay": 2.9})


def test_every_paper_number_is_listed(rows):
    printed = [r.paper for r in rows]
    # The numbers printed in the paper's section "An experimental study".
    for p in ("0.4000", "1.1099e-3", "6.2406", "1.0997", "11.3450", "0.1433", "1.0474", "129.15",
              "53.2207", "-9.7366", "-62.9573", "180", "about 3"):
        assert p in printed


def test_agreement_and_notes(rows):
    by = {r.quantity: r for r in rows}
    # Exact closed forms reproduce the paper's printed digits.
    assert by["gamma_theta_a, nominal (55)"].agrees
    assert by["gamma_theta_a, reconfigured (55)"].agrees
    assert by["gamma_r_y, nominal (56)"].agrees
    # Where they differ, the row says why.
    assert all(r.note for r in rows if not r.agrees)


@pytest.mark.parametrize("printed, value, ok", [
    ("0.4000", 0.40000000001, True), ("1.1099e-3", 1 / 901, True), ("11.3450", 11.344867, False),
    ("129.15", 129.1355, False), ("6.2406", 6.240611, True), ("3", 2.9, True), ("3", 3.6, False),
])
def test_agreement_at_printed_precision(printed, value, ok):
    assert agrees_to_printed_digits(printed, value) is ok


def test_paper_comparison_needs_the_case_study_modes(doc):
    one = edited(doc, lambda d: d["modes"].pop("reconfigured"))
    with pytest.raises(BundleError, match="no mode.*reconfigured"):
        paper_comparison(one)


def test_write_report_links_png_and_vector_and_embeds_png(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    fig = fg.common.new_figure(3.0)
    fig.add_subplot().plot([0, 1], [0, 1])
    png, pdf = fg.save_figure(fig, out / "fig")
    md, page = write_report(out, "plant", None, [Figure(png, "a test figure: text", pdf)])
    text = md.read_text()
    assert "![a test figure](fig.png)" in text and "(vector: [fig.pdf](fig.pdf))" in text
    assert "Paper vs cpsdesign" not in text
    assert base64.b64encode(png.read_bytes()).decode("ascii") in page.read_text()


# --------------------------------------------------------------------------- traces and figures


@pytest.fixture(scope="module")
def ctx(doc):
    return tr.context(doc, runs=4, seed=1)


@pytest.fixture(scope="module")
def claims(doc):
    """The claims of the suites the traces are compared with, on the traces' runs and seed."""
    return {c.id: c for c in monte_carlo_claims(doc, runs=4, seed=1, scenarios="fault,traditional,stealthy")}


def test_traces_are_the_claims_runs(ctx, claims):
    # Alarm counts over the compared samples equal the k of the rate claims: same arms, seeds, samples.
    fault = tr.suite_traces(ctx, "fault")
    a = fault.alarms["J"]
    assert int(a.alarms[:, a.compared].sum()) == claims["fault.detection.rate"].k
    trad = tr.suite_traces(ctx, "traditional")
    for key, cid in (("full", "traditional.chi2.full"), ("trad", "traditional.chi2.input_attack"),
                     ("mod", "traditional.new_detector.input_attack")):
        a = trad.alarms[key]
        assert int(a.alarms[:, a.compared].sum()) == claims[cid].k, key
    st = tr.suite_traces(ctx, "stealthy")
    a = st.alarms["additive"]
    assert int(a.alarms[:, a.compared].sum()) == claims["stealthy.additive.detection"].k
    reg = st.alarms["regular"]
    sel = reg.compared & st.extra["attack.additive"]
    assert int(reg.alarms[:, sel].sum()) == claims["stealthy.additive.regular"].k


def test_run0_with_all_signals_is_run0_of_the_statistics(ctx):
    fault = tr.suite_traces(ctx, "fault")
    sig = fault.signals["detection"]
    assert sig.y is not None and sig.u is not None and sig.r_yu is not None
    # Equal up to rounding: the simulator's batched products round differently for other batch sizes.
    np.testing.assert_allclose(sig.J_rel[0], fault.alarms["J"].J[0, :sig.J_rel.shape[1]], rtol=1e-12)


def test_deviations_match_their_predictions_on_the_compared_samples(ctx, claims):
    fault = tr.suite_traces(ctx, "fault")
    rms = {}
    for label, dev in fault.deviations.items():
        w = dev.window
        pred, meas = dev.predicted[w], dev.measured[w]
        assert np.abs(meas - pred).max() <= DEVIATION_RTOL * np.abs(pred).max(), label
        rms[label] = np.sqrt(np.mean(meas ** 2))
    # The claim's ratio of RMS deviations, reconfigured over nominal, over the same samples.
    ratio = claims["fault.ratio"].value
    assert rms["switched to 'reconfigured'"] / rms["'nominal' throughout"] == pytest.approx(ratio, rel=1e-12)


def test_deviation_arms_switch_when_the_claims_switch_them_at_detection(doc):
    from dataclasses import replace

    pf = doc.plant_file
    spec = pf.scenarios
    r = replace(spec.fault.reconfiguration, start=spec.fault.fault.start, at_detection=True)
    d = replace(doc, plant_file=replace(pf, scenarios=replace(spec, fault=replace(spec.fault, reconfiguration=r))))
    claim = {c.id: c for c in monte_carlo_claims(d, runs=4, seed=2, scenarios="fault")}["fault.ratio"]
    fault = tr.suite_traces(tr.context(d, runs=4, seed=2), "fault")
    mode = next(i for i in fault.intervals if i.kind == "mode")
    assert mode.t0 > r.start  # one sample after the median first alarm after r.start
    devs = list(fault.deviations.values())
    w = devs[0].window
    ratio = np.sqrt(np.mean(devs[1].measured[w] ** 2)) / np.sqrt(np.mean(devs[0].measured[w] ** 2))
    assert ratio == pytest.approx(claim.value, rel=1e-12)


def test_figures_draw_the_traces_with_the_plant_files_output_names(ctx, doc):
    fault = tr.suite_traces(ctx, "fault")
    fig = fg.suite_figure(fault, doc)
    top = next(line for line in fig.axes[0].lines if line.get_label() == "J_rel (run 0)").get_ydata()
    J0 = fault.alarms["J"].J[0]
    np.testing.assert_array_equal(np.asarray(top)[np.isfinite(J0)], J0[np.isfinite(J0)])
    titles = [ax.get_title() for ax in fig.axes]
    # designs/robotino.yaml names its outputs v_x, v_y, omega.
    assert [t.split(":")[0] for t in titles[2:]] == ["v_x", "v_y", "omega"]
    qt = bundle.read(GOLDEN / "quadruple_tank")
    assert fg.output_names(qt) == [("y[0]", ""), ("y[1]", "")]


def test_objectives_figure_marks_each_gamma_at_its_peak(doc):
    fig = fg.objectives_figure(doc)
    m = doc.modes["nominal"]
    ax = fig.axes[1]  # (56) of the first mode
    # The largest singular value on the grid reaches the level-set gamma (eq16-21b) from below.
    largest = max(line.get_ydata().max() for line in ax.lines if line.get_label().startswith("largest"))
    assert largest <= m.gamma_r_y * (1 + 1e-9) and largest >= m.gamma_r_y * (1 - 1e-4)
    assert any(f"gamma = {m.gamma_r_y:.5g}" == line.get_label() for line in ax.lines)


# --------------------------------------------------------------------------- the report command


@pytest.fixture(scope="module")
def small_far():
    """verify's false-alarm suite with small fixed sample sizes (module docstring)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("cpsdesign.verification.montecarlo.far.FAR_MIN_SAMPLES", 2_000)
        mp.setattr("cpsdesign.verification.montecarlo.far.GLR_FAR_WINDOWS", 100)
        mp.setattr("cpsdesign.verification.pipeline.GLR_CHECK_SAMPLES", 20_000)
        yield


@pytest.fixture(scope="module")
def report_dir(doc, tmp_path_factory, small_far):
    """``cpsdesign report`` of a fresh robotino bundle (3 runs, seed 1) with ``--force`` over an older report
    of this tool (its manifest lists ``report.md`` and ``z_old.png``)."""
    tmp = tmp_path_factory.mktemp("report")
    bundle.write(doc, tmp / "bundle")
    out = tmp / "out"
    out.mkdir()
    (out / "report.md").write_text("# old\n\n![old](z_old.png)\n")
    (out / "z_old.png").write_bytes(b"old")
    (out / "manifest.json").write_text(json.dumps({"format": "cpsdesign-report/1",
                                                   "files": {"report.md": "0", "z_old.png": "0"}}))
    res = runner.invoke(app, ["report", str(tmp / "bundle"), "-o", str(out), "--runs", "3", "--seed", "1", "--force"])
    assert res.exit_code == 0, res.output
    return out


def _png_header(path: Path) -> tuple[int, int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height, data[25]


def test_report_writes_md_html_and_every_figure_as_png_and_pdf(report_dir):
    md = (report_dir / "report.md").read_text(encoding="utf-8")
    page = (report_dir / "report.html").read_text(encoding="utf-8")
    pngs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    assert pngs == [f"{stem}.png" for stem in fg.FIGURE_FILES.values()]
    for name in pngs:
        f = report_dir / name
        width, height, colour = _png_header(f)
        assert width >= 600 and height > 0 and colour in (2, 6)  # truecolour, not a palette (3)
        assert (report_dir / name).with_suffix(".pdf").read_bytes()[:4] == b"%PDF"
        assert f"({Path(name).with_suffix('.pdf')})" in md
        assert base64.b64encode(f.read_bytes()).decode("ascii") in page
    assert page.count("data:image/png;base64,") == len(pngs)
    assert "seed 1" in md and "3 Monte Carlo runs" in md


def test_report_replaces_only_its_own_files(report_dir):
    names = {p.name for p in report_dir.iterdir()}
    listed = json.loads((report_dir / "manifest.json").read_text())["files"]
    assert "z_old.png" not in names and names == set(listed) | {"manifest.json"}
    for name, digest in listed.items():
        assert hashlib.sha256((report_dir / name).read_bytes()).hexdigest() == digest, name
    assert not [p for p in report_dir.parent.iterdir() if p.name.startswith(".out.")]  # no temporary left


def test_report_claims_table_is_verify(report_dir, doc, small_far):
    from cpsdesign.verification.pipeline import verify_bundle

    md = (report_dir / "report.md").read_text(encoding="utf-8")
    table = md.split("## Claims")[1]
    rows = [row.split(" | ") for row in table.splitlines() if row.startswith("| ")][1:]  # after the header
    cells = {row[0][2:]: row for row in rows if not row[0].startswith("| ---")}
    report = verify_bundle(report_dir.parent / "bundle", seed=1, runs=3)
    assert list(cells) == [c.id for c in report.claims]
    for c in report.claims:
        assert cells[c.id][2] == c.comparison(), c.id
        if c.statistical:
            assert cells[c.id][3] and cells[c.id][4], c.id  # p-value and level shown
    ok = sum(c.passed for c in report.claims)
    assert f"{ok} of {len(report.claims)} claims" in md


def test_report_table_has_every_paper_number(report_dir):
    md = (report_dir / "report.md").read_text(encoding="utf-8")
    table = md.split("## Paper vs cpsdesign")[1].split("## Scenarios")[0]
    printed = [row.split(" | ")[1] for row in table.splitlines() if row.startswith("| ") and " | " in row]
    for p in ("0.4000", "1.1099e-3", "6.2406", "1.0997", "11.3450", "0.1433", "1.0474", "129.15",
              "53.2207", "-9.7366", "-62.9573", "180", "about 3"):
        assert p in printed, p
    # The known discrepancy: Pi_a = -I is not invisible to the regular detector.
    row = next(r for r in table.splitlines() if "multiplicative stealthy attack Pi_a = -I" in r)
    assert "invisible" in row and "≠" in row and "-1.5 I" in row


@pytest.mark.parametrize("plant", ["quadruple_tank", "cart_pendulum"])
def test_report_succeeds_for_a_plant_without_paper_comparison(plant, tmp_path, small_far):
    d = bundle.read(GOLDEN / plant)
    assert not d.plant_file.report.paper_comparison
    res = runner.invoke(app, ["report", str(GOLDEN / plant), "-o", str(tmp_path / "r"), "--runs", "2", "-q"])
    assert res.exit_code == 0, res.output
    md = (tmp_path / "r" / "report.md").read_text(encoding="utf-8")
    assert "Paper vs cpsdesign" not in md and md.startswith(f"# {d.name}: cpsdesign report")
    assert d.moving_target is None  # no moving-target figure then
    assert re.findall(r"\]\(([^)]+\.png)\)", md) == [f"{s}.png" for k, s in fg.FIGURE_FILES.items()
                                                      if k != "moving_target"]


def test_report_refuses_a_foreign_directory(doc, tmp_path):
    bundle.write(doc, tmp_path / "bundle")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    res = runner.invoke(app, ["report", str(tmp_path / "bundle"), "-o", str(foreign), "--runs", "1"])
    assert res.exit_code == EXIT_INVALID and "--force" in res.output
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


def test_report_refuses_scenarios_the_design_cannot_run(doc, tmp_path):
    one = edited(doc, lambda d: d["modes"].pop("reconfigured"))
    bundle.write(one, tmp_path / "nominal")
    res = runner.invoke(app, ["report", str(tmp_path / "nominal"), "-o", str(tmp_path / "r"), "--runs", "1"])
    assert res.exit_code == EXIT_INVALID and "reconfigured" in res.output
    assert not (tmp_path / "r").exists()


def test_a_failing_report_leaves_the_directory_as_it_was(doc, tmp_path, monkeypatch):
    bundle.write(doc, tmp_path / "bundle")
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("# previous\n")
    (out / "manifest.json").write_text(json.dumps({"format": "cpsdesign-report/1", "files": {"report.md": "0"}}))
    monkeypatch.setattr("cpsdesign.verification.pipeline.verify_bundle", lambda *a, **k: Report("b", ()))

    def broken(*_a, **_k):
        raise RuntimeError("drawing failed")

    monkeypatch.setattr("cpsdesign.report.figures.suite_figure", broken)
    with pytest.raises(RuntimeError, match="drawing failed"):
        make_report(tmp_path / "bundle", out, runs=1, force=True)
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "report.md"]
    assert (out / "report.md").read_text() == "# previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bundle", "out"]


def test_report_rejects_zero_runs(doc, tmp_path):
    bundle.write(doc, tmp_path / "bundle")
    res = runner.invoke(app, ["report", str(tmp_path / "bundle"), "-o", str(tmp_path / "r"), "--runs", "0"])
    assert res.exit_code == EXIT_INVALID
