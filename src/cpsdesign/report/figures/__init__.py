"""Figures of ``cpsdesign report``: one per scenario suite, drawn from its seeded traces, and the objective
systems' singular values.

* :func:`suite_figure` -- the figure of one suite from :func:`cpsdesign.verification.montecarlo.traces.suite_traces`
  (:mod:`.suites`, :mod:`.stealthy`): statistics against thresholds, simulated alarm rates beside the
  predicted per-sample alarm probabilities, simulated deviations beside their predictions, and the
  scenario's intervals.
* :func:`objectives_figure` -- singular values of every mode's (55) and (56) objective systems and of
  the traditional objective, with their ``gamma`` and peak frequency (:mod:`.objectives`).
* :func:`save_figure` -- PNG (RGBA, no palette) and PDF (vector) beside it.

Output names and units come from the plant file's ``report.outputs`` (else ``y[i]``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from matplotlib.figure import Figure

from ...synthesis.pipeline import Design
from ...verification.montecarlo.traces import SuiteTraces
from .common import DPI, WIDTH_IN, output_names, save_figure
from .moving_target import moving_target_figure
from .objectives import objectives_figure
from .stealthy import stealthy_figure
from .suites import attack_figure, fault_figure, switch_figure, traditional_figure

#: File stem of each figure of the report, in report order.
FIGURE_FILES = {"fault": "a_fault", "attack": "b_attack", "switch": "c_switch", "traditional": "d_traditional",
                "stealthy": "e_stealthy", "objectives": "f_objectives", "moving_target": "g_moving_target"}

_SUITE_FIGURES: dict[str, Callable[[SuiteTraces, Design], Figure]] = {
    "fault": fault_figure, "attack": attack_figure, "switch": switch_figure, "traditional": traditional_figure,
    "stealthy": stealthy_figure}


def suite_figure(traces: SuiteTraces, design: Design) -> Figure:
    """The figure of ``traces.suite``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return _SUITE_FIGURES[traces.suite](traces, design)


__all__ = ["DPI", "FIGURE_FILES", "WIDTH_IN", "moving_target_figure", "objectives_figure", "output_names", "save_figure", "suite_figure"]
