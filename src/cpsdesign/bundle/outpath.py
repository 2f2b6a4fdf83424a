"""The output path: a directory cpsdesign writes is installed atomically and exclusively.

:func:`install_directory` writes everything into a temporary sibling directory and renames it
onto the target only when complete. The rename is exclusive: POSIX ``rename`` of a directory
fails when the target is a non-empty directory or a file, so two writers racing for one path
end with one complete directory and one :class:`~cpsdesign.errors.OutputExistsError` (an empty
directory, the only thing a rename replaces, holds nothing to lose). Replacing (``force``)
applies only to a directory the caller recognises as its own (``owned``): the old one is
renamed aside into a private temporary sibling, checked again there (so nothing is deleted
that was swapped in between the check and the move), and removed only once the new one is in
place. Every failure of the operating system (read-only, permission, a parent that is a
file, a full disk) becomes one :class:`~cpsdesign.errors.OutputError` naming the path, and
nothing temporary is left behind, also on ``KeyboardInterrupt``.

A process killed by ``SIGKILL`` (or a power cut) cannot clean up: its temporary sibling is named
after this host and the process id (``.NAME.tmp-HOST-PID-*``), and the next write to the same path
removes the siblings of processes of this host that no longer run, after renaming a directory
that was moved aside for ``force`` back into place when nothing took its place. Siblings of other
hosts (a shared file system) are never touched.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import socket
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Optional

from ..errors import CpsDesignError, InputError, OutputError, OutputExistsError, Problem

__all__ = ["check_directory_target", "check_file_target", "check_parent", "install_directory", "os_error",
           "remove_stale_siblings", "replace_file", "temporary_sibling", "translated", "write_file"]

#: ``owned(path)``: ``None`` when ``path`` is a directory cpsdesign may replace, else why not.
Owned = Callable[[Path], Optional[str]]

#: This host in temporary names (only the characters a file name keeps everywhere).
HOST = re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname())[:64] or "host"
#: The kinds of temporary sibling: a new output being written, an old one moved aside.
KINDS = ("tmp", "old")


def _file_ancestor(target: Path) -> Path | None:
    """The nearest ancestor of ``target`` that exists and is not a directory."""
    for parent in target.parents:
        if os.path.lexists(parent):
            return None if parent.is_dir() else parent
    return None


def os_error(target: Path, exc: OSError) -> OutputError:
    """The one-line :class:`OutputError` of ``exc``, raised while writing ``target``."""
    blocker = _file_ancestor(target)
    if blocker is not None:
        return OutputError(f"{target}: cannot write: {blocker} is not a directory")
    reason = exc.strerror or str(exc)
    where = exc.filename
    if where and Path(where) != target:
        reason += f" ({where})"
    return OutputError(f"{target}: cannot write: {reason}")


@contextmanager
def translated(target: Path) -> Iterator[None]:
    """Raise every ``OSError`` of the block as :func:`os_error` of ``target`` (cpsdesign's own
    :class:`OutputError` and :class:`OutputExistsError` are ``OSError`` too and pass unchanged)."""
    try:
        yield
    except CpsDesignError:
        raise
    except OSError as exc:
        raise os_error(target, exc) from None


def write_file(path: Path, data: bytes) -> None:
    """Write ``data`` to the new file ``path`` and flush it to the disk."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


def check_directory_target(out: Path, force: bool, owned: Owned, what: str) -> None:
    """Raise unless ``out`` may be written: it does not exist, or ``force`` is given and ``out``
    is an empty directory or one that ``owned`` recognises (``what`` names it in the message).

    Raises
    ------
    OutputExistsError
        ``out`` exists and ``force`` is false, or ``out`` is not ``what`` (a file, a link, a
        directory holding other files): ``--force`` never replaces anything else.
    OutputError
        ``out`` cannot be inspected.
    """
    if not os.path.lexists(out):
        check_parent(out)
        return
    if not force:
        raise OutputExistsError(f"{out} exists; pass --force to replace it")
    with translated(out):
        reason = _not_owned(out, owned)
    if reason:
        raise OutputExistsError(f"{out}: --force replaces only {what}; {reason}; nothing was changed")


def check_parent(out: Path) -> None:
    """Fail early (before a long computation) when ``out`` cannot be created: its nearest existing
    ancestor is a file, or a directory this process cannot write (:class:`OutputError`)."""
    for parent in out.parents:
        if os.path.lexists(parent):
            if not parent.is_dir():
                raise OutputError(f"{out}: cannot write: {parent} is not a directory")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise OutputError(f"{out}: cannot write: {parent} is not writable (permission denied or a "
                                  "read-only file system)")
            return


