"""The crowd solve: windows, groups, parallel solving, resume, and assembling one result.

:func:`solve_crowd` cuts the shot into planning windows (:mod:`usdfight.crowd.windows`),
forms fight groups at every window start (:mod:`usdfight.crowd.grouping`), solves the
groups of a window independently (in this process, a process pool or a Dask cluster, see
:mod:`usdfight.crowd.parallel`), and joins every window to the last: the planner's end
state of every fighter (``stats["end_states"]``) starts it in the next window, whatever
group it lands in, so an action in progress runs on and damage adds up. After each window the
pieces are saved atomically to a work folder, so a solve killed at any moment continues
with ``resume=True`` from the last completed window and gives the same bytes as one that
never stopped; every work file is verified (:class:`WorkFolder`) and a damaged one is solved
again. Farm tasks (:mod:`usdfight.crowd.tasks`) run one shard of one window each
and write the same files.

Everything random is seeded from the shot seed, the window index and the group's prim
paths, and every piece is assembled in prim-path order, so one worker, many workers and a
Dask cluster give identical results.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import pickle
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from usdfight import records
from usdfight.crowd.grouping import FightGroup, Grouping, form_groups, opponents_in_group
from usdfight.crowd.pieces import (
    GroupPiece,
    GroupTask,
    Solver,
    group_seed,
    load_pieces,
    save_pieces,
)
from usdfight.crowd.windows import BLEND_SECONDS, Window, floor_state, plan_windows
from usdfight.errors import BadInput, UnreadableFile
from usdfight.fileio import atomic_write_text, ensure_folder
from usdfight.rules import MIN_START_SEPARATION_M, eligibility

log = logging.getLogger(__name__)

WORK_FORMAT = 2
"""Version of the work-folder layout; a folder of another version is not resumed."""


@dataclass(frozen=True)
class CrowdSettings:
    """What a crowd solve needs besides the fighters and libraries."""

    frame_count: int
    """Frames to solve."""
    fps: float
    """Frames per second of the shot."""
    seed: int = 0
    """The shot seed."""
    grouping_radius: float = 4.0
    """Fighters closer than this (metres) form one fight group (``fight:groupingRadius``)."""
    regroup_interval: float = 2.0
    """Planning-window length: groups are re-formed this often, seconds
    (``fight:regroupInterval``)."""
    budget_nodes: int | None = None
    """Planner node budget per decision, None for its default."""
    blend_seconds: float = BLEND_SECONDS
    """Length of the offset blend at window boundaries, seconds."""

    @property
    def blend_frames(self) -> int:
        """The blend length in frames (at least 1)."""
        return max(round(self.blend_seconds * self.fps), 1)

    def windows(self) -> list[Window]:
        """The planning windows of the shot."""
        return plan_windows(self.frame_count, self.fps, self.regroup_interval)


@dataclass(frozen=True)
class WindowProgress:
    """What a progress callback hears after every completed window."""

    window: int
    """Index of the window just completed."""
    windows: int
    """Number of windows."""
    frames_done: int
    """Frames of the shot solved so far."""
    frames_total: int
    """Frames of the shot."""
    groups: int
    """Fight groups solved in the window (idle fighters not counted)."""
    elapsed_s: float
    """Wall seconds since the solve started."""
    remaining_s: float
    """Estimated wall seconds left, from the pace of the windows solved in this run."""
    resumed: bool
    """True when the window was read back from the work folder rather than solved."""

    def as_json(self) -> str:
        """One JSON line (the ``--json-progress`` format)."""
        return json.dumps(dataclasses.asdict(self), sort_keys=True)


def fingerprint_parts(fighters: list[records.Fighter],
                      libraries: dict[str, records.MotionLibrary], settings: CrowdSettings,
                      salt: str = "", files: dict[str, str] | None = None) -> dict[str, str]:
    """SHA-256 digests of everything that decides a crowd result, one per named part: the
    settings (and ``salt``: say the input hash and frame range), each fighter (its placement,
    team, bindings), each style, each motion library, and each input file of ``files``
    (path to its own digest), so a change can be named (:func:`what_changed`)."""

    def digest(*values) -> str:
        return hashlib.sha256(pickle.dumps(values, protocol=4)).hexdigest()

    parts = {"settings": digest(f"usdfight-crowd-{WORK_FORMAT}:{salt}", settings)}
    for fighter in sorted(fighters, key=lambda f: f.path):
        parts[f"fighter {fighter.path}"] = digest(dataclasses.replace(
            fighter, style=records.Style(fighter.style.name)))
        parts[f"style {fighter.style.name}"] = digest(fighter.style)
    for key in sorted(libraries):
        library = libraries[key]
        hashed = hashlib.sha256(pickle.dumps((key, library.actions, library.counters,
                                              library.fps), protocol=4))
        for take in library.takes:
            hashed.update(np.ascontiguousarray(take.lrot).tobytes())
            hashed.update(np.ascontiguousarray(take.lpos).tobytes())
        parts[f"library {key}"] = hashed.hexdigest()
    for name in sorted(files or {}):
        parts[f"file {name}"] = files[name]
    return parts


def digest_of(parts: dict[str, str]) -> str:
    """The one fingerprint of :func:`fingerprint_parts`."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def fingerprint(fighters: list[records.Fighter], libraries: dict[str, records.MotionLibrary],
                settings: CrowdSettings, salt: str = "",
                files: dict[str, str] | None = None) -> str:
    """SHA-256 of everything that decides a crowd result (:func:`fingerprint_parts`): a work
    folder made for another input is never resumed, a farm task never solves into it."""
    return digest_of(fingerprint_parts(fighters, libraries, settings, salt, files))


