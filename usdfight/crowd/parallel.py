"""Where the groups of a window are solved: this process, a process pool, or Dask.

A :class:`TaskRunner` takes the :class:`~usdfight.crowd.pieces.GroupTask` list of a window
and returns the pieces in task order, whatever ran them, so the result never depends on the
backend or the worker count:

- ``workers=1``: one after the other in this process;
- ``workers=N`` (``0`` means every core): a ``ProcessPoolExecutor`` whose workers receive
  the motion libraries once, at start-up, and then only tasks (records and arrays, never a
  ``Usd.Stage``); the largest groups are submitted first so the cores stay busy;
- ``scheduler="tcp://host:port"``: the same tasks on a Dask distributed cluster (the
  ``dist`` extra: ``pip install 'usdfight[dist]'``); the libraries are scattered to every
  worker once. On a SLURM, PBS, SGE or LSF farm, ``dask-jobqueue`` starts the workers as
  batch jobs, for example::

      from dask_jobqueue import SLURMCluster   # PBSCluster, SGECluster, LSFCluster
      cluster = SLURMCluster(cores=8, memory="16GB", walltime="02:00:00")
      cluster.scale(jobs=10)
      print(cluster.scheduler_address)        # pass it to usdfight solve --scheduler

  Every worker needs usdfight installed; the libraries travel from the client.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from typing import TYPE_CHECKING

from usdfight import records
from usdfight.crowd.pieces import GroupPiece, GroupTask, Solver, solve_group
from usdfight.errors import BadInput, BadUsage, MissingExtra

if TYPE_CHECKING:
    from usdfight.plan.cache import PlannerCache

log = logging.getLogger(__name__)

_WORKER_LIBRARIES: dict[str, records.MotionLibrary] = {}
_WORKER_SOLVER: Solver | None = None
_WORKER_CACHE: PlannerCache | None = None
"""The planner cache of this worker process (pool or Dask), made by its first task: it lives
as long as the process, so every group the worker solves reuses the action tables and
counter matrices of the crowd's few libraries."""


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


def _init_worker(libraries: dict[str, records.MotionLibrary], solver: Solver | None) -> None:
    """Process-pool initializer: keep the libraries and the solver for every task."""
    global _WORKER_LIBRARIES, _WORKER_SOLVER
    _WORKER_LIBRARIES = libraries
    _WORKER_SOLVER = solver


def _worker_cache() -> PlannerCache:
    """This worker process's planner cache (:data:`_WORKER_CACHE`)."""
    global _WORKER_CACHE
    from usdfight.plan.cache import PlannerCache

    if _WORKER_CACHE is None:
        _WORKER_CACHE = PlannerCache()
    return _WORKER_CACHE


def _solve_in_worker(task: GroupTask) -> GroupPiece:
    """Solve one task with the libraries the initializer left in this process."""
    return solve_group(task, _WORKER_LIBRARIES, _WORKER_SOLVER, _worker_cache())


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
        self._pool: ProcessPoolExecutor | None = None
        self._client = None
        self._libraries_future = None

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
            self._libraries_future = self._client.scatter(self.libraries, broadcast=True)
        elif self.workers > 1:
            # forkserver, not fork: the parent may hold pxr's worker threads; the server
            # imports the solver once and forks every worker from it.
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context("forkserver" if "forkserver" in methods
                                                  else "spawn")
            if context.get_start_method() == "forkserver":
                context.set_forkserver_preload(["usdfight.crowd.pieces", "usdfight.plan"])
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context,
                                             initializer=_init_worker,
                                             initargs=(self.libraries, self.solver))
        return self

    def __exit__(self, *exc_info) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def run(self, tasks: list[GroupTask]) -> list[GroupPiece]:
        """The pieces of ``tasks``, in task order."""
        if self._client is not None:
            order = sorted(range(len(tasks)), key=lambda i: _task_cost(tasks[i]))
            futures = {i: self._client.submit(_solve_on_dask, tasks[i], self._libraries_future,
                                              self.solver, pure=False) for i in order}
            return [futures[i].result() for i in range(len(tasks))]
        if self._pool is not None:
            order = sorted(range(len(tasks)), key=lambda i: _task_cost(tasks[i]))
            futures = {i: self._pool.submit(_solve_in_worker, tasks[i]) for i in order}
            return [futures[i].result() for i in range(len(tasks))]
        return [solve_group(task, self.libraries, self.solver, self.cache) for task in tasks]
