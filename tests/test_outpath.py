"""The output path is sacred (issue 15, item 7): ``synth --force`` replaces only a bundle, the
bundle appears atomically and exclusively, I/O failures are one-line errors with their own exit
code, and nothing temporary is left behind (also on Ctrl-C)."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest
from conftest import ROBOTINO_YAML, ROOT
from typer.testing import CliRunner

from cpsdesign.bundle import io as bundle
from cpsdesign.bundle import outpath
from cpsdesign.cli.app import EXIT_INVALID, EXIT_IO, app
from cpsdesign.errors import OutputError, OutputExistsError

runner = CliRunner()
GOLDEN = ROOT / "designs" / "golden" / "robotino"


@pytest.fixture(scope="module")
def golden():
    return bundle.read(GOLDEN)


@pytest.fixture
def fast_synth(monkeypatch, golden):
    """``synth`` with the design step replaced by the golden robotino design (the output path is
    what is tested)."""
    import cpsdesign.synthesis.pipeline

    monkeypatch.setattr(cpsdesign.synthesis.pipeline, "design", lambda pf, progress=None: golden)


def _synth(out, *more):
    return runner.invoke(app, ["synth", str(ROBOTINO_YAML), "-o", str(out), "-q", *map(str, more)])


def _hidden(parent):
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def _is_bundle(path):
    return bundle.not_a_bundle(path) is None and bundle.manifest_mismatches(path) == []


# ---------------------------------------------------------------------------------------
# --force replaces only a bundle


def test_force_refuses_a_user_directory_and_leaves_it_intact(tmp_path, fast_synth):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "thesis.tex").write_text("\\documentclass{article}")
    res = _synth(out, "--force")
    assert res.exit_code == EXIT_INVALID, res.output
    assert "--force replaces only a cpsdesign bundle" in res.output and "thesis.tex" in res.output
    assert [p.name for p in out.iterdir()] == ["thesis.tex"]
    assert (out / "thesis.tex").read_text() == "\\documentclass{article}"
    assert _hidden(tmp_path) == []


def test_force_refuses_a_user_directory_that_holds_a_bundle_and_more(tmp_path, fast_synth):
    out = tmp_path / "b"
    shutil.copytree(GOLDEN, out)
    (out / "notes.txt").write_text("mine")
    assert _synth(out, "--force").exit_code == EXIT_INVALID
    assert (out / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("make", ["file", "symlink", "no_manifest", "other_manifest"])
def test_force_refuses_anything_but_a_bundle(tmp_path, fast_synth, make):
    out = tmp_path / "b"
    if make == "file":
        out.write_text("data")
    elif make == "symlink":
        (tmp_path / "target").mkdir()
        out.symlink_to(tmp_path / "target")
    else:
        out.mkdir()
        (out / "bundle.json").write_text("{}")
        if make == "other_manifest":
            (out / "manifest.json").write_text(json.dumps({"files": {"x.txt": "0"}}))
    before = {p.name: p.read_bytes() for p in out.iterdir()} if out.is_dir() else out.read_bytes()
    res = _synth(out, "--force")
    assert res.exit_code == EXIT_INVALID and "--force replaces only" in res.output, res.output
    assert before == ({p.name: p.read_bytes() for p in out.iterdir()} if out.is_dir() else out.read_bytes())
    assert _hidden(tmp_path) == []


def test_force_replaces_a_bundle_a_tampered_bundle_and_an_empty_directory(tmp_path, fast_synth):
    out = tmp_path / "b"
    shutil.copytree(GOLDEN, out)
    (out / "bundle.json").write_text("tampered")
    assert _synth(out, "--force").exit_code == 0
    assert _is_bundle(out) and _hidden(tmp_path) == []
    assert _synth(out, "--force").exit_code == 0 and _is_bundle(out)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _synth(empty).exit_code == EXIT_INVALID  # exists, no --force
    assert _synth(empty, "--force").exit_code == 0 and _is_bundle(empty)
    assert _hidden(tmp_path) == []


def test_a_directory_swapped_in_after_the_check_is_put_back(tmp_path, golden, monkeypatch):
    """Between the check of ``out`` and its move aside, a user directory takes its place: it is
    recognised in the private place it was moved to, put back and left intact."""
    out = tmp_path / "b"
    shutil.copytree(GOLDEN, out)
    real = outpath._move_aside

    def swap(target, owned, what):
        shutil.rmtree(target)
        target.mkdir()
        (target / "thesis.tex").write_text("mine")
        return real(target, owned, what)

    monkeypatch.setattr(outpath, "_move_aside", swap)
    with pytest.raises(OutputExistsError, match="it changed while this process was writing"):
        bundle.write(golden, out, force=True)
    assert [p.name for p in out.iterdir()] == ["thesis.tex"] and _hidden(tmp_path) == []


# ---------------------------------------------------------------------------------------
# Exclusive: two writers, one bundle


def _race(golden, out, monkeypatch, force):
    """Two threads write ``out`` at once; both have passed their checks before either renames."""
    barrier = threading.Barrier(2, timeout=30)
    real = outpath._rename_exclusive

    def rename(tmp, target):
        barrier.wait()
        return real(tmp, target)

    monkeypatch.setattr(outpath, "_rename_exclusive", rename)
    results = []

    def run():
        try:
            bundle.write(golden, out, force=force)
            results.append("ok")
        except Exception as exc:  # noqa: BLE001
            results.append(exc)

    threads = [threading.Thread(target=run) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    return results


def test_two_concurrent_writers_give_one_bundle_and_one_clear_error(tmp_path, golden, monkeypatch):
    out = tmp_path / "b"
    results = _race(golden, out, monkeypatch, force=False)
    errors = [r for r in results if r != "ok"]
    assert results.count("ok") == 1 and len(errors) == 1, results
    assert isinstance(errors[0], OutputExistsError) and "another process" in str(errors[0])
    assert _is_bundle(out) and _hidden(tmp_path) == []


def test_two_concurrent_forced_writers_leave_one_complete_bundle(tmp_path, golden, monkeypatch):
    out = tmp_path / "b"
    shutil.copytree(GOLDEN, out)
    results = _race(golden, out, monkeypatch, force=True)
    assert "ok" in results and all(r == "ok" or isinstance(r, OutputExistsError) for r in results), results
    assert _is_bundle(out) and _hidden(tmp_path) == []


# ---------------------------------------------------------------------------------------
# I/O errors: one line, exit EXIT_IO, nothing left behind


def test_parent_is_a_file(tmp_path, fast_synth):
    (tmp_path / "file").write_text("data")
    res = _synth(tmp_path / "file" / "b")
    assert res.exit_code == EXIT_IO, res.output
    assert "cannot write" in res.output and f"{tmp_path / 'file'} is not a directory" in res.output
    assert len(res.output.strip().splitlines()) == 1 and "internal error" not in res.output
    assert (tmp_path / "file").read_text() == "data" and _hidden(tmp_path) == []


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root ignores permissions")
@pytest.mark.parametrize("mode", [0o555, 0o000])
def test_read_only_or_forbidden_parent(tmp_path, fast_synth, mode):
    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(mode)
    try:
        res = _synth(parent / "b")
        assert res.exit_code == EXIT_IO and "cannot write" in res.output, res.output
        assert str(parent) in res.output and "internal error" not in res.output
    finally:
        parent.chmod(0o755)
    assert list(parent.iterdir()) == []


def test_permission_denied_while_writing(tmp_path, golden, monkeypatch):
    """The operating system's refusal after the checks (as for a read-only file system or a
    directory made unwritable meanwhile; also run as root)."""
    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(tmp_path))

    monkeypatch.setattr(outpath.tempfile, "mkdtemp", refuse)
    with pytest.raises(OutputError, match="cannot write: Permission denied"):
        bundle.write(golden, tmp_path / "b")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("force", [False, True])
def test_disk_full_is_one_line_exit_io_and_leaves_the_old_bundle(tmp_path, fast_synth, monkeypatch, force):
    out = tmp_path / "b"
    if force:
        shutil.copytree(GOLDEN, out)
    real, calls = outpath.write_file, []

    def full(path, data):
        calls.append(path)
        if len(calls) == 2:  # bundle.json written, the manifest does not fit
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        real(path, data)

    monkeypatch.setattr(outpath, "write_file", full)
    res = _synth(out, *(["--force"] if force else []))
    assert res.exit_code == EXIT_IO, res.output
    assert f"{out}: cannot write: No space left on device" in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert _hidden(tmp_path) == []
    if force:
        assert sorted(p.name for p in out.iterdir()) == ["bundle.json", "manifest.json"]
        assert (out / "bundle.json").read_bytes() == (GOLDEN / "bundle.json").read_bytes()
    else:
        assert not out.exists()


# ---------------------------------------------------------------------------------------
# Ctrl-C


@pytest.mark.parametrize("where", ["write_file", "_rename_exclusive"])
def test_keyboard_interrupt_leaves_no_partial_bundle_and_keeps_the_old_one(tmp_path, golden, monkeypatch, where):
    fresh, old = tmp_path / "fresh", tmp_path / "old"
    shutil.copytree(GOLDEN, old)
    (old / "bundle.json").write_text("the old one")

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(outpath, where, interrupt)
    for out, force in ((fresh, False), (old, True)):
        with pytest.raises(KeyboardInterrupt):
            bundle.write(golden, out, force=force)
    assert not fresh.exists() and (old / "bundle.json").read_text() == "the old one"
    assert _hidden(tmp_path) == []


_SLOW_WRITE = """
import sys, time
from cpsdesign.bundle import outpath
from cpsdesign.cli.app import main
real = outpath.write_file
def slow(path, data):
    real(path, data)
    time.sleep(60)
