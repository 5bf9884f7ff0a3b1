"""A process pool for crowd groups that survives dying workers and leaves no process behind.

:class:`WorkerPool` keeps ``workers`` processes (started by the ``forkserver``, so they
never inherit the parent's pxr threads), each holding the motion libraries it received once
at start-up and solving one :class:`~usdfight.crowd.pieces.GroupTask` at a time over its
own pipe, so the pool always knows which task each worker is on:

- **A worker that dies** (any signal, the out-of-memory killer, a crash in native code) is
  replaced by a fresh one and its task is solved again, up to :data:`TASK_TRIES` times in
  all; the other workers go on undisturbed. A task is a pure function of its records and
  seeds, so the re-solved piece is byte-identical. When the same task's worker dies on
  every try, :class:`~usdfight.errors.WorkersKeptDying` names the window, the group and the
  likely cause (exit code 5).
- **Nothing outlives the pool:** every worker watches a pipe whose only writing end the
  parent holds; when the parent exits in any way (a normal exit, an exception, SIGTERM,
  even SIGKILL) the pipe closes and the worker exits at once, even mid-task. :meth:`close`
  also ends the workers itself (asking first, then SIGTERM, then SIGKILL) and stops the
  forkserver, so a long-lived process (a DCC, a test run) is left with no child either.
- Workers ignore SIGINT: Ctrl-C reaches the whole process group, and only the parent
  decides what happens (it ends the workers and keeps the finished windows).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing
import os
import signal
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait

from usdfight import records
from usdfight.crowd.pieces import GroupPiece, GroupTask, Solver
from usdfight.errors import WorkersKeptDying

log = logging.getLogger(__name__)

TASK_TRIES = 3
"""How many times one group task is started before the solve gives up on it: a task whose
worker dies is solved again on a fresh worker, twice more at most."""

START_TRIES = 3
"""How many workers in a row may die before solving anything (a broken environment) before
the pool gives up."""

_GRACE_S = 2.0
"""Seconds a worker is given to end after being asked (then SIGTERM, then SIGKILL)."""


def _exit_when_closed(alive: Connection) -> None:
    """Block on the parent's pipe; when it closes (the parent is gone) end this process."""
    with contextlib.suppress(EOFError, OSError):
        while True:
            alive.recv_bytes()
    os._exit(1)


def _worker_main(conn: Connection, alive: Connection,
                 libraries: dict[str, records.MotionLibrary], solver: Solver | None) -> None:
    """One pool worker: solve tasks from ``conn`` until told to stop or the parent goes."""
    from usdfight.crowd.pieces import solve_group
    from usdfight.plan.cache import PlannerCache

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_when_closed, args=(alive,), daemon=True).start()
    # one planner cache for the worker's life: every group it solves reuses the tables of
    # the crowd's few libraries
    cache = PlannerCache()
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        index, task = message
        try:
            reply = (index, True, solve_group(task, libraries, solver, cache))
        except Exception as exc:  # noqa: BLE001 - handed to the parent, which raises it
            reply = (index, False, (exc, traceback.format_exc()))
        try:
            conn.send(reply)
        except (EOFError, OSError):
            return
        except Exception as exc:  # noqa: BLE001 - an exception that does not pickle
            conn.send((index, False, (RuntimeError(f"{type(exc).__name__}: {exc}"),
                                      traceback.format_exc())))


def likely_cause(exitcode: int | None) -> str:
    """What a worker's exit code most likely means, in words.

    >>> likely_cause(-9)
    'killed by signal 9 (SIGKILL), most often the out-of-memory killer'
    """
    if exitcode is None:
        return "lost without an exit code"
    if exitcode < 0:
        number = -exitcode
        try:
            name = signal.Signals(number).name
        except ValueError:
            name = "an unknown signal"
        why = {signal.SIGKILL: ", most often the out-of-memory killer",
               signal.SIGSEGV: ", a crash in native code",
               signal.SIGBUS: ", a crash in native code or a vanished memory-mapped file",
               signal.SIGTERM: ", stopped by someone or by the farm"}.get(number, "")
        return f"killed by signal {number} ({name}){why}"
    return f"exited with code {exitcode} without answering"


@dataclass
class _Worker:
    """One worker process, its end of the task pipe and the task it is on."""

    process: multiprocessing.process.BaseProcess
    conn: Connection
    task: int | None = None
    solved: int = 0
    since: float = 0.0
    """``time.perf_counter()`` when the current task was sent."""


