"""The unit of crowd work: one fight group solved over one planning window.

A :class:`GroupTask` is everything a worker needs to solve one group (records and numbers,
no stage, so it pickles to a process pool, a Dask worker or a farm task); a
:class:`GroupPiece` is what comes back: each member's motion over the window already joined
to the previous window, with launches and events in shot time. Pieces are saved to and
loaded from ``.npz`` files (arrays plus one JSON document) so resumed and farm solves read
back exactly the floats they wrote.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import logging
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from usdfight import records
from usdfight.crowd.windows import Window, floor_state, join_to_previous
from usdfight.errors import EmptyLibrary, UnreadableFile
from usdfight.fileio import atomic_write_bytes
from usdfight.motion.floor import place_on_floor

if TYPE_CHECKING:
    from usdfight.plan.cache import PlannerCache

log = logging.getLogger(__name__)

Solver = Callable[..., records.BoutResult]
"""``solve_bout(fighters, libraries, frame_count, fps, seed, budget_nodes=None,
initial_states=None, search_frames=None, outcome_seed=None, time_offset=0.0, cache=None)``:
``stats["end_states"]`` of one window is passed as ``initial_states`` of the next (see
:func:`usdfight.plan.solve_bout`), and ``cache`` is the planner cache of whoever runs the
group (a :class:`~usdfight.plan.cache.PlannerCache`, or None), which another solver may
ignore."""


@dataclass(frozen=True)
class GroupTask:
    """One fight group to solve over one window (picklable)."""

    window: Window
    """The planning window."""
    members: tuple[str, ...]
    """Prim paths of the members, sorted."""
    fighters: tuple[records.Fighter, ...]
    """The members as the planner sees them at the window start (position, heading and
    in-group opponents set)."""
    fps: float
    """Frames per second of the shot."""
    seed: int
    """Seed of this group's solve (from the shot seed, the window and the members)."""
    previous_pose: dict = field(default_factory=dict)
    """Prim path to ``(lrot (J, 4), lpos (J, 3))`` at the window's first frame, from the last
    window; empty for the first window."""
    blend_frames: int = 8
    """Frames of the offset blend onto the previous window."""
    last_window: bool = False
    """Whether this window ends the shot."""
    idle: bool = False
    """True for a fighter with no one to fight: it plays its library's idle motion."""
    budget_nodes: int | None = None
    """Node budget handed to the planner per decision, None for its default."""
    engaged: bool = True
    """Whether the group was in reach when formed (False: walking in)."""
    initial_states: dict[str, records.EndState] = field(default_factory=dict)
    """Prim path to the planner's end state of the last window (``stats["end_states"]`` of
    :func:`usdfight.plan.solve_bout`) for members the planner solved there: the action in
    progress, damage, recent launches and knockdowns continue. Empty for fresh starts."""
    search_frames: int | None = None
    """Frames left in the shot from the window start: how long the planner believes the
    bout lasts (its last decisions look past the window as one bout would)."""
    shot_seed: int | None = None
    """The shot's seed, from which the planner draws whether guards stop strikes (keyed by
    shot time, so windowing does not change them); None: the group seed."""
    obstacles: tuple[tuple[float, float], ...] = ()
    """Floor positions (x, z, metres) of the fighters of other groups near this one at the
    window's start, sorted: bodies its members plan not to walk into (``solve_bout``'s
    ``obstacles``)."""


@dataclass(eq=False)
class GroupPiece:
    """One group's solved window: per-member arrays over shot frames ``start..stop``."""

    window: int
    """Index of the window."""
    members: tuple[str, ...]
    """Prim paths of the members, sorted."""
    engaged: bool
    """Whether the group was in reach when formed; False for walking in or idle."""
    idle: bool
    """True for a lone idle fighter."""
    lrot: dict[str, np.ndarray]
    """Per member ``(n, J, 4)`` local rotations, ``n`` the window's frame count."""
    lpos: dict[str, np.ndarray]
    """Per member ``(n, J, 3)`` local translations, metres."""
    launches: dict[str, list[records.Launch]]
    """Per member the launches the window owns, shot frame indices."""
    events: list[records.Event]
    """Events the window owns, shot seconds."""
    summaries: dict[str, records.FighterSummary | None]
    """Per member the planner's summary over the window (None for an idle fighter)."""
    stats: dict
    """The planner's search statistics for the group's window."""
    end_states: dict[str, records.EndState] = field(default_factory=dict)
    """Per member the planner's state at the window's last frame, passed on as the next
    window's ``initial_states``; empty for idle fighters."""


