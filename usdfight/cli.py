"""The ``usdfight`` command line: argparse verbs, progress lines, errors to exit codes.

Exit codes (DESIGN.md): 0 success; 1 ``validate`` found problems; 2 bad input or usage (one
line on stderr naming the file, line or prim and the fix, nothing written); 3 an internal
error (one line asking to rerun with ``--debug``); 130 interrupted.

Each verb is a pair of functions, ``_add_<verb>(subparsers)`` (which ends with
``parser.set_defaults(run=_run_<verb>)``) and ``_run_<verb>(args) -> int``; the ``_add_``
functions are listed in :data:`_VERBS`. The library itself never prints.
"""

from __future__ import annotations

import argparse
import logging
import sys
import traceback

import usdfight
from usdfight.errors import BadUsage, UsdFightError

EXIT_OK = 0
EXIT_PROBLEMS = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors become :class:`BadUsage` (exit 2, one line)."""

    def error(self, message: str) -> None:
        raise BadUsage(f"{self.prog}: {message} (see '{self.prog} --help')")


def _say(args: argparse.Namespace, line: str) -> None:
    """One progress line on stderr unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(line, file=sys.stderr, flush=True)


def _naming(source: str):
    """A context manager giving core errors (which know no files) the input file's name."""
    import contextlib

    @contextlib.contextmanager
    def prefixed():
        try:
            yield
        except UsdFightError as exc:
            if source in str(exc):
                raise
            raise type(exc)(f"{source}: {exc}") from exc

    return prefixed()


# --- verbs -----------------------------------------------------------------------------

def _add_validate(sub) -> None:
    p = sub.add_parser("validate", help="report every problem of fight stages",
                       description="Open each composed stage and report every problem, one "
                                   "line each with the prim path and the fix (usdFight checks "
                                   "plus every pxr.UsdValidation error). Exit 0 clean, 1 "
                                   "problems found, 2 a stage cannot be read.")
    p.add_argument("stages", nargs="+", metavar="STAGE", help="USD stage files")
    p.add_argument("--json", action="store_true",
                   help="print the problems as one JSON list (file, path, check, message)")
    p.add_argument("--quiet", action="store_true", help="no summary line on stderr")
    p.set_defaults(run=_run_validate)


def _run_validate(args: argparse.Namespace) -> int:
    import json

    from usdfight.errors import UnreadableFile
    from usdfight.usd.stage import quiet_usd_diagnostics
    from usdfight.usd.validate import Problem, validate_file

    problems, unreadable = [], []
    for stage in args.stages:
        try:
            with quiet_usd_diagnostics():  # USD's warnings go to the --debug log
                problems += validate_file(stage)
        except UnreadableFile as exc:
            unreadable.append(Problem("", "unreadable", str(exc), stage))
    if args.json:
        print(json.dumps([p.as_dict() for p in unreadable + problems], indent=2))
    else:
        for problem in problems:
            print(problem.line())
        for problem in unreadable:
            print(f"usdfight: error: {problem.message}", file=sys.stderr)
    _say(args, f"validate: {len(problems)} problems in {len(args.stages) - len(unreadable)} "
               f"stages" + (f", {len(unreadable)} unreadable" if unreadable else ""))
    if unreadable:
        return EXIT_BAD_INPUT
    return EXIT_PROBLEMS if problems else EXIT_OK


