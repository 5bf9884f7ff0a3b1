"""usdfight.usd.stage: opening stages with one-line errors, units, and small prim helpers."""

from __future__ import annotations

from pathlib import Path

import pytest
from pxr import Sdf, Usd, UsdGeom

import usdfight  # noqa: F401 - registers the schemas
from usdfight.errors import UnreadableFile
from usdfight.usd.stage import (
    attribute_value,
    missing_unit_metadata,
    open_stage,
    prims_of_type,
    prims_with_api,
    quiet_usd_diagnostics,
    relationship_targets,
    stage_units,
)

DATA = Path(__file__).resolve().parent / "data"


def test_open_stage_maps_missing_folder_and_garbage_to_one_line_errors(tmp_path):
    for path, words in ((tmp_path / "absent.usda", "no such file"),
                        (tmp_path, "is a folder"),
                        (DATA / "garbage.usda", "garbage.usda:3")):
        with pytest.raises(UnreadableFile) as caught:
            open_stage(path)
        assert words in str(caught.value) and "\n" not in str(caught.value)


def test_stage_units_honour_a_z_up_centimetre_24_fps_stage(tmp_path):
    stage = Usd.Stage.CreateNew(str(tmp_path / "film.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    stage.SetTimeCodesPerSecond(24)
    stage.GetRootLayer().Save()
    reopened = open_stage(tmp_path / "film.usda")
    assert stage_units(reopened) == ("Z", 0.01, 24.0)
    assert missing_unit_metadata(reopened) == []


def test_missing_unit_metadata_lists_unauthored_keys():
    stage = Usd.Stage.CreateInMemory()
    stage.SetTimeCodesPerSecond(60)
    assert missing_unit_metadata(stage) == ["upAxis", "metersPerUnit"]


def test_prim_helpers_find_fight_prims_and_follow_relationships():
    stage = open_stage(DATA / "fight_clean.usda")
    assert [p.GetName() for p in prims_of_type(stage, "FightPoseNode")] == ["n000", "n001",
                                                                            "n002"]
    assert [p.GetName() for p in prims_with_api(stage, "FightAvatarAPI")] == ["Red", "Blue"]
    red = stage.GetPrimAtPath("/World/Red")
    assert relationship_targets(red, "fight:library") == [Sdf.Path("/World/Library")]
    assert relationship_targets(red, "fight:noSuchRelationship") == []
    assert attribute_value(red, "fight:team") == "red"
    assert attribute_value(red, "fight:noSuchAttribute", 7) == 7


def test_quiet_usd_diagnostics_captures_usd_warnings():
    with quiet_usd_diagnostics() as captured:
        layer = Sdf.Layer.CreateAnonymous()
        layer.subLayerPaths.append("/nonexistent/sublayer_for_the_test.usda")
        Usd.Stage.Open(layer)
    assert any("sublayer_for_the_test.usda" in line for line in captured)
