"""validate reports each problem of a crafted stage with its prim path, and nothing on clean
stages."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from pxr import Usd

import usdfight  # noqa: F401 - registers the schemas
from usdfight.errors import UnreadableFile
from usdfight.usd.validate import usd_validation_problems, validate_file, validate_stage

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data"

# crafted stage -> (check, prim path the message must name, words of the message)
CRAFTED = {
    "validate_fighter_without_library.usda": ("fighterUnbound", "/World/Red", "fight:library"),
    "validate_fighter_without_style.usda": ("fighterUnbound", "/World/Red", "fight:style"),
    "validate_missing_target.usda": ("missingTarget", "/World/Red", "/World/Nobody"),
    "validate_action_ends_before_start.usda": ("emptyAction", "/World/Library/a0000",
                                               "not after"),
    "validate_token_not_allowed.usda": ("tokenNotAllowed", "/World/Library/a0000", "'punch'"),
    "validate_counter_kind_mismatch.usda": ("counterKindMismatch", "/World/Library/c000",
                                            "/World/Library/a0000"),
    "validate_negative_weight.usda": ("negativeWeight", "/World/Boxer",
                                      "fight:wDamageReceived"),
    "validate_depth_below_one.usda": ("depthTooSmall", "/World/Boxer", "fight:depth"),
    "validate_missing_units.usda": ("missingUnits", "/", "metersPerUnit"),
    "validate_usd_validation_error.usda": ("usdValidation:MissingDefaultPrim", "/",
                                           "defaultPrim"),
    "validate_missing_sublayer.usda": ("usdValidation:CompositionError", "/",
                                       "validate_missing_sublayer_not_here.usda"),
}


@pytest.mark.parametrize("name", sorted(CRAFTED))
def test_crafted_stage_problem_is_reported_with_its_prim_path(name):
    check, path, words = CRAFTED[name]
    problems = validate_file(DATA / name)
    found = [p for p in problems if p.check == check]
    assert found, [p.line() for p in problems]
    line = found[0].line()
    assert f": {path}" in line and words in line
    assert "\n" not in line and "(" in line, "one line, with the fix in parentheses"
    assert found[0].file == str(DATA / name)


def test_missing_units_names_every_missing_key_once():
    problems = validate_file(DATA / "validate_missing_units.usda")
    messages = " ".join(p.message for p in problems)
    for key in ("upAxis", "metersPerUnit", "timeCodesPerSecond"):
        assert key in messages
    assert not [p for p in problems if p.check.startswith("usdValidation:Missing")
                and ("UpAxis" in p.check or "MetersPerUnit" in p.check)], "no duplicates"


def test_counter_reports_both_the_non_attack_and_the_non_defense():
    problems = validate_file(DATA / "validate_counter_kind_mismatch.usda")
    messages = [p.message for p in problems if p.check == "counterKindMismatch"]
    assert any("fight:attacks" in m and "transition" in m for m in messages)
    assert any("fight:defenses" in m and "idle" in m for m in messages)


@pytest.mark.parametrize("stage", ["tests/data/fight_clean.usda", "stages/styles.usda"])
def test_clean_stages_have_no_problems(stage):
    assert [p.line() for p in validate_file(REPO / stage)] == []


def test_usd_validation_problems_reports_errors_with_the_validator_name():
    stage = Usd.Stage.CreateInMemory()
    stage.DefinePrim("/World", "Xform")
    checks = {p.check for p in usd_validation_problems(stage)}
    assert {"usdValidation:MissingDefaultPrim", "usdValidation:MissingUpAxisMetadata",
            "usdValidation:MissingMetersPerUnitMetadata"} <= checks


def test_label_that_does_not_match_its_kind_is_reported():
    stage = Usd.Stage.Open(str(DATA / "fight_clean.usda"))
    stage.GetPrimAtPath("/World/Library/a0000").GetAttribute("fight:label").Set("block")
    problems = validate_stage(stage)
    assert [p.path for p in problems if p.check == "labelKindMismatch"] == [
        "/World/Library/a0000"]


def test_fighter_api_on_a_non_skelroot_and_wrong_target_types_are_reported():
    stage = Usd.Stage.Open(str(DATA / "fight_clean.usda"))
    stage.GetPrimAtPath("/World/Red").GetRelationship("fight:style").SetTargets(
        ["/World/Library"])
    plain = stage.DefinePrim("/World/Green", "Xform")
    plain.AddAppliedSchema("FightAvatarAPI")
    problems = validate_stage(stage)
    checks = {(p.check, p.path) for p in problems}
    assert ("wrongTargetType", "/World/Red") in checks
    assert ("fighterNotSkelRoot", "/World/Green") in checks


def test_unreadable_file_raises_a_one_line_error_naming_it():
    with pytest.raises(UnreadableFile) as caught:
        validate_file(DATA / "garbage.usda")
    message = str(caught.value)
    assert "garbage.usda" in message and "\n" not in message
    with pytest.raises(UnreadableFile, match="no such file"):
        validate_file(DATA / "does_not_exist.usda")


def test_schemas_not_registered_is_a_reported_problem():
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    env["PYTHONPATH"] = str(REPO)
    code = ("from pxr import Usd\n"
            "Usd.Stage.CreateInMemory().DefinePrim('/X', 'Xform')\n"
            "import usdfight\n"
            "from usdfight.usd.validate import validate_file\n"
            f"for p in validate_file({str(DATA / 'fight_clean.usda')!r}):\n"
            "    print(p.check, p.path)\n")
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    assert "schemasNotRegistered /" in run.stdout.splitlines()


def test_shot_with_reversed_range_and_a_non_fighter_is_reported():
    stage = Usd.Stage.Open(str(DATA / "fight_clean.usda"))
    shot = stage.DefinePrim("/World/Shot", "FightShot")
    shot.GetAttribute("fight:startFrame").Set(100.0)
    shot.GetAttribute("fight:endFrame").Set(50.0)
    shot.GetAttribute("fight:groupingRadius").Set(0.0)
    shot.CreateRelationship("fight:fighters").SetTargets(["/World/Red", "/World/Boxer"])
    problems = [p for p in validate_stage(stage) if p.path == "/World/Shot"]
    checks = sorted(p.check for p in problems)
    assert checks == ["emptyShot", "shotFighterNotAvatar", "shotSetting"]
    assert any("/World/Boxer" in p.message for p in problems)