outpath.write_file = slow
sys.argv = ["cpsdesign", "synth", sys.argv[1], "-o", sys.argv[2], "-q"] + sys.argv[3:]
main()
"""


def _interrupt_while_writing(tmp_path, out, sig, *more):
    """Run synth in a subprocess whose write stalls after ``bundle.json``; send ``sig`` once the
    temporary sibling holds it."""
    proc = subprocess.Popen([sys.executable, "-c", _SLOW_WRITE, str(ROBOTINO_YAML), str(out), *more],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not any(tmp_path.glob(f".{out.name}.tmp-*/bundle.json")):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, stderr


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_sigint_during_synth_leaves_nothing_and_keeps_the_old_bundle(tmp_path):
    fresh = tmp_path / "fresh"
    code, stderr = _interrupt_while_writing(tmp_path, fresh, signal.SIGINT)
    assert code not in (0, 70) and "Traceback" not in stderr, stderr
    assert not fresh.exists() and _hidden(tmp_path) == []
    old = tmp_path / "old"
    shutil.copytree(GOLDEN, old)
    code, stderr = _interrupt_while_writing(tmp_path, old, signal.SIGINT, "--force")
    assert code not in (0, 70) and "Traceback" not in stderr, stderr
    assert (old / "bundle.json").read_bytes() == (GOLDEN / "bundle.json").read_bytes()
    assert _hidden(tmp_path) == []


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_sigkill_during_synth_leaves_no_partial_bundle_and_the_next_write_removes_its_sibling(tmp_path, golden):
    """SIGKILL cannot be handled: the output path holds no partial bundle; the temporary sibling
    (``.NAME.tmp-HOST-PID-*``) stays until the next write to that path, which removes it because
    its process no longer runs."""
    out = tmp_path / "b"
    code, _ = _interrupt_while_writing(tmp_path, out, signal.SIGKILL)
    assert code == -signal.SIGKILL and not out.exists()
    left = _hidden(tmp_path)
    assert len(left) == 1 and left[0].startswith(f".b.tmp-{outpath.HOST}-"), left
    bundle.write(golden, out)
    assert _hidden(tmp_path) == [] and _is_bundle(out)


def _dead_pid():
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_a_bundle_moved_aside_by_a_killed_writer_is_put_back(tmp_path, golden):
    """Killed between moving the old bundle aside (``--force``) and installing the new one: the
    next write to the path restores the old bundle first, so nothing the user had is lost."""
    out = tmp_path / "b"
    hold = tmp_path / f".b.old-{outpath.HOST}-{_dead_pid()}-x1"
    hold.mkdir()
    shutil.copytree(GOLDEN, hold / "b")
    with pytest.raises(OutputExistsError, match="exists; pass --force"):
        bundle.write(golden, out)
    assert _hidden(tmp_path) == [] and _is_bundle(out)


def test_siblings_of_running_processes_and_other_hosts_are_kept(tmp_path, golden):
    mine = tmp_path / f".b.tmp-{outpath.HOST}-{os.getpid()}-x2"
    other_host = tmp_path / f".b.tmp-{outpath.HOST}x-{_dead_pid()}-x3"
    other_name = tmp_path / f".bb.tmp-{outpath.HOST}-{_dead_pid()}-x4"
    for d in (mine, other_host, other_name):
        d.mkdir()
    assert outpath.remove_stale_siblings(tmp_path / "b") == []
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(d.name for d in (mine, other_host, other_name))


def test_a_bundle_directory_follows_the_umask(tmp_path, golden):
    """mkdtemp creates 0700; the installed bundle is as readable as any directory the user makes."""
    old = os.umask(0o022)
    try:
        bundle.write(golden, tmp_path / "b")
    finally:
        os.umask(old)
    assert (tmp_path / "b").stat().st_mode & 0o777 == 0o755


# ---------------------------------------------------------------------------------------
# export and schema write one file the same way


def test_export_io_errors_exit_io_and_leave_nothing(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("data")
    res = runner.invoke(app, ["export", str(GOLDEN), "-o", str(tmp_path / "file" / "d.mat")])
    assert res.exit_code == EXIT_IO and "is not a directory" in res.output, res.output

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("scipy.io.savemat", full)
    res = runner.invoke(app, ["export", str(GOLDEN), "-o", str(tmp_path / "d.mat")])
    assert res.exit_code == EXIT_IO and "d.mat: cannot write: No space left on device" in res.output, res.output
    res = runner.invoke(app, ["schema", "-o", str(tmp_path / "file" / "s.json")])
    assert res.exit_code == EXIT_IO, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_export_without_force_never_replaces_a_file_created_meanwhile(tmp_path):
    target = tmp_path / "d.mat"

    def write(tmp):
        tmp.write_text("ours")
        target.write_text("theirs")  # another process, between the check and the rename

    with pytest.raises(OutputExistsError, match="another process"):
        outpath.replace_file(target, write)
    assert target.read_text() == "theirs" and sorted(p.name for p in tmp_path.iterdir()) == ["d.mat"]


# ---------------------------------------------------------------------------------------
# verify's --json / --junit files and report's directory


@pytest.mark.parametrize("option", ["--json", "--junit"])
def test_verify_report_files_that_cannot_be_written_exit_io_before_verifying(tmp_path, monkeypatch, option):
    import cpsdesign.verification.pipeline

    def not_reached(*args, **kwargs):
        raise AssertionError("verify ran although its output cannot be written")

    monkeypatch.setattr(cpsdesign.verification.pipeline, "verify_bundle", not_reached)
    (tmp_path / "file").write_text("data")
    res = runner.invoke(app, ["verify", str(GOLDEN), "-q", option, str(tmp_path / "file" / "x")])
    assert res.exit_code == EXIT_IO, res.output
    assert f"{tmp_path / 'file' / 'x'}: cannot write: {tmp_path / 'file'} is not a directory" in res.output
    res = runner.invoke(app, ["verify", str(GOLDEN), "-q", option, str(tmp_path)])
    assert res.exit_code == EXIT_INVALID and "expected a file name; found a directory" in res.output, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_verify_json_disk_full_exits_io_and_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "claims.json"
    target.write_text("old")
    real = outpath.replace_file

    def full(path, write, **kwargs):
        def failing(tmp):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
        return real(path, failing, **kwargs)

    monkeypatch.setattr(outpath, "replace_file", full)
    res = runner.invoke(app, ["verify", str(GOLDEN), "-q", "--scenarios", "none", "--json", str(target), "--force"])
    assert res.exit_code == EXIT_IO and "claims.json: cannot write: No space left on device" in res.output, res.output
    assert target.read_text() == "old" and _hidden(tmp_path) == []


def test_report_under_a_file_exits_io_before_simulating(tmp_path):
    (tmp_path / "file").write_text("data")
    res = runner.invoke(app, ["report", str(GOLDEN), "-o", str(tmp_path / "file" / "r"), "--runs", "1", "-q"])
    assert res.exit_code == EXIT_IO, res.output
    assert "is not a directory" in res.output and "internal error" not in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
