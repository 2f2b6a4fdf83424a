"""Running a sweep on ``dask.distributed``: every point is one task (:func:`~.job.evaluate_point`).

The client is the caller's, or one connected to ``scheduler`` (an existing cluster), or a
``LocalCluster`` of ``workers`` single-threaded worker processes (default: one per CPU). At most
:data:`IN_FLIGHT` tasks per worker are submitted at a time, so a sweep of 10^6 points does not
build 10^6 futures. Finished points are written in batches (:class:`~.table.ResultsWriter`);
points already in the table are skipped (``resume``).
"""

from __future__ import annotations

import logging
import math
import os
import re
import socket
import struct
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from ..errors import InputError, Problem
from ..progress import Progress
from .job import ERROR, OK, PointResult, evaluate_point
from .points import Point, apply_point, grid_points, make_point, search_column
from .robust_job import evaluate_member
from .spec import Sweep, robust_options
from .table import ResultsWriter, check_results_target, locked, open_results, read_results, results_schema

__all__ = ["IN_FLIGHT", "SearchResult", "SweepResult", "connect", "nominal_document", "run_sweep", "search_rounds"]

#: Tasks in flight per worker.
IN_FLIGHT = 4
#: A batch of finished points is written when it holds this many points or is this old (s).
BATCH_POINTS, BATCH_SECONDS = 32, 10.0

#: Seconds to wait for an existing scheduler (``scheduler``).
CONNECT_SECONDS = 30

#: ``exit_code(error class or None, claims passed or None)``: the code recorded for a point.
ExitCode = Callable[["type[BaseException] | None", "bool | None"], int]


@dataclass(frozen=True)
class SearchResult:
    """The bracket ``[lower, upper]`` (at most ``tolerance`` wide) in which ``column`` crosses
    ``target``, ``estimate``, the linear interpolation of the crossing in it, and the ``rounds`` run."""

    column: str
    target: float
    lower: float
    upper: float
    estimate: float
    rounds: int


@dataclass(frozen=True)
class SweepResult:
    """What a run did: ``points`` of the sweep, ``skipped`` (already in the table), ``evaluated``
    and, among them, ``failed`` (outcome not ``ok``); the search's result for a search sweep."""

    out: Path
    points: int
    skipped: int
    evaluated: int
    failed: int
    seconds: float
    search: SearchResult | None = None