_PART_ORDER = ("file", "library", "style", "fighter", "settings")


def _part_rank(name: str) -> tuple[int, str]:
    kind = name.split(" ", 1)[0]
    return (_PART_ORDER.index(kind) if kind in _PART_ORDER else len(_PART_ORDER), name)


def what_changed(recorded: dict[str, str] | None, now: dict[str, str]) -> str:
    """The parts that differ between a recorded fingerprint and today's, in words:
    ``"library /Libraries/energetic, file /shots/lib.usdc"``; files and libraries first.

    >>> what_changed({"settings": "a", "library /L": "b"}, {"settings": "a", "library /L": "c"})
    'library /L'
    """
    if not recorded:
        return "the inputs (no record of what they were)"
    names = sorted(set(recorded) | set(now), key=_part_rank)
    changed = []
    for name in names:
        if name not in now:
            changed.append(f"{name} (gone)")
        elif name not in recorded:
            changed.append(f"{name} (new)")
        elif recorded[name] != now[name]:
            changed.append(name)
    if not changed:
        return "the fingerprint (same parts, other format)"
    if len(changed) > 4:
        changed = [*changed[:4], f"and {len(changed) - 4} more"]
    return ", ".join(changed)


@dataclass
class CrowdState:
    """Where every fighter stands at a window boundary, and the groups that led there."""

    positions: dict[str, tuple[float, float]]
    """Floor (x, z), metres."""
    headings: dict[str, float]
    """Heading, radians."""
    poses: dict[str, tuple[np.ndarray, np.ndarray]]
    """Last frame ``(lrot (J, 4), lpos (J, 3))`` per fighter; empty at the shot start."""
    grouping: Grouping | None
    """The groups of the window just completed, None at the shot start."""
    checkpoints: dict[str, int] = dataclasses.field(default_factory=dict)
    """Path checkpoints each fighter has passed so far (the next window starts at the next)."""
    end_states: dict[str, records.EndState] = dataclasses.field(default_factory=dict)
    """The planner's end state of every fighter it solved in the window just completed
    (idle fighters have none): the next window's ``initial_states``."""


def initial_state(fighters: list[records.Fighter]) -> CrowdState:
    """The state at the first frame: the fighters where the shot places them."""
    return CrowdState({f.path: tuple(f.position) for f in fighters},
                      {f.path: float(f.heading) for f in fighters}, {}, None,
                      {f.path: 0 for f in fighters})


