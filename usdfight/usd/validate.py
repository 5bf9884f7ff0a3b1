"""Every problem of a fight stage, one :class:`Problem` each, with the prim path and the fix.

:func:`validate_stage` runs the usdFight checks (schemas registered, fighters bound to a
library and a style, relationships to existing prims, action frame ranges, tokens inside
``allowedTokens``, counters pairing attacks with defenses, non-negative weights, search
depth, shot settings, beats (:mod:`usdfight.usd.beats`), root-layer unit metadata, a
fighter's ``fight:character``: a prim with one Skeleton, a ``fight:characterJointMap``
naming joints that exist, every core joint matched) plus every error of ``pxr.UsdValidation``
(:func:`usd_validation_problems`, reused by the solver's output tests) on the composed
stage. :func:`validate_file` opens a file first; unreadable files raise
:class:`~usdfight.errors.UnreadableFile` for the caller to report (exit 2).
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import asdict, dataclass

from pxr import Sdf, Tf, Usd, UsdSkel, UsdValidation

from usdfight.errors import MalformedStage
from usdfight.records import ALL_LABELS, ATTACK_LABELS, DEFENSE_LABELS, LABELS_BY_KIND
from usdfight.usd.beats import beat_problems
from usdfight.usd.character import character_problems, library_skeleton
from usdfight.usd.schemas import API_SCHEMAS, TYPED_SCHEMAS, registration_problem
from usdfight.usd.stage import (
    missing_unit_metadata,
    number_value,
    open_stage,
    prims_of_type,
    quiet_usd_diagnostics,
    relationship_targets,
    tf_message,
)
from usdfight.usd.styles import STYLE_ATTRIBUTES, WEIGHT_FIELDS

log = logging.getLogger(__name__)

FIGHTER_API = "FightAvatarAPI"

_UNIT_FIXES = {
    "upAxis": 'upAxis = "Y" (or "Z")',
    "metersPerUnit": "metersPerUnit = 1 (or 0.01 for centimetres)",
    "timeCodesPerSecond": "timeCodesPerSecond = 60 (the capture rate, same in every sublayer)",
}
_UNIT_VALIDATION_ERRORS = {"MissingUpAxisMetadata": "upAxis",
                           "MissingMetersPerUnitMetadata": "metersPerUnit"}
"""UsdValidation errors that repeat a unit-metadata problem this module reports itself."""


@dataclass(frozen=True)
class Problem:
    """One problem of a stage: where, which check found it, and what is wrong plus the fix."""

    path: str
    """Prim (or property) path, ``/`` for the stage as a whole."""
    check: str
    """Short name of the check, e.g. ``missingTarget`` or ``usdValidation:MissingDefaultPrim``."""
    message: str
    """What is wrong and how to fix it, one line."""
    file: str = ""
    """The stage file, when known."""

    def line(self) -> str:
        """The problem as one line: ``file: path: message [check]``."""
        where = f"{self.file}: {self.path}" if self.file else self.path
        return f"{where}: {self.message} [{self.check}]"

    def as_dict(self) -> dict:
        """The problem as a JSON-ready dict."""
        return asdict(self)


def usd_validation_problems(stage: Usd.Stage) -> list[Problem]:
    """Every error (not warning) ``pxr.UsdValidation``'s registered validators find on ``stage``."""
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    try:
        with quiet_usd_diagnostics():
            errors = UsdValidation.ValidationContext(validators).Validate(stage)
    except Tf.ErrorException as exc:  # a validator that cannot read the layer (changed on disk)
        return [Problem("/", "usdValidation:failed", f"pxr.UsdValidation could not run "
                        f"({tf_message(exc)}); check the file is complete and readable")]
    problems = []
    for error in errors:
        if error.GetType() != UsdValidation.ValidationErrorType.Error:
            continue
        paths = []
        for site in error.GetSites():
            if site.IsProperty():
                paths.append(str(site.GetProperty().GetPath()))
            elif site.IsPrim():
                paths.append(str(site.GetPrim().GetPath()))
        message = " ".join(error.GetMessage().split())
        problems.append(Problem(path=", ".join(paths) or "/",
                                check=f"usdValidation:{error.GetName()}",
                                message=f"{message} (fix what the USD validator describes)"))
    return sorted(problems, key=lambda p: (p.path, p.check, p.message))


def _number(prim: Usd.Prim, name: str, problems: list[Problem]):
    """The attribute's number, or ``None`` after recording a wrongValueType problem."""
    try:
        return number_value(prim, name)
    except MalformedStage as exc:
        path, _, message = str(exc).partition(": ")
        problems.append(Problem(path, "wrongValueType", message))
        return None


def _fight_prims(stage: Usd.Stage, type_name: str) -> list[Usd.Prim]:
    """Defined prims of usdFight type ``type_name``."""
    return [prim for prim in stage.Traverse() if prim.GetTypeName() == type_name]


