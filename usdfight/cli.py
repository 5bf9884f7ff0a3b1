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

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        raise BadUsage(f"{self.prog}: {message} (see '{self.prog} --help')")


def _say(args: argparse.Namespace, line: str) -> None:
    """One progress line on stderr unless ``--quiet``."""
    if not getattr(args, "quiet", False):
        print(line, file=sys.stderr, flush=True)


# --- verbs -----------------------------------------------------------------------------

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


_VERBS: list = [_add_schemas]  # the _add_<verb> functions, in the order --help lists them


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