def state_after(pieces: list[GroupPiece], fighters: list[records.Fighter],
                libraries: dict[str, records.MotionLibrary], before: CrowdState) -> CrowdState:
    """The state at the end of a window from its pieces and the state it started from."""
    library_of = {f.path: libraries[f.library] for f in fighters}
    positions, headings, poses = {}, {}, {}
    end_states: dict[str, records.EndState] = {}
    checkpoints = dict(before.checkpoints)
    members = []
    idle = []
    for piece in pieces:
        for path in piece.members:
            rot, pos = piece.lrot[path][-1], piece.lpos[path][-1]
            library = library_of[path]
            positions[path], headings[path] = floor_state(rot, pos, library.takes[0].skeleton,
                                                          library.joints)
            poses[path] = (rot, pos)
            summary = piece.summaries.get(path)
            passed = summary.checkpoints_passed if summary is not None else 0
            checkpoints[path] = checkpoints.get(path, 0) + passed
            if path in piece.end_states:
                end_states[path] = piece.end_states[path]
        if piece.idle:
            idle.extend(piece.members)
        else:
            members.append(FightGroup(piece.members, piece.engaged))
    missing = [f.path for f in fighters if f.path not in positions]
    if missing:
        raise BadInput(f"crowd work file lacks fighter {missing[0]}: delete the work folder "
                       "and solve again")
    members.sort(key=lambda group: group.members)
    return CrowdState(positions, headings, poses, Grouping(tuple(members), tuple(sorted(idle))),
                      checkpoints, end_states)


def group_window(fighters: list[records.Fighter], state: CrowdState,
                 settings: CrowdSettings) -> Grouping:
    """The fight groups of the window starting at ``state``."""
    paths = [f.path for f in fighters]
    positions = np.array([state.positions[p] for p in paths], dtype=float)
    return form_groups(paths, [f.team for f in fighters], positions, settings.grouping_radius,
                       previous=state.grouping, opponents=[tuple(f.opponents) for f in fighters])


def separate_overlaps(positions: np.ndarray, min_distance: float = MIN_START_SEPARATION_M,
                      iterations: int = 64) -> np.ndarray:
    """Floor positions ``(N, 2)`` metres with every pair at least ``min_distance`` apart:
    each overlapping pair moves apart along its line, half each (coincident ones along +x
    in input order). Pure and deterministic; positions already apart are returned as is.

    Group members are pushed to :data:`usdfight.rules.MIN_START_SEPARATION_M`, the closest
    start the planner accepts; the offset blend hides the few centimetres. Passes repeat
    until no pair moves (at most ``iterations``), so no pair is left closer than the planner
    allows."""
    out = np.array(positions, dtype=float)
    for _ in range(iterations):
        moved = False
        for a in range(len(out)):
            for b in range(a + 1, len(out)):
                moved |= _push_pair_apart(out, a, b, min_distance)
        if not moved:
            break
    return out



def _push_pair_apart(out: np.ndarray, a: int, b: int, min_distance: float) -> bool:
    """Move floor positions ``out[a]`` and ``out[b]`` (metres, in place) apart along their line
    to ``min_distance``, half each (coincident ones along +x); True when they moved."""
    gap = out[b] - out[a]
    distance = float(np.hypot(*gap))
    if distance >= min_distance:
        return False
    direction = gap / distance if distance > 1e-9 else np.array([1.0, 0.0])
    push = 0.5 * (min_distance - distance) + 1e-6
    out[a] -= push * direction
    out[b] += push * direction
    return True

APART_ACROSS_GROUPS_M = 1.0
"""Fighters of different fight groups closer than this at a window start are pushed apart on
the floor: no group's planner sees the others, and bodies whose hips come within about
0.6 m touch. Measured on the 100-fighter brawl (12 s): without it 60 % of frames had such a
contact (mostly teammates of neighbouring groups, every one within 1 m at its window start);
at 0.75 m 32 %; at 1 m none, and the hips move no faster after a join than elsewhere. Over
the 30 s benchmark brawl 13 % of frames still have one (79 % without the push): contacts
that start mid-window, which only the planner (teammates' bodies) or physics can prevent."""


OBSTACLE_RADIUS = 3.0
"""Fighters of other groups within this of a group member at a window start are obstacles
its planner keeps clear of (:attr:`GroupTask.obstacles`): about the farthest a fighter's
hips travel in a 2 s window plus the clearance, metres."""


