"""The output folder's lock: one solve at a time writes a folder.

``usdfight solve``, ``plan-tasks`` and ``assemble`` hold ``<folder>/.usdfight.lock`` while
they write a result folder. The lock file is created atomically (its contents are written
to a private file first, then hard-linked into place, which fails when a lock exists, even
on NFS) and records the host, the process id, the process's start time and the command.
A second solve on the folder refuses at once (:class:`~usdfight.errors.FolderLocked`, exit
2) naming the first's host and process, or waits for it (``wait=True``, ``--wait``). A lock
left by a process that died without cleaning up (SIGKILL, a node reboot) is stale: on the
same host it is detected (no such process, or another process under a reused id) and
removed with a warning; a lock from another host is reported with the path to delete once
that job is known to be gone. The lock is removed on every exit path a process survives.

Farm tasks (``solve --task``) of one task graph do not take the lock (they run at once and
each writes only its own files) but refuse a folder a whole solve holds.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

from usdfight.errors import FolderLocked
from usdfight.fileio import ensure_folder, write_failed

log = logging.getLogger(__name__)

LOCK_NAME = ".usdfight.lock"
"""The lock file's name inside the output folder."""

POLL_S = 0.5
"""Seconds between looks at a held lock while waiting."""


@dataclass(frozen=True)
class LockOwner:
    """Who holds a folder's lock."""

    host: str
    """Host name of the holding process."""
    pid: int
    """Its process id."""
    started: str
    """Its start time as the kernel counts it (``/proc/<pid>/stat``), ``""`` where unknown:
    tells a live holder from another process that reused a dead one's id."""
    command: str
    """Its command line."""
    token: str
    """A random token: whose lock is whose when two processes race to break a stale one."""

    def describe(self) -> str:
        """``host node07, pid 4242 (usdfight solve shot.usda ...)``."""
        return f"host {self.host}, pid {self.pid} ({self.command})"


def lock_file(folder: str | os.PathLike) -> Path:
    """The lock file of an output folder."""
    return Path(folder) / LOCK_NAME


def _start_ticks(pid: int) -> str:
    """A process's start time in clock ticks since boot, ``""`` where /proc has none."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    # the command name (field 2) may hold spaces and parentheses: split after its last ')'
    fields = text[text.rindex(")") + 2:].split()
    return fields[19] if len(fields) > 19 and fields[0] != "Z" else ""


def _this_process() -> LockOwner:
    command = " ".join(os.path.basename(a) if i == 0 else a for i, a in enumerate(sys.argv))
    return LockOwner(socket.gethostname(), os.getpid(), _start_ticks(os.getpid()),
                     command[:300] or "python", uuid.uuid4().hex)


def read_owner(folder: str | os.PathLike) -> LockOwner | None:
    """The holder recorded in a folder's lock, or None when there is no readable lock."""
    return read_owner_file(lock_file(folder))


