"""The Python API: what the command line, farm tasks, benchmarks and DCC scripts call.

>>> import usdfight
>>> result = usdfight.solve_shot("stages/demo/shot.usda", "out/shot_solved.usda",
...                              frames=(1, 120))                      # doctest: +SKIP
>>> result.summary["fighters"]["/Shot/Red"]["attacks_landed"]          # doctest: +SKIP

Every function reads its inputs and never modifies them, writes its outputs atomically, and
raises :mod:`usdfight.errors` exceptions (one line naming the file, prim or option, with the
fix; ``exc.exit_code`` is what the command line exits with) instead of printing. Long calls
take ``progress``, a callable that hears :class:`Progress` records; the same lines go to
``logging.getLogger("usdfight.api")`` at INFO level. ``pxr`` is imported only through
:mod:`usdfight.usd`, when a function needs it.

:func:`solve_shot` is ``usdfight solve``: read the shot (:func:`read_shot`), plan it as one
bout or as a crowd (:func:`plan_shot`), make it physical
(:func:`usdfight.physics.shot.make_physical`), write the layers (:func:`write_solved`) with
the provenance command line of :func:`solve_command`, optionally render a preview.
:func:`plan_tasks`, :func:`solve_task` and :func:`assemble` are the farm's version of the same
pipeline.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from usdfight import records
from usdfight.errors import BadUsage, UnreadableFile, UsdFightError
from usdfight.frames import FrameRange, format_frames, frame_range

log = logging.getLogger(__name__)

PathLike = str | os.PathLike
RESULT_SUFFIXES = (".usda", ".usdc", ".usd")
"""What a solved shot, a motion library or a flattened export may be written as."""


@dataclass(frozen=True)
class Progress:
    """One step of a long call, for a progress display (the library itself never prints)."""

    message: str = ""
    """What happens now (``"reading shot.usda"``); ``""`` when only the counts moved."""
    done: float = 0
    """Work done so far: frames solved or rendered, or the analysed share (of ``total`` 1)."""
    total: float = 0
    """Work in all, in the unit of :attr:`done`; 0 when the step has no count."""
    fps: float = 0.0
    """Frames per second of the shot when the counts are frames, else 0."""
    window: object = None
    """The :class:`usdfight.crowd.solve.WindowProgress` of a crowd window just completed."""


ProgressCallback = Callable[[Progress], None]


@dataclass(eq=False)
class SolveResult:
    """What :func:`solve_shot` and :func:`assemble` wrote and what they solved."""

    output: Path
    """The composed result, ``out/shot_solved.usda``."""
    summary: dict
    """What ``usdfight solve --json`` prints: output, seed, frames, per-fighter summaries,
    event count."""
    files: list[Path]
    """Every file written (the layers beside :attr:`output` and :attr:`output` itself)."""
    result: records.BoutResult
    """The written motions (metres, Y up), events and search statistics."""
    setup: records.ShotSetup
    """The shot as it was read."""


@dataclass(eq=False)
class IngestResult:
    """What :func:`ingest` wrote."""

    output: Path
    """The motion library layer."""
    library: records.MotionLibrary
    """The analysed library."""
    report: dict
    """Segmentation, classification, graph and counter figures (``usdfight ingest --json``)."""


@dataclass(eq=False)
class ValidationReport:
    """Every problem :func:`validate` found."""

    problems: list = field(default_factory=list)
    """:class:`usdfight.usd.validate.Problem` of the stages that could be read."""
    unreadable: list = field(default_factory=list)
    """One :class:`~usdfight.usd.validate.Problem` (check ``unreadable``) per stage that could
    not be opened."""
    stages: int = 0
    """How many stages were given."""

    @property
    def ok(self) -> bool:
        """No problem and nothing unreadable."""
        return not self.problems and not self.unreadable


# --- solving ---------------------------------------------------------------------------

def solve_command(shot: PathLike, *, frames: FrameRange | str | None = None,
                  seed: int | None = None, physics: bool = True,
                  usda: bool = False) -> list[str]:
    """The ``usdfight solve`` command line a solve records as its provenance (DESIGN.md:
    without ``-o`` and the execution-only flags), and farm tasks and assembly repeat.

    >>> solve_command("shot.usda", frames=(1001, 1240), seed=3, physics=False)
    ['solve', 'shot.usda', '--frames', '1001:1240', '--seed', '3', '--no-physics']
    """
    command = ["solve", str(shot)]
    frames = frame_range(frames)
    if frames is not None:
        command += ["--frames", format_frames(frames)]
    if seed is not None:
        command += ["--seed", str(seed)]
    if not physics:
        command.append("--no-physics")
    if usda:
        command.append("--usda")
    return command


def read_shot(shot: PathLike, *, frames: FrameRange | str | None = None,
              seed: int | None = None) -> records.ShotSetup:
    """The shot stage at ``shot`` as records (``frames`` and ``seed`` override the
    FightShot's); see :func:`usdfight.usd.shot.read_shot`."""
    from usdfight.usd.shot import read_shot as read

    return read(shot, frames=frame_range(frames), seed=seed)


def plan_shot(setup: records.ShotSetup, output: PathLike | None = None, *,
              workers: int | None = None, scheduler: str | None = None, resume: bool = False,
              crowd: bool = False, progress: ProgressCallback | None = None,
              solver=None) -> records.BoutResult:
    """Plan every fighter of ``setup``: one game tree for a bout of two to four fighters, the
    crowd solver (fight groups in planning windows, its work folder beside ``output``) for a
    larger shot or when ``workers``, ``scheduler``, ``resume`` or ``crowd`` ask for it.

    ``workers`` counts processes (0 every core, ``None`` the FightShot's ``fight:workers``),
    ``scheduler`` is a Dask address; ``solver`` replaces :func:`usdfight.plan.solve_bout`
    for the crowd's groups (tests). The motions are kinematic: physics comes after.
    """
    from usdfight.crowd import run as crowd_run

    frame_count, fps = setup.frame_count, setup.fps

    def frames_done(count: int) -> None:
        _report(progress, done=count, total=frame_count, fps=fps)

    if crowd_run.crowd_requested(setup, workers=workers, scheduler=scheduler, resume=resume,
                                 crowd=crowd):
        if output is None:
            raise BadUsage("a crowd solve keeps its work folder beside its output: give one")
        settings = crowd_run.settings_from_setup(setup)
        count = crowd_run.workers_for(setup, workers)
        _report(progress, f"crowd of {len(setup.fighters)} fighters in "
                          f"{len(settings.windows())} windows of {settings.regroup_interval:g} "
                          f"s, {count or 'every'} worker(s)"
                          + (f" on {scheduler}" if scheduler else ""))

        def window_done(window) -> None:
            _report(progress, done=window.frames_done, total=frame_count, fps=fps,
                    window=window)

        result = crowd_run.solve_shot(setup, output, workers=workers, scheduler=scheduler,
                                      resume=resume, progress=window_done, solver=solver)
    else:
        from usdfight import plan

        with naming(setup.path):
            result = plan.solve_bout(setup.fighters, setup.libraries, frame_count, fps,
                                     setup.seed, progress=frames_done, beats=setup.beats)
    frames_done(frame_count)
    if setup.beats and not result.beats:
        result = _beats_reported(setup, result)
    return result


def _beats_reported(setup: records.ShotSetup, result: records.BoutResult) -> records.BoutResult:
    """``result`` with its beats' outcomes and ``beat`` events, read from its events (a
    crowd solve does not steer toward beats: README, Directable fights)."""
    import dataclasses

    from usdfight.plan.beats import beat_event, outcomes

    labels = {}
    for fighter in setup.fighters:
        for key in (fighter.library, fighter.reaction_library):
            if key in setup.libraries:
                for action in setup.libraries[key].actions:
                    labels.setdefault((fighter.path, action.name), action.label)
    done = outcomes(setup.beats, result.events, setup.fps, labels,
                    [f.path for f in setup.fighters])
    events = sorted(list(result.events) + [beat_event(d, setup.fps) for d in done],
                    key=lambda e: (e.time, e.actor, e.kind))
    return dataclasses.replace(result, events=events, beats=done)


def write_solved(output: PathLike, shot: PathLike, setup: records.ShotSetup,
                 result: records.BoutResult, command: list[str], *,
                 usda: bool = False) -> list[Path]:
    """Write ``result`` as DESIGN.md's output layout at ``output`` (fighter layers as
    ``.usda`` text with ``usda``, else ``.usdc``); ``command`` is the provenance
    (:func:`solve_command`). Returns the files written."""
    from usdfight.usd.output import write_result

    return write_result(output, shot, setup, result,
                        {"command": command, "input_hash": setup.input_hash, "seed": setup.seed},
                        fighter_suffix=".usda" if usda else ".usdc")


def solve_shot(shot: PathLike, output: PathLike, *, frames: FrameRange | str | None = None,
               seed: int | None = None, physics: bool = True, workers: int | None = None,
               scheduler: str | None = None, resume: bool = False, crowd: bool = False,
               preview: bool | PathLike | None = None, usda: bool = False,
               wait: bool = False, progress: ProgressCallback | None = None) -> SolveResult:
    """Plan and simulate the shot at ``shot`` into ``output`` (``usdfight solve``).

    ``frames`` ``(first, last)`` time codes (or ``"1001:1240"``) and ``seed`` override the
    FightShot's; ``physics=False`` writes the planned motion; ``workers``, ``scheduler``,
    ``resume`` and ``crowd`` are those of :func:`plan_shot` (they change how, not what, is
    solved); ``preview`` renders the result into a folder (``True``: ``preview/`` beside
    ``output``) with a contact sheet; ``usda`` writes text fighter layers. Nothing is
    written when the input is bad, and the shot's own layers are never written over.
    The output folder is locked while the solve runs (:mod:`usdfight.folderlock`): another
    solve of it raises :class:`~usdfight.errors.FolderLocked` naming the holder, or with
    ``wait`` waits for it.
    """
    from usdfight.crowd import run as crowd_run

    out = _result_path(output, "-o")
    frames = frame_range(frames)
    _report(progress, f"reading {shot}")
    setup = read_shot(shot, frames=frames, seed=seed)
    _refuse_overwriting_inputs(out, setup, ".usda" if usda else ".usdc")
    _report(progress, f"{len(setup.fighters)} fighters, {setup.frame_count} frames at "
                      f"{setup.fps:g} fps, seed {setup.seed}")
    with _output_lock(out, wait, progress):
        result = plan_shot(setup, out, workers=workers, scheduler=scheduler, resume=resume,
                           crowd=crowd, progress=progress)
        if physics:
            from usdfight.physics.shot import make_physical

            result = make_physical(result, setup.fighters, setup.libraries)
        command = solve_command(shot, frames=frames, seed=seed, physics=physics, usda=usda)
        files = write_solved(out, shot, setup, result, command, usda=usda)
        if crowd_run.crowd_requested(setup, workers=workers, scheduler=scheduler,
                                     resume=resume, crowd=crowd):
            crowd_run.finished(out)  # the work folder goes once the result is out
        _report(progress, f"wrote {out} ({len(files)} files, {len(result.events)} events)")
        if preview:
            folder = out.parent / "preview" if preview is True else Path(preview)
            _preview(out, folder, contact_sheet=folder / "contact_sheet.png")
            _report(progress, f"preview frames and contact sheet in {folder}")
    return SolveResult(out, _summary(out, setup, result), files, result, setup)


def solve_task(shot: PathLike, output: PathLike, task: str, *,
               frames: FrameRange | str | None = None, seed: int | None = None,
               workers: int | None = None, scheduler: str | None = None,
               progress: ProgressCallback | None = None) -> Path:
    """Run one farm task of :func:`plan_tasks` (``usdfight solve SHOT -o OUT --task ID``):
    solve its shard of its window into the work folder beside ``output``; returns the shard
    file. ``frames`` and ``seed`` must be the plan's (its task command lines carry them)."""
    from usdfight.crowd import run as crowd_run

    out = _result_path(output, "-o")
    _report(progress, f"reading {shot}")
    setup = read_shot(shot, frames=frames, seed=seed)
    _report(progress, f"{len(setup.fighters)} fighters, {setup.frame_count} frames at "
                      f"{setup.fps:g} fps, seed {setup.seed}")
    from usdfight.folderlock import ensure_unlocked

    ensure_unlocked(out.parent)  # tasks run at once, but never under a whole solve
    target, window = crowd_run.solve_task(setup, out, task, workers=workers,
                                          scheduler=scheduler)
    _report(progress, done=window.frames_done, total=setup.frame_count, fps=setup.fps,
            window=window)
    _report(progress, f"task {task} wrote {target}")
    return target


def plan_tasks(shot: PathLike, tasks: PathLike, *, result: PathLike | None = None,
               shards: int = 4, frames: FrameRange | str | None = None, seed: int | None = None,
               physics: bool = True, usda: bool = False,
               progress: ProgressCallback | None = None) -> dict:
    """Write the farm task graph of a crowd solve to ``tasks`` (``usdfight plan-tasks``):
    ``shards`` tasks per planning window, each a :func:`solve_task`, then one
    :func:`assemble`; ``result`` is the solved shot they make (default: the shot's name +
    ``_solved.usda`` beside ``tasks``). Returns the tasks.json document."""
    from usdfight.crowd import run as crowd_run
    from usdfight.fileio import atomic_write_text

    tasks_path = Path(tasks).resolve()
    if tasks_path.suffix != ".json":
        raise BadUsage(f"-o {tasks}: the task graph is a .json file")
    if shards < 1:
        raise BadUsage(f"--shards {shards}: give at least 1")
    result_path = Path(result).resolve() if result else \
        tasks_path.parent / f"{Path(shot).stem}_solved.usda"
    _result_path(result_path, "--result")
    frames = frame_range(frames)
    setup = read_shot(shot, frames=frames, seed=seed)
    absolute = str(Path(shot).resolve())
    options = solve_command(absolute, frames=frames, seed=seed, physics=physics, usda=usda)[2:]
    document = crowd_run.plan_farm(setup, absolute, str(result_path), shards, options)
    document["solve_settings"] = {"frames": format_frames(frames) if frames else None,
                                  "seed": seed, "no_physics": not physics, "usda": bool(usda)}
    for task in document["tasks"]:
        task["command"] = [str(tasks_path) if part == "TASKS_JSON" else part
                           for part in task["command"]]
    with _output_lock(result_path, False, progress):
        work = crowd_run.prepare_work_folder(document)
    atomic_write_text(tasks_path, json.dumps(document, indent=2, sort_keys=True) + "\n")
    _report(progress, f"{len(document['tasks']) - 1} solve tasks in {len(document['windows'])} "
                      f"windows of {shards} shards, then assemble; wrote {tasks_path} "
                      f"(work folder {work})")
    return document


def assemble(tasks: PathLike, *, progress: ProgressCallback | None = None) -> SolveResult:
    """Compose the result of the finished tasks of a tasks.json (``usdfight assemble``),
    written exactly as :func:`solve_shot` writes it."""
    from usdfight.crowd import run as crowd_run

    try:
        document = json.loads(Path(tasks).read_text())
        settings = document["solve_settings"]
        shot, out = document["shot"], Path(document["output"])
    except (OSError, ValueError, KeyError) as exc:
        raise UnreadableFile(f"{tasks}: not a tasks.json of usdfight plan-tasks ({exc}); "
                             "run usdfight plan-tasks again") from exc
    frames, seed = settings.get("frames"), settings.get("seed")
    physics, usda = not settings.get("no_physics"), bool(settings.get("usda"))
    setup = read_shot(shot, frames=frames, seed=seed)
    _report(progress, f"{len(document['windows'])} windows of {document['shards']} shards")
    with _output_lock(out, False, progress):
        result = crowd_run.assemble_farm(setup, document)
        if physics:
            from usdfight.physics.shot import make_physical

            result = make_physical(result, setup.fighters, setup.libraries)
        command = solve_command(shot, frames=frames, seed=seed, physics=physics, usda=usda)
        files = write_solved(out, shot, setup, result, command, usda=usda)
    _report(progress, f"wrote {out} ({len(files)} files, {len(result.events)} events)")
    return SolveResult(out, _summary(out, setup, result), files, result, setup)


# --- capture, stages, previews, exports ------------------------------------------------

def ingest(takes: Sequence[PathLike], output: PathLike | None = None, *, performer: str,
           name: str | None = None, style_tags: Sequence[str] = (),
           joint_map: PathLike | dict[str, str] | None = None, animation: str | None = None,
           record_sources: bool = True,
           progress: ProgressCallback | None = None) -> IngestResult:
    """Turn one performer's takes (BVH, or UsdSkel in USD files) into a motion library layer
    (``usdfight ingest``): segments, labels, the action graph and the counter table.

    ``takes`` are files, folders (their BVH and USD files, sorted, sub-folders included,
    motion libraries left out) or glob patterns (:func:`expand_takes`); takes of different
    frame rates are resampled to the highest of them (the library's rate).
    ``output`` defaults to ``<first take>.library.usdc`` here (``.usda`` for text); ``name``
    to the performer made a valid prim name; ``joint_map`` (a file of ``role = JointName``
    lines, or that dict) names joints the detection cannot find; ``animation`` picks the
    SkelAnimation of USD takes; ``record_sources=False`` leaves the take files out of
    ``fight:sourceFiles``. Progress ``done`` is the analysed share of ``total`` 1.
    """
    from usdfight.analysis.joints import read_joint_map
    from usdfight.analysis.library import build_library
    from usdfight.motion.bvh import read_bvh
    from usdfight.usd.library_io import write_library
    from usdfight.usd.skel import read_animation

    takes = expand_takes(takes)
    output = Path(output or f"{Path(takes[0]).stem}.library.usdc")
    takes = [take for take in takes if Path(take).resolve() != output.resolve()]
    if not takes:
        raise BadUsage(f"ingest: the only take given is the output {output}")
    if output.suffix not in (".usdc", ".usda", ".usd"):
        raise BadUsage(f"ingest: output {output} must end in .usdc, .usd or .usda")
    name = name or re.sub(r"\W", "_", performer) or "library"
    if name[0].isdigit():
        name = f"_{name}"
    if joint_map is not None and not isinstance(joint_map, dict):
        joint_map = read_joint_map(str(joint_map))
    clips = []
    for take in takes:
        _report(progress, f"reading {take}")
        clips.append(read_bvh(take) if Path(take).suffix.lower() == ".bvh"
                     else read_animation(take, animation))

    def analysed(step: str, share: float) -> None:
        _report(progress, step, done=share, total=1.0)

    with naming(", ".join(takes)):
        library, report = build_library(clips, name, performer, joint_map, tuple(style_tags),
                                        analysed, source=", ".join(takes))
    _report(progress, f"writing {output}")
    write_library(output, library, source_files=list(takes) if record_sources else [])
    report["output"] = str(output)
    return IngestResult(output, library, report)


TAKE_FILE_SUFFIXES = (".bvh", ".usd", ".usda", ".usdc")
"""Suffixes of the capture files ``ingest`` reads from a folder or a glob."""


def expand_takes(takes: Sequence[PathLike]) -> list[str]:
    """Capture files named by ``takes``: files as given, folders as their take files (sorted,
    sub-folders included, ``*.library.usd*`` motion libraries left out), glob patterns as
    their sorted matches. Each file once, in that order; :class:`BadUsage` when a folder or a
    pattern names no take, or nothing is given."""
    import glob

    found: list[str] = []
    for take in takes:
        text = str(take)
        path = Path(text)
        if path.is_dir():
            matches = sorted(str(p) for p in path.rglob("*") if _is_take_file(p))
            if not matches:
                raise BadUsage(f"ingest: folder {text} holds no take "
                               f"({', '.join(TAKE_FILE_SUFFIXES)} files)")
        elif not path.exists() and glob.has_magic(text):
            matches = sorted(p for p in glob.glob(text, recursive=True)
                             if _is_take_file(Path(p)))
            if not matches:
                raise BadUsage(f"ingest: pattern {text} matches no take "
                               f"({', '.join(TAKE_FILE_SUFFIXES)} files)")
        else:
            matches = [text]
        found.extend(matches)
    if not found:
        raise BadUsage("ingest: give at least one take")
    return list(dict.fromkeys(found))


def _is_take_file(path: Path) -> bool:
    """A capture file a folder or a glob contributes (not a library ingest wrote)."""
    return (path.is_file() and path.suffix.lower() in TAKE_FILE_SUFFIXES
            and ".library." not in path.name)


def validate(paths: Sequence[PathLike]) -> ValidationReport:
    """Every problem of the composed stages at ``paths`` (``usdfight validate``): usdFight's
    checks and every error of ``pxr.UsdValidation``; a stage that cannot be opened is listed
    in :attr:`ValidationReport.unreadable` instead of raising."""
    from usdfight.usd.stage import quiet_usd_diagnostics
    from usdfight.usd.validate import Problem, validate_file

    report = ValidationReport(stages=len(paths))
    for path in paths:
        try:
            with quiet_usd_diagnostics():  # USD's warnings go to the debug log
                report.problems += validate_file(path)
        except UnreadableFile as exc:
            report.unreadable.append(Problem("", "unreadable", str(exc), str(path)))
    return report


def inspect_stage(path: PathLike) -> dict:
    """A summary of the stage at ``path`` (``usdfight inspect --json``): fighters, libraries,
    counters, styles, units."""
    from usdfight.usd.inspect import inspect_file
    from usdfight.usd.stage import quiet_usd_diagnostics

    with quiet_usd_diagnostics():
        return inspect_file(path)


def preview(solved: PathLike, folder: PathLike, *, frames: FrameRange | str | None = None,
            every: int = 1, size: tuple[int, int] | str = (960, 540), exr: bool = False,
            contact_sheet: PathLike | None = None, sheet_frames: int = 12,
            mp4: PathLike | None = None, camera: str | None = None, overlay: bool = True,
            anti_aliasing: bool = False, progress: ProgressCallback | None = None):
    """Render the solved shot at ``solved`` off-screen into ``folder`` (``usdfight preview``):
    ``preview.<time code>.png`` (or EXR), optionally a contact sheet and an MP4 movie
    (the ``video`` extra). ``size`` is ``(width, height)`` or ``"WxH"``; ``camera`` a
    UsdGeom.Camera prim path. Returns the :class:`usdfight.preview.dailies.PreviewOutputs`."""
    from usdfight.preview.dailies import PreviewOptions, parse_size, render_preview
    from usdfight.usd.solved import read_solved

    if every < 1:
        raise BadUsage(f"--every {every}: give a whole number of frames, 1 or more")
    options = PreviewOptions(
        output_dir=Path(folder), frames=frame_range(frames), every=every,
        size=parse_size(size) if isinstance(size, str) else tuple(size), exr=exr,
        contact_sheet=Path(contact_sheet) if contact_sheet else None,
        sheet_frames=sheet_frames, mp4=Path(mp4) if mp4 else None, camera=camera,
        overlay=overlay, anti_aliasing=anti_aliasing)
    if options.mp4 is not None:
        from usdfight.preview.movie import require_video

        require_video(options.mp4)  # before anything is read or rendered
    _report(progress, f"reading {solved}")
    shot = read_solved(solved, camera=options.camera, frames=options.frames)
    width, height = options.size
    _report(progress, f"{len(shot.fighters)} fighters, {shot.frame_count} frames, camera "
                      f"{shot.camera.name if shot.camera else 'auto'}, {width}x{height}")

    def rendered(done: int, total: int) -> None:
        _report(progress, done=done, total=total)

    return render_preview(shot, options, rendered)


_preview = preview  # solve_shot's ``preview`` argument hides the function's name there


def show(solved: PathLike, *, frames: FrameRange | str | None = None,
         size: tuple[int, int] | str = (1280, 720), camera: str | None = None) -> None:
    """Open the interactive preview window on a solved shot (``usdfight preview --show``);
    raises :class:`BadUsage` where no display is available."""
    from usdfight.preview.dailies import parse_size
    from usdfight.preview.viewer import require_display
    from usdfight.preview.viewer import show as show_window
    from usdfight.usd.solved import read_solved

    require_display()
    shot = read_solved(solved, camera=camera, frames=frame_range(frames))
    show_window(shot, parse_size(size) if isinstance(size, str) else tuple(size))


def export(solved: PathLike, *, bvh: PathLike | None = None,
           flatten: PathLike | None = None) -> list[Path]:
    """Export a solved shot (``usdfight export``): one BVH per fighter into the folder
    ``bvh`` (centimetres, ZYX) and/or one self-contained flattened USD file ``flatten``.
    Returns the files written; the solved shot is never modified."""
    from usdfight.usd.export import export_bvh, export_flattened

    if not bvh and not flatten:
        raise BadUsage("export: give --bvh DIR, --flatten FILE or both (see "
                       "'usdfight export --help')")
    if flatten and Path(flatten).suffix not in RESULT_SUFFIXES:  # before any BVH is written
        raise BadUsage(f"--flatten {flatten}: the flattened file must end in .usda, .usdc or "
                       ".usd")
    written = list(export_bvh(solved, bvh)) if bvh else []
    if flatten:
        written.append(export_flattened(solved, flatten))
    return written


def synth(performer: str, output: PathLike, *, seconds: float = 60.0, seed: int = 0,
          fps: float = 60.0, clip: str | None = None,
          progress: ProgressCallback | None = None) -> list[Path]:
    """Write a procedural sample performer's take (``usdfight synth``): BVH (centimetres) or
    a UsdSkel layer by ``output``'s suffix, and ``<stem>.labels.json`` beside it with the
    true segments. ``clip`` (``punches``, ``sidestep`` or ``run``) makes a short clip of that
    content only. Returns both files."""
    from usdfight.synth import TAKE_SUFFIXES, generate_take, write_labels

    take = Path(output)
    if take.suffix.lower() not in TAKE_SUFFIXES:
        raise BadUsage(f"synth: {take}: the take must be written as "
                       f"{', '.join(TAKE_SUFFIXES)}")
    _report(progress, f"{performer}{f' {clip} clip' if clip else ''}, {seconds:g} s at "
                      f"{fps:g} fps, seed {seed}")
    made, segments = generate_take(performer, seconds, seed, fps, clip_kind=clip)
    if take.suffix.lower() == ".bvh":
        from usdfight.motion.bvh import write_bvh

        write_bvh(take, made)
    else:
        from usdfight.usd.skel import write_take

        write_take(take, made)
    return [take, write_labels(take, made, segments)]


# --- helpers ---------------------------------------------------------------------------

@contextlib.contextmanager
def naming(source: str) -> Iterator[None]:
    """Give core errors (which know no files) the input's name: ``source: message``."""
    try:
        yield
    except UsdFightError as exc:
        if source in str(exc):
            raise
        raise type(exc)(f"{source}: {exc}") from exc


def _report(progress: ProgressCallback | None, message: str = "", **counts) -> None:
    """Tell ``progress`` (and the log) about one step."""
    if message:
        log.info("%s", message)
    if progress is not None:
        progress(Progress(message, **counts))


def _output_lock(out: Path, wait: bool, progress: ProgressCallback | None):
    """The lock of ``out``'s folder (:func:`usdfight.folderlock.folder_lock`), saying whom a
    ``wait`` waits for."""
    from usdfight.folderlock import folder_lock

    def waiting(owner) -> None:
        _report(progress, f"waiting for {owner.describe()} to finish with {out.parent}")

    return folder_lock(out.parent, wait=wait, waiting=waiting)


def _result_path(path: PathLike, option: str) -> Path:
    """``path`` as a Path, refused (:class:`BadUsage`) unless it ends in .usda/.usdc/.usd."""
    path = Path(path)
    if path.suffix not in RESULT_SUFFIXES:
        raise BadUsage(f"{option} {path}: the result must be a .usda, .usdc or .usd file")
    return path


def _refuse_overwriting_inputs(out: Path, setup: records.ShotSetup, suffix: str) -> None:
    """Refuse an output whose files would land on a layer of the shot."""
    from usdfight.usd.output import fighter_layer_name

    planned = [out, out.parent / "solve.usda", out.parent / "events.usda"]
    planned += [out.parent / fighter_layer_name(f.path, suffix) for f in setup.fighters]
    inputs = set(setup.input_files)
    for target in planned:
        if os.path.realpath(target) in inputs:
            raise BadUsage(f"-o {out}: writing it would overwrite the input layer {target}; "
                           "choose an output folder away from the shot's files")


def _summary(out: Path, setup: records.ShotSetup, result: records.BoutResult) -> dict:
    """What ``--json`` prints for a solved shot."""
    summary = {"output": str(out), "seed": setup.seed, "frames": [setup.start, setup.end],
               "fighters": {m.fighter: m.summary_dict() for m in result.motions},
               "events": len(result.events)}
    if setup.beats:
        summary["beats"] = [done.as_dict(setup.start) for done in result.beats]
        summary["beats_met"] = sum(done.met for done in result.beats)
    return summary


def unmet_required_beats(result: SolveResult) -> list[records.BeatOutcome]:
    """The ``required`` beats ``result`` did not meet (``usdfight solve`` exits 4 for them)."""
    return [done for done in result.result.beats if done.beat.required and not done.met]