def _add_inspect(sub) -> None:
    p = sub.add_parser("inspect", help="summarise a fight stage (--json)",
                       description="Summarise a composed stage: fighters (team, style, "
                                   "library), libraries (actions by kind and label, pose nodes, "
                                   "graph connectivity), counter table size, styles and weights.")
    p.add_argument("stage", metavar="STAGE", help="a USD stage file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(run=_run_inspect)


def _run_inspect(args: argparse.Namespace) -> int:
    import json

    from usdfight.usd.inspect import inspect_file, summary_lines
    from usdfight.usd.stage import quiet_usd_diagnostics

    with quiet_usd_diagnostics():  # USD's warnings go to the --debug log
        summary = inspect_file(args.stage)
    if args.json:
        print(json.dumps(summary, indent=2, sort_keys=True))
    else:
        print("\n".join(summary_lines(summary)))
    return EXIT_OK


def _add_schemas(sub) -> None:
    p = sub.add_parser("schemas", help="where the usdFight schema plugin lives, for DCC environments",
                       description="Print the usdFight schema plugin folder and how to make a "
                                   "DCC or another Python load it (PXR_PLUGINPATH_NAME).")
    p.add_argument("--path", action="store_true",
                   help="print only the plugin folder (for PXR_PLUGINPATH_NAME)")
    p.set_defaults(run=_run_schemas)


def _run_schemas(args: argparse.Namespace) -> int:
    from usdfight.usd import schemas

    folder = schemas.plugin_folder()
    if args.path:
        print(folder)
        return EXIT_OK
    schemas.ensure_registered()
    print(f"plugin {schemas.PLUGIN_NAME}: {folder}")
    print(f"typed schemas: {', '.join(schemas.TYPED_SCHEMAS)}")
    print(f"applied API schemas: {', '.join(schemas.API_SCHEMAS)}")
    print(f"for a DCC or another Python: export {schemas.PLUGIN_PATH_VARIABLE}={folder}")
    return EXIT_OK


def _add_solve(sub) -> None:
    p = sub.add_parser("solve", help="plan and simulate a fight shot into UsdSkel layers",
                       description="Read a shot (fighters with FightAvatarAPI bound to motion "
                                   "libraries and styles), plan every fighter's actions with the "
                                   "temporal-expansion game tree and write out/shot_solved.usda "
                                   "with one animation layer per fighter and a FightEvent layer "
                                   "(DESIGN.md output layout). The shot is never modified.")
    p.add_argument("shot", metavar="SHOT", help="the shot stage (.usda/.usdc/.usd)")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="the composed result to write, e.g. out/shot_solved.usda; its layers "
                        "go beside it")
    p.add_argument("--frames", metavar="START:END",
                   help="time codes to solve, inclusive (default: the FightShot's range)")
    p.add_argument("--seed", type=int, help="seed of every random choice (default: the shot's)")
    p.add_argument("--json", action="store_true",
                   help="print the per-fighter summary as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--no-physics", action="store_true",
                   help="write the planned (kinematic) motion without contact physics")
    p.add_argument("--usda", action="store_true",
                   help="write the fighter layers as text .usda instead of binary .usdc")
    p.add_argument("--preview", action="store_true",
                   help="also render the result off-screen: OUT's folder/preview/ gets the "
                        "frames (preview.<frame>.png) and contact_sheet.png")
    crowd = p.add_argument_group("crowd and farm (usdfight.crowd)")
    crowd.add_argument("--workers", type=int, metavar="N",
                       help="processes solving fight groups in parallel; 0 uses every core "
                            "(default: the FightShot's fight:workers)")
    crowd.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="solve the fight groups on this Dask distributed scheduler (the "
                            "'dist' extra; dask-jobqueue starts one on SLURM, PBS, SGE, LSF)")
    crowd.add_argument("--task", metavar="ID",
                       help="run one farm task of 'usdfight plan-tasks' (writes its work file)")
    crowd.add_argument("--resume", action="store_true",
                       help="continue a killed solve from its last completed window")
    crowd.add_argument("--json-progress", action="store_true",
                       help="one JSON line per completed window on stdout (frames done, "
                            "groups, elapsed, estimated remaining)")
    p.set_defaults(run=_run_solve)