def _registration(stage: Usd.Stage) -> list[Problem]:
    """The schemas must be usable, and Fight* type names must be real schemas."""
    problems = []
    reason = registration_problem()
    if reason:
        problems.append(Problem("/", "schemasNotRegistered", reason))
    known = set(TYPED_SCHEMAS)
    for prim in stage.Traverse():
        type_name = prim.GetTypeName()
        if type_name.startswith("Fight") and type_name not in known:
            problems.append(Problem(str(prim.GetPath()), "unknownFightType",
                                    f"type {type_name} is not a usdFight schema (use one of "
                                    f"{', '.join(TYPED_SCHEMAS)})"))
        applied = prim.GetMetadata("apiSchemas")
        names = applied.GetAddedOrExplicitItems() if applied else []
        for name in names:
            if name.startswith("Fight") and name not in API_SCHEMAS:
                problems.append(Problem(str(prim.GetPath()), "unknownFightType",
                                        f"applied schema {name} is not a usdFight schema "
                                        f"(use {', '.join(API_SCHEMAS)})"))
    return problems


def _target_type_problem(stage: Usd.Stage, owner: Usd.Prim, relationship: str,
                         wanted: str) -> list[Problem]:
    """Targets of ``relationship`` that exist but are not ``wanted`` prims."""
    problems = []
    for target in relationship_targets(owner, relationship):
        prim = stage.GetPrimAtPath(target.GetPrimPath())
        if prim and prim.GetTypeName() != wanted:
            problems.append(Problem(str(owner.GetPath()), "wrongTargetType",
                                    f"{relationship} targets {target}, a "
                                    f"{prim.GetTypeName() or 'typeless prim'}, not a {wanted} "
                                    f"(retarget it to a {wanted})"))
    return problems


def _fighters(stage: Usd.Stage) -> list[Problem]:
    """Fighters need a library and a style of the right types, on a SkelRoot."""
    problems = []
    for prim in stage.Traverse():
        if not prim.HasAPI(FIGHTER_API):
            continue
        path = str(prim.GetPath())
        if not prim.IsA(UsdSkel.Root):
            problems.append(Problem(path, "fighterNotSkelRoot",
                                    f"{FIGHTER_API} is applied to a {prim.GetTypeName() or 'typeless'}"
                                    " prim (apply it to the fighter's SkelRoot)"))
        for relationship, wanted in (("fight:library", "FightMotionLibrary"),
                                     ("fight:style", "FightStyle")):
            if not relationship_targets(prim, relationship):
                problems.append(Problem(path, "fighterUnbound",
                                        f"fighter has no {relationship} (add a {relationship} "
                                        f"relationship to a {wanted} prim)"))
            problems += _target_type_problem(stage, prim, relationship, wanted)
        problems += _target_type_problem(stage, prim, "fight:reactionLibrary",
                                         "FightMotionLibrary")
        problems += [Problem(path, check, message) for check, message in
                     character_problems(stage, prim, library_skeleton(stage, prim))]
    return problems


def _missing_targets(stage: Usd.Stage) -> list[Problem]:
    """Every ``fight:`` relationship target must be a prim (or property) of the stage."""
    problems = []
    for prim in stage.Traverse():
        for relationship in prim.GetRelationships():
            name = relationship.GetName()
            if not name.startswith("fight:"):
                continue
            for target in relationship.GetTargets():
                target_prim = stage.GetPrimAtPath(target.GetPrimPath())
                exists = bool(target_prim) and (
                    not target.IsPropertyPath() or
                    bool(target_prim.GetProperty(target.name)))
                if not exists:
                    problems.append(Problem(str(prim.GetPath()), "missingTarget",
                                            f"{name} targets {target}, which does not exist "
                                            "(fix the path or add the prim)"))
    return problems


def _actions(stage: Usd.Stage) -> list[Problem]:
    """Actions end after they start, and their labels belong to their kind."""
    problems = []
    for prim in _fight_prims(stage, "FightAction"):
        path = str(prim.GetPath())
        start = _number(prim, "fight:startFrame", problems)
        end = _number(prim, "fight:endFrame", problems)
        if start is not None and end is not None and end <= start:
            problems.append(Problem(path, "emptyAction",
                                    f"fight:endFrame {end} is not after fight:startFrame {start} "
                                    "(set endFrame to the segment's last frame, > startFrame)"))
        kind = prim.GetAttribute("fight:kind").Get()
        label = prim.GetAttribute("fight:label").Get()
        if kind in LABELS_BY_KIND and label in ALL_LABELS and label not in LABELS_BY_KIND[kind]:
            problems.append(Problem(path, "labelKindMismatch",
                                    f"fight:label {label} is not a {kind} label (use one of "
                                    f"{', '.join(LABELS_BY_KIND[kind])}, or change fight:kind)"))
    return problems