@contextmanager
def connect(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A ``distributed.Client`` of the scheduler at ``scheduler``, or of a ``LocalCluster`` of
    ``workers`` single-threaded worker processes (default: one per CPU) that lives as long as the
    context.

    Raises
    ------
    InputError
        ``scheduler`` cannot be reached within :data:`CONNECT_SECONDS`.
    """
    with _client(None, scheduler, workers) as c:
        yield c


@contextmanager
def _client(client, scheduler: str | None, workers: int | None) -> Iterator[Any]:
    if client is not None:
        yield client
        return
    from distributed import Client, LocalCluster

    if scheduler:
        deadline = time.monotonic() + CONNECT_SECONDS
        probe_scheduler(scheduler, CONNECT_SECONDS)
        try:
            c = Client(scheduler, timeout=max(1.0, deadline - time.monotonic()))
        except (OSError, TimeoutError, ValueError, TypeError, MemoryError) as exc:
            raise InputError([Problem("", "the address of a running Dask scheduler",
                                      f"{scheduler!r}: {type(exc).__name__}: {exc}")], "--scheduler") from None
        with c:
            yield c
        return
    n = int(workers or os.cpu_count() or 1)
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        yield c


def _bad_scheduler(scheduler: str, found: str) -> InputError:
    return InputError([Problem("", "the address of a running Dask scheduler (tcp://HOST:PORT)",
                               f"{scheduler!r}: {found}")], "--scheduler")


def probe_scheduler(scheduler: str, seconds: float) -> None:
    """Check within ``seconds`` in all (connect and handshake) that ``scheduler`` is a Dask scheduler.

    The address must be ``tcp://HOST:PORT`` (or ``HOST:PORT``; ``inproc://`` of a scheduler in this
    process is passed on unchecked) with a port in 1..65535, checked
    before anything is opened. A Dask server writes its handshake first, so the first 8 bytes it
    sends (the length of that message) must arrive in time and be a plausible length: a listener
    that accepts and never answers, or a service that waits for a request (HTTP), is refused after
    ``seconds``, and one that answers something else at once.

    Raises
    ------
    InputError
        On ``--scheduler``, with the reason.
    """
    if scheduler.startswith("inproc://"):
        return  # a scheduler of this process (LocalCluster(processes=False)): nothing to wait for
    m = re.fullmatch(r"(?:tcp://)?(\[[0-9A-Fa-f:.]+\]|[^:/\[\]\s]+):(\d{1,10})/?", scheduler.strip())
    if m is None:
        scheme = scheduler.split("://")[0] + "://" if "://" in scheduler else ""
        raise _bad_scheduler(scheduler, f"the scheme {scheme} is not supported" if scheme and scheme != "tcp://"
                             else "not of the form tcp://HOST:PORT")
    host, port = m.group(1).strip("[]"), int(m.group(2))
    if not 1 <= port <= 65535:
        raise _bad_scheduler(scheduler, f"the port {port} is not in 1..65535")
    deadline = time.monotonic() + seconds
    head = b""
    try:
        with socket.create_connection((host, port), timeout=seconds) as conn:
            while len(head) < 8:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError
                conn.settimeout(left)
                chunk = conn.recv(8 - len(head))
                if not chunk:
                    raise _bad_scheduler(scheduler, "it closed the connection without a Dask handshake")
                head += chunk
    except (TimeoutError, socket.timeout):
        raise _bad_scheduler(scheduler, f"no Dask handshake within {seconds:g} s (connect and handshake; a "
                             "service that is not a Dask scheduler, or one that does not answer)") from None
    except OSError as exc:
        raise _bad_scheduler(scheduler, f"{type(exc).__name__}: {exc.strerror or exc}") from None
    size = struct.unpack("Q", head)[0]
    if not 0 < size <= 2 ** 20:
        raise _bad_scheduler(scheduler, f"not a Dask scheduler (its first message announces {size} bytes)")


def _workers(client) -> int:
    try:
        return max(1, len(client.scheduler_info().get("workers", {})))
    except Exception:  # noqa: BLE001 -- only a sizing hint
        return 1


class _Runner:
    """Submits points, records their results and reports progress."""

    def __init__(self, sweep: Sweep, out: Path, client, progress: Progress | None, exit_code: ExitCode | None,
                 total: int, nominal: dict | None = None) -> None:
        self.sweep, self.client, self.exit_code = sweep, client, exit_code
        # A fixed-design sweep: the nominal bundle document, sent to the cluster once.
        self.nominal = None if nominal is None else client.scatter(nominal, hash=False)
        self.ropts = robust_options(sweep.doc).model_dump() if sweep.fixed_design else None
        self.progress = progress
        self.writer = ResultsWriter(out, results_schema(sweep))
        self.done = read_results(out, self.writer.schema)
        self.known: dict[str, dict] = ({} if self.done is None else
                                       {r["point_id"]: r for r in self.done.select(self._light()).to_pylist()})
        self.total, self.count, self.skipped, self.evaluated, self.failed = total, 0, 0, 0, 0
        verify = sweep.doc.verify
        self.vopts = None if verify is False else {"scenarios": verify.scenarios, "runs": verify.runs}

    def _say(self, what: str) -> None:
        if self.progress is not None:
            self.progress(f"{self.count}/{self.total} {what}", self.count / max(self.total, 1))

    def _light(self) -> list[str]:
        return [n for n in self.writer.schema.names if n != "claims"]

    def run(self, points: Sequence[Point]) -> dict[str, dict]:
        """Evaluate the points not yet in the table; return every point's record (without claims)."""
        from distributed import as_completed

        out: dict[str, dict] = {}
        todo: dict[str, Point] = {}
        for p in points:
            if p.id in self.known:
                out[p.id] = self.known[p.id]
                self.skipped += 1
                self.count += 1
                self._say(f"point {p.id} already in the table")
            else:
                todo.setdefault(p.id, p)
        window = IN_FLIGHT * _workers(self.client)
        pending, batch, last = iter(todo.values()), [], time.monotonic()
        running: dict[Any, Point] = {}
        ac = as_completed(loop=self.client.loop)
        for p in _take(pending, window):
            ac.add(self._submit(p, running))
        try:
            for fut in ac:
                rec = self._finish(self._result(fut, running.pop(fut)))
                out[rec["point_id"]] = {k: v for k, v in rec.items() if k != "claims"}
                batch.append(rec)
                for p in _take(pending, 1):
                    ac.add(self._submit(p, running))
                if len(batch) >= BATCH_POINTS or time.monotonic() - last > BATCH_SECONDS:
                    self.writer.write(batch)
                    batch, last = [], time.monotonic()
        finally:
            self.writer.write(batch)
            for fut in running:
                fut.cancel()
        self.known.update(out)
        return out

    def _submit(self, p: Point, running: dict):
        doc = apply_point(self.sweep, p.params)
        key, keep = f"cpsdesign-point-{p.id}-{time.monotonic_ns()}", self.sweep.doc.keep.claims
        if self.nominal is not None:
            fut = self.client.submit(evaluate_member, self.nominal, self.sweep.fingerprint, doc, p, self.ropts, keep,
                                     pure=False, key=key)
        else:
            fut = self.client.submit(evaluate_point, doc, p, self.vopts, keep, pure=False, key=key)
        running[fut] = p
        return fut

    @staticmethod
    def _result(fut, p: Point) -> PointResult:
        """The task's result; a task that did not return (its worker died, the cluster lost it) is
        the point's error (the job itself never raises)."""
        try:
            return fut.result()
        except Exception as exc:  # noqa: BLE001 -- a failed point is recorded, never fatal
            rec = {"point_id": p.id, **p.params, "seed": p.seed, "outcome": ERROR, "error": type(exc).__name__,
                   "message": f"the task did not return: {type(exc).__name__}: {exc}"}
            return PointResult(rec, type(exc), None)

    def _finish(self, res: PointResult) -> dict:
        rec = dict(res.record)
        rec["exit_code"] = None if self.exit_code is None else int(self.exit_code(res.error, res.passed))
        self.evaluated += 1
        self.failed += rec["outcome"] != OK
        self.count += 1
        self._say(f"point {rec['point_id']}: {rec['outcome']}")
        return rec


