"""Design campaigns: many synth + verify runs as Dask tasks, with the results in a Parquet table (``cpsdesign sweep``).

A campaign runs over a grid, a random plant family or a 1-D search, or evaluates one design over a
plant family (``fixed_design``); docs/sweep.md is the user reference.

- :mod:`.spec`: the sweep file's strict schema; :mod:`.load`: :func:`load_sweep`, reading and checking a file.
- :mod:`.points`: each point's parameters, id and seed, and its plant document.
- :mod:`.job`: one point's synth + verify as a flat record (:func:`evaluate_point`).
- :mod:`.robust_job`: one member of a fixed-design sweep (the design of the base plant evaluated on
  the member, :mod:`cpsdesign.verification.robust`) as a flat record.
- :mod:`.table`: the results directory and its Parquet schema.
- :mod:`.run`: :func:`run_sweep` on ``dask.distributed``.
- :mod:`.summary`: best feasible points and the Pareto front (:func:`summarize`).

``dask[distributed]`` and ``pyarrow`` are the optional extra ``cpsdesign[sweep]``; they are
imported only when a sweep runs.
"""

from .job import evaluate_point
from .points import Point, apply_point, grid_points, make_point
from .run import SearchResult, SweepResult, connect, run_sweep
from .load import load_sweep, parse_sweep
from .spec import Sweep
from .summary import Summary, summarize
from .table import read_results, results_schema

__all__ = ["Point", "SearchResult", "Summary", "Sweep", "SweepResult", "apply_point", "connect", "evaluate_point",
           "grid_points", "load_sweep", "make_point", "parse_sweep", "read_results", "results_schema",
           "run_sweep", "summarize"]