def holder_alive(owner: LockOwner) -> bool | None:
    """Whether the lock's holder still runs: True, False, or None when it runs on another
    host (which this process cannot see)."""
    if owner.host != socket.gethostname():
        return None
    try:
        os.kill(owner.pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # another user's process: it exists
    ticks = _start_ticks(owner.pid)
    if Path("/proc/self/stat").exists() and not ticks:
        return False  # a zombie, or gone meanwhile
    return not (owner.started and ticks and ticks != owner.started)


def _create_exclusive(path: Path, data: bytes) -> bool:
    """Create ``path`` holding ``data``; False when it exists already."""
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    try:
        os.write(fd, data)
    finally:
        os.close(fd)
    return True


def _try_create(lock: Path, owner: LockOwner) -> bool:
    """Create ``lock`` holding ``owner``, atomically; False when a lock is there already."""
    data = (json.dumps(asdict(owner), indent=2, sort_keys=True) + "\n").encode()
    private = lock.with_name(f"{lock.name}.{owner.token}")  # a name only this process uses
    try:
        _create_exclusive(private, data)
    except FileNotFoundError:
        return False  # the folder went meanwhile (its last holder removed it empty): retry
    except OSError as exc:
        raise write_failed(lock, exc) from exc
    try:
        os.link(private, lock)  # the lock appears whole, or not at all
        return True
    except FileExistsError:
        return False
    except OSError:
        # a file system without hard links: an exclusive create does nearly as well
        return _create_exclusive(lock, data)
    finally:
        with contextlib.suppress(FileNotFoundError):
            private.unlink()


def _break_stale(lock: Path, stale: LockOwner | None) -> None:
    """Remove a stale lock, unless another process replaced it meanwhile."""
    aside = lock.with_name(f"{lock.name}.stale.{uuid.uuid4().hex}")
    try:
        os.rename(lock, aside)
    except FileNotFoundError:
        return  # someone else broke it first
    moved = read_owner_file(aside)
    if stale is not None and moved is not None and moved.token != stale.token:
        # a fresh lock was taken in between: put it back
        with contextlib.suppress(OSError):
            os.link(aside, lock)
    with contextlib.suppress(FileNotFoundError):
        aside.unlink()


def read_owner_file(path: Path) -> LockOwner | None:
    """The holder recorded in any lock file (see :func:`read_owner`)."""
    try:
        values = json.loads(path.read_text())
        return LockOwner(str(values["host"]), int(values["pid"]), str(values.get("started", "")),
                         str(values.get("command", "")), str(values.get("token", "")))
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError):
        return None


def _refusal(folder: Path, owner: LockOwner) -> FolderLocked:
    where = "this host" if owner.host == socket.gethostname() else f"host {owner.host}"
    return FolderLocked(
        f"{folder}: another usdfight run is writing this folder ({owner.describe()}); wait "
        f"for it, rerun with --wait, or once that process is gone from {where} delete "
        f"{lock_file(folder)}")


def ensure_unlocked(folder: str | os.PathLike) -> None:
    """Raise :class:`FolderLocked` when a live process holds ``folder``'s lock (farm tasks
    call this: they may run at once, but never under a whole solve of the folder)."""
    owner = read_owner(folder)
    if owner is not None and holder_alive(owner) is not False:
        raise _refusal(Path(folder), owner)


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike, wait: bool = False,
                waiting: Callable[[LockOwner], None] | None = None) -> Iterator[LockOwner]:
    """Hold ``folder``'s lock for the ``with`` block (the folder is created if need be).

    Raises :class:`FolderLocked` when another live process holds it, unless ``wait``: then
    it polls every :data:`POLL_S` seconds until the lock is free, telling ``waiting`` once
    who it waits for. A stale lock is removed with a warning. Folders made for the lock
    are removed again when the block wrote nothing into them.
    """
    folder = Path(folder)
    # folders made for the lock alone go again if nothing was written into them
    made = [f for f in (folder, *folder.parents) if not f.exists()]
    lock = lock_file(folder)
    me = _this_process()
    told = False
    while True:
        ensure_folder(folder)  # again each time: a holder leaving removes a folder it made
        if _try_create(lock, me):
            break
        owner = read_owner(folder)
        if owner is None:
            if lock.exists() and time.time() - lock.stat().st_mtime > 10 * POLL_S:
                log.warning("%s cannot be read; removing it as a stale lock", lock)
                _break_stale(lock, None)
            else:
                time.sleep(0.05)  # gone meanwhile, or being written by a link-less create
            continue
        if holder_alive(owner) is False:
            log.warning("%s: removing the stale lock of %s, which no longer runs", lock,
                        owner.describe())
            _break_stale(lock, owner)
            continue
        if not wait:
            raise _refusal(folder, owner)
        if not told and waiting is not None:
            waiting(owner)
        told = True
        time.sleep(POLL_S)
    try:
        yield me
    finally:
        if (read_owner(folder) or me).token == me.token:
            with contextlib.suppress(FileNotFoundError):
                lock.unlink()
        for empty in made:
            with contextlib.suppress(OSError):
                empty.rmdir()