def separate_across_groups(positions: np.ndarray, groups: np.ndarray,
                           min_distance: float = APART_ACROSS_GROUPS_M,
                           iterations: int = 8) -> np.ndarray:
    """Floor positions ``(N, 2)`` metres with fighters of different ``groups`` ``(N,)`` (any
    labels) at least ``min_distance`` apart: each close pair moves apart along its line, half
    each, pairs in index order. Fighters of one group are left to the planner (and to
    :func:`separate_overlaps`). Pure and deterministic; a KD-tree finds the close pairs."""
    out = np.array(positions, dtype=float)
    groups = np.asarray(groups)
    for _ in range(iterations):
        pairs = sorted(cKDTree(out).query_pairs(min_distance)) if len(out) > 1 else []
        moved = False
        for a, b in pairs:
            if groups[a] != groups[b]:
                moved |= _push_pair_apart(out, a, b, min_distance)
        if not moved:
            break
    return out


def window_tasks(fighters: list[records.Fighter], state: CrowdState, grouping: Grouping,
                 window: Window, settings: CrowdSettings, last_window: bool) -> list[GroupTask]:
    """One task per group (and per idle fighter) of ``window``, in prim-path order."""
    by_path = {f.path: f for f in fighters}
    paths = [f.path for f in fighters]
    teams = [f.team for f in fighters]
    explicit = [tuple(f.opponents) for f in fighters]

    def placed(path: str, opponents: tuple[str, ...]) -> records.Fighter:
        fighter = by_path[path]
        points = fighter.path_points
        if points is not None:
            remaining = np.asarray(points, dtype=float)[state.checkpoints.get(path, 0):]
            points = remaining if len(remaining) else None
        position, heading = state.positions[path], state.headings[path]
        if path in state.end_states:
            # where the planner left the fighter (its hips path), so the action in progress
            # continues from the very spot; the offset blend takes up what synthesis differs
            position, heading = state.end_states[path].position, state.end_states[path].heading
        return dataclasses.replace(fighter, position=position, heading=heading,
                                   opponents=opponents, path_points=points)

    def continued(members: tuple[str, ...]) -> dict[str, records.EndState]:
        out = {}
        for path in members:
            if path not in state.end_states:
                continue
            # the path points handed on start at the next checkpoint
            initial = dataclasses.replace(state.end_states[path], checkpoint=0)
            if initial.target and initial.target not in members:
                # the struck opponent fights in another group now: the blow misses
                initial = dataclasses.replace(initial, pending_hit=None, target="")
            out[path] = initial
        return out

    # fighters of different groups start apart (their planners cannot see each other)
    label = {path: g for g, group in enumerate(grouping.groups) for path in group.members}
    label.update({path: len(grouping.groups) + i for i, path in enumerate(grouping.idle)})
    starts = [placed(path, ()).position for path in paths]
    pushed = separate_across_groups(np.array(starts, dtype=float),
                                    np.array([label[path] for path in paths]))
    start_of = {path: (float(x), float(z)) for path, (x, z) in zip(paths, pushed)}

    def separated(members: tuple[records.Fighter, ...]) -> tuple[records.Fighter, ...]:
        positions = separate_overlaps(np.array([start_of[f.path] for f in members], dtype=float))
        return tuple(dataclasses.replace(f, position=(float(x), float(z)))
                     for f, (x, z) in zip(members, positions))

    floor = np.array([start_of[path] for path in paths], dtype=float).reshape(-1, 2)
    tree = cKDTree(floor) if len(floor) else None
    index = {path: i for i, path in enumerate(paths)}

    def obstacles(members: tuple[str, ...]) -> tuple[tuple[float, float], ...]:
        """Where the fighters of other groups within OBSTACLE_RADIUS of a member stand."""
        mine = {index[p] for p in members}
        near = set()
        for i in mine:
            near.update(tree.query_ball_point(floor[i], OBSTACLE_RADIUS))
        return tuple(sorted((float(floor[j, 0]), float(floor[j, 1])) for j in near - mine))

    tasks = []
    common = {"window": window, "fps": settings.fps, "blend_frames": settings.blend_frames,
              "last_window": last_window, "budget_nodes": settings.budget_nodes}
    for group in grouping.groups:
        in_group = opponents_in_group(group, paths, teams, explicit)
        tasks.append(GroupTask(
            members=group.members,
            fighters=separated(tuple(placed(p, in_group[p]) for p in group.members)),
            seed=group_seed(settings.seed, window.index, group.members),
            previous_pose={p: state.poses[p] for p in group.members if p in state.poses},
            engaged=group.engaged, initial_states=continued(group.members),
            search_frames=settings.frame_count - window.start, shot_seed=settings.seed,
            obstacles=obstacles(group.members), **common))
    for path in grouping.idle:
        tasks.append(GroupTask(
            members=(path,),
            fighters=(dataclasses.replace(placed(path, ()), position=start_of[path]),),
            seed=group_seed(settings.seed, window.index, (path,)),
            previous_pose={path: state.poses[path]} if path in state.poses else {},
            idle=True, engaged=False, **common))
    tasks.sort(key=lambda task: task.members)
    return tasks