def _solve_progress(args: argparse.Namespace, frame_count: int, fps: float):
    """A callback taking frames completed: a bar on a terminal, else a line per second."""
    total_seconds = (frame_count - 1) / fps if frame_count > 1 else 0.0
    state = {"second": 0}

    def report(frames_done: int) -> None:
        if getattr(args, "quiet", False):
            return
        seconds = min(frames_done, frame_count) / fps
        if sys.stderr.isatty():
            width = 30
            filled = int(width * min(frames_done, frame_count) / max(frame_count, 1))
            print(f"\rsolve [{'#' * filled}{'.' * (width - filled)}] {seconds:5.1f} of "
                  f"{total_seconds:.1f} s", end="" if frames_done < frame_count else "\n",
                  file=sys.stderr, flush=True)
            return
        while state["second"] + 1 <= seconds:
            state["second"] += 1
            print(f"solve: {state['second']} s of {total_seconds:.1f} s animated",
                  file=sys.stderr, flush=True)

    return report


def _run_solve(args: argparse.Namespace) -> int:
    import inspect
    import json
    import os
    from pathlib import Path

    from usdfight import plan
    from usdfight.frames import parse_frames
    from usdfight.usd.output import fighter_layer_name, write_result
    from usdfight.usd.shot import read_shot

    out = Path(args.output)
    if out.suffix not in (".usda", ".usdc", ".usd"):
        raise BadUsage(f"-o {out}: the result must be a .usda, .usdc or .usd file")
    frames = parse_frames(args.frames) if args.frames else None
    _say(args, f"solve: reading {args.shot}")
    setup = read_shot(args.shot, frames=frames, seed=args.seed)
    suffix = ".usda" if args.usda else ".usdc"
    planned = [out, out.parent / "solve.usda", out.parent / "events.usda"]
    planned += [out.parent / fighter_layer_name(f.path, suffix) for f in setup.fighters]
    inputs = set(setup.input_files)
    for target in planned:
        if os.path.realpath(target) in inputs:
            raise BadUsage(f"-o {out}: writing it would overwrite the input layer {target}; "
                           "choose an output folder away from the shot's files")
    _say(args, f"solve: {len(setup.fighters)} fighters, {setup.frame_count} frames at "
               f"{setup.fps:g} fps, seed {setup.seed}")
    progress = _solve_progress(args, setup.frame_count, setup.fps)
    options = {}
    if "progress" in inspect.signature(plan.solve_bout).parameters:
        options["progress"] = progress
    from usdfight.crowd import run as crowd_run
    if crowd_run.crowd_requested(args, setup):
        result = crowd_run.solve_for_cli(args, setup, out, lambda line: _say(args, line),
                                         lambda line: print(line, flush=True), progress)
        if result is None:  # --task: one farm task wrote its work file
            return EXIT_OK
    else:
        with _naming(args.shot):
            result = plan.solve_bout(setup.fighters, setup.libraries, setup.frame_count,
                                     setup.fps, setup.seed, **options)
    progress(setup.frame_count)
    if not args.no_physics:
        result = _simulate_physics(result, setup)
    command = ["solve", args.shot]
    if args.frames:
        command += ["--frames", args.frames]
    if args.seed is not None:
        command += ["--seed", str(args.seed)]
    if args.no_physics:
        command.append("--no-physics")
    if args.usda:
        command.append("--usda")
    written = write_result(out, args.shot, setup, result,
                           {"command": command, "input_hash": setup.input_hash,
                            "seed": setup.seed}, fighter_suffix=suffix)
    crowd_run.finished(args, setup, out)  # the crowd work folder goes once the result is out
    _say(args, f"solve: wrote {out} ({len(written)} files, {len(result.events)} events)")
    if args.preview:
        from usdfight.preview.dailies import PreviewOptions, render_preview
        from usdfight.usd.solved import read_solved

        folder = out.parent / "preview"
        render_preview(read_solved(out), PreviewOptions(output_dir=folder,
                                                        contact_sheet=folder / "contact_sheet.png"))
        _say(args, f"solve: preview frames and contact sheet in {folder}")
    if args.json:
        summary = {"output": str(out), "seed": setup.seed,
                   "frames": [setup.start, setup.end],
                   "fighters": {m.fighter: m.summary for m in result.motions},
                   "events": len(result.events)}
        print(json.dumps(summary, indent=2, sort_keys=True, default=str))
    return EXIT_OK


