"""Where the groups of a window are solved: this process, a process pool, or Dask.

A :class:`TaskRunner` takes the :class:`~usdfight.crowd.pieces.GroupTask` list of a window
and returns the pieces in task order, whatever ran them, so the result never depends on the
backend or the worker count:

- ``workers=1``: one after the other in this process;
- ``workers=N`` (``0`` means every core): a :class:`~usdfight.crowd.pool.WorkerPool` whose
  workers receive the motion libraries once, at start-up, and then only tasks (records and
  arrays, never a ``Usd.Stage``); the largest groups are submitted first so the cores stay
  busy; a worker that dies is replaced and its group solved again (``pool.TASK_TRIES``),
  and no worker outlives the runner;
- ``scheduler="tcp://host:port"``: the same tasks on a Dask distributed cluster (the
  ``dist`` extra: ``pip install 'usdfight[dist]'``); the libraries are scattered to every
  worker once. On a SLURM, PBS, SGE or LSF farm, ``dask-jobqueue`` starts the workers as
  batch jobs, for example::

      from dask_jobqueue import SLURMCluster   # PBSCluster, SGECluster, LSFCluster
      cluster = SLURMCluster(cores=8, memory="16GB", walltime="02:00:00")
      cluster.scale(jobs=10)
      print(cluster.scheduler_address)        # pass it to usdfight solve --scheduler

  Every worker needs usdfight installed; the libraries travel from the client. The
  scheduler retries the tasks of a lost worker on another up to :data:`DASK_ALLOWED_FAILURES`
  times (its ``allowed-failures``, set on the scheduler when the runner connects); a task
  that keeps losing its worker (Dask's ``KilledWorker``) is
  :class:`~usdfight.errors.WorkersKeptDying`, exit code 5.
"""

from __future__ import annotations

import contextlib
import logging
import os
from typing import TYPE_CHECKING

from usdfight import records
from usdfight.crowd.pieces import GroupPiece, GroupTask, Solver, solve_group
from usdfight.errors import BadInput, BadUsage, MissingExtra, WorkersKeptDying

if TYPE_CHECKING:
    from usdfight.plan.cache import PlannerCache

log = logging.getLogger(__name__)

DASK_ALLOWED_FAILURES = 3
"""How many times the Dask scheduler may lose a worker running one task before it gives up
on the task (``distributed.scheduler.allowed-failures``; 3 is also Dask's default, set here
so a cluster configured lower still retries)."""

_WORKER_CACHE: PlannerCache | None = None
"""The planner cache of this Dask worker process, made by its first task: it lives as long
as the process, so every group the worker solves reuses the action tables and counter
matrices of the crowd's few libraries."""


def resolve_workers(workers: int) -> int:
    """The process count for ``workers`` (0 means every core available to this process)."""
    if workers < 0:
        raise BadUsage(f"--workers must be 0 (every core) or a positive count, got {workers}")
    if workers == 0:
        try:
            return max(len(os.sched_getaffinity(0)), 1)
        except AttributeError:
            return max(os.cpu_count() or 1, 1)
    return workers


def _worker_cache() -> PlannerCache:
    """This Dask worker process's planner cache (:data:`_WORKER_CACHE`)."""
    global _WORKER_CACHE
    from usdfight.plan.cache import PlannerCache

    if _WORKER_CACHE is None:
        _WORKER_CACHE = PlannerCache()
    return _WORKER_CACHE


def _solve_on_dask(task: GroupTask, libraries: dict[str, records.MotionLibrary],
                   solver: Solver | None) -> GroupPiece:
    """Solve one task on a Dask worker (the libraries arrive as a scattered future)."""
    return solve_group(task, libraries, solver, _worker_cache())


def _task_cost(task: GroupTask) -> tuple:
    """Larger groups first, then by members (a stable order of submission)."""
    return (-len(task.members) if not task.idle else 0, task.members)


