"""Registration of the codeless ``usdFight`` schema plugin with USD.

The plugin folder holds ``plugInfo.json`` and ``generatedSchema.usda``. In an installed
wheel it is ``usdfight/schemas/usdFight`` inside the package; in a source checkout it is the
repository's top-level ``schemas/usdFight`` (the source of truth, copied into the wheel at
build time). :func:`register` is called by ``import usdfight``: before ``pxr`` is imported it
appends the folder to ``PXR_PLUGINPATH_NAME`` (which child processes inherit too); once
``pxr`` is loaded it calls ``Plug.Registry().RegisterPlugins``. Registration only works
before USD builds its schema registry, i.e. before the first stage is created or opened, so
every stage reader calls :func:`ensure_registered`, which fails loudly with the fix instead
of letting fallbacks read ``None``.

This module imports ``pxr`` only inside functions, so ``import usdfight`` stays pxr-free.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

from usdfight.errors import SchemasNotRegistered

log = logging.getLogger(__name__)

PLUGIN_NAME = "usdFight"
"""The plugin (and schema library) name."""
PLUGIN_PATH_VARIABLE = "PXR_PLUGINPATH_NAME"
"""Environment variable USD reads plugin folders from (``os.pathsep`` separated)."""
TYPED_SCHEMAS = ("FightMotionLibrary", "FightPoseNode", "FightAction", "FightCounter",
                 "FightStyle", "FightShot", "FightEvent", "FightBeat")
"""Prim type names of the concrete typed schemas."""
API_SCHEMAS = ("FightAvatarAPI",)
"""Names of the single-apply API schemas."""

_verified = False


def plugin_folder() -> Path:
    """The folder holding the plugin's ``plugInfo.json`` (wheel data first, then checkout)."""
    package = Path(__file__).resolve().parent.parent
    candidates = (package / "schemas" / PLUGIN_NAME, package.parent / "schemas" / PLUGIN_NAME)
    for folder in candidates:
        if (folder / "plugInfo.json").is_file():
            return folder
    raise SchemasNotRegistered(
        f"the usdFight schema plugin is missing: no plugInfo.json in {candidates[0]} or "
        f"{candidates[1]} (reinstall usdfight with 'pip install .')")


def register() -> str:
    """Make USD know the usdFight schemas; returns ``"environment"`` or ``"registry"``.

    Without ``pxr`` loaded, appends :func:`plugin_folder` to ``PXR_PLUGINPATH_NAME``;
    with ``pxr`` loaded, registers the folder with ``Plug.Registry`` directly.
    """
    folder = str(plugin_folder())
    if "pxr" not in sys.modules:
        entries = [e for e in os.environ.get(PLUGIN_PATH_VARIABLE, "").split(os.pathsep) if e]
        if folder not in entries:
            entries.append(folder)
        os.environ[PLUGIN_PATH_VARIABLE] = os.pathsep.join(entries)
        return "environment"
    from pxr import Plug

    Plug.Registry().RegisterPlugins(folder)
    return "registry"


def _fix_hint() -> str:
    """The one-line instruction for a process or DCC that lacks the schemas."""
    try:
        folder = str(plugin_folder())
    except SchemasNotRegistered:
        folder = "the folder 'usdfight schemas --path' prints"
    return (f"import usdfight before opening any stage, or set {PLUGIN_PATH_VARIABLE}={folder} "
            "(the folder 'usdfight schemas --path' prints) before starting Python or the DCC")