class WorkFolder:
    """The files of a crowd solve in progress: ``manifest.json`` and one ``wNNNN.npz`` per
    completed window (or ``wNNNN.sSS.npz`` per shard for farm tasks).

    Every window file is verified before it is used: the manifest records its SHA-256 and
    size (a shard's, written concurrently by farm tasks, sits in its own ``.sha256`` file
    beside it), and the file names its solve's fingerprint and window inside. A file that is
    missing, truncated, corrupted or from another solve is reported (a warning naming it)
    and the window is solved again; :meth:`load_window` never fails on one."""

    def __init__(self, path: str | Path, digest: str, parts: dict[str, str] | None = None):
        self.path = Path(path)
        self.digest = digest
        self.parts = parts
        """The named parts of :attr:`digest` (:func:`fingerprint_parts`), recorded in the
        manifest so a change can be named."""

    @property
    def manifest_file(self) -> Path:
        """``manifest.json``."""
        return self.path / "manifest.json"

    def manifest(self) -> dict | None:
        """The manifest, or None when absent or unreadable."""
        try:
            manifest = json.loads(self.manifest_file.read_text())
        except (OSError, ValueError, UnicodeDecodeError):
            return None
        return manifest if isinstance(manifest, dict) else None

    def matches(self) -> bool:
        """Whether the folder belongs to this very input."""
        manifest = self.manifest()
        return bool(manifest) and manifest.get("fingerprint") == self.digest \
            and manifest.get("format") == WORK_FORMAT

    def mismatch(self) -> str:
        """Why the folder does not belong to this input, in words (``""`` when it does)."""
        if not self.manifest_file.exists():
            return f"{self.manifest_file} is missing"
        manifest = self.manifest()
        if manifest is None:
            return f"{self.manifest_file} cannot be read"
        if manifest.get("format") != WORK_FORMAT:
            return f"{self.path} is of work format {manifest.get('format')}, not {WORK_FORMAT}"
        if manifest.get("fingerprint") != self.digest:
            recorded = manifest.get("parts")
            changed = what_changed(recorded, self.parts) if self.parts is not None else \
                "the inputs"
            return (f"{changed} changed (fingerprint {str(manifest.get('fingerprint'))[:12]} "
                    f"then, {self.digest[:12]} now)")
        return ""

    def start(self, fresh: bool, extra: dict | None = None) -> None:
        """Create the folder; with ``fresh`` (or a foreign or unreadable folder) clear it
        first, with a warning saying why when it was not asked for."""
        if self.path.exists() and (fresh or not self.matches()):
            if not fresh:
                log.warning("%s: %s; starting over", self.path, self.mismatch())
            shutil.rmtree(self.path)
        ensure_folder(self.path)
        if not self.matches():
            manifest = {"format": WORK_FORMAT, "fingerprint": self.digest, "files": {}}
            if self.parts is not None:
                manifest["parts"] = self.parts
            manifest.update(extra or {})
            self._write_manifest(manifest)

    def _write_manifest(self, manifest: dict) -> None:
        atomic_write_text(self.manifest_file, json.dumps(manifest, indent=2, sort_keys=True)
                          + "\n")

    def window_file(self, window: int) -> Path:
        """The file of a completed window."""
        return self.path / f"w{window:04d}.npz"

    def shard_file(self, window: int, shard: int) -> Path:
        """The file of one shard of a window (farm tasks)."""
        return self.path / f"w{window:04d}.s{shard:02d}.npz"

    @staticmethod
    def checksum_file(shard_file: Path) -> Path:
        """The ``.sha256`` file beside a shard file (its task's own record)."""
        return shard_file.with_name(shard_file.name + ".sha256")

    def save_window(self, window: int, pieces: list[GroupPiece]) -> Path:
        """Write a completed window's file, then record its checksum in the manifest."""
        target = self.window_file(window)
        checksum = save_pieces(target, pieces, extra={"fingerprint": self.digest,
                                                      "window": window})
        manifest = self.manifest() or {"format": WORK_FORMAT, "fingerprint": self.digest}
        files = manifest.setdefault("files", {})
        files[target.name] = {"sha256": checksum, "bytes": target.stat().st_size}
        self._write_manifest(manifest)
        return target

    def save_shard(self, window: int, shard: int, pieces: list[GroupPiece]) -> Path:
        """Write one shard's file, then its ``.sha256`` file (a farm task writes only these
        two, so the tasks of a window may run at once)."""
        target = self.shard_file(window, shard)
        checksum = save_pieces(target, pieces, extra={"fingerprint": self.digest,
                                                      "window": window, "shard": shard})
        atomic_write_text(self.checksum_file(target),
                          f"{checksum}  {target.name} {target.stat().st_size}\n")
        return target

    def _recorded(self, target: Path) -> dict | None:
        """The checksum and size recorded for ``target``, or None when nothing is."""
        if len(target.suffixes) == 2:  # wNNNN.sSS.npz, a shard: its own .sha256 file
            try:
                checksum, _, size = self.checksum_file(target).read_text().split()
                return {"sha256": checksum, "bytes": int(size)}
            except (OSError, ValueError):
                return None
        entry = ((self.manifest() or {}).get("files") or {}).get(target.name)
        return entry if isinstance(entry, dict) else None

    def verified(self, target: Path, window: int) -> tuple[list[GroupPiece] | None, str]:
        """The pieces of a window or shard file and ``""``, or None and why it cannot be
        used (``""`` too when it simply is not there and nothing says it should be)."""
        recorded = self._recorded(target)
        if not target.exists():
            return None, "is missing (the manifest records it)" if recorded else ""
        data = target.read_bytes()
        if recorded is not None:
            if len(data) != int(recorded.get("bytes", -1)):
                return None, (f"is truncated or grown ({len(data)} bytes, "
                              f"{recorded.get('bytes')} recorded)")
            if hashlib.sha256(data).hexdigest() != recorded.get("sha256"):
                return None, "is corrupted (its checksum differs from the one recorded)"
        try:
            pieces, extra = load_pieces(target)
        except UnreadableFile as exc:
            return None, f"cannot be read ({exc.__cause__ or exc})"
        except Exception as exc:  # noqa: BLE001 - any damage a checksum did not catch
            return None, f"cannot be read ({type(exc).__name__}: {exc})"
        if extra.get("fingerprint") != self.digest:
            return None, (f"is from another solve (fingerprint "
                          f"{str(extra.get('fingerprint'))[:12]}, this one {self.digest[:12]})")
        if extra.get("window") != window or any(piece.window != window for piece in pieces):
            return None, f"holds window {extra.get('window')}, not {window}"
        return pieces, ""

    def load_window(self, window: int, shards: int = 0) -> list[GroupPiece] | None:
        """The verified pieces of a completed window (whole-window file, else all its
        shards), or None when it is not complete; a damaged file is a warning naming it,
        and the window is then solved again."""
        whole = self.window_file(window)
        if whole.exists() or self._recorded(whole) is not None:
            pieces, why = self.verified(whole, window)
            if pieces is not None:
                return pieces
            log.warning("%s %s; solving window %d again", whole, why, window)
        if shards:
            found = []
            for shard in range(shards):
                target = self.shard_file(window, shard)
                pieces, why = self.verified(target, window)
                if pieces is None:
                    if why:
                        log.warning("%s %s; solving window %d again", target, why, window)
                    return None
                found.extend(pieces)
            found.sort(key=lambda piece: piece.members)
            return found
        return None


