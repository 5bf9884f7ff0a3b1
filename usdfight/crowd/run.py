"""The crowd side of the command line: when ``usdfight solve`` goes through the crowd solver,
and the glue of ``--workers``, ``--scheduler``, ``--task``, ``--resume`` and
``--json-progress``, ``plan-tasks`` and ``assemble``.

A shot of more than :data:`~usdfight.crowd.grouping.MAX_GROUP_SIZE` fighters, or any of the
crowd options, is solved in planning windows with fight groups (:mod:`usdfight.crowd.solve`);
a bout of two to four fighters without them is one game tree (``usdfight.plan.solve_bout``),
as in the paper's experiments. The work folder of ``-o out/shot_solved.usda`` is
``out/shot_solved.work``: it holds the completed windows while a solve runs (so ``--resume``
can continue after a crash, even one while the result is being written) and is removed
once the result is written (:func:`finished`). This module works on
the records of a read shot (``usdfight.records.ShotSetup``) and never imports ``pxr``.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from usdfight import records
from usdfight.crowd.grouping import MAX_GROUP_SIZE
from usdfight.crowd.solve import CrowdSettings, WindowProgress, solve_crowd
from usdfight.crowd.tasks import assemble_tasks, plan_tasks, run_task, work_folder_for
from usdfight.errors import BadInput

CROWD_OPTIONS = ("workers", "scheduler", "task", "resume", "json_progress")
"""``usdfight solve`` options that ask for the crowd solver."""


def crowd_requested(args: argparse.Namespace, setup) -> bool:
    """Whether ``usdfight solve`` should go through the crowd solver for this shot."""
    if len(setup.fighters) > MAX_GROUP_SIZE:
        return True
    return any(getattr(args, name, None) not in (None, False) for name in CROWD_OPTIONS)


def settings_from_setup(setup) -> CrowdSettings:
    """Crowd settings from a read shot (the FightShot's grouping radius and regroup interval)."""
    shot = setup.settings or {}
    where = setup.shot_prim or setup.path
    radius = float(shot.get("grouping_radius", 4.0))
    interval = float(shot.get("regroup_interval", 2.0))
    if not radius > 0:
        raise BadInput(f"{where}: fight:groupingRadius is {radius:g}; give a positive distance "
                       "in metres (4 is typical)")
    if not interval * setup.fps >= 2:
        raise BadInput(f"{where}: fight:regroupInterval is {interval:g} s, under two frames; "
                       "give a few seconds (2 is typical)")
    return CrowdSettings(frame_count=setup.frame_count, fps=setup.fps, seed=setup.seed,
                         grouping_radius=radius, regroup_interval=interval)


def salt_of(setup) -> str:
    """What besides the records makes a work folder belong to one solve: the input hash and
    the frame range."""
    return f"{setup.input_hash}:{setup.start!r}:{setup.end!r}"


def workers_of(args: argparse.Namespace, setup) -> int:
    """``--workers`` when given, else the FightShot's ``fight:workers`` (0: every core)."""
    given = getattr(args, "workers", None)
    if given is not None:
        return int(given)
    return int((setup.settings or {}).get("workers", 0) or 0)


def solve_for_cli(args: argparse.Namespace, setup, out: str | Path, say: Callable[[str], None],
                  emit: Callable[[str], None], frames_progress: Callable[[int], None] | None = None,
                  solver=None) -> records.BoutResult | None:
    """Run ``usdfight solve`` through the crowd solver; None when ``--task`` ran one farm
    task (its work file is the whole output), else the shot's BoutResult.

    ``say`` takes progress lines (stderr), ``emit`` the ``--json-progress`` lines (stdout),
    ``frames_progress`` the frames completed (the solve verb's bar).
    """
    settings = settings_from_setup(setup)
    work = work_folder_for(out)
    workers = workers_of(args, setup)
    scheduler = getattr(args, "scheduler", None)

    def report(progress: WindowProgress) -> None:
        if getattr(args, "json_progress", False):
            emit(progress.as_json())
        if frames_progress is not None:
            frames_progress(progress.frames_done)

    task = getattr(args, "task", None)
    if task:
        target, progress = run_task(task, setup.fighters, setup.libraries, settings, work,
                                    salt=salt_of(setup), workers=workers, scheduler=scheduler,
                                    solver=solver)
        report(progress)
        say(f"solve: task {task} wrote {target}")
        return None
    windows = settings.windows()
    say(f"solve: crowd of {len(setup.fighters)} fighters in {len(windows)} windows of "
        f"{settings.regroup_interval:g} s, {workers or 'every'} worker(s)"
        + (f" on {scheduler}" if scheduler else ""))
    return solve_crowd(setup.fighters, setup.libraries, settings, work_dir=work,
                       workers=workers, scheduler=scheduler,
                       resume=bool(getattr(args, "resume", False)), progress=report,
                       solver=solver, salt=salt_of(setup), keep_work=True)


def finished(args: argparse.Namespace, setup, out: str | Path) -> None:
    """After ``usdfight solve`` wrote its result: remove the crowd work folder (kept until
    then, so a solve killed while writing still resumes)."""
    import shutil

    if crowd_requested(args, setup) and not getattr(args, "task", None):
        shutil.rmtree(work_folder_for(out), ignore_errors=True)


def plan_for_cli(setup, shot: str, output: str, shards: int, solve_options: list[str]) -> dict:
    """The tasks.json document of ``usdfight plan-tasks`` (its work folder is prepared by
    :func:`prepare_work_folder`)."""
    return plan_tasks(setup.fighters, setup.libraries, settings_from_setup(setup), shards,
                      shot, output, solve_options, salt=salt_of(setup))


def prepare_work_folder(setup, document: dict) -> Path:
    """Create (empty) the farm work folder of a task plan, with its manifest."""
    from usdfight.crowd.solve import WorkFolder

    folder = WorkFolder(document["work_dir"], document["fingerprint"])
    folder.start(fresh=True, extra={"shards": document["shards"],
                                    "windows": len(document["windows"])})
    return folder.path


def assemble_for_cli(setup, document: dict) -> records.BoutResult:
    """The shot's BoutResult from the finished farm tasks of a tasks.json document."""
    return assemble_tasks(setup.fighters, setup.libraries, settings_from_setup(setup),
                          document["work_dir"], int(document["shards"]), salt=salt_of(setup))