def group_seed(shot_seed: int, window_index: int, members: tuple[str, ...]) -> int:
    """Seed of one group's solve in one window: a stable hash of the shot seed, the window
    and the members (independent of worker count and order)."""
    text = f"{int(shot_seed)}:{window_index}:{'|'.join(members)}"
    return zlib.crc32(text.encode("utf-8")) & 0x7FFFFFFF


def _owns_frame(window: Window, shot_frame: int) -> bool:
    """Whether a launch or event at ``shot_frame`` belongs to ``window``: every frame it
    covers, the shared last one included. The next window continues the planner's state
    (``initial_states``), so it never repeats a launch or an event of this one; what it
    reports on its first frame is new (a decision due exactly there)."""
    return window.start <= shot_frame <= window.stop


def _idle_action(library: records.MotionLibrary) -> records.Action:
    """The action a fighter with no one to fight loops: an idle, else a guard, else the
    transition that moves least (ties by name)."""
    for wanted in (lambda a: a.kind == "idle", lambda a: a.label == "guard",
                   lambda a: a.kind == "transition"):
        found = [a for a in library.actions if wanted(a)]
        if found:
            return min(found, key=lambda a: (float(np.hypot(a.root_delta[0], a.root_delta[2])),
                                             a.name))
    raise EmptyLibrary(f"motion library '{library.name}' has no idle, guard or transition "
                       "action for a fighter with no opponent: add one to the library")


