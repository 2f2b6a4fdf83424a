"""The results directory: ``sweep.json`` and the Parquet table ``points/part-*.parquet``.

Results stream: every batch of finished points becomes one Parquet file, written to a temporary
name and renamed into ``points/`` when complete, so an interrupted sweep leaves only complete
files, and ``--resume`` reads them (the points already there are skipped). The schema is explicit
(:func:`results_schema`): it follows from the sweep file alone, never from the values.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

from .. import __version__
from ..bundle.outpath import check_directory_target, install_directory, translated
from ..errors import InputError, OutputExistsError, Problem
from .job import delay_columns, design_columns
from .points import column_types
from .robust_job import member_columns
from .spec import Sweep

__all__ = ["MANIFEST", "PARTS", "ResultsWriter", "check_results_target", "locked", "open_results", "read_results",
           "results_schema"]

#: The results directory's manifest and the directory of its Parquet parts.
MANIFEST = "sweep.json"
PARTS = "points"
FORMAT = "cpsdesign-sweep/1"
WHAT = "a cpsdesign sweep results directory"


def _arrow(kind: str):
    import pyarrow as pa

    return {"int": pa.int64(), "float": pa.float64(), "string": pa.string(), "bool": pa.bool_()}[kind]


def results_schema(sweep: Sweep):
    """The ``pyarrow.Schema`` of the sweep's table (module docstring; docs/sweep.md lists the columns).

    A fixed-design sweep has the member's columns (:func:`~.robust_job.member_columns`) in place of
    the design's, and ``evaluate_seconds`` in place of ``synth_seconds``, ``verify_seconds``."""
    import pyarrow as pa

    fields = [pa.field("point_id", pa.string(), nullable=False)]
    fields += [pa.field(name, _arrow(kind), nullable=False) for name, kind in column_types(sweep.doc).items()]
    fields += [pa.field("seed", pa.int64(), nullable=False), pa.field("outcome", pa.string(), nullable=False),
               pa.field("exit_code", pa.int32()), pa.field("error", pa.string()), pa.field("message", pa.string())]
    numbers = member_columns(sweep.mode_names) if sweep.fixed_design else design_columns(sweep.mode_names)
    fields += [pa.field(name, _arrow(kind)) for name, kind in numbers]
    if not sweep.fixed_design and sweep.doc.verify is not False:
        fields += [pa.field(name, _arrow(kind)) for name, kind in delay_columns()]
    fields += [pa.field("n_claims", pa.int32()), pa.field("n_failed", pa.int32()),
               pa.field("failed_claims", pa.string())]
    if sweep.doc.keep.claims:
        claim = pa.struct([("id", pa.string()), ("kind", pa.string()), ("value", pa.float64()),
                           ("relation", pa.string()), ("bound", pa.float64()), ("lower", pa.float64()),
                           ("upper", pa.float64()), ("p_value", pa.float64()), ("level", pa.float64()),
                           ("passed", pa.bool_()), ("description", pa.string())])
        fields.append(pa.field("claims", pa.list_(claim)))
    times = ("evaluate_seconds",) if sweep.fixed_design else ("synth_seconds", "verify_seconds")
    fields += [pa.field(name, pa.float64()) for name in times]
    return pa.schema(fields, metadata={"format": FORMAT})


def _manifest(sweep: Sweep) -> dict[str, Any]:
    return {"format": FORMAT, "version": __version__, "sweep": sweep.source, "base": sweep.base_source,
            "fingerprint": sweep.fingerprint, "columns": list(column_types(sweep.doc))}


#: The files a sweep writes into its results directory (``--force`` replaces a directory holding only these).
WRITTEN = (MANIFEST, PARTS, "summary.md", "pareto.png")
#: A part in ``points/`` and the temporary file it is written to first.
_PART = re.compile(r"part-\d{6,}\.parquet|\.part-[^/]*\.tmp")