def _simulate_physics(result, setup):
    """The planned bout made physical (paper section 6): contact physics over the motions."""
    import dataclasses

    from usdfight.physics.bodies import fighter_bodies
    from usdfight.physics.metrics import speed_percentile
    from usdfight.physics.solver import simulate

    sources = {name: speed_percentile([t.lrot for t in library.takes], library.fps)
               for name, library in setup.libraries.items()}
    motions = simulate(result.motions, result.events, result.fps,
                       bodies=fighter_bodies(result.motions, setup.fighters),
                       speed_limits=[sources[f.library] for f in setup.fighters])
    return dataclasses.replace(result, motions=motions)


def _add_ingest(sub) -> None:
    p = sub.add_parser("ingest", help="turn capture takes into a motion library layer",
                       description="Segment takes (BVH, or UsdSkel SkelAnimation in a USD file) "
                                   "into actions at double-support centres, label them, build "
                                   "the action-level motion graph and the offense/defense "
                                   "table, and write one FightMotionLibrary layer (.usdc by "
                                   "default, .usda when -o ends in .usda).")
    p.add_argument("takes", nargs="+", metavar="TAKE",
                   help="capture files of one performer (.bvh, .usd, .usda, .usdc)")
    p.add_argument("--performer", required=True, help="who performed the takes")
    p.add_argument("-o", "--output", metavar="LIBRARY",
                   help="library layer to write (default: <first take>.library.usdc here)")
    p.add_argument("--name", help="library prim name (default: the performer, made valid)")
    p.add_argument("--style-tag", action="append", default=[], metavar="TAG",
                   help="style tag such as energetic (repeatable)")
    p.add_argument("--joint-map", metavar="FILE",
                   help="file of 'role = JointName' lines for skeletons with unusual names "
                        "(roles: hips, head, leftFoot, rightFoot, leftToe, rightToe, leftHand, "
                        "rightHand, leftShoulder, rightShoulder, leftHip, rightHip)")
    p.add_argument("--animation", metavar="PRIM",
                   help="SkelAnimation prim path to read from USD takes (default: the first)")
    p.add_argument("--no-source-files", action="store_true",
                   help="do not record the take files in fight:sourceFiles (for libraries "
                        "shipped without their takes)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(run=_run_ingest)


def _run_ingest(args: argparse.Namespace) -> int:
    import json
    import re
    from pathlib import Path

    from usdfight.analysis.joints import read_joint_map
    from usdfight.analysis.library import build_library
    from usdfight.motion.bvh import read_bvh
    from usdfight.usd.library_io import write_library
    from usdfight.usd.skel import read_animation

    output = Path(args.output or f"{Path(args.takes[0]).stem}.library.usdc")
    if output.suffix not in (".usdc", ".usda", ".usd"):
        raise BadUsage(f"ingest: output {output} must end in .usdc, .usd or .usda")
    name = args.name or re.sub(r"\W", "_", args.performer) or "library"
    if name[0].isdigit():
        name = f"_{name}"
    overrides = read_joint_map(args.joint_map) if args.joint_map else None
    clips = []
    for take in args.takes:
        _say(args, f"ingest: reading {take}")
        if Path(take).suffix.lower() == ".bvh":
            clips.append(read_bvh(take))
        else:
            clips.append(read_animation(take, args.animation))
    shown = {"step": ""}

    def progress(step: str, share: float) -> None:
        if step != shown["step"]:
            shown["step"] = step
            filled = round(share * 20)
            _say(args, f"ingest: [{'#' * filled}{'.' * (20 - filled)}] {share:4.0%} {step}")

    with _naming(", ".join(args.takes)):
        library, report = build_library(clips, name, args.performer, overrides,
                                        tuple(args.style_tag), progress,
                                        source=", ".join(args.takes))
    _say(args, f"ingest: writing {output}")
    write_library(output, library, source_files=[] if args.no_source_files else list(args.takes))
    report["output"] = str(output)
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True, default=str))
    else:
        from usdfight.analysis.library import summary_lines

        print("\n".join(summary_lines(report)))
    return EXIT_OK


