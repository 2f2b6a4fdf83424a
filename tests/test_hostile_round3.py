"""Hostile input, round 3 (issue 22): the reproducers of the output rule, the hangs and the internal errors.

The output rule: without ``--force`` an existing target is refused (exit 2); ``--force`` replaces only
what cpsdesign wrote (a manifest lists its files) and never a file it did not write; every write is
atomic; of concurrent writers one wins and the others exit 2. The user-file cases compare the user's
files byte for byte afterwards.
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import ROBOTINO_YAML, ROOT
from typer.testing import CliRunner

from cpsdesign.bundle import io as bundle
from cpsdesign.bundle import outpath
from cpsdesign.cli.app import EXIT_INVALID, EXIT_OK, app
from cpsdesign.errors import OutputError, OutputExistsError

runner = CliRunner()
GOLDEN = ROOT / "designs" / "golden" / "robotino"


def _cli(*args):
    return runner.invoke(app, [str(a) for a in args])


def _snapshot(d: Path) -> dict[str, bytes]:
    """Every file under ``d`` (relative path: bytes)."""
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


def _one_error(res) -> None:
    assert res.output.count("error:") == 1, res.output


# ---------------------------------------------------------------------------------------------
# report -o


def _users_report_dir(tmp_path: Path) -> Path:
    d = tmp_path / "proj"
    d.mkdir()
    (d / "report.md").write_text("# my notes\n\n![d](diagram.png) [n](notes.pdf)\n")
    (d / "diagram.png").write_bytes(b"\x89PNG my diagram")
    (d / "notes.pdf").write_bytes(b"%PDF my notes")
    (d / "a_fault.png").write_bytes(b"\x89PNG mine")
    (d / "report.html").write_text("<p>mine</p>")
    (d / "todo.txt").write_text("keep me")
    return d


@pytest.mark.parametrize("force", [False, True])
def test_report_never_touches_a_users_directory(tmp_path, force):
    d = _users_report_dir(tmp_path)
    before = _snapshot(d)
    res = _cli("report", GOLDEN, "-o", d, "--runs", "2", *(["--force"] if force else []))
    assert res.exit_code == EXIT_INVALID, res.output
    _one_error(res)
    assert ("no readable manifest.json of a cpsdesign report" if force else "exists; pass --force") in res.output.replace("\n", " ")
    assert _snapshot(d) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["proj"]  # no temporary left


def test_report_refuses_an_existing_empty_directory_without_force(tmp_path):
    (tmp_path / "r").mkdir()
    res = _cli("report", GOLDEN, "-o", tmp_path / "r", "--runs", "1")
    assert res.exit_code == EXIT_INVALID and "exists; pass --force" in res.output
    assert list((tmp_path / "r").iterdir()) == []


# ---------------------------------------------------------------------------------------------
# sweep --force and concurrent --resume


@pytest.fixture
def sweep_file(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"base": str(ROBOTINO_YAML), "grid": [{"path": "design.far", "values": [0.01, 0.05]}],
                                 "verify": False}))
    return f


def _results_dir(tmp_path: Path, sweep_file: Path) -> Path:
    """A results directory of ``sweep_file`` as a sweep leaves it (its sweep.json, a part, summary.md)."""
    from cpsdesign.sweep import load_sweep
    from cpsdesign.sweep.table import open_results

    out = open_results(load_sweep(sweep_file), tmp_path / "r1")
    (out / "points" / "part-000000.parquet").write_bytes(b"PAR1 part PAR1")
    (out / "summary.md").write_text("# summary\n")
    return out


def test_sweep_force_never_deletes_a_users_file(tmp_path, sweep_file):
    out = _results_dir(tmp_path, sweep_file)
    (out / "analysis.ipynb").write_text("{}")
    (out / "plots").mkdir()
    (out / "plots" / "fig1.png").write_bytes(b"\x89PNG fig")
    before = _snapshot(out)
    res = _cli("sweep", sweep_file, "-o", out, "--workers", "1", "--force")
    assert res.exit_code == EXIT_INVALID, res.output
    _one_error(res)
    assert "which the sweep did not write" in res.output.replace("\n", " ")
    assert _snapshot(out) == before


def test_sweep_force_replaces_a_results_directory_of_only_its_files(tmp_path, sweep_file):
    from cpsdesign.sweep.table import check_results_target

    out = _results_dir(tmp_path, sweep_file)
    check_results_target(out, True)  # nothing but the sweep's files: replaceable
    (out / "points" / "mine.csv").write_text("1,2\n")
    with pytest.raises(OutputExistsError, match=r"'points/mine.csv', which the sweep did not write"):
        check_results_target(out, True)


def test_concurrent_resume_is_refused_while_the_results_are_locked(tmp_path, sweep_file):
    from cpsdesign.sweep.table import locked

    out = _results_dir(tmp_path, sweep_file)
    before = _snapshot(out)
    with locked(out):
        res = _cli("sweep", sweep_file, "-o", out, "--workers", "1", "--resume")
    assert res.exit_code == EXIT_INVALID, res.output
    _one_error(res)
    assert "another cpsdesign sweep is writing these results" in res.output.replace("\n", " ")
    assert _snapshot(out) == before
    with locked(out):  # released again
        pass


def test_the_lock_is_exclusive_between_processes(tmp_path, sweep_file):
    out = _results_dir(tmp_path, sweep_file)
    code = ("import sys, time; from cpsdesign.sweep.table import locked\n"
            "with locked(sys.argv[1]):\n    print('held', flush=True); time.sleep(30)\n")
    holder = subprocess.Popen([sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        from cpsdesign.sweep.table import locked

        with pytest.raises(OutputExistsError, match="another cpsdesign sweep"):
            with locked(out):
                pass
    finally:
        holder.kill()
        holder.wait(10)
    with locked(out):  # a killed holder releases it
        pass


# ---------------------------------------------------------------------------------------------
# schema -o, verify --json/--junit, diff --json


def _mine(tmp_path: Path, name: str) -> Path:
    f = tmp_path / name
    f.write_bytes(b"my own notes\n")
    return f


@pytest.mark.parametrize("args", [
    ("schema", "-o", "{f}"),
    ("verify", GOLDEN, "--scenarios", "none", "--json", "{f}"),
    ("verify", GOLDEN, "--scenarios", "none", "--junit", "{f}"),
    ("diff", GOLDEN, GOLDEN, "--json", "{f}"),
], ids=["schema", "verify-json", "verify-junit", "diff-json"])
def test_an_existing_file_is_replaced_only_with_force(tmp_path, args):
    f = _mine(tmp_path, "notes.json")
    argv = [str(a).replace("{f}", str(f)) for a in args]
    res = _cli(*argv)
    assert res.exit_code == EXIT_INVALID, res.output
    _one_error(res)
    assert f"{f} exists; pass --force to replace it" in res.output.replace("\n", "")
    assert f.read_bytes() == b"my own notes\n"
    res = _cli(*argv, "--force")
    assert res.exit_code == EXIT_OK, res.output
    assert f.read_bytes() != b"my own notes\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.json"]


def test_force_never_replaces_a_fifo(tmp_path):
    f = tmp_path / "fifo"
    os.mkfifo(f)
    for argv in (("schema", "-o", f, "--force"), ("verify", GOLDEN, "--scenarios", "none", "--json", f, "--force")):
        res = _cli(*argv)
        assert res.exit_code == EXIT_INVALID, res.output
        assert "--force replaces only a file; found a special file" in res.output.replace("\n", " ")
    assert os.path.exists(f) and not f.is_file()


# ---------------------------------------------------------------------------------------------
# synth --force onto a full disk keeps the old bundle


def _fill_until(d: Path, free: int) -> None:
    """Fill the file system of ``d`` until about ``free`` bytes are left."""
    st = os.statvfs(d)
    left = st.f_bavail * st.f_frsize - free
    if left > 0:
        (d / "filler").write_bytes(b"\0" * left)


def test_a_bundle_that_cannot_be_written_leaves_the_old_one(tmp_path, monkeypatch):
    design = bundle.read(GOLDEN)
    out = bundle.write(design, tmp_path / "b")
    before = _snapshot(out)
    real = outpath.write_file

    def full(path, data):
        if path.name == "manifest.json":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data)

    monkeypatch.setattr(outpath, "write_file", full)
    with pytest.raises(OutputError, match="No space left on device"):
        bundle.write(design, out, force=True)
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]


def test_a_bundle_onto_a_full_tmpfs_leaves_the_old_one(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    size = (GOLDEN / "bundle.json").stat().st_size
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={2 * size // 1024 + 40}k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (not root)")
    try:
        design = bundle.read(GOLDEN)
        out = bundle.write(design, mnt / "b")
        before = _snapshot(out)
        _fill_until(mnt, size // 2)
        with pytest.raises(OutputError, match="No space left on device"):
            bundle.write(design, out, force=True)
        assert _snapshot(out) == before
        assert sorted(p.name for p in mnt.iterdir()) == ["b", "filler"]
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_a_report_is_recognised_by_its_manifest_only(tmp_path):
    from cpsdesign.report.document import REPORT_FORMAT, not_a_report

    d = tmp_path / "r"
    d.mkdir()
    (d / "report.md").write_text("# r\n")
    assert "no readable manifest.json" in not_a_report(d)
    (d / "manifest.json").write_text(json.dumps({"format": REPORT_FORMAT, "files": {"report.md": "0"}}))
    assert not_a_report(d) is None
    (d / "todo.txt").write_text("mine")
    assert not_a_report(d) == "it holds 'todo.txt', which the report did not write"


# ---------------------------------------------------------------------------------------------
# Hangs: special files, the scheduler, unbounded work


def _run(*args, timeout=60, prelude=""):
    """The command line in a subprocess (a hang is a failure after ``timeout`` s, not a stuck suite)."""
    res = subprocess.run([sys.executable, "-c", prelude + "from cpsdesign.cli.app import main; main()", *map(str, args)],
                         capture_output=True, text=True,
                         timeout=timeout, cwd=ROOT)
    return res.returncode, res.stdout + res.stderr


def _sweep_yaml(tmp_path, name="s.yaml", **body):
    f = tmp_path / name
    f.write_text(yaml.safe_dump({"base": str(ROBOTINO_YAML), "verify": False, **body}))
    return f


def test_a_fifo_is_refused_unopened_as_plant_sweep_file_and_base(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump({"base": str(fifo), "grid": [{"path": "design.far", "values": [0.01]}]}))
    for args, what in ((("synth", fifo, "-o", tmp_path / "b"), "a regular file"),
                       (("sweep", fifo, "-o", tmp_path / "r"), "a regular sweep file"),
                       (("sweep", base, "-o", tmp_path / "r"), "a regular base plant file")):
        code, out = _run(*args)
        assert code == EXIT_INVALID, out
        assert out.count("error:") == 1 and f"expected {what}; found a special file (FIFO" in out, out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["base.yaml", "fifo"]


def test_a_device_as_base_is_refused(tmp_path):
    f = _sweep_yaml(tmp_path, base="/dev/zero", grid=[{"path": "design.far", "values": [0.01]}])
    res = _cli("sweep", f, "-o", tmp_path / "r")
    assert res.exit_code == EXIT_INVALID and "found a special file" in res.output, res.output


def test_a_base_larger_than_a_plant_file_is_refused(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_bytes(ROBOTINO_YAML.read_bytes() + b"#" * (16 * 2 ** 20))
    f = _sweep_yaml(tmp_path, base=str(big), grid=[{"path": "design.far", "values": [0.01]}])
    res = _cli("sweep", f, "-o", tmp_path / "r")
    assert res.exit_code == EXIT_INVALID and "a base plant file of at most 16 MiB" in res.output, res.output


@pytest.mark.parametrize("body, match", [
    ({"grid": [{"path": "design.far", "linspace": {"start": 0.01, "stop": 0.1, "num": 1000000}},
               {"path": "plant.noise.process_cov", "label": "q", "linspace": {"start": 1, "stop": 2, "num": 1000000}}]},
     r"at most 1,000,000 points in all .*; found 1e\+12 points"),
    ({"grid": [{"path": "design.far", "linspace": {"start": 0.01, "stop": 0.1, "num": 1000}}],
      "family": {"members": 1000000, "draws": [{"path": "plant.noise.process_cov", "uniform": [1, 2]}]}},
     r"at most 1,000,000 points in all .*; found 1e\+09 points"),
    ({"grid": [{"path": "design.far", "values": [10 ** 30]}]}, r"integers within int64 .*found 1e\+30 at index 0"),
    ({"grid": [{"path": "design.far", "values": [0.01]}],
      "family": {"members": 2, "seed": 2 ** 63, "draws": [{"path": "plant.noise.process_cov", "uniform": [1, 2]}]}},
     r"family.seed: expected a value <= 9223372036854775807"),
    ({"grid": [{"path": "design.far", "logspace": {"start": -400, "stop": 400, "num": 3}}]},
     r"logspace exponents within \[-300, 300\]"),
], ids=["two-axes", "axis-x-members", "int-value", "int-seed", "logspace"])
def test_sweep_points_and_values_are_bounded_before_anything_runs(tmp_path, body, match):
    import re

    f = _sweep_yaml(tmp_path, **body)
    res = _cli("sweep", f, "-o", tmp_path / "r", "--workers", "1")
    assert res.exit_code == EXIT_INVALID, res.output
    _one_error(res)
    assert re.search(match, " ".join(res.output.split())), res.output
    assert not (tmp_path / "r").exists()


def test_far_samples_has_an_upper_bound(tmp_path):
    from cpsdesign.verification.pipeline import verify_bundle
    from cpsdesign.errors import SimulationError

    code, out = _run("verify", GOLDEN, "--far-samples", "99999999999999999999999", timeout=60)
    assert code == EXIT_INVALID and "at most 1e+09 samples per detector" in " ".join(out.split()), out
    with pytest.raises(SimulationError, match=r"far_samples must be <= 1e\+09 \(about 2.78 hours"):
        verify_bundle(GOLDEN, far_samples=10 ** 9 + 1)


class _Server:
    """A loopback listener that accepts and either never answers or answers like an HTTP server."""

    def __init__(self, answer: bytes | None):
        import socket
        import threading

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(4)
        self.port = self.sock.getsockname()[1]
        self.answer, self.conns = answer, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.answer is not None:
                try:
                    conn.recv(65536)
                    conn.sendall(self.answer)
                except OSError:
                    pass

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("answer, match", [
    (None, r"no Dask handshake within 2 s"),
    (b"HTTP/1.0 400 Bad Request\r\nContent-Length: 0\r\n\r\n", r"no Dask handshake within 2 s"),
])
def test_scheduler_connect_and_handshake_have_one_deadline(tmp_path, answer, match):
    import re
    import time

    server = _Server(answer)
    try:
        t0 = time.monotonic()
        code, out = _run("verify", GOLDEN, "--scenarios", "none", "--scheduler", f"tcp://127.0.0.1:{server.port}",
                         prelude="import cpsdesign.sweep.run as r; r.CONNECT_SECONDS = 2; ")
        took = time.monotonic() - t0
    finally:
        server.close()
    assert code == EXIT_INVALID, out
    assert out.count("error:") == 1 and re.search(match, " ".join(out.split())), out
    assert took < 30, took


def test_an_eager_non_dask_answer_is_not_a_scheduler():
    import socket
    import threading

    from cpsdesign.errors import InputError
    from cpsdesign.sweep.run import probe_scheduler

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def eager():
        conn, _ = srv.accept()
        conn.sendall(b"HTTP/1.0 200 OK\r\n\r\n")
        conn.close()
    threading.Thread(target=eager, daemon=True).start()
    try:
        with pytest.raises(InputError, match=r"not a Dask scheduler \(its first message announces"):
            probe_scheduler(f"tcp://127.0.0.1:{srv.getsockname()[1]}", 2)
    finally:
        srv.close()


@pytest.mark.parametrize("address, match", [
    ("tcp://127.0.0.1:99999", r"the port 99999 is not in 1..65535"),
    ("tls://127.0.0.1:8786", r"the scheme tls:// is not supported"),
    ("ucx://127.0.0.1:8786", r"the scheme ucx:// is not supported"),
    ("tcp://127.0.0.1", r"not of the form tcp://HOST:PORT"),
])
def test_a_bad_scheduler_address_fails_at_once(address, match):
    import time

    t0 = time.monotonic()
    res = _cli("verify", GOLDEN, "--scenarios", "none", "--scheduler", address)
    assert res.exit_code == EXIT_INVALID, res.output
    _one_error(res)
    assert __import__("re").search(match, " ".join(res.output.split())), res.output
    assert time.monotonic() - t0 < 5


def test_a_real_scheduler_passes_the_probe():
    from distributed import LocalCluster

    from cpsdesign.sweep.run import connect, probe_scheduler

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                      dashboard_address=":0") as cluster:
        probe_scheduler(cluster.scheduler_address, 5)
        with connect(cluster.scheduler_address) as client:
            assert client.submit(sum, [40, 2]).result() == 42


# ---------------------------------------------------------------------------------------------
# Internal errors


@pytest.mark.parametrize("signal", [{"constant": 0}, {"gaussian": {"mean": 0, "var": 0}}], ids=["constant", "gaussian"])
def test_a_zero_scenario_fault_has_no_ratio_to_divide(tmp_path, signal):
    import hashlib

    from cpsdesign.plantfile import yamlio
    from cpsdesign.verification.pipeline import verify_bundle

    doc = json.loads((GOLDEN / "bundle.json").read_text())
    plant = yamlio.load(doc["plant_file"]["text"])
    plant["scenarios"]["fault"]["fault"]["signal"] = signal
    doc["plant_file"]["text"] = yamlio.dump(plant)
    d = tmp_path / "b"
    d.mkdir()
    text = json.dumps(doc)
    (d / "bundle.json").write_text(text)
    (d / "manifest.json").write_text(json.dumps({"files": {"bundle.json": hashlib.sha256(text.encode()).hexdigest()}}))
    report = verify_bundle(d, scenarios="fault", runs=2)
    ratio = next(c for c in report.claims if c.id == "fault.ratio")
    assert ratio.passed and "is undefined" in ratio.description and ratio.value == 0.0, ratio