def _owned(path: Path) -> str | None:
    """``None`` when ``path`` holds the ``sweep.json`` of a results directory (what ``--resume`` needs)."""
    try:
        info = os.lstat(path / MANIFEST)
        if not stat.S_ISREG(info.st_mode):
            return f"its {MANIFEST} is not a regular file"
        doc = json.loads((path / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return f"found a directory without {MANIFEST}"
    except (OSError, ValueError, RecursionError):
        return f"found an unreadable {MANIFEST}"
    return None if isinstance(doc, dict) and doc.get("format") == FORMAT else f"found a foreign {MANIFEST}"


def _replaceable(path: Path) -> str | None:
    """``None`` when ``path`` is a results directory holding nothing but what a sweep writes
    (:data:`WRITTEN`, and only parts in ``points/``): what ``--force`` may replace."""
    reason = _owned(path)
    if reason:
        return reason
    others = sorted(p.name for p in path.iterdir() if p.name not in WRITTEN)
    parts = path / PARTS
    if parts.is_symlink() or (os.path.lexists(parts) and not parts.is_dir()):
        others.append(PARTS)
    elif parts.is_dir():
        others += sorted(f"{PARTS}/{p.name}" for p in parts.iterdir() if not _PART.fullmatch(p.name) or p.is_dir())
    if others:
        shown = ", ".join(repr(n)[:60] for n in others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
        return f"it holds {shown}, which the sweep did not write"
    return None


@contextmanager
def locked(out: str | Path) -> Iterator[None]:
    """Hold an exclusive lock on the results directory ``out`` (``flock`` of its ``sweep.json``,
    released when the block ends or the process dies, also by ``SIGKILL``).

    Raises
    ------
    OutputExistsError
        Another process holds the lock (a sweep writing or resuming ``out``).
    OutputError
        ``sweep.json`` cannot be opened.
    """
    out = Path(out)
    with translated(out):
        fd = os.open(out / MANIFEST, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputExistsError(f"{out}: another cpsdesign sweep is writing these results (it holds the lock "
                                    f"on {MANIFEST}); nothing was changed") from None
        yield
    finally:
        os.close(fd)


def open_results(sweep: Sweep, out: str | Path, *, resume: bool = False, force: bool = False) -> Path:
    """Create the results directory ``out`` (atomically, with its manifest) or, with ``resume``,
    check that the existing one holds results of this sweep.

    Raises
    ------
    OutputExistsError
        ``out`` exists without ``resume`` or ``force``; ``force`` replaces only a results directory
        holding nothing but what a sweep writes (``sweep.json``, ``points/part-*.parquet``,
        ``summary.md``, ``pareto.png``): never a file the user added.
    InputError
        ``resume`` on a directory of another sweep (a different base plant, verify options or kept
        columns: the fingerprint in ``sweep.json`` differs). ``resume`` of a missing ``out`` creates it.
    OutputError
        The operating system refused.
    """
    out = Path(out)
    if resume and os.path.lexists(out):
        reason = _owned(out)
        if reason:
            raise OutputExistsError(f"{out}: --resume needs a sweep results directory; {reason}")
        old = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
        if old.get("fingerprint") != sweep.fingerprint or old.get("columns") != list(column_types(sweep.doc)):
            raise InputError([Problem("", f"the sweep whose results are in {out}",
                                      "a sweep with another base plant, set, verify, keep or columns")], sweep.source)
        with translated(out):
            (out / PARTS).mkdir(exist_ok=True)
        return out
    text = json.dumps(_manifest(sweep), indent=1) + "\n"

    def fill(tmp: Path) -> None:
        (tmp / MANIFEST).write_text(text, encoding="utf-8")
        (tmp / PARTS).mkdir()

    return install_directory(out, fill, force=force, owned=_replaceable, what=WHAT)


def check_results_target(out: str | Path, force: bool) -> None:
    """Raise (as :func:`open_results` would) unless a new results directory may be created at ``out``."""
    check_directory_target(Path(out), force, _replaceable, WHAT)


def read_results(out: str | Path, schema=None):
    """The table of every point in ``out`` (``None`` when there is none yet), sorted by ``point_id``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((Path(out) / PARTS).glob("part-*.parquet"))
    if not files:
        return None
    tables = [pq.read_table(f, schema=schema) for f in files]
    return pa.concat_tables(tables).sort_by("point_id")


class ResultsWriter:
    """Writes batches of records as Parquet parts of ``out`` (each complete before it is visible)."""

    def __init__(self, out: str | Path, schema) -> None:
        self.dir = Path(out) / PARTS
        self.schema = schema
        self.count = len(list(self.dir.glob("part-*.parquet")))
        self.written = 0

    def write(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Write ``records`` (every column of the schema; missing ones are null) as one part."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = [{name: r.get(name) for name in self.schema.names} for r in records]
        if not rows:
            return
        table = pa.Table.from_pylist(rows, schema=self.schema)
        with translated(self.dir):
            fd, tmp = tempfile.mkstemp(prefix=".part-", suffix=".tmp", dir=self.dir)
            os.close(fd)
            try:
                pq.write_table(table, tmp)
                while True:
                    target = self.dir / f"part-{self.count:06d}.parquet"
                    self.count += 1
                    if not target.exists():
                        os.rename(tmp, target)
                        break
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        self.written += len(rows)