def _take(it: Iterator[Point], n: int) -> list[Point]:
    out = []
    for _ in range(n):
        try:
            out.append(next(it))
        except StopIteration:
            break
    return out


def search_rounds(width: float, tolerance: float, per_round: int) -> int:
    """Rounds (the first included) that shrink a bracket of ``width`` to ``tolerance``: each keeps
    one of ``per_round + 1`` equal sub-intervals."""
    return max(1, math.ceil(math.log(width / tolerance) / math.log(per_round + 1) - 1e-12))


def _unique(points: list[Point]) -> list[Point]:
    seen: set[str] = set()
    out = []
    for p in points:
        if p.id not in seen:
            seen.add(p.id)
            out.append(p)
    return out


def run_sweep(sweep: Sweep, out: str | Path, *, client=None, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, force: bool = False,
              progress: Progress | None = None, exit_code: ExitCode | None = None) -> SweepResult:
    """Run every point of ``sweep`` (synth + verify) and write the results table into ``out``.

    A fixed-design sweep (``fixed_design: true``) synthesizes once at the base plant, here, and
    evaluates that design on every family member as one task each
    (:func:`~.robust_job.evaluate_member`).

    Parameters
    ----------
    sweep : Sweep
        From :func:`cpsdesign.sweep.load_sweep`.
    out : path
        The results directory (``sweep.json``, ``points/part-*.parquet``).
    client : distributed.Client, optional
        Run on this client's cluster (otherwise one is made from ``scheduler`` or ``workers``).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``).
    workers : int, optional
        Worker processes of the local cluster (default: the number of CPUs).
    resume : bool
        Continue the sweep whose results are in ``out``: its points are skipped (a missing ``out``
        is created).
    force : bool
        Replace an existing results directory (never anything else).
    progress : callable, optional
        ``progress(message, fraction)`` (:class:`cpsdesign.progress.Progress`) after every point: the
        message ``"<done>/<total> point <id>: <outcome>"``, the fraction ``done / total``.
    exit_code : callable, optional
        ``exit_code(error class or None, claims passed or None)``: the exit code recorded per point
        (the command line's table); without it, ``exit_code`` is null.

    Raises
    ------
    InputError
        ``scheduler`` cannot be reached; ``resume`` on results of another sweep; for a search, a
        bracket in which the target column does not cross the target.
    CpsDesignError
        A fixed-design sweep whose base plant cannot be designed (:func:`nominal_document`).
    OutputExistsError, OutputError
        As :func:`cpsdesign.sweep.table.open_results`.
    """
    with ExitStack() as held:
        return _run_locked(held, sweep, out, client, scheduler, workers, resume, force, progress, exit_code)


