"""Reading FightStyle prims into :class:`usdfight.records.Style` records.

Attribute names come from ``schemas/usdFight/schema.usda``. USD stores the weights as 32-bit
floats; each is turned back into the shortest decimal that round-trips that float
(``0.8``, not ``0.800000011920929``), and ``fight:desiredHeading`` goes from degrees in USD to
radians in the record.
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Usd

from usdfight.errors import MalformedStage
from usdfight.records import Style
from usdfight.usd.schemas import ensure_registered
from usdfight.usd.stage import number_value

STYLE_ATTRIBUTES = {
    "w_theta": "fight:wTheta",
    "w_r": "fight:wR",
    "r_d": "fight:preferredDistance",
    "w_orient": "fight:wOrient",
    "theta_d": "fight:desiredHeading",
    "w_l": "fight:wL",
    "wd_plus_short": "fight:wDamageGivenShort",
    "wd_plus_long": "fight:wDamageGivenLong",
    "wd_minus": "fight:wDamageReceived",
    "w_dur": "fight:wDuration",
    "w_rep": "fight:wRepeat",
    "depth": "fight:depth",
    "temperature": "fight:temperature",
    "reaction_time": "fight:reactionTime",
}
"""Style record field -> FightStyle attribute name."""

WEIGHT_FIELDS = ("w_theta", "w_r", "w_orient", "w_l", "wd_plus_short", "wd_plus_long",
                 "wd_minus", "w_dur", "w_rep")
"""Record fields that are weights of the objective (must not be negative)."""


def _decimal(value) -> float:
    """A 32-bit USD float as the shortest decimal Python float that round-trips it."""
    return float(str(np.float32(value)))


def read_style(prim: Usd.Prim) -> Style:
    """The :class:`Style` a FightStyle prim describes (composed values or schema fallbacks).

    Raises :class:`MalformedStage` naming the prim when it is not a FightStyle, and
    :class:`SchemasNotRegistered` when the schemas are unusable in this process.
    """
    ensure_registered()
    if not prim or not prim.IsA("FightStyle"):
        kind = prim.GetTypeName() if prim else "no prim"
        raise MalformedStage(f"{prim.GetPath() if prim else '?'}: is {kind or 'typeless'}, not a "
                             "FightStyle (point fight:style at a FightStyle prim)")
    values: dict = {}
    for field, attribute_name in STYLE_ATTRIBUTES.items():
        value = number_value(prim, attribute_name)
        if value is None:
            raise MalformedStage(f"{prim.GetPath()}: {attribute_name} has no value or fallback "
                                 "(register the usdFight schemas or author the attribute)")
        values[field] = int(value) if field == "depth" else _decimal(value)
    values["theta_d"] = math.radians(values["theta_d"])
    return Style(name=prim.GetName(), **values)


def read_styles(stage: Usd.Stage) -> dict[str, Style]:
    """Every FightStyle of the stage, keyed by prim path string, in traversal order."""
    ensure_registered()
    return {str(prim.GetPath()): read_style(prim)
            for prim in stage.Traverse() if prim.IsA("FightStyle")}