class WorkerPool:
    """``workers`` processes solving group tasks; see the module docstring (a context
    manager; :meth:`close` on every exit path)."""

    def __init__(self, libraries: dict[str, records.MotionLibrary], workers: int,
                 solver: Solver | None = None):
        methods = multiprocessing.get_all_start_methods()
        self._context = multiprocessing.get_context("forkserver" if "forkserver" in methods
                                                    else "spawn")
        if self._context.get_start_method() == "forkserver":
            # the server imports the solver once and forks every worker from it
            self._context.set_forkserver_preload(["usdfight.crowd.pieces", "usdfight.plan"])
        self.libraries = libraries
        self.solver = solver
        self.size = workers
        self.replaced = 0
        """Workers that died and were replaced so far."""
        self._alive_r, self._alive_w = self._context.Pipe(duplex=False)
        self._workers: list[_Worker] = []
        self._start_deaths = 0
        for _ in range(workers):
            self._workers.append(self._spawn())

    def __enter__(self) -> WorkerPool:  # noqa: PYI034 - not subclassed
        return self

    def __exit__(self, exc_type, *_rest) -> None:
        self.close(orderly=exc_type is None)

    def pids(self) -> list[int]:
        """Process ids of the current workers."""
        return [worker.process.pid for worker in self._workers]

    def _spawn(self) -> _Worker:
        parent, child = self._context.Pipe(duplex=True)
        process = self._context.Process(target=_worker_main, name="usdfight-worker",
                                        args=(child, self._alive_r, self.libraries, self.solver),
                                        daemon=True)
        # a signal arriving while the worker's data is half sent would leave the new
        # process to die on a truncated pickle, traceback and all: hold SIGINT and SIGTERM
        # until the start is complete (their handlers run right after)
        held = {signal.SIGINT, signal.SIGTERM}
        blocked = hasattr(signal, "pthread_sigmask") and \
            threading.current_thread() is threading.main_thread()
        if blocked:
            previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            process.start()
        finally:
            if blocked:
                signal.pthread_sigmask(signal.SIG_SETMASK, previous)
        child.close()
        return _Worker(process, parent)

    def run(self, tasks: list[GroupTask], order: list[int]) -> list[GroupPiece]:
        """The pieces of ``tasks`` in task order, submitted in ``order``; a task whose worker
        dies is solved again on a fresh worker (see :data:`TASK_TRIES`)."""
        waiting = deque(order)
        pieces: dict[int, GroupPiece] = {}
        tries = dict.fromkeys(range(len(tasks)), 0)
        while len(pieces) < len(tasks):
            for worker in self._workers:
                if worker.task is None and waiting:
                    index = waiting.popleft()
                    tries[index] += 1
                    worker.task = index
                    worker.since = time.perf_counter()
                    try:
                        worker.conn.send((index, tasks[index]))
                    except (OSError, EOFError):
                        pass  # it died meanwhile; its sentinel says so below
            watched = {worker.conn: worker for worker in self._workers}
            watched.update({worker.process.sentinel: worker for worker in self._workers})
            for ready in wait(list(watched)):
                worker = watched[ready]
                if worker not in self._workers:
                    continue  # already replaced in this round
                if ready is worker.conn or worker.conn.poll():
                    try:
                        index, ok, value = worker.conn.recv()
                    except (EOFError, OSError):
                        self._replace(worker, tasks, tries, waiting)
                        continue
                    if not ok:
                        exc, text = value
                        log.debug("worker %s failed on task %d:\n%s", worker.process.pid,
                                  index, text)
                        raise exc
                    pieces[index] = value
                    worker.task = None
                    worker.solved += 1
                    self._start_deaths = 0
                if not worker.process.is_alive() and worker in self._workers:
                    self._replace(worker, tasks, tries, waiting)
        return [pieces[i] for i in range(len(tasks))]

    def _replace(self, worker: _Worker, tasks: list[GroupTask], tries: dict[int, int],
                 waiting: deque) -> None:
        """A worker died: give up on its task after :data:`TASK_TRIES`, else start a fresh
        worker and put the task first in line."""
        worker.process.join(timeout=_GRACE_S)
        cause = likely_cause(worker.process.exitcode)
        worker.conn.close()
        self._workers.remove(worker)
        index = worker.task
        if index is None:
            self._start_deaths += 1 if not worker.solved else 0
            log.warning("a crowd worker (pid %s) %s while idle; starting another",
                        worker.process.pid, cause)
            if self._start_deaths >= START_TRIES:
                raise WorkersKeptDying(f"{START_TRIES} crowd workers in a row {cause} before "
                                       "solving anything; check the farm node (memory, "
                                       "installed usdfight) and rerun with --resume")
        else:
            task = tasks[index]
            where = (f"window {task.window.index} (frames {task.window.start}.."
                     f"{task.window.stop}), group {', '.join(task.members)}")
            if tries[index] >= TASK_TRIES:
                raise WorkersKeptDying(
                    f"the worker solving {where} {cause}, {tries[index]} times; finished "
                    "windows are kept: give the job more memory or fewer --workers and rerun "
                    "with --resume")
            log.warning("the worker solving %s %s after %.2f s on it; solving it again on a "
                        "fresh worker (try %d of %d)", where, cause,
                        time.perf_counter() - worker.since, tries[index] + 1, TASK_TRIES)
            waiting.appendleft(index)
        self.replaced += 1
        self._workers.append(self._spawn())

    def close(self, orderly: bool = True) -> None:
        """End every worker (asked first when ``orderly``, then SIGTERM, then SIGKILL) and
        the forkserver; safe to call twice."""
        workers, self._workers = self._workers, []
        if orderly:
            for worker in workers:
                with contextlib.suppress(OSError, EOFError):
                    worker.conn.send(None)
        # closing the only writing end ends every worker's watch thread: os._exit at once
        with contextlib.suppress(OSError):
            self._alive_w.close()
        for worker in workers:
            worker.process.join(timeout=_GRACE_S if orderly else 0.5)
        for worker in workers:
            if worker.process.is_alive():
                worker.process.terminate()
                worker.process.join(timeout=_GRACE_S)
            if worker.process.is_alive():
                worker.process.kill()
                worker.process.join(timeout=_GRACE_S)
            worker.conn.close()
        with contextlib.suppress(OSError):
            self._alive_r.close()
        stop_forkserver()


def stop_forkserver() -> None:
    """Stop multiprocessing's forkserver of this process, if one runs (the next pool starts
    a new one); it would otherwise live until this process exits."""
    from multiprocessing import forkserver

    server = getattr(forkserver, "_forkserver", None)
    stop = getattr(server, "_stop", None)
    if stop is not None:
        with contextlib.suppress(OSError, ChildProcessError):
            stop()
