"""The ``usdfight`` command line: argparse verbs, progress lines, errors to exit codes.

Exit codes (DESIGN.md): 0 success; 1 ``validate`` found problems; 2 bad input or usage (one
line on stderr naming the file, line or prim and the fix, nothing written); 3 an internal
error (one line asking to rerun with ``--debug``); 5 crowd workers kept dying (finished
windows kept, rerun with ``--resume``); 130 interrupted (Ctrl-C); 143 terminated (SIGTERM).
SIGTERM is turned into :class:`~usdfight.errors.Terminated` while a verb runs, so pools,
locks and temporary files are cleaned up on the way out.

Each verb is a pair of functions, ``_add_<verb>(subparsers)`` (which ends with
``parser.set_defaults(run=_run_<verb>)``) and ``_run_<verb>(args) -> int``; the ``_add_``
functions are listed in :data:`_VERBS`. A verb parses, calls :mod:`usdfight.api` (where the
pipeline lives), and prints; options several verbs share are in :mod:`usdfight.cli_options`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import signal
import sys
import threading
import traceback
from collections.abc import Iterator

import usdfight
from usdfight import api
from usdfight.cli_options import ProgressLines, add_frames, add_json, add_quiet, add_seed
from usdfight.errors import BadUsage, RequiredBeatsNotMet, Terminated, UsdFightError

EXIT_OK = 0
EXIT_PROBLEMS = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3
EXIT_WORKERS_DIED = 5
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors become :class:`BadUsage` (exit 2, one line)."""

    def error(self, message: str) -> None:
        raise BadUsage(f"{self.prog}: {message} (see '{self.prog} --help')")


def _print_json(value) -> None:
    print(json.dumps(value, indent=2, sort_keys=True, default=str))


# --- verbs -----------------------------------------------------------------------------

def _add_validate(sub) -> None:
    p = sub.add_parser("validate", help="report every problem of fight stages",
                       description="Open each composed stage and report every problem, one "
                                   "line each with the prim path and the fix (usdFight checks "
                                   "plus every pxr.UsdValidation error). Exit 0 clean, 1 "
                                   "problems found, 2 a stage cannot be read.")
    p.add_argument("stages", nargs="+", metavar="STAGE", help="USD stage files")
    add_json(p, "print the problems as one JSON list (file, path, check, message)")
    add_quiet(p, "no summary line on stderr")
    p.set_defaults(run=_run_validate)


def _run_validate(args: argparse.Namespace) -> int:
    report = api.validate(args.stages)
    if args.json:
        print(json.dumps([p.as_dict() for p in report.unreadable + report.problems], indent=2))
    else:
        for problem in report.problems:
            print(problem.line())
        for problem in report.unreadable:
            print(f"usdfight: error: {problem.message}", file=sys.stderr)
    unreadable = len(report.unreadable)
    ProgressLines("validate", args.quiet).say(
        f"{len(report.problems)} problems in {report.stages - unreadable} stages"
        + (f", {unreadable} unreadable" if unreadable else ""))
    if unreadable:
        return EXIT_BAD_INPUT
    return EXIT_PROBLEMS if report.problems else EXIT_OK


def _add_inspect(sub) -> None:
    p = sub.add_parser("inspect", help="summarise a fight stage (--json)",
                       description="Summarise a composed stage: fighters (team, style, "
                                   "library), libraries (actions by kind and label, pose nodes, "
                                   "graph connectivity), counter table size, styles and weights.")
    p.add_argument("stage", metavar="STAGE", help="a USD stage file")
    add_json(p, "print the summary as JSON")
    p.set_defaults(run=_run_inspect)


def _run_inspect(args: argparse.Namespace) -> int:
    from usdfight.usd.inspect import summary_lines

    summary = api.inspect_stage(args.stage)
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
    _add_solve_settings(p)
    add_json(p, "print the per-fighter summary as JSON on stdout")
    add_quiet(p)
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
    crowd.add_argument("--wait", action="store_true",
                       help="when another solve is writing OUT's folder, wait for it to "
                            "finish instead of stopping at once (exit 2)")
    crowd.add_argument("--json-progress", action="store_true",
                       help="one JSON line per completed window on stdout (frames done, "
                            "groups, elapsed, estimated remaining)")
    p.set_defaults(run=_run_solve)