def idle_motion(library: records.MotionLibrary, position: tuple[float, float], heading: float,
                frame_count: int, blend_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Loop the library's idle action on the spot: ``(frame_count, J, 4)`` rotations and
    ``(frame_count, J, 3)`` translations, its first frame at ``position`` (x, z) metres facing
    ``heading`` radians, each repetition offset-blended onto the last."""
    action = _idle_action(library)
    take = library.takes[action.take]
    clip_rot = take.lrot[action.start:action.end + 1]
    clip_pos = take.lpos[action.start:action.end + 1]
    start, start_heading = floor_state(clip_rot[0], clip_pos[0], take.skeleton, library.joints)
    placed_rot, placed_pos = place_on_floor(clip_rot, clip_pos, 0, start,
                                            heading - start_heading, position)
    out_rot = np.empty((frame_count,) + placed_rot.shape[1:])
    out_pos = np.empty((frame_count,) + placed_pos.shape[1:])
    length = placed_rot.shape[0]
    done = 0
    while done < frame_count:
        take_n = min(length, frame_count - done)
        seg_rot, seg_pos = placed_rot[:take_n], placed_pos[:take_n]
        if done:
            seg_rot, seg_pos = join_to_previous(placed_rot, placed_pos, out_rot[done - 1],
                                                out_pos[done - 1], blend_frames)
            seg_rot, seg_pos = seg_rot[1:take_n + 1], seg_pos[1:take_n + 1]
            take_n = seg_rot.shape[0]
        out_rot[done:done + take_n] = seg_rot
        out_pos[done:done + take_n] = seg_pos
        done += take_n
    return out_rot, out_pos


def solve_group(task: GroupTask, libraries: dict[str, records.MotionLibrary],
                solver: Solver | None = None, cache: PlannerCache | None = None) -> GroupPiece:
    """Solve one group over its window and join it to the previous window.

    ``solver`` defaults to :func:`usdfight.plan.solve_bout`; it receives the task's fighters
    and ``cache`` (the caller's :class:`~usdfight.plan.cache.PlannerCache`, so the tables of
    the crowd's libraries are measured once for every group it solves) and returns motions
    over ``task.window.frame_count`` frames, which are then offset-blended onto
    ``task.previous_pose`` and moved to shot time.
    """
    window = task.window
    count = window.frame_count
    lrot: dict[str, np.ndarray] = {}
    lpos: dict[str, np.ndarray] = {}
    launches: dict[str, list[records.Launch]] = {}
    events: list[records.Event] = []
    summaries: dict[str, records.FighterSummary | None] = {}
    stats: dict = {}
    end_states: dict[str, records.EndState] = {}
    if task.idle:
        fighter = task.fighters[0]
        rot, pos = idle_motion(libraries[fighter.library], fighter.position, fighter.heading,
                               count, task.blend_frames)
        lrot[fighter.path], lpos[fighter.path] = rot, pos
        launches[fighter.path] = []
        summaries[fighter.path] = None
    else:
        if solver is None:
            from usdfight.plan import solve_bout as solver
        result = solver(list(task.fighters), libraries, count, task.fps, task.seed,
                        budget_nodes=task.budget_nodes,
                        initial_states=dict(task.initial_states) or None,
                        search_frames=task.search_frames, outcome_seed=task.shot_seed,
                        time_offset=window.start / task.fps, cache=cache,
                        obstacles=np.array(task.obstacles, dtype=float).reshape(-1, 2))
        for motion in result.motions:
            lrot[motion.fighter] = np.asarray(motion.lrot, dtype=float)
            lpos[motion.fighter] = np.asarray(motion.lpos, dtype=float)
            launches[motion.fighter] = [
                dataclasses.replace(launch, frame=launch.frame + window.start)
                for launch in motion.launches
                if _owns_frame(window, launch.frame + window.start)]
            summaries[motion.fighter] = motion.summary
        offset_s = window.start / task.fps
        for event in result.events:
            frame = window.start + round(event.time * task.fps)
            if _owns_frame(window, frame):
                events.append(dataclasses.replace(event, time=event.time + offset_s))
        stats = dict(result.stats)
        end_states = dict(stats.pop("end_states", None) or {})
    for path, (prev_rot, prev_pos) in task.previous_pose.items():
        if path in lrot:
            lrot[path], lpos[path] = join_to_previous(lrot[path], lpos[path], prev_rot, prev_pos,
                                                      task.blend_frames)
    return GroupPiece(window.index, task.members, task.engaged and not task.idle, task.idle,
                      lrot, lpos, launches, events, summaries, stats, end_states)


# --- saving and loading -----------------------------------------------------------------

def _jsonable(value):
    """numpy scalars and arrays as plain JSON values (floats keep every bit through repr)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"cannot store {type(value).__name__} in a crowd work file")


def save_pieces(target: str | Path, pieces: list[GroupPiece], extra: dict | None = None) -> str:
    """Write ``pieces`` to one ``.npz`` file atomically (arrays plus a JSON document);
    returns the SHA-256 of the bytes written (a work folder's manifest records it)."""
    arrays: dict[str, np.ndarray] = {}
    meta_pieces = []
    for p, piece in enumerate(pieces):
        for m, member in enumerate(piece.members):
            arrays[f"p{p}_m{m}_lrot"] = piece.lrot[member]
            arrays[f"p{p}_m{m}_lpos"] = piece.lpos[member]
        meta_pieces.append({
            "window": piece.window,
            "members": list(piece.members),
            "engaged": piece.engaged,
            "idle": piece.idle,
            "launches": {member: [dataclasses.asdict(launch) for launch in piece.launches[member]]
                         for member in piece.members},
            "events": [dataclasses.asdict(event) for event in piece.events],
            "summaries": {path: {} if summary is None else summary.as_dict()
                          for path, summary in piece.summaries.items()},
            "stats": piece.stats,
            "end_states": {path: state.to_json() for path, state in piece.end_states.items()},
        })
    document = {"pieces": meta_pieces, "extra": extra or {}}
    arrays["meta"] = np.array(json.dumps(document, sort_keys=True, default=_jsonable))
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    data = buffer.getvalue()
    atomic_write_bytes(target, data)
    return hashlib.sha256(data).hexdigest()


def load_pieces(source: str | Path) -> tuple[list[GroupPiece], dict]:
    """Read the pieces and the extra document saved by :func:`save_pieces`."""
    try:
        with np.load(source, allow_pickle=False) as data:
            document = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in data.files if name != "meta"}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise UnreadableFile(f"{source}: not a usdfight crowd work file ({exc}); delete the "
                             "work folder and solve again") from exc
    pieces = []
    for p, meta in enumerate(document["pieces"]):
        members = tuple(meta["members"])
        pieces.append(GroupPiece(
            window=int(meta["window"]),
            members=members,
            engaged=bool(meta["engaged"]),
            idle=bool(meta["idle"]),
            lrot={member: arrays[f"p{p}_m{m}_lrot"] for m, member in enumerate(members)},
            lpos={member: arrays[f"p{p}_m{m}_lpos"] for m, member in enumerate(members)},
            launches={member: [records.Launch(**launch) for launch in meta["launches"][member]]
                      for member in members},
            events=[_event(event) for event in meta["events"]],
            summaries={path: records.FighterSummary.from_dict(values) if values else None
                       for path, values in meta["summaries"].items()},
            stats=meta["stats"],
            end_states={path: records.EndState.from_json(values, path)
                        for path, values in meta.get("end_states", {}).items()},
        ))
    return pieces, document["extra"]


def _event(values: dict) -> records.Event:
    """An Event from its JSON form (tuples come back as lists)."""
    values = dict(values)
    for name in ("point", "velocity"):
        values[name] = tuple(values[name])
    return records.Event(**values)
