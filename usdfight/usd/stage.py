"""Opening stages safely and reading the small facts every stage reader needs.

:func:`open_stage` turns a missing, unreadable or garbage file into a one-line
:class:`~usdfight.errors.UnreadableFile` (USD's Tf error text condensed, no traceback) and
checks the usdFight schemas are registered first; USD's composition warnings go to the
debug log, not the terminal (:func:`quiet_usd_diagnostics`). The other helpers read stage units, find
prims by schema and follow relationships, so readers elsewhere in :mod:`usdfight.usd` need
not repeat them.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from pxr import Sdf, Tf, Usd, UsdGeom

from usdfight.errors import MalformedStage, UnreadableFile
from usdfight.usd.schemas import ensure_registered

log = logging.getLogger(__name__)

UNIT_METADATA = ("upAxis", "metersPerUnit", "timeCodesPerSecond")
"""Root-layer metadata every fight stage must author."""


def tf_message(error: BaseException) -> str:
    """The first reason of a Tf error (USD's own words, often with file:line), on one line."""
    reasons = []
    for chunk in str(error).split("Error in '")[1:]:
        _, sep, reason = chunk.partition(" : '")
        if sep:
            reasons.append(" ".join(reason.strip().rstrip("'").split()))
    if reasons:
        return reasons[0]
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[-1] if lines else type(error).__name__


@contextlib.contextmanager
def quiet_usd_diagnostics() -> Iterator[list[str]]:
    """Capture what USD prints to stderr (Tf warnings) into a list instead of the terminal.

    USD's C++ diagnostics bypass Python's ``sys.stderr``, so the process-level stderr file
    descriptor is redirected to a temporary file while the block runs; the captured lines
    are appended to the yielded list and logged at debug level (``--debug`` shows them).
    """
    captured: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.extend(line for line in sink.read().decode("utf-8", "replace").splitlines()
                            if line.strip())
            for line in captured:
                log.debug("usd: %s", line)


def open_stage(path: str | os.PathLike, load_payloads: bool = True,
               check_schemas: bool = True) -> Usd.Stage:
    """Open the composed stage at ``path`` (schemas checked first unless ``check_schemas``
    is false, for callers such as ``validate`` that report that problem themselves).

    Raises :class:`SchemasNotRegistered` when the usdFight schemas are not usable and
    :class:`UnreadableFile` (one line naming the file) when the file is missing, unreadable
    or not a USD layer.
    """
    if check_schemas:
        ensure_registered()
    path = Path(path)
    if not path.exists():
        raise UnreadableFile(f"{path}: no such file (check the path)")
    if path.is_dir():
        raise UnreadableFile(f"{path}: is a folder, not a USD file (give a .usda/.usdc/.usd path)")
    if not os.access(path, os.R_OK):
        raise UnreadableFile(f"{path}: not readable (check its permissions)")
    load = Usd.Stage.LoadAll if load_payloads else Usd.Stage.LoadNone
    try:
        with quiet_usd_diagnostics():
            stage = Usd.Stage.Open(str(path), load)
    except Tf.ErrorException as exc:
        raise UnreadableFile(f"{path}: not a readable USD stage ({tf_message(exc)}); "
                             "check the file is USD and not truncated") from None
    if stage is None:
        raise UnreadableFile(f"{path}: USD could not open it (check the file is USD)")
    return stage


def stage_units(stage: Usd.Stage) -> tuple[str, float, float]:
    """``(up_axis, metres_per_unit, time_codes_per_second)`` of the composed stage.

    Unauthored values come back as USD's fallbacks (``"Y"``, ``0.01``, ``24``); see
    :func:`missing_unit_metadata` to tell them apart.
    """
    return (str(UsdGeom.GetStageUpAxis(stage)), float(UsdGeom.GetStageMetersPerUnit(stage)),
            float(stage.GetTimeCodesPerSecond()))


def missing_unit_metadata(stage: Usd.Stage) -> list[str]:
    """Which of :data:`UNIT_METADATA` the stage's root layer does not author."""
    root = stage.GetRootLayer().pseudoRoot
    return [key for key in UNIT_METADATA if not root.HasInfo(key)]


def prims_of_type(stage: Usd.Stage, type_name: str) -> list[Usd.Prim]:
    """Every active, defined prim whose schema type is (or derives from) ``type_name``."""
    schema_type = Usd.SchemaRegistry.GetTypeFromName(f"UsdFight{type_name}")
    if schema_type == Tf.Type.Unknown:
        schema_type = Usd.SchemaRegistry.GetTypeFromName(type_name)
    return [prim for prim in stage.Traverse() if prim.IsA(schema_type)]


def prims_with_api(stage: Usd.Stage, api_name: str) -> list[Usd.Prim]:
    """Every active, defined prim that has the applied API schema ``api_name``."""
    return [prim for prim in stage.Traverse() if prim.HasAPI(api_name)]


def relationship_targets(prim: Usd.Prim, name: str) -> list[Sdf.Path]:
    """The forwarded targets of relationship ``name`` on ``prim`` (empty when unauthored)."""
    relationship = prim.GetRelationship(name)
    if not relationship:
        return []
    try:
        return list(relationship.GetForwardedTargets())
    except Tf.ErrorException as exc:
        # Composition can disagree with the schema (a layer authoring the name as an attribute).
        raise MalformedStage(f"{prim.GetPath()}.{name}: cannot read its targets "
                             f"({tf_message(exc)}); author it as a relationship "
                             f"('rel {name} = </Target>')") from None


def attribute_value(prim: Usd.Prim, name: str, default=None):
    """The composed value (or schema fallback) of attribute ``name``; ``default`` if none."""
    attribute = prim.GetAttribute(name)
    if not attribute:
        return default
    value = attribute.Get()
    return default if value is None else value


def number_value(prim: Usd.Prim, name: str, default=None):
    """The composed int or float of attribute ``name`` (or its schema fallback); ``default``
    when it has none. Raises :class:`MalformedStage` naming the property when the strongest
    opinion holds another type (a ``string fight:depth = "deep"``), so readers never turn a
    wrongly typed value into a traceback."""
    attribute = prim.GetAttribute(name)
    value = attribute.Get() if attribute else None
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        stack = attribute.GetPropertyStack(Usd.TimeCode.Default())
        authored = f" (authored as {stack[0].typeName})" if stack else ""
        wanted = "a number"
        definition = prim.GetPrimDefinition().GetSchemaAttributeSpec(name)
        if definition:
            wanted = f"{definition.typeName}, as the schema declares"
        raise MalformedStage(f"{attribute.GetPath()}: holds {value!r}{authored}, not a number; "
                             f"author it as {wanted}")
    return value