def _add_synth(sub) -> None:
    p = sub.add_parser("synth", help="write a sample performer's take and its answer sheet",
                       description="Generate a procedural take of one sample performer "
                                   "(energetic kickboxer, tired boxer or runner) at 60 fps "
                                   "and write it as BVH (centimetres) or a UsdSkel layer, plus "
                                   "<stem>.labels.json beside it with the true segments.")
    p.add_argument("--performer", required=True, choices=("energetic", "tired", "runner"),
                   help="which sample performer")
    p.add_argument("--seconds", type=float, default=60.0, help="length of the take (default 60)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--fps", type=float, default=60.0, help="frames per second (default 60)")
    p.add_argument("-o", "--output", required=True, metavar="TAKE",
                   help="take file to write: .bvh, .usda, .usdc or .usd")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(run=_run_synth)


def _run_synth(args: argparse.Namespace) -> int:
    from pathlib import Path

    from usdfight.synth import TAKE_SUFFIXES, generate_take, write_labels

    take = Path(args.output)
    if take.suffix.lower() not in TAKE_SUFFIXES:
        raise BadUsage(f"synth: {take}: the take must be written as "
                       f"{', '.join(TAKE_SUFFIXES)}")
    _say(args, f"synth: {args.performer}, {args.seconds:g} s at {args.fps:g} fps, "
               f"seed {args.seed}")
    clip, segments = generate_take(args.performer, args.seconds, args.seed, args.fps)
    if take.suffix.lower() == ".bvh":
        from usdfight.motion.bvh import write_bvh

        write_bvh(take, clip)
    else:
        from usdfight.usd.skel import write_take

        write_take(take, clip)
    labels = write_labels(take, clip, segments)
    _say(args, f"synth: wrote {take} and {labels}")
    return EXIT_OK


def _add_plan_tasks(sub) -> None:
    p = sub.add_parser("plan-tasks", help="describe a crowd solve as farm tasks (tasks.json)",
                       description="Write the task graph of a crowd solve: one task per shard "
                                   "of every planning window ('usdfight solve SHOT -o OUT --task "
                                   "ID'), each depending on the window before, and a final "
                                   "'usdfight assemble tasks.json'. Submit it with "
                                   "examples/opencue_submit.py or examples/deadline_submit.py.")
    p.add_argument("shot", metavar="SHOT", help="the shot stage")
    p.add_argument("-o", "--output", required=True, metavar="TASKS_JSON",
                   help="the task graph to write, e.g. farm/tasks.json")
    p.add_argument("--result", metavar="OUT",
                   help="the composed result the tasks produce (default: SHOT's name + "
                        "_solved.usda beside TASKS_JSON)")
    p.add_argument("--shards", type=int, default=4, metavar="N",
                   help="tasks per planning window, each solving a share of its fight groups "
                        "(default 4)")
    p.add_argument("--frames", metavar="START:END", help="time codes to solve, inclusive")
    p.add_argument("--seed", type=int, help="seed of every random choice")
    p.add_argument("--no-physics", action="store_true", help="as for usdfight solve")
    p.add_argument("--usda", action="store_true", help="as for usdfight solve")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_run_plan_tasks)


