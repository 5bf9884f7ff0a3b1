"""A read shot through the crowd solver: when a solve needs it, and the glue between a
:class:`~usdfight.records.ShotSetup` and the crowd solver, its farm tasks and their assembly
(:mod:`usdfight.api` calls these; so can a farm wrapper).

A shot of more than :data:`~usdfight.crowd.grouping.MAX_GROUP_SIZE` fighters, or any crowd
option (workers, a scheduler, resuming, or asking for it outright), is solved in planning
windows with fight groups (:mod:`usdfight.crowd.solve`); a bout of two to four fighters
without them is one game tree (``usdfight.plan.solve_bout``), as in the paper's
experiments. The work folder of ``out/shot_solved.usda`` is ``out/shot_solved.work``: it
holds the completed windows while a solve runs (so a resumed solve can continue after a
crash, even one while the result is being written) and is removed once the result is
written (:func:`finished`). Nothing here prints or imports ``pxr``.
"""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Callable
from pathlib import Path

from usdfight import records
from usdfight.crowd.grouping import MAX_GROUP_SIZE
from usdfight.crowd.solve import CrowdSettings, WindowProgress, WorkFolder, solve_crowd
from usdfight.crowd.tasks import assemble_tasks, plan_tasks, run_task, work_folder_for
from usdfight.errors import BadInput

WindowCallback = Callable[[WindowProgress], None]
"""Hears every completed window of a crowd solve."""


def crowd_requested(setup: records.ShotSetup, *, workers: int | None = None,
                    scheduler: str | None = None, resume: bool = False,
                    crowd: bool = False) -> bool:
    """Whether a solve of ``setup`` goes through the crowd solver: more fighters than one
    group holds, or any crowd option given (``workers`` not None, a ``scheduler``,
    ``resume``, or ``crowd``)."""
    if len(setup.fighters) > MAX_GROUP_SIZE:
        return True
    return crowd or resume or workers is not None or bool(scheduler)


def settings_from_setup(setup: records.ShotSetup) -> CrowdSettings:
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


def salt_of(setup: records.ShotSetup) -> str:
    """What besides the records and the input files (:func:`input_files_of`, which the
    fingerprint holds one by one) makes a work folder belong to one solve: the frame range."""
    return f"{setup.start!r}:{setup.end!r}"


def input_files_of(setup: records.ShotSetup) -> dict[str, str]:
    """Each input layer of the shot (the shot, its styles and libraries) to the SHA-256 of
    its bytes: a change since a plan or a work folder was made is named by file."""
    out = {}
    for name in setup.input_files:
        try:
            out[str(name)] = hashlib.sha256(Path(name).read_bytes()).hexdigest()
        except OSError:
            out[str(name)] = "unreadable"
    return out


def workers_for(setup: records.ShotSetup, workers: int | None) -> int:
    """``workers`` when given, else the FightShot's ``fight:workers`` (0: every core)."""
    if workers is not None:
        return int(workers)
    return int((setup.settings or {}).get("workers", 0) or 0)


def solve_shot(setup: records.ShotSetup, output: str | Path, *, workers: int | None = None,
               scheduler: str | None = None, resume: bool = False,
               progress: WindowCallback | None = None, solver=None) -> records.BoutResult:
    """The shot's BoutResult from the crowd solver, its work folder beside ``output`` (kept
    until :func:`finished`); ``resume`` continues from the last completed window."""
    return solve_crowd(setup.fighters, setup.libraries, settings_from_setup(setup),
                       work_dir=work_folder_for(output), workers=workers_for(setup, workers),
                       scheduler=scheduler, resume=resume, progress=progress, solver=solver,
                       salt=salt_of(setup), files=input_files_of(setup), keep_work=True)


def solve_task(setup: records.ShotSetup, output: str | Path, task: str, *,
               workers: int | None = None, scheduler: str | None = None,
               solver=None) -> tuple[Path, WindowProgress]:
    """Run one farm task of a plan made by :func:`plan_farm` (its shard of its window);
    returns the shard file written and the window's progress record."""
    return run_task(task, setup.fighters, setup.libraries, settings_from_setup(setup),
                    work_folder_for(output), salt=salt_of(setup),
                    workers=workers_for(setup, workers), scheduler=scheduler, solver=solver,
                    files=input_files_of(setup))


def finished(output: str | Path) -> None:
    """After a crowd solve wrote ``output``: remove its work folder (kept until then, so a
    solve killed while writing still resumes)."""
    shutil.rmtree(work_folder_for(output), ignore_errors=True)


def plan_farm(setup: records.ShotSetup, shot: str, output: str, shards: int,
              solve_options: list[str]) -> dict:
    """The tasks.json document of a farm solve (its work folder is prepared by
    :func:`prepare_work_folder`)."""
    return plan_tasks(setup.fighters, setup.libraries, settings_from_setup(setup), shards,
                      shot, output, solve_options, salt=salt_of(setup),
                      files=input_files_of(setup))


def prepare_work_folder(document: dict) -> Path:
    """Create (empty) the farm work folder of a task plan, with its manifest."""
    folder = WorkFolder(document["work_dir"], document["fingerprint"],
                        document.get("fingerprint_parts"))
    folder.start(fresh=True, extra={"shards": document["shards"],
                                    "windows": len(document["windows"])})
    return folder.path


def assemble_farm(setup: records.ShotSetup, document: dict) -> records.BoutResult:
    """The shot's BoutResult from the finished farm tasks of a tasks.json document."""
    return assemble_tasks(setup.fighters, setup.libraries, settings_from_setup(setup),
                          document["work_dir"], int(document["shards"]), salt=salt_of(setup),
                          files=input_files_of(setup))