def _not_owned(path: Path, owned: Owned) -> str | None:
    if path.is_symlink():
        return "found a symbolic link"
    if not path.is_dir():
        return "found a file"
    if not any(path.iterdir()):
        return None
    return owned(path)


@contextmanager
def _removed_on_failure(tmp: Path) -> Iterator[None]:
    try:
        yield
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def install_directory(out: str | Path, fill: Callable[[Path], None], *, force: bool, owned: Owned,
                      what: str) -> Path:
    """Create ``out`` with what ``fill(tmp)`` writes into a temporary sibling directory.

    Parameters
    ----------
    out : path
    fill : callable
        Writes the directory's files into the directory it is given.
    force : bool
        Replace an existing ``out`` that ``owned`` recognises (see :func:`check_directory_target`).
    owned : callable
        ``owned(path)`` is ``None`` for a directory that may be replaced, else the reason it may not.
    what : str
        What ``owned`` recognises, for messages ("a cpsdesign bundle").

    Stale temporary siblings of ``out`` are removed first (:func:`remove_stale_siblings`).

    Raises
    ------
    OutputExistsError
        As :func:`check_directory_target`, and when another process created ``out`` meanwhile.
    OutputError
        The operating system refused a step (the path and its reason).
    """
    out = Path(out)
    remove_stale_siblings(out)
    check_directory_target(out, force, owned, what)
    with translated(out):
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary_sibling(out)
    with _removed_on_failure(tmp):
        with translated(out):
            fill(tmp)
            os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp's 0700 would hide the output from the user's group
        aside = _move_aside(out, owned, what) if force else None
        try:
            _rename_exclusive(tmp, out)
        except BaseException:
            if aside is not None:
                _put_back(aside, out)
            raise
    if aside is not None:
        shutil.rmtree(aside.parent, ignore_errors=True)
    return out


def _move_aside(out: Path, owned: Owned, what: str) -> Path | None:
    """Rename the existing ``out`` into a private temporary sibling and return its new path
    (``None`` when ``out`` is gone); checked again there, and put back if it is not ``what``."""
    with translated(out):
        hold = temporary_sibling(out, "old")
        moved = hold / out.name
        try:
            os.rename(out, moved)
        except FileNotFoundError:
            hold.rmdir()
            return None
        except BaseException:
            hold.rmdir()
            raise
    try:
        reason = _not_owned(moved, owned)
    except BaseException:
        _put_back(moved, out)
        raise
    if reason:
        _put_back(moved, out)
        raise OutputExistsError(f"{out}: --force replaces only {what}; {reason} (it changed while this "
                                "process was writing); nothing was changed")
    return moved


def _put_back(moved: Path, out: Path) -> None:
    """Rename ``moved`` back to ``out``; if ``out`` was taken meanwhile by another writer, the old
    directory (which ``force`` asked to replace) is removed."""
    try:
        os.rename(moved, out)
    except OSError:
        if not os.path.lexists(out):
            return  # leave it where it is rather than lose it
        shutil.rmtree(moved, ignore_errors=True)
    try:
        moved.parent.rmdir()
    except OSError:
        pass


def _rename_exclusive(tmp: Path, out: Path) -> None:
    try:
        os.rename(tmp, out)
    except OSError as exc:
        taken = exc.errno in (errno.EEXIST, errno.ENOTEMPTY, errno.ENOTDIR, errno.EISDIR)
        if taken and os.path.lexists(out):
            raise OutputExistsError(f"{out} was created by another process while this one was writing; "
                                    "nothing was written (pass --force to replace it)") from None
        raise os_error(out, exc) from None


# ---------------------------------------------------------------------------------------
# Temporary siblings


def _umask() -> int:
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _prefix(out: Path, kind: str) -> str:
    return f".{out.name}.{kind}-{HOST}-{os.getpid()}-"


def temporary_sibling(out: Path, kind: str = "tmp", *, directory: bool = True) -> Path:
    """A new private directory (or empty file) next to ``out``, named after this host and process
    so that :func:`remove_stale_siblings` can tell when it is stale; the caller translates ``OSError``."""
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}; found {kind!r}")
    out = Path(out)
    if directory:
        return Path(tempfile.mkdtemp(prefix=_prefix(out, kind), dir=out.parent))
    fd, name = tempfile.mkstemp(prefix=_prefix(out, kind), dir=out.parent)
    os.close(fd)
    return Path(name)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