def run_window(tasks: list[GroupTask], libraries: dict[str, records.MotionLibrary],
               runner: Callable | None, solver: Solver | None) -> list[GroupPiece]:
    """Solve ``tasks`` with ``runner`` (None: one after the other here), in task order."""
    if runner is None:
        from usdfight.crowd.pieces import solve_group
        return [solve_group(task, libraries, solver) for task in tasks]
    return runner(tasks)


def solve_crowd(fighters: list[records.Fighter], libraries: dict[str, records.MotionLibrary],
                settings: CrowdSettings, work_dir: str | Path | None = None,
                workers: int = 1, scheduler: str | None = None, resume: bool = False,
                progress: Callable[[WindowProgress], None] | None = None,
                solver: Solver | None = None, keep_work: bool = False,
                salt: str = "", files: dict[str, str] | None = None) -> records.BoutResult:
    """Solve a crowd shot window by window; returns one BoutResult over the whole shot.

    ``workers`` is the process count (1: this process; 0: every core); ``scheduler`` a Dask
    scheduler address (``tcp://host:port``) that takes over from the pool; ``work_dir``
    keeps the completed windows (required for ``resume``), removed at the end unless
    ``keep_work``; ``progress`` hears every completed window; ``solver`` replaces
    :func:`usdfight.plan.solve_bout` (same signature); ``salt`` joins the work folder's
    fingerprint (the input hash and frame range, say), and ``files`` (input file path to
    its SHA-256) lets a warning name the file that changed.
    """
    from usdfight.crowd.parallel import TaskRunner

    if not fighters:
        raise BadInput("the shot has no fighters: apply FightAvatarAPI to SkelRoots")
    shot_order = list(fighters)
    fighters = sorted(fighters, key=lambda f: f.path)
    windows = settings.windows()
    folder = None
    if work_dir is not None:
        parts = fingerprint_parts(fighters, libraries, settings, salt, files)
        folder = WorkFolder(work_dir, digest_of(parts), parts)
        folder.start(fresh=not resume, extra={"windows": len(windows)})
    elif resume:
        raise BadInput("--resume needs a work folder (the solve's output folder)")
    shards = int((folder.manifest() or {}).get("shards", 0)) if folder is not None else 0
    started = time.perf_counter()
    solved_windows = 0
    solved_seconds = 0.0
    state = initial_state(fighters)
    all_pieces: list[list[GroupPiece]] = []
    with TaskRunner(libraries, workers=workers, scheduler=scheduler, solver=solver) as runner:
        for window in windows:
            window_started = time.perf_counter()
            # a farm run's shard files count too: a local --resume may finish a farm solve
            pieces = folder.load_window(window.index, shards) if (folder and resume) else None
            resumed = pieces is not None
            if pieces is None:
                grouping = group_window(fighters, state, settings)
                tasks = window_tasks(fighters, state, grouping, window, settings,
                                     last_window=window.index == len(windows) - 1)
                pieces = runner.run(tasks)
                if folder is not None:
                    folder.save_window(window.index, pieces)
                solved_windows += 1
                solved_seconds += time.perf_counter() - window_started
            all_pieces.append(pieces)
            state = state_after(pieces, fighters, libraries, state)
            if progress is not None:
                left = len(windows) - window.index - 1
                pace = solved_seconds / solved_windows if solved_windows else 0.0
                progress(WindowProgress(
                    window=window.index, windows=len(windows), frames_done=window.stop + 1,
                    frames_total=settings.frame_count,
                    groups=sum(1 for piece in pieces if not piece.idle),
                    elapsed_s=round(time.perf_counter() - started, 3),
                    remaining_s=round(pace * left, 3), resumed=resumed))
    result = assemble_pieces(all_pieces, shot_order, libraries, settings, windows)
    if folder is not None and not keep_work:
        shutil.rmtree(folder.path, ignore_errors=True)
    return result


