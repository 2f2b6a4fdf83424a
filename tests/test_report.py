"""The case-study report: every number of the paper beside ours."""

from __future__ import annotations

import pytest

from cpsdesign.bundle import bundle_dict
from cpsdesign.design import design
from cpsdesign.model import load_plant
from cpsdesign.report import Figure, _agrees, paper_comparison, write_report

from conftest import ROBOTINO_YAML


@pytest.fixture(scope="module")
def rows():
    return paper_comparison(bundle_dict(design(load_plant(ROBOTINO_YAML))), {"switch_off_delay": 2.9})


def test_every_paper_number_is_listed(rows):
    printed = [r.paper for r in rows]
    # The numbers printed in the paper's section "An experimental study".
    for p in ("0.4000", "1.1099e-3", "6.2406", "1.0997", "11.3450", "0.1433", "1.0474", "129.15",
              "53.2207", "-9.7366", "-62.9573", "180", "3"):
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
    assert _agrees(printed, value) is ok


def test_write_report(rows, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3), dpi=100)
    ax.plot([0, 1], [0, 1])
    png = tmp_path / "out" / "fig.png"
    png.parent.mkdir()
    fig.savefig(png)
    plt.close(fig)
    md, html = write_report(tmp_path / "out", "robotino", rows, [Figure(png, "a test figure")])
    text = md.read_text()
    assert "| gamma_r_y, nominal (56) | 6.2406 |" in text and "![a test figure](fig.png)" in text
    page = html.read_text()
    assert "data:image/png;base64," in page and "129.15" in page