def _run_plan_tasks(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from usdfight.crowd import run as crowd_run
    from usdfight.fileio import atomic_write_text
    from usdfight.frames import parse_frames
    from usdfight.usd.shot import read_shot

    tasks_path = Path(args.output).resolve()
    if tasks_path.suffix != ".json":
        raise BadUsage(f"-o {args.output}: the task graph is a .json file")
    if args.shards < 1:
        raise BadUsage(f"--shards {args.shards}: give at least 1")
    shot = str(Path(args.shot).resolve())
    result = Path(args.result).resolve() if args.result else \
        tasks_path.parent / f"{Path(args.shot).stem}_solved.usda"
    if result.suffix not in (".usda", ".usdc", ".usd"):
        raise BadUsage(f"--result {args.result}: the result must be a .usda, .usdc or .usd file")
    frames = parse_frames(args.frames) if args.frames else None
    setup = read_shot(args.shot, frames=frames, seed=args.seed)
    options = []
    if args.frames:
        options += ["--frames", args.frames]
    if args.seed is not None:
        options += ["--seed", str(args.seed)]
    if args.no_physics:
        options.append("--no-physics")
    if args.usda:
        options.append("--usda")
    document = crowd_run.plan_for_cli(setup, shot, str(result), args.shards, options)
    document["solve_settings"] = {"frames": args.frames, "seed": args.seed,
                                  "no_physics": bool(args.no_physics), "usda": bool(args.usda)}
    for task in document["tasks"]:
        task["command"] = [str(tasks_path) if part == "TASKS_JSON" else part
                           for part in task["command"]]
    work = crowd_run.prepare_work_folder(setup, document)
    atomic_write_text(tasks_path, json.dumps(document, indent=2, sort_keys=True) + "\n")
    _say(args, f"plan-tasks: {len(document['tasks']) - 1} solve tasks in "
               f"{len(document['windows'])} windows of {args.shards} shards, then assemble; "
               f"wrote {tasks_path} (work folder {work})")
    return EXIT_OK


def _add_assemble(sub) -> None:
    p = sub.add_parser("assemble", help="compose the result of finished farm tasks",
                       description="Join the work files of every task of a tasks.json into the "
                                   "solved shot, written as usdfight solve writes it.")
    p.add_argument("tasks", metavar="TASKS_JSON", help="the task graph of usdfight plan-tasks")
    p.add_argument("--json", action="store_true",
                   help="print the per-fighter summary as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_run_assemble)


def _run_assemble(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from usdfight.crowd import run as crowd_run
    from usdfight.errors import UnreadableFile
    from usdfight.frames import parse_frames
    from usdfight.usd.output import write_result
    from usdfight.usd.shot import read_shot

    try:
        document = json.loads(Path(args.tasks).read_text())
        solve_settings = document["solve_settings"]
        shot, out = document["shot"], Path(document["output"])
    except (OSError, ValueError, KeyError) as exc:
        raise UnreadableFile(f"{args.tasks}: not a tasks.json of usdfight plan-tasks ({exc}); "
                             "run usdfight plan-tasks again") from exc
    frames_text, seed = solve_settings.get("frames"), solve_settings.get("seed")
    setup = read_shot(shot, frames=parse_frames(frames_text) if frames_text else None, seed=seed)
    _say(args, f"assemble: {len(document['windows'])} windows of {document['shards']} shards")
    result = crowd_run.assemble_for_cli(setup, document)
    if not solve_settings.get("no_physics"):
        result = _simulate_physics(result, setup)
    command = ["solve", shot, *document.get("solve_options", [])]
    suffix = ".usda" if solve_settings.get("usda") else ".usdc"
    written = write_result(out, shot, setup, result,
                           {"command": command, "input_hash": setup.input_hash,
                            "seed": setup.seed}, fighter_suffix=suffix)
    _say(args, f"assemble: wrote {out} ({len(written)} files, {len(result.events)} events)")
    if args.json:
        print(json.dumps({"output": str(out), "seed": setup.seed,
                          "fighters": {m.fighter: m.summary for m in result.motions},
                          "events": len(result.events)}, indent=2, sort_keys=True, default=str))
    return EXIT_OK


def _add_preview(sub) -> None:
    p = sub.add_parser("preview", help="render a solved shot to frames, a contact sheet, a movie",
                       description="Render a solved shot (out/shot_solved.usda) off-screen with "
                                   "pyvista: capsule bodies coloured by team, a floor with "
                                   "contact shadows, a camera framing the fight (or --camera), "
                                   "names, actions, damage and hit flashes. Frames are written "
                                   "with OpenImageIO as DIR/preview.<timecode>.png.")
    p.add_argument("solved", metavar="SOLVED", help="the solved shot (shot_solved.usda)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="folder for the frames (created when missing)")
    p.add_argument("--frames", metavar="START:END",
                   help="time codes to render, inclusive (default: the shot's range)")
    p.add_argument("--size", default="960x540", metavar="WxH",
                   help="image size in pixels (default 960x540)")
    p.add_argument("--every", type=int, default=1, metavar="N",
                   help="render every N-th frame (default 1)")
    p.add_argument("--exr", action="store_true",
                   help="write half-float EXR frames (linear, shot/frame/version in the "
                        "header) instead of PNG")
    p.add_argument("--contact-sheet", metavar="SHEET", help="also write a contact sheet image")
    p.add_argument("--sheet-frames", type=int, default=12, metavar="N",
                   help="frames on the contact sheet, spread evenly (default 12)")
    p.add_argument("--mp4", metavar="MOVIE",
                   help="also write an H.264 movie (needs: pip install 'usdfight[video]')")
    p.add_argument("--camera", metavar="PATH",
                   help="render through this UsdGeom.Camera prim, e.g. /World/Cam")
    p.add_argument("--no-overlay", action="store_true",
                   help="leave out names, actions, damage and the frame caption")
    p.add_argument("--fxaa", action="store_true",
                   help="smooth edges (FXAA; about twice the render time without a GPU)")
    p.add_argument("--show", action="store_true",
                   help="open an interactive window (play, pause, scrub) instead of writing "
                        "frames; needs a display")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=_run_preview)


def _preview_progress(args: argparse.Namespace):
    """A callback taking (frames done, total): a bar on a terminal, else a line per 10 %."""
    state = {"tenth": 0}

    def report(done: int, total: int) -> None:
        if getattr(args, "quiet", False):
            return
        if sys.stderr.isatty():
            width = 30
            filled = int(width * done / max(total, 1))
            print(f"\rpreview [{'#' * filled}{'.' * (width - filled)}] {done}/{total} frames",
                  end="" if done < total else "\n", file=sys.stderr, flush=True)
            return
        tenth = min(10, done * 10 // max(total, 1))
        if tenth > state["tenth"]:
            state["tenth"] = tenth
            print(f"preview: {done}/{total} frames", file=sys.stderr, flush=True)

    return report


def _run_preview(args: argparse.Namespace) -> int:
    from pathlib import Path

    from usdfight.frames import parse_frames
    from usdfight.preview.dailies import PreviewOptions, parse_size, render_preview

    options = PreviewOptions(
        output_dir=Path(args.output),
        frames=parse_frames(args.frames) if args.frames else None,
        every=args.every, size=parse_size(args.size), exr=args.exr,
        contact_sheet=Path(args.contact_sheet) if args.contact_sheet else None,
        sheet_frames=args.sheet_frames, mp4=Path(args.mp4) if args.mp4 else None,
        camera=args.camera, overlay=not args.no_overlay, anti_aliasing=args.fxaa)
    if args.every < 1:
        raise BadUsage(f"--every {args.every}: give a whole number of frames, 1 or more")
    if args.show:
        from usdfight.preview.viewer import require_display

        require_display()
    if options.mp4 is not None:
        from usdfight.preview.movie import require_video

        require_video(options.mp4)
    from usdfight.usd.solved import read_solved

    _say(args, f"preview: reading {args.solved}")
    shot = read_solved(args.solved, camera=options.camera, frames=options.frames)
    if args.show:
        from usdfight.preview.viewer import show

        show(shot, options.size)
        return EXIT_OK
    _say(args, f"preview: {len(shot.fighters)} fighters, {shot.frame_count} frames, "
               f"camera {shot.camera.name if shot.camera else 'auto'}, "
               f"{options.size[0]}x{options.size[1]}")
    outputs = render_preview(shot, options, _preview_progress(args))
    rate = len(outputs.frames) / outputs.seconds if outputs.seconds > 0 else 0.0
    _say(args, f"preview: wrote {len(outputs.frames)} frames to {options.output_dir} "
               f"({rate:.1f} frames/s)")
    if outputs.contact_sheet:
        _say(args, f"preview: wrote {outputs.contact_sheet}")
    if outputs.movie:
        _say(args, f"preview: wrote {outputs.movie}")
    return EXIT_OK


def _add_export(sub) -> None:
    p = sub.add_parser("export", help="BVH per fighter, or one flattened USD file",
                       description="Export a solved shot for other tools: --bvh DIR writes "
                                   "each fighter as DIR/<prim path>.bvh (centimetres, ZYX, "
                                   "valid joint names; MotionBuilder, Blender, Maya); --flatten "
                                   "FILE writes the composed result as one self-contained USD "
                                   "file (no sublayers or references) for importers that "
                                   "handle composition poorly. The solved shot is never "
                                   "modified.")
    p.add_argument("solved", metavar="SOLVED", help="the solved shot (shot_solved.usda)")
    p.add_argument("--bvh", metavar="DIR", help="folder for one BVH file per fighter")
    p.add_argument("--flatten", metavar="FILE", help="one flattened .usda/.usdc/.usd file")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(run=_run_export)


def _run_export(args: argparse.Namespace) -> int:
    if not args.bvh and not args.flatten:
        raise BadUsage("export: give --bvh DIR, --flatten FILE or both (see "
                       "'usdfight export --help')")
    from usdfight.usd.export import export_bvh, export_flattened

    if args.flatten:
        from pathlib import Path

        if Path(args.flatten).suffix not in (".usda", ".usdc", ".usd"):
            raise BadUsage(f"--flatten {args.flatten}: the flattened file must end in .usda, "
                           ".usdc or .usd")
    if args.bvh:
        for written in export_bvh(args.solved, args.bvh):
            _say(args, f"export: wrote {written}")
    if args.flatten:
        _say(args, f"export: wrote {export_flattened(args.solved, args.flatten)}")
    return EXIT_OK


_VERBS: list = [_add_synth, _add_validate, _add_inspect, _add_schemas, _add_ingest, _add_solve, _add_plan_tasks, _add_assemble, _add_preview, _add_export]  # the _add_<verb> functions, in the order --help lists them


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every verb."""
    parser = _Parser(
        prog="usdfight",
        description="Crowd fight shots from singly captured motions, as USD "
                    "(Shum, Komura, Yamazaki, VRST 2007).",
    )
    parser.add_argument("--version", action="version", version=f"usdfight {usdfight.__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show Python tracebacks and debug logging")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    for add in _VERBS:
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    logging.basicConfig(level=logging.DEBUG if debug else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not args.verb:
            parser.print_help()
            return EXIT_OK
        return int(args.run(args) or 0)
    except UsdFightError as exc:
        if debug:
            traceback.print_exc()
        print(f"usdfight: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("usdfight: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SystemExit as exc:  # --help and --version
        return int(exc.code or 0)
    except Exception as exc:  # noqa: BLE001 - the last line of defence
        if debug:
            traceback.print_exc()
        else:
            print(f"usdfight: internal error: {type(exc).__name__}: {exc} "
                  "(rerun with --debug for the traceback and report it)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
