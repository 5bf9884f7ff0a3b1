"""Crowds: fight groups by proximity, regrouping, and the parallel and distributed backends (paper section 8).

A crowd shot is solved in planning windows of ``fight:regroupInterval`` seconds; at every
window start the fighters are split into fight groups of two to four of at most two teams
(:mod:`~usdfight.crowd.grouping`), each group is solved with its own game tree
(``usdfight.plan.solve_bout``) and joined to the last window (:mod:`~usdfight.crowd.windows`).
The groups of a window run here, on a process pool (:mod:`~usdfight.crowd.pool`, which
replaces dying workers and leaves no process behind) or on Dask
(:mod:`~usdfight.crowd.parallel`), or as farm tasks (:mod:`~usdfight.crowd.tasks`), and the
result is the same bytes every way. :mod:`~usdfight.crowd.solve` drives it and keeps every
completed window in a work folder, verified by checksums, so a killed solve resumes; :mod:`~usdfight.crowd.run` ties
it to a read shot for :mod:`usdfight.api` (``solve_shot``, ``plan_tasks``, ``solve_task``,
``assemble``), which the command line calls::

    usdfight solve stages/crowd/brawl.usda -o out/brawl_solved.usda            # every core
    usdfight solve brawl.usda -o out/brawl_solved.usda --workers 2 --json-progress
    usdfight solve brawl.usda -o out/brawl_solved.usda --resume                # after a crash
    usdfight solve brawl.usda -o out/brawl_solved.usda --scheduler tcp://head:8786
    usdfight plan-tasks brawl.usda -o farm/tasks.json --shards 8               # farm graph
    usdfight solve brawl.usda -o farm/brawl_solved.usda --task w0003s01        # one task
    usdfight assemble farm/tasks.json                                          # the result

A Dask cluster on a SLURM, PBS, SGE or LSF farm comes from ``dask-jobqueue`` (see
:mod:`~usdfight.crowd.parallel`); OpenCue and Deadline submission scripts are in
``examples/``. Nothing here imports ``pxr``.
"""
