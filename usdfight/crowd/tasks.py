"""Farm tasks: the crowd solve as a graph of independent jobs for OpenCue, Deadline and kin.

``usdfight plan-tasks shot.usda -o tasks.json`` describes the graph: for every planning
window ``k`` there are ``shards`` tasks ``wKKKKsSS`` (``usdfight solve SHOT -o OUT --task
ID``), each solving its share of the window's fight groups and writing ``wKKKK.sSS.npz``
into the work folder ``OUT``'s stem + ``.work``; every task of window ``k`` depends on every
task of window ``k - 1`` (the groups of a window are formed from where the last one left the
fighters, so only window 0's groups are known when planning); a final ``assemble`` task
(``usdfight assemble tasks.json``) depends on the last window and composes the result with
the same writer as ``usdfight solve``. A shard always recomputes the window's grouping from
the files of the windows before it, so any shard may run on any machine, twice, or after a
crash: its file is written atomically and is the same every time.

Groups are dealt to shards by longest-processing-time first (cost grows with group size),
ties by prim path, so the split is deterministic and even.
"""

from __future__ import annotations

import re
from pathlib import Path

from usdfight import records
from usdfight.crowd.pieces import GroupTask
from usdfight.crowd.solve import (
    CrowdSettings,
    CrowdState,
    WindowProgress,
    WorkFolder,
    digest_of,
    fingerprint_parts,
    group_window,
    initial_state,
    state_after,
    window_tasks,
)
from usdfight.errors import BadInput, BadUsage, InputsChanged

TASKS_FORMAT = 1
"""Version of the tasks.json document."""
_TASK_ID = re.compile(r"^w(\d{4})s(\d{1,2})$")


def task_id(window: int, shard: int) -> str:
    """The id of one shard of one window, ``w0003s01``."""
    return f"w{window:04d}s{shard:02d}"


def parse_task_id(text: str) -> tuple[int, int]:
    """``(window, shard)`` of a task id (the shard may be unpadded, as farm frame tokens
    expand: ``w0003s1``); raises :class:`BadUsage` for anything else."""
    match = _TASK_ID.match(text)
    if not match:
        raise BadUsage(f"--task {text!r}: expected an id such as w0003s01 from tasks.json")
    return int(match.group(1)), int(match.group(2))


def work_folder_for(output: str | Path) -> Path:
    """The work folder of a solve writing ``output``: ``out/shot_solved.work``."""
    output = Path(output)
    return output.with_name(output.stem + ".work")


def deal_to_shards(tasks: list[GroupTask], shards: int) -> list[list[GroupTask]]:
    """Split a window's tasks into ``shards`` lists, largest groups first onto the least
    loaded shard (cost: members squared; ties by prim path and shard number)."""
    loads = [0] * shards
    out: list[list[GroupTask]] = [[] for _ in range(shards)]
    for task in sorted(tasks, key=lambda t: (-len(t.members) ** 2, t.members)):
        shard = min(range(shards), key=lambda s: (loads[s], s))
        out[shard].append(task)
        loads[shard] += len(task.members) ** 2 if not task.idle else 1
    for share in out:
        share.sort(key=lambda t: t.members)
    return out


def plan_tasks(fighters: list[records.Fighter], libraries: dict[str, records.MotionLibrary],
               settings: CrowdSettings, shards: int, shot: str, output: str,
               solve_options: list[str], salt: str = "",
               files: dict[str, str] | None = None) -> dict:
    """The task graph of a crowd shot as a JSON-ready document (see the module docstring).

    ``shot`` and ``output`` are the paths the task commands use; ``solve_options`` are the
    extra ``usdfight solve`` arguments every task repeats (``--frames``, ``--seed``, ...);
    ``salt`` and ``files`` join the fingerprint (:func:`~usdfight.crowd.solve.fingerprint_parts`),
    whose parts the document keeps so a task can name what changed since.
    """
    if shards < 1:
        raise BadUsage(f"--shards must be at least 1, got {shards}")
    fighters = sorted(fighters, key=lambda f: f.path)
    parts = fingerprint_parts(fighters, libraries, settings, salt, files)
    windows = settings.windows()
    first = group_window(fighters, initial_state(fighters), settings)
    work = str(work_folder_for(output))
    solve = ["usdfight", "solve", shot, "-o", output, *solve_options]
    tasks = []
    previous: list[str] = []
    for window in windows:
        ids = [task_id(window.index, s) for s in range(shards)]
        for shard, ident in enumerate(ids):
            entry = {
                "id": ident, "kind": "solve", "window": window.index, "shard": shard,
                "frames": [window.start, window.stop],
                "depends_on": list(previous),
                "command": [*solve, "--task", ident],
                "output": str(Path(work) / f"w{window.index:04d}.s{shard:02d}.npz"),
            }
            if window.index == 0:
                dealt = deal_to_shards(window_tasks(fighters, initial_state(fighters), first,
                                                    window, settings, len(windows) == 1),
                                       shards)[shard]
                entry["groups"] = [list(task.members) for task in dealt]
            else:
                entry["groups"] = None
            tasks.append(entry)
        previous = ids
    tasks.append({"id": "assemble", "kind": "assemble", "depends_on": list(previous),
                  "command": ["usdfight", "assemble", "TASKS_JSON"], "output": output})
    return {
        "format": TASKS_FORMAT,
        "shot": shot,
        "output": output,
        "work_dir": work,
        "solve_options": list(solve_options),
        "shards": shards,
        "fingerprint": digest_of(parts),
        "fingerprint_parts": parts,
        "frame_count": settings.frame_count,
        "fps": settings.fps,
        "windows": [{"index": w.index, "start": w.start, "stop": w.stop} for w in windows],
        "groups_note": "groups of windows after the first are formed when the window runs, "
                       "from where the previous window left the fighters",
        "tasks": tasks,
    }