def _run_locked(held: ExitStack, sweep: Sweep, out: str | Path, client, scheduler: str | None,
                workers: int | None, resume: bool, force: bool, progress: Progress | None,
                exit_code: ExitCode | None) -> SweepResult:
    """:func:`run_sweep` with the results directory locked (:func:`~.table.locked`, held by ``held``)
    from before its table is read until the last part is written: of two concurrent ``--resume``
    runs one works and the other is refused."""
    t0 = time.perf_counter()
    if resume:
        out = open_results(sweep, out, resume=True)
        held.enter_context(locked(out))
    else:
        check_results_target(out, force)  # before a cluster is started or reached
    if sweep.fixed_design:
        root = robust_options(sweep.doc).seed
    else:
        root = 0 if sweep.doc.verify is False else sweep.doc.verify.seed
    s = sweep.doc.search
    if s is not None:
        lo, hi = s.bracket
        total = 2 + s.points_per_round * min(search_rounds(hi - lo, s.tolerance, s.points_per_round), s.max_rounds)
    else:
        points = _unique([make_point(p, root) for p in grid_points(sweep)])
        total = len(points)
    nominal = nominal_document(sweep) if sweep.fixed_design else None
    with _client(client, scheduler, workers) as c:
        if not resume:
            out = open_results(sweep, out, force=force)
            held.enter_context(locked(out))
        runner = _Runner(sweep, Path(out), c, progress, exit_code, total, nominal)
        found = None
        if s is not None:
            found = _search(sweep, runner, root)
        else:
            runner.run(points)
    return SweepResult(Path(out), runner.count, runner.skipped, runner.evaluated, runner.failed,
                       time.perf_counter() - t0, found)


def nominal_document(sweep: Sweep) -> dict:
    """The bundle document of the design synthesized at the sweep's base plant (a fixed-design sweep).

    Raises
    ------
    CpsDesignError
        The base plant file is invalid or its design fails (the sweep cannot start).
    """
    from ..bundle.io import to_document
    from ..plantfile.read import parse_plant
    from ..synthesis.pipeline import design

    return to_document(design(parse_plant(sweep.base, source=sweep.base_source)))


def _search(sweep: Sweep, runner: _Runner, root: int) -> SearchResult:
    """The bracketing search of ``sweep.doc.search`` (:class:`~.spec.Search`)."""
    s = sweep.doc.search
    assert s is not None  # a search sweep
    col, target, name = s.target.column, s.target.value, search_column(s)
    lo, hi = s.bracket
    k = s.points_per_round
    xs = [lo, hi] + [lo + (hi - lo) * j / (k + 1) for j in range(1, k + 1)]
    values: dict[float, float | None] = {}
    for rounds in range(s.max_rounds + 1):
        pts = [make_point({name: float(x)}, root) for x in xs]
        recs = runner.run(pts)
        for x, p in zip(xs, pts):
            v = recs[p.id].get(col)
            values[float(x)] = None if v is None or recs[p.id]["outcome"] == "error" else float(v) - target
        lo, hi = _bracket(sweep, values, lo, hi, col, target)
        if hi - lo <= s.tolerance:
            f_lo, f_hi = values[lo], values[hi]
            assert f_lo is not None and f_hi is not None  # _bracket refuses a failed point
            est = lo if f_hi == f_lo else lo + (hi - lo) * f_lo / (f_lo - f_hi)
            return SearchResult(col, target, lo, hi, est, rounds + 1)
        xs = [lo + (hi - lo) * j / (k + 1) for j in range(1, k + 1)]
    raise InputError([Problem("search.max_rounds", f"enough rounds to reach the tolerance {s.tolerance:g}",
                              f"the bracket [{lo:.9g}, {hi:.9g}] after {s.max_rounds} rounds")], sweep.source)


def _bracket(sweep: Sweep, values: dict[float, float | None], lo: float, hi: float, col: str,
             target: float) -> tuple[float, float]:
    """The first sub-interval of ``[lo, hi]`` between evaluated points where ``column - target`` changes sign."""
    xs = sorted(x for x in values if lo <= x <= hi)
    bad = [x for x in xs if values[x] is None]
    if bad:
        raise InputError([Problem("search", f"a bracket in which every point has {col}",
                                  f"no value at {bad[0]:.9g} (the point failed; see its message in the table)")],
                         sweep.source)
    known = {x: v for x in xs if (v := values[x]) is not None}  # every x (bad is empty)
    for a, b in zip(xs, xs[1:]):
        if known[a] == 0.0:
            return a, a
        if known[a] * known[b] <= 0.0:
            return a, b
    found = ", ".join(f"{known[x] + target:.6g}" for x in (xs[0], xs[-1]))
    raise InputError([Problem("search", f"a bracket over which {col} crosses {target:g}",
                              f"{col} = {found} at its ends and no crossing between")], sweep.source)