def _merge_numbers(into: dict, more: dict) -> None:
    """Add the numbers of ``more`` into ``into`` (recursing into dicts; lists are joined;
    other values keep the first seen)."""
    for key in sorted(more):
        value = more[key]
        if isinstance(value, dict):
            _merge_numbers(into.setdefault(key, {}), value)
        elif isinstance(value, bool):
            into.setdefault(key, value)
        elif isinstance(value, (int, float)) and isinstance(into.get(key, 0), (int, float)):
            into[key] = into.get(key, 0) + value
        elif isinstance(value, list):
            into[key] = list(into.get(key, [])) + value
        else:
            into.setdefault(key, value)


def merge_summaries(per_window: list[records.FighterSummary | None]
                    ) -> records.FighterSummary | None:
    """One fighter's summary over the shot from its per-window planner summaries (None for
    the windows it idled in; None when it idled in all).

    Counts and damage add up (``actions_by_kind`` kind by kind); ``caught_at`` is the first
    catch; ``median_distance_m`` is the first window's, for the caller to recompute over the
    whole shot (a median does not add).
    """
    solved = [summary for summary in per_window if summary is not None]
    if not solved:
        return None
    kinds: dict[str, int] = {}
    for summary in solved:
        for kind, count in summary.actions_by_kind.items():
            kinds[kind] = kinds.get(kind, 0) + count
    special = ("actions_by_kind", "median_distance_m", "caught_at")
    added = {field.name: sum(getattr(summary, field.name) for summary in solved)
             for field in dataclasses.fields(records.FighterSummary) if field.name not in special}
    return records.FighterSummary(
        actions_by_kind=dict(sorted(kinds.items())), median_distance_m=solved[0].median_distance_m,
        caught_at=next((s.caught_at for s in solved if s.caught_at is not None), None), **added)


