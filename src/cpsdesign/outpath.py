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
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, Optional

from .errors import OutputError, OutputExistsError

__all__ = ["check_directory_target", "install_directory", "os_error", "translated", "write_file"]

#: ``owned(path)``: ``None`` when ``path`` is a directory cpsdesign may replace, else why not.
Owned = Callable[[Path], Optional[str]]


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
    """Raise every ``OSError`` of the block as :func:`os_error` of ``target``."""
    try:
        yield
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
        _check_parent(out)
        return
    if not force:
        raise OutputExistsError(f"{out} exists; pass --force to replace it")
    with translated(out):
        reason = _not_owned(out, owned)
    if reason:
        raise OutputExistsError(f"{out}: --force replaces only {what}; {reason}; nothing was changed")


def _check_parent(out: Path) -> None:
    """Fail early (before a long design) when ``out`` cannot be created: its nearest existing
    ancestor is a file, or a directory this process cannot write."""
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

    Raises
    ------
    OutputExistsError
        As :func:`check_directory_target`, and when another process created ``out`` meanwhile.
    OutputError
        The operating system refused a step (the path and its reason).
    """
    out = Path(out)
    check_directory_target(out, force, owned, what)
    with translated(out):
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    with _removed_on_failure(tmp):
        with translated(out):
            fill(tmp)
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
        hold = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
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