def _tokens(stage: Usd.Stage) -> list[Problem]:
    """Token attributes of Fight prims hold one of their ``allowedTokens``."""
    problems = []
    for prim in stage.Traverse():
        if not (prim.GetTypeName().startswith("Fight") or prim.HasAPI(FIGHTER_API)):
            continue
        for attribute in prim.GetAttributes():
            if not attribute.GetName().startswith("fight:"):
                continue
            allowed = attribute.GetMetadata("allowedTokens")
            if not allowed or attribute.GetTypeName() != Sdf.ValueTypeNames.Token:
                continue
            value = attribute.Get()
            if value is not None and value not in allowed:
                problems.append(Problem(str(attribute.GetPath()), "tokenNotAllowed",
                                        f"{value!r} is not allowed (use one of "
                                        f"{', '.join(allowed)})"))
    return problems


def _counters(stage: Usd.Stage) -> list[Problem]:
    """Counter rows pair attacks with defenses, with a sane window and effectiveness."""
    problems = []
    for prim in _fight_prims(stage, "FightCounter"):
        path = str(prim.GetPath())
        for relationship, kind in (("fight:attacks", "attack"), ("fight:defenses", "defense")):
            for target in relationship_targets(prim, relationship):
                action = stage.GetPrimAtPath(target)
                if not action or action.GetTypeName() != "FightAction":
                    if action:
                        problems.append(Problem(path, "counterNotAction",
                                                f"{relationship} targets {target}, not a "
                                                "FightAction (target FightAction prims)"))
                    continue
                actual = action.GetAttribute("fight:kind").Get()
                if actual != kind:
                    problems.append(Problem(path, "counterKindMismatch",
                                            f"{relationship} targets {target}, whose "
                                            f"fight:kind is {actual}, not {kind} (counters "
                                            "pair attacks with defenses: retarget it)"))
        for attribute, labels, kind in (("fight:attackLabels", ATTACK_LABELS, "attack"),
                                        ("fight:defenseLabels", DEFENSE_LABELS, "defense")):
            for label in prim.GetAttribute(attribute).Get() or ():
                if label not in labels:
                    problems.append(Problem(path, "counterKindMismatch",
                                            f"{attribute} has {label}, not a {kind} label "
                                            f"(use {', '.join(labels)})"))
        window = prim.GetAttribute("fight:window").Get()
        if (window is not None and not isinstance(window, str) and len(window) == 2
                and window[0] > window[1]):
            problems.append(Problem(path, "counterWindow",
                                    f"fight:window ({window[0]:g}, {window[1]:g}) ends before it "
                                    "starts (author earliest, latest seconds)"))
        effectiveness = _number(prim, "fight:effectiveness", problems)
        if effectiveness is not None and not 0.0 <= effectiveness <= 1.0:
            problems.append(Problem(path, "counterEffectiveness",
                                    f"fight:effectiveness {effectiveness:g} is outside [0, 1] "
                                    "(1 removes all damage, 0 none)"))
    return problems


def _styles(stage: Usd.Stage) -> list[Problem]:
    """Style weights and temperature are not negative; depth is at least 1."""
    problems = []
    negatives = [STYLE_ATTRIBUTES[field] for field in WEIGHT_FIELDS] + ["fight:temperature",
                                                                       "fight:reactionTime"]
    for prim in _fight_prims(stage, "FightStyle"):
        path = str(prim.GetPath())
        for name in negatives:
            value = _number(prim, name, problems)
            if value is not None and not math.isfinite(value):
                problems.append(Problem(path, "notFinite",
                                        f"{name} is {value}, not a finite number (author a "
                                        "finite value, 0 switches a term off)"))
            if value is not None and value < 0:
                problems.append(Problem(path, "negativeWeight",
                                        f"{name} is {value:g}, negative (weights are >= 0; "
                                        "use 0 to switch a term off)"))
        depth = _number(prim, "fight:depth", problems)
        if depth is not None and depth < 1:
            problems.append(Problem(path, "depthTooSmall",
                                    f"fight:depth is {depth}, below 1 (search at least 1 ply; "
                                    "the presets use 3)"))
    return problems