class TaskRunner:
    """Runs the tasks of each window on the chosen backend (a context manager)."""

    def __init__(self, libraries: dict[str, records.MotionLibrary], workers: int = 1,
                 scheduler: str | None = None, solver: Solver | None = None):
        self.libraries = libraries
        self.workers = resolve_workers(workers)
        self.scheduler = scheduler
        from usdfight.plan.cache import PlannerCache

        self.solver = solver
        self.cache = PlannerCache()
        """The planner cache of the groups this process solves (the serial backend)."""
        self._pool = None
        self._client = None
        self._libraries_future = None
        self._futures: list = []

    @property
    def backend(self) -> str:
        """``dask``, ``pool`` or ``serial``."""
        if self.scheduler:
            return "dask"
        return "pool" if self.workers > 1 else "serial"

    def __enter__(self) -> TaskRunner:  # noqa: PYI034 - subclasses are not expected
        if self.scheduler:
            try:
                from distributed import Client
            except ImportError as exc:
                raise MissingExtra("--scheduler needs Dask distributed: pip install "
                                   "'usdfight[dist]' (dask[distributed], dask-jobqueue)") from exc
            if not self.scheduler.startswith(("tcp://", "tls://", "inproc://", "ucx://")):
                raise BadUsage(f"--scheduler {self.scheduler}: expected an address such as "
                               "tcp://host:8786")
            try:
                # the connect timeout is Dask's own setting (distributed.comm.timeouts.connect)
                self._client = Client(self.scheduler, set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise BadInput(f"--scheduler {self.scheduler}: no Dask scheduler answers there "
                               f"({type(exc).__name__}); start one ('dask scheduler', or "
                               "dask-jobqueue on a farm) or fix the address") from exc
            with contextlib.suppress(Exception):  # a scheduler that refuses keeps its own
                self._client.run_on_scheduler(_allow_failures, DASK_ALLOWED_FAILURES)
            self._libraries_future = self._client.scatter(self.libraries, broadcast=True)
        elif self.workers > 1:
            from usdfight.crowd.pool import WorkerPool

            self._pool = WorkerPool(self.libraries, self.workers, self.solver)
        return self

    def __exit__(self, exc_type, *_rest) -> None:
        self.close(orderly=exc_type is None)

    def close(self, orderly: bool = True) -> None:
        """End the pool's workers (at once unless ``orderly``) or leave the Dask cluster
        (cancelling this runner's tasks on it); safe to call twice."""
        if self._pool is not None:
            pool, self._pool = self._pool, None
            pool.close(orderly=orderly)
        if self._client is not None:
            client, self._client = self._client, None
            if self._futures and not orderly:
                with contextlib.suppress(Exception):
                    client.cancel(self._futures)
            client.close()
        self._futures = []

    def run(self, tasks: list[GroupTask]) -> list[GroupPiece]:
        """The pieces of ``tasks``, in task order."""
        order = sorted(range(len(tasks)), key=lambda i: _task_cost(tasks[i]))
        if self._client is not None:
            return self._run_on_dask(tasks, order)
        if self._pool is not None:
            return self._pool.run(tasks, order)
        return [solve_group(task, self.libraries, self.solver, self.cache) for task in tasks]

    def _run_on_dask(self, tasks: list[GroupTask], order: list[int]) -> list[GroupPiece]:
        from distributed import KilledWorker

        futures = {i: self._client.submit(_solve_on_dask, tasks[i], self._libraries_future,
                                          self.solver, pure=False) for i in order}
        self._futures = list(futures.values())
        pieces = []
        for i in range(len(tasks)):
            try:
                pieces.append(futures[i].result())
            except KilledWorker as exc:
                task = tasks[i]
                raise WorkersKeptDying(
                    f"window {task.window.index} (frames {task.window.start}.."
                    f"{task.window.stop}), group {', '.join(task.members)}: the Dask workers "
                    f"running it died {DASK_ALLOWED_FAILURES + 1} times (often out of memory: "
                    "give the workers more, or fewer threads each); finished windows are "
                    "kept: rerun with --resume") from exc
        self._futures = []
        return pieces


def _allow_failures(count: int, dask_scheduler=None) -> None:
    """On the Dask scheduler: retry a task whose worker died up to ``count`` times."""
    dask_scheduler.allowed_failures = count