def replay_state(folder: WorkFolder, fighters: list[records.Fighter],
                 libraries: dict[str, records.MotionLibrary], settings: CrowdSettings,
                 up_to: int, shards: int) -> CrowdState:
    """The crowd state at the start of window ``up_to`` from the completed windows before it;
    raises :class:`BadInput` naming the first window not finished."""
    state = initial_state(fighters)
    for index in range(up_to):
        pieces = folder.load_window(index, shards)
        if pieces is None:
            raise BadInput(f"{folder.path}: window {index} is not finished (or a file of it is "
                           "damaged, see the warning); run the tasks "
                           f"{task_id(index, 0)}..{task_id(index, shards - 1)} first")
        state = state_after(pieces, fighters, libraries, state)
    return state


def open_plan_folder(work_dir: str | Path, fighters: list[records.Fighter],
                     libraries: dict[str, records.MotionLibrary], settings: CrowdSettings,
                     salt: str = "", files: dict[str, str] | None = None) -> WorkFolder:
    """The work folder of a farm plan, refused (:class:`InputsChanged`, naming what changed)
    unless it was planned for these very inputs: a task never solves a window of a library,
    style or shot edited since ``usdfight plan-tasks`` into the others' result."""
    parts = fingerprint_parts(fighters, libraries, settings, salt, files)
    folder = WorkFolder(work_dir, digest_of(parts), parts)
    if folder.manifest() is None:
        raise BadInput(f"{folder.path}: no readable manifest.json; run usdfight plan-tasks "
                       "first")
    if not folder.matches():
        raise InputsChanged(f"{folder.path}: {folder.mismatch()} since usdfight plan-tasks; "
                            "run usdfight plan-tasks again and every task after it, so no "
                            "window mixes old and new inputs")
    return folder


def run_task(ident: str, fighters: list[records.Fighter],
             libraries: dict[str, records.MotionLibrary], settings: CrowdSettings,
             work_dir: str | Path, salt: str = "", workers: int = 1,
             scheduler: str | None = None, solver=None,
             files: dict[str, str] | None = None) -> tuple[Path, WindowProgress]:
    """Run one farm task: solve its shard of its window and write the shard file (and its
    checksum file: the only files a task writes, so the tasks of a window may run at once).

    Returns the file written and a progress record for ``--json-progress``.
    """
    import time

    from usdfight.crowd.parallel import TaskRunner

    started = time.perf_counter()
    window_index, shard = parse_task_id(ident)
    fighters = sorted(fighters, key=lambda f: f.path)
    folder = open_plan_folder(work_dir, fighters, libraries, settings, salt, files)
    shards = int(folder.manifest().get("shards", 1))
    windows = settings.windows()
    if window_index >= len(windows) or shard >= shards:
        raise BadUsage(f"--task {ident}: the plan has {len(windows)} windows of {shards} "
                       "shards")
    window = windows[window_index]
    state = replay_state(folder, fighters, libraries, settings, window_index, shards)
    grouping = group_window(fighters, state, settings)
    tasks = window_tasks(fighters, state, grouping, window, settings,
                         last_window=window_index == len(windows) - 1)
    mine = deal_to_shards(tasks, shards)[shard]
    with TaskRunner(libraries, workers=workers, scheduler=scheduler, solver=solver) as runner:
        pieces = runner.run(mine)
    target = folder.save_shard(window_index, shard, pieces)
    progress = WindowProgress(window=window_index, windows=len(windows),
                              frames_done=window.stop + 1, frames_total=settings.frame_count,
                              groups=sum(1 for p in pieces if not p.idle),
                              elapsed_s=round(time.perf_counter() - started, 3),
                              remaining_s=0.0, resumed=False)
    return target, progress


def assemble_tasks(fighters: list[records.Fighter], libraries: dict[str, records.MotionLibrary],
                   settings: CrowdSettings, work_dir: str | Path, shards: int,
                   salt: str = "", files: dict[str, str] | None = None) -> records.BoutResult:
    """The whole shot's BoutResult from the shard files of every window."""
    from usdfight.crowd.solve import assemble_pieces

    shot_order = list(fighters)
    fighters = sorted(fighters, key=lambda f: f.path)
    folder = open_plan_folder(work_dir, fighters, libraries, settings, salt, files)
    windows = settings.windows()
    window_pieces = []
    for window in windows:
        pieces = folder.load_window(window.index, shards)
        if pieces is None:
            raise BadInput(f"{folder.path}: window {window.index} is not finished (or a file "
                           "of it is damaged, see the warning); run the tasks "
                           f"{task_id(window.index, 0)}..{task_id(window.index, shards - 1)}")
        window_pieces.append(pieces)
    return assemble_pieces(window_pieces, shot_order, libraries, settings, windows)