def _shots(stage: Usd.Stage) -> list[Problem]:
    """Shots have a frame range, positive grouping settings and fighters with FightAvatarAPI."""
    problems = []
    for prim in _fight_prims(stage, "FightShot"):
        path = str(prim.GetPath())
        start = _number(prim, "fight:startFrame", problems)
        end = _number(prim, "fight:endFrame", problems)
        if start is not None and end is not None and end < start:
            problems.append(Problem(path, "emptyShot",
                                    f"fight:endFrame {end:g} is before fight:startFrame "
                                    f"{start:g} (set the last frame to solve, >= startFrame)"))
        for name in ("fight:groupingRadius", "fight:regroupInterval"):
            value = _number(prim, name, problems)
            if value is not None and not value > 0:
                problems.append(Problem(path, "shotSetting",
                                        f"{name} is {value:g}, not positive (use the fallback "
                                        "4 m and 2 s, or another positive value)"))
        workers = _number(prim, "fight:workers", problems)
        if workers is not None and workers < 0:
            problems.append(Problem(path, "shotSetting",
                                    f"fight:workers is {workers}, negative (0 uses every core)"))
        for target in relationship_targets(prim, "fight:fighters"):
            fighter = stage.GetPrimAtPath(target)
            if fighter and not fighter.HasAPI(FIGHTER_API):
                problems.append(Problem(path, "shotFighterNotAvatar",
                                        f"fight:fighters lists {target}, which lacks "
                                        f"{FIGHTER_API} (apply it, or drop the target)"))
    return problems


def _beats(stage: Usd.Stage) -> list[Problem]:
    """Beats name two fighters, a known event, a label the actor has, a frame in the shot
    (:func:`usdfight.usd.beats.beat_problems`)."""
    start = end = None
    shots = _fight_prims(stage, "FightShot")
    if shots:
        start = number_value(shots[0], "fight:startFrame")
        end = number_value(shots[0], "fight:endFrame")
    elif stage.HasAuthoredTimeCodeRange():
        start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    return [Problem(path, check, message)
            for path, check, message in beat_problems(stage, start, end)]


def _units(stage: Usd.Stage) -> list[Problem]:
    """The root layer authors upAxis, metersPerUnit and timeCodesPerSecond."""
    return [Problem("/", "missingUnits",
                    f"the root layer does not author {key} (add {_UNIT_FIXES[key]} to its "
                    "layer metadata)")
            for key in missing_unit_metadata(stage)]


def validate_stage(stage: Usd.Stage, file: str = "") -> list[Problem]:
    """Every problem of the composed ``stage``, sorted by prim path; ``file`` labels them."""
    problems = _registration(stage)
    if not problems or all(p.check != "schemasNotRegistered" for p in problems):
        for check in (_fighters, _missing_targets, _actions, _tokens, _counters, _styles,
                      _shots, _beats):
            problems += check(stage)
    unit_problems = _units(stage)
    missing = set(missing_unit_metadata(stage))
    problems += unit_problems
    problems += [p for p in usd_validation_problems(stage)
                 if _UNIT_VALIDATION_ERRORS.get(p.check.split(":", 1)[-1]) not in missing]
    problems = sorted(set(problems), key=lambda p: (p.path, p.check, p.message))
    return [Problem(p.path, p.check, p.message, file) for p in problems]


def validate_file(path: str | os.PathLike) -> list[Problem]:
    """Open ``path`` and return every problem; raises :class:`UnreadableFile` when it cannot.

    A stage that is a shot (it has a FightShot prim) is also read the way ``solve``
    reads it, so faults only solving would meet (placement, search depth, frame range,
    library takes) are reported before a farm spends time on them.
    """
    stage = open_stage(path, check_schemas=False)  # unregistered schemas are a reported problem
    problems = validate_stage(stage, file=str(path))
    registered = all(p.check != "schemasNotRegistered" for p in problems)
    if registered and prims_of_type(stage, "FightShot"):
        problems += _solve_reading_problems(path)
    elif not prims_of_type(stage, "FightMotionLibrary"):
        problems += _take_reading_problems(stage, path)
    return sorted(set(problems), key=lambda p: (p.path, p.check, p.message))


def _take_reading_problems(stage: Usd.Stage, path: str | os.PathLike) -> list[Problem]:
    """What ``usdfight ingest`` would refuse in each SkelAnimation of a take file."""
    from usdfight.errors import BadInput
    from usdfight.usd.skel import read_animation

    problems = []
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Animation):
            try:
                read_animation(path, str(prim.GetPath()))
            except BadInput as exc:
                message = str(exc).removeprefix(f"{path}: ")
                problems.append(Problem(str(prim.GetPath()), "takeReading", message, str(path)))
    return problems


def _solve_reading_problems(path: str | os.PathLike) -> list[Problem]:
    """What ``usdfight solve`` would refuse while reading the shot at ``path``."""
    from usdfight.errors import BadInput
    from usdfight.usd.shot import read_shot

    try:
        read_shot(path)
    except BadInput as exc:
        message = str(exc)
        message = message.removeprefix(f"{path}: ")
        first = message.split(None, 1)[0] if message.strip() else ""
        prim = first.rstrip(":").split(".", 1)[0] if first.startswith("/") else "/"
        if first.endswith(":"):
            message = message[len(first):].lstrip()
        return [Problem(prim, "solveReading", message, str(path))]
    return []