def registration_problem() -> str:
    """Why the usdFight schemas are unusable in this process, or ``""`` when they work."""
    from pxr import Tf, Usd

    registry = Usd.SchemaRegistry()
    missing_type = [name for name in TYPED_SCHEMAS + API_SCHEMAS
                    if Tf.Type.FindByName(f"UsdFight{name}") == Tf.Type.Unknown]
    if missing_type:
        return (f"the usdFight schemas are not registered (USD does not know "
                f"{', '.join(missing_type)}): {_fix_hint()}")
    undefined = [name for name in TYPED_SCHEMAS if registry.FindConcretePrimDefinition(name) is None]
    undefined += [name for name in API_SCHEMAS
                  if registry.FindAppliedAPIPrimDefinition(name) is None]
    if undefined:
        return (f"the usdFight schemas were registered after USD built its schema registry "
                f"(a stage was opened before 'import usdfight'), so {', '.join(undefined)} "
                f"have no definitions: {_fix_hint()}")
    return ""


def ensure_registered() -> None:
    """Raise :class:`SchemasNotRegistered` with the fix unless every usdFight schema is defined.

    Registers the plugin first if that has not happened yet (works only while no stage has
    been opened in this process).
    """
    global _verified
    if _verified:
        return
    from pxr import Plug

    if Plug.Registry().GetPluginWithName(PLUGIN_NAME) is None:
        register()
    problem = registration_problem()
    if problem:
        raise SchemasNotRegistered(problem)
    _verified = True


# --- generation (dev and tests; needs jinja2) -------------------------------------------

def _source_folder() -> Path:
    """The repository's ``schemas/usdFight`` source folder, or the installed copy."""
    checkout = Path(__file__).resolve().parent.parent.parent / "schemas" / PLUGIN_NAME
    return checkout if (checkout / "schema.usda").is_file() else plugin_folder()


def finish_plug_info(text: str) -> str:
    """Make usdGenSchema's ``plugInfo.json`` text loadable from its own folder.

    Drops the ``LibraryPath`` build placeholder (codeless: no library) and points ``Root``
    and ``ResourcePath`` at the folder itself, keeping the header comment lines.
    """
    header = "".join(line for line in text.splitlines(True) if line.lstrip().startswith("#"))
    body = "".join(line for line in text.splitlines(True) if not line.lstrip().startswith("#"))
    info = json.loads(body)
    for plugin in info.get("Plugins", []):
        if plugin.get("Name") == PLUGIN_NAME:
            plugin.pop("LibraryPath", None)
            plugin["Root"] = "."
            plugin["ResourcePath"] = "."
    return header + json.dumps(info, indent=4, sort_keys=True, separators=(", ", ": ")) + "\n"


def generate(destination: str | os.PathLike, source: str | os.PathLike | None = None) -> Path:
    """Regenerate ``generatedSchema.usda`` and ``plugInfo.json`` into ``destination``.

    Copies ``schema.usda`` (and the committed ``plugInfo.json``, whose hand edits
    usdGenSchema keeps) from ``source`` (default: the checkout's ``schemas/usdFight``), runs
    the usdGenSchema that usd-core ships with the current interpreter, and finishes the
    ``plugInfo.json`` with :func:`finish_plug_info`. Raises ``RuntimeError`` with
    usdGenSchema's output when it fails (for example without jinja2).
    """
    from pxr import Usd

    source = Path(source) if source is not None else _source_folder()
    destination = Path(destination)
    destination.mkdir(parents=True, exist_ok=True)
    if source.resolve() != destination.resolve():  # regenerating in place needs no copy
        shutil.copyfile(source / "schema.usda", destination / "schema.usda")
        if (source / "plugInfo.json").is_file():
            shutil.copyfile(source / "plugInfo.json", destination / "plugInfo.json")
    generator = Path(Usd.__file__).resolve().parent / "usdGenSchema.py"
    run = subprocess.run([sys.executable, str(generator), "schema.usda", "."], cwd=destination,
                         capture_output=True, text=True, check=False)
    if run.returncode != 0:
        raise RuntimeError(f"usdGenSchema failed in {destination}: "
                           f"{(run.stderr or run.stdout).strip().splitlines()[-1:]}")
    plug_info = destination / "plugInfo.json"
    plug_info.write_text(finish_plug_info(plug_info.read_text()))
    return destination