def _add_solve_settings(p: argparse.ArgumentParser, same_as_solve: bool = False) -> None:
    """What decides a solve's result: frames, seed, physics, text layers (solve, plan-tasks)."""
    add_frames(p, "time codes to solve, inclusive (default: the FightShot's range)")
    add_seed(p)
    p.add_argument("--no-physics", action="store_true",
                   help="as for usdfight solve" if same_as_solve else
                   "write the planned (kinematic) motion without contact physics")
    p.add_argument("--usda", action="store_true",
                   help="as for usdfight solve" if same_as_solve else
                   "write the fighter layers as text .usda instead of binary .usdc")


def _run_solve(args: argparse.Namespace) -> int:
    progress = ProgressLines("solve", args.quiet,
                             windows_to=sys.stdout if args.json_progress else None)
    settings = {"frames": args.frames, "seed": args.seed, "workers": args.workers,
                "scheduler": args.scheduler, "progress": progress}
    if args.task:
        api.solve_task(args.shot, args.output, args.task, **settings)
        return EXIT_OK
    result = api.solve_shot(args.shot, args.output, physics=not args.no_physics,
                            resume=args.resume, crowd=args.json_progress,
                            preview=args.preview, usda=args.usda, wait=args.wait,
                            **settings)
    if args.json:
        _print_json(result.summary)
    unmet = api.unmet_required_beats(result)
    if unmet:
        raise RequiredBeatsNotMet(
            f"{len(unmet)} required beat(s) not met (output written): " + "; ".join(
                f"{d.beat.path} ({d.beat.event} {d.beat.label or 'any'}, "
                + ("nothing of the kind happened" if d.frame is None else
                   f"nearest at frame {_shot_frame(result, d.frame):g}") + ")"
                for d in unmet))
    return EXIT_OK


def _shot_frame(result, frame: float) -> float:
    """A frame index of ``result``'s bout as a time code of its shot."""
    return result.setup.start + frame


def _add_ingest(sub) -> None:
    p = sub.add_parser("ingest", help="turn capture takes into a motion library layer",
                       description="Segment takes (BVH, or UsdSkel SkelAnimation in a USD file) "
                                   "into actions at double-support centres, label them, build "
                                   "the action-level motion graph and the offense/defense "
                                   "table, and write one FightMotionLibrary layer (.usdc by "
                                   "default, .usda when -o ends in .usda).")
    p.add_argument("takes", nargs="+", metavar="TAKE",
                   help="capture files of one performer (.bvh, .usd, .usda, .usdc), folders "
                        "of them or glob patterns ('clips/*.bvh'); any frame rates (resampled "
                        "to the highest)")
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
    add_json(p, "print the report as JSON")
    add_quiet(p, "no progress lines on stderr")
    p.set_defaults(run=_run_ingest)


def _run_ingest(args: argparse.Namespace) -> int:
    from usdfight.analysis.library import summary_lines

    result = api.ingest(args.takes, args.output, performer=args.performer, name=args.name,
                        style_tags=args.style_tag, joint_map=args.joint_map,
                        animation=args.animation, record_sources=not args.no_source_files,
                        progress=ProgressLines("ingest", args.quiet, unit="share"))
    if args.json:
        _print_json(result.report)
    else:
        print("\n".join(summary_lines(result.report)))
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
    add_seed(p, "random seed (default 0)", default=0)
    p.add_argument("--fps", type=float, default=60.0, help="frames per second (default 60)")
    p.add_argument("--clip", choices=("punches", "sidestep", "run"),
                   help="a short studio-style clip of only punches or side steps (boxers, "
                        "runner: side steps) or one run (runner) instead of a varied take")
    p.add_argument("-o", "--output", required=True, metavar="TAKE",
                   help="take file to write: .bvh, .usda, .usdc or .usd")
    add_quiet(p, "no progress lines on stderr")
    p.set_defaults(run=_run_synth)