def remove_stale_siblings(out: str | Path) -> list[Path]:
    """Remove the temporary siblings of ``out`` left by processes of this host that no longer run.

    A directory moved aside (``.NAME.old-*``) is first renamed back onto ``out`` when ``out`` does
    not exist: its writer was killed between moving the old output aside and installing the new
    one. Best effort: what cannot be removed stays. Returns the siblings removed."""
    out = Path(out)
    pattern = re.compile(re.escape(f".{out.name}.") + f"({'|'.join(KINDS)})-" + re.escape(HOST) + r"-(\d+)-")
    removed: list[Path] = []
    try:
        entries = list(os.scandir(out.parent))
    except OSError:
        return removed
    for entry in entries:
        m = pattern.match(entry.name)
        if m is None or int(m.group(2)) == os.getpid() or _running(int(m.group(2))):
            continue
        path = Path(entry.path)
        try:
            if m.group(1) == "old" and os.path.lexists(path / out.name) and not os.path.lexists(out):
                os.rename(path / out.name, out)
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
        except OSError:
            continue
        removed.append(path)
    return removed


# ---------------------------------------------------------------------------------------
# Single files


def check_file_target(path: str | Path, force: bool = False) -> None:
    """Raise before a long computation when the file ``path`` could not be written: it is a
    directory, it exists and ``force`` is false, it is not a regular file (``--force`` replaces
    only a file), or its nearest existing ancestor is a file or a directory this process cannot write.

    Raises
    ------
    InputError
        ``path`` is a directory.
    OutputExistsError
        ``path`` exists and ``force`` is false, or it is a FIFO, socket or device.
    OutputError
    """
    path = Path(path)
    if path.is_dir():
        raise InputError([Problem("output", "a file name", "a directory")], str(path))
    _check_replaceable(path, force)
    if not os.path.lexists(path):
        check_parent(path)
    elif not os.access(path, os.W_OK) and not os.access(path.parent, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: cannot write: permission denied")


def replace_file(path: str | Path, write: Callable[[Path], object], *, force: bool = False) -> Path:
    """Create or replace the file ``path`` with what ``write(tmp)`` writes to a temporary sibling.

    The temporary file is renamed onto ``path`` only once ``write`` has returned, so a failure
    leaves neither a partial file nor a changed one.

    Parameters
    ----------
    path : path
    write : callable
        Writes the whole file to the path it is given.
    force : bool
        Replace an existing ``path``.

    Raises
    ------
    OutputExistsError
        If ``path`` exists and ``force`` is false (also when another process created it meanwhile:
        without ``force`` the file is linked into place, which fails if ``path`` exists).
    InputError
        If ``path`` is a directory.
    OutputError
        If the operating system refused (permission, read-only, a parent that is a file, disk full).
    """
    path = Path(path)
    remove_stale_siblings(path)
    if path.is_dir():
        raise InputError([Problem("output", "a file name", "a directory")], str(path))
    _check_replaceable(path, force)
    with translated(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary_sibling(path, directory=False)
    try:
        with translated(path):
            write(tmp)
            os.chmod(tmp, 0o644)
            if force:
                os.replace(tmp, path)
            else:
                _link_exclusive(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _check_replaceable(path: Path, force: bool) -> None:
    """Raise :class:`OutputExistsError` when ``path`` exists and ``force`` is false, or when it is
    not a regular file (or a link): ``--force`` never replaces a FIFO, socket or device."""
    try:
        info = os.lstat(path)
    except OSError:
        return
    if not force:
        raise OutputExistsError(f"{path} exists; pass --force to replace it")
    if not (stat.S_ISREG(info.st_mode) or stat.S_ISLNK(info.st_mode)):
        raise OutputExistsError(f"{path}: --force replaces only a file; found a special file (FIFO, socket or "
                                "device); nothing was changed")


def _link_exclusive(tmp: Path, path: Path) -> None:
    """Put ``tmp`` at ``path`` unless ``path`` exists (a hard link: exclusive and atomic; where the
    file system has none, a rename after a last check)."""
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise OutputExistsError(f"{path} was created by another process meanwhile; pass --force to replace it") from None
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
            raise
        if os.path.lexists(path):
            raise OutputExistsError(f"{path} exists; pass --force to replace it") from None
        os.replace(tmp, path)