def nearest_opponent_distances(motions: list[records.FighterMotion],
                               fighters: list[records.Fighter]) -> list[np.ndarray]:
    """Per fighter ``(F,)`` floor distance from its hips to the nearest opponent's, metres
    (any opponent of the layout it may fight; infinite when it has none)."""
    from usdfight.motion.floor import hips_tracks
    from usdfight.motion.floor import nearest_opponent_distances as nearest

    order = {f.path: i for i, f in enumerate(fighters)}
    in_motion_order = [order[motion.fighter] for motion in motions]
    allowed = eligibility(fighters)[np.ix_(in_motion_order, in_motion_order)]
    return nearest(hips_tracks(motions), allowed)


def assemble_pieces(window_pieces: list[list[GroupPiece]], fighters: list[records.Fighter],
                    libraries: dict[str, records.MotionLibrary], settings: CrowdSettings,
                    windows: list[Window]) -> records.BoutResult:
    """Join the windows' pieces into one BoutResult over the shot (motions in the order of
    ``fighters``; each window after the first contributes its frames after the shared one;
    ``stats["end_states"]`` holds the planner's state of every fighter at the last frame)."""
    from usdfight.crowd.metrics import crowd_figures

    rot_parts: dict[str, list[np.ndarray]] = {f.path: [] for f in fighters}
    pos_parts: dict[str, list[np.ndarray]] = {f.path: [] for f in fighters}
    launches: dict[str, list[records.Launch]] = {f.path: [] for f in fighters}
    window_summaries: dict[str, list[records.FighterSummary | None]] = {f.path: []
                                                                        for f in fighters}
    events: list[records.Event] = []
    stats: dict = {}
    for w, pieces in enumerate(window_pieces):
        for piece in pieces:
            for path in piece.members:
                first = 0 if w == 0 else 1
                rot_parts[path].append(piece.lrot[path][first:])
                pos_parts[path].append(piece.lpos[path][first:])
                launches[path].extend(piece.launches[path])
                window_summaries[path].append(piece.summaries.get(path))
            events.extend(piece.events)
            _merge_numbers(stats, piece.stats)
    motions = []
    for fighter in fighters:
        library = libraries[fighter.library]
        lrot = np.concatenate(rot_parts[fighter.path], axis=0)
        lpos = np.concatenate(pos_parts[fighter.path], axis=0)
        if lrot.shape[0] != settings.frame_count:
            raise BadInput(f"crowd windows of {fighter.path} cover {lrot.shape[0]} frames, not "
                           f"{settings.frame_count}: delete the work folder and solve again")
        motions.append(records.FighterMotion(
            fighter=fighter.path, skeleton=library.skeleton, joints=library.joints,
            lrot=lrot, lpos=lpos, team=fighter.team,
            launches=sorted(launches[fighter.path], key=lambda l: (l.frame, l.action)),
            summary=merge_summaries(window_summaries[fighter.path])))
    events.sort(key=lambda e: (e.time, e.actor, e.kind, e.target, e.action))
    distances = nearest_opponent_distances(motions, fighters)
    motions = [motion if motion.summary is None else dataclasses.replace(
        motion, summary=dataclasses.replace(motion.summary,
                                            median_distance_m=float(np.median(distance))))
        for motion, distance in zip(motions, distances)]
    stats["crowd"] = crowd_figures(window_pieces, fighters, motions, settings, windows)
    # like solve_bout: where the planner left every fighter it solved in the last window
    stats["end_states"] = {path: piece.end_states[path] for piece in window_pieces[-1]
                           for path in piece.members if path in piece.end_states} \
        if window_pieces else {}
    return records.BoutResult(motions=motions, events=events, fps=settings.fps, stats=stats)