def _run_synth(args: argparse.Namespace) -> int:
    progress = ProgressLines("synth", args.quiet)
    take, labels = api.synth(args.performer, args.output, seconds=args.seconds, seed=args.seed,
                             fps=args.fps, clip=args.clip, progress=progress)
    progress.say(f"wrote {take} and {labels}")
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
    _add_solve_settings(p, same_as_solve=True)
    add_quiet(p)
    p.set_defaults(run=_run_plan_tasks)


def _run_plan_tasks(args: argparse.Namespace) -> int:
    api.plan_tasks(args.shot, args.output, result=args.result, shards=args.shards,
                   frames=args.frames, seed=args.seed, physics=not args.no_physics,
                   usda=args.usda, progress=ProgressLines("plan-tasks", args.quiet))
    return EXIT_OK


def _add_assemble(sub) -> None:
    p = sub.add_parser("assemble", help="compose the result of finished farm tasks",
                       description="Join the work files of every task of a tasks.json into the "
                                   "solved shot, written as usdfight solve writes it.")
    p.add_argument("tasks", metavar="TASKS_JSON", help="the task graph of usdfight plan-tasks")
    add_json(p, "print the per-fighter summary as JSON on stdout")
    add_quiet(p)
    p.set_defaults(run=_run_assemble)


def _run_assemble(args: argparse.Namespace) -> int:
    result = api.assemble(args.tasks, progress=ProgressLines("assemble", args.quiet))
    if args.json:
        _print_json(result.summary)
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
    add_frames(p, "time codes to render, inclusive (default: the shot's range)")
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
    add_quiet(p)
    p.set_defaults(run=_run_preview)


def _run_preview(args: argparse.Namespace) -> int:
    if args.show:
        api.show(args.solved, frames=args.frames, size=args.size, camera=args.camera)
        return EXIT_OK
    progress = ProgressLines("preview", args.quiet, unit="images")
    outputs = api.preview(args.solved, args.output, frames=args.frames, every=args.every,
                          size=args.size, exr=args.exr, contact_sheet=args.contact_sheet,
                          sheet_frames=args.sheet_frames, mp4=args.mp4, camera=args.camera,
                          overlay=not args.no_overlay, anti_aliasing=args.fxaa,
                          progress=progress)
    rate = len(outputs.frames) / outputs.seconds if outputs.seconds > 0 else 0.0
    progress.say(f"wrote {len(outputs.frames)} frames to {args.output} ({rate:.1f} frames/s)")
    for written in (outputs.contact_sheet, outputs.movie):
        if written:
            progress.say(f"wrote {written}")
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
    add_quiet(p, "no progress lines on stderr")
    p.set_defaults(run=_run_export)


def _run_export(args: argparse.Namespace) -> int:
    say = ProgressLines("export", args.quiet).say
    for written in api.export(args.solved, bvh=args.bvh, flatten=args.flatten):
        say(f"wrote {written}")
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


def _raise_terminated(signum, _frame) -> None:
    raise Terminated(f"signal {signum}")


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[None]:
    """While a verb runs, SIGTERM raises :class:`Terminated` (the main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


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
        with _sigterm_raises():
            return int(args.run(args) or 0)
    except UsdFightError as exc:
        if debug:
            traceback.print_exc()
        print(f"usdfight: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except Terminated:
        print("usdfight: terminated (SIGTERM); a crowd solve keeps its finished windows: "
              "rerun with --resume", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("usdfight: interrupted; a crowd solve keeps its finished windows: rerun with "
              "--resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:
        # the system refused a file operation (a folder that vanished, a lock that cannot
        # be made): the path and the error, not a traceback
        if debug:
            traceback.print_exc()
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"usdfight: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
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
