"""Atomic file writing: every result goes to a temporary file beside its target, then is
renamed into place, so a killed process leaves the previous file or nothing, never half a file.

:func:`atomic_files` does the same for a set of files that belong together (a solved shot's
layers): each is written to its temporary, and only when all are written are they renamed
into place, so a write that fails half-way (a full disk) leaves the previous set whole.

A write the system refuses (no space, permission denied, a read-only mount, a parent that
is a file) raises :class:`~usdfight.errors.WriteFailed` naming the path and the error, after
removing the temporary files: nothing is left behind.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from usdfight.errors import WriteFailed

_ADVICE = {
    errno.ENOSPC: "free space on that disk or write elsewhere",
    errno.EDQUOT: "the disk quota is used up: free some or write elsewhere",
    errno.EACCES: "check the folder's permissions or write elsewhere",
    errno.EPERM: "check the folder's permissions or write elsewhere",
    errno.EROFS: "the file system is read-only: write to a writable folder",
    errno.ENOTDIR: "a part of the path is a file, not a folder: choose another path",
    errno.EEXIST: "a file is in the way of a folder there: choose another path",
    errno.ENAMETOOLONG: "choose a shorter path",
}


def write_failed(target: str | os.PathLike, exc: OSError) -> WriteFailed:
    """The :class:`WriteFailed` for an ``OSError`` met while writing ``target``: one line with
    the path, the system's words and what to do."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    advice = _ADVICE.get(exc.errno or 0, "")
    return WriteFailed(f"{target}: cannot write it ({reason})" + (f"; {advice}" if advice
                                                                    else ""))


def ensure_folder(folder: str | os.PathLike) -> Path:
    """Create ``folder`` (and its parents) if need be; :class:`WriteFailed` when it cannot be."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_failed(folder, exc) from exc
    if not folder.is_dir():
        raise write_failed(folder, OSError(errno.EEXIST, "a file is there, not a folder"))
    return folder


def _temporary(target: Path, suffix: str | None) -> Path:
    """A new empty temporary file beside ``target``, mode as the umask would give."""
    ensure_folder(target.parent)
    suffix = suffix if suffix is not None else target.suffix
    try:
        handle, name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=f".part{suffix}",
                                        dir=target.parent)
    except OSError as exc:
        raise write_failed(target, exc) from exc
    os.close(handle)
    temp = Path(name)
    # mkstemp makes the file private (0600); results get the usual umask-based mode instead.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(temp, 0o666 & ~umask)
    return temp


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in ``target``'s folder; rename it onto ``target`` on success.

    The temporary keeps ``target``'s suffix (or ``suffix``) so format-sniffing writers such
    as ``Sdf.Layer.Export`` pick the right format. On an exception the temporary is removed;
    an ``OSError`` becomes :class:`WriteFailed` naming ``target``.
    """
    target = Path(target)
    temp = _temporary(target, suffix)
    try:
        yield temp
        os.replace(temp, target)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            temp.unlink()
        if isinstance(exc, OSError):
            raise write_failed(target, exc) from exc
        raise


class AtomicFiles:
    """Files written together (see :func:`atomic_files`): :meth:`path` gives the temporary
    to write each target to."""

    def __init__(self) -> None:
        self._staged: list[tuple[Path, Path]] = []

    def path(self, target: str | os.PathLike, suffix: str | None = None) -> Path:
        """A temporary beside ``target`` that replaces it when the set is complete."""
        target = Path(target)
        temp = _temporary(target, suffix)
        self._staged.append((temp, target))
        return temp

    def _commit(self) -> None:
        for temp, target in self._staged:
            try:
                os.replace(temp, target)
            except OSError as exc:
                raise write_failed(target, exc) from exc
        self._staged = []

    def _discard(self) -> None:
        for temp, _target in self._staged:
            with contextlib.suppress(FileNotFoundError):
                temp.unlink()
        self._staged = []


@contextlib.contextmanager
def atomic_files() -> Iterator[AtomicFiles]:
    """Write several files as one: every target is replaced (in the order staged) only once
    all are written; on an exception none is, and every temporary is removed."""
    files = AtomicFiles()
    try:
        yield files
        files._commit()
    except BaseException as exc:
        files._discard()
        if isinstance(exc, OSError):
            raise WriteFailed(f"cannot write the files ({exc.strerror or exc})") from exc
        raise


def atomic_write_bytes(target: str | os.PathLike, data: bytes,
                       into: AtomicFiles | None = None) -> None:
    """Write ``data`` to ``target`` atomically (as part of ``into``'s set, when given)."""
    if into is not None:
        temp = into.path(target)
        _write(temp, data, target)
        return
    with atomic_path(target) as temp:
        _write(temp, data, target)


def _write(temp: Path, data: bytes, target: str | os.PathLike) -> None:
    try:
        with open(temp, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
    except OSError as exc:
        raise write_failed(target, exc) from exc


def atomic_write_text(target: str | os.PathLike, text: str,
                      into: AtomicFiles | None = None) -> None:
    """Write UTF-8 ``text`` to ``target`` atomically (as part of ``into``'s set, when given)."""
    atomic_write_bytes(target, text.encode("utf-8"), into)
