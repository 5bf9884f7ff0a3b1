"""stages/styles.usda holds the six Table 1 presets with the paper's values, all authored
explicitly, and read_style turns FightStyle prims into Style records."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pxr import Sdf, Usd

import usdfight  # noqa: F401 - registers the schemas
from usdfight.errors import MalformedStage
from usdfight.records import Style
from usdfight.usd.stage import open_stage, stage_units
from usdfight.usd.styles import STYLE_ATTRIBUTES, read_style, read_styles

STYLES = Path(__file__).resolve().parents[1] / "stages" / "styles.usda"

# Table 1 of the paper: (r_d, w_l, w_D+ short, w_D+ long, w_D-); w_theta = w_r = 10 for all.
TABLE_1 = {
    "GeneralBoxer": (0.8, 0.0, 1e5, 1e5, 1e5),
    "PathFollower": (0.8, 10.0, 1e5, 1e5, 1e5),
    "Infighter": (0.5, 0.0, 1e5, 1e1, 1e5),
    "Outboxer": (2.0, 0.0, 1e1, 1e5, 1e5),
    "Chaser": (0.1, 0.0, 1e5, 1e5, 0.0),
    "Runaway": (3.0, 0.0, 0.0, 0.0, 1e5),
}


@pytest.fixture(scope="module")
def styles() -> dict[str, Style]:
    return read_styles(open_stage(STYLES))


def test_styles_stage_holds_exactly_the_six_presets_in_paper_order(styles):
    assert list(styles) == [f"/Styles/{name}" for name in TABLE_1]


@pytest.mark.parametrize("name", list(TABLE_1))
def test_preset_values_are_table_1(styles, name):
    style = styles[f"/Styles/{name}"]
    r_d, w_l, wd_short, wd_long, wd_minus = TABLE_1[name]
    assert (style.w_theta, style.w_r) == (10.0, 10.0)
    assert style.r_d == r_d
    assert style.w_l == w_l
    assert (style.wd_plus_short, style.wd_plus_long, style.wd_minus) == (wd_short, wd_long,
                                                                          wd_minus)
    assert (style.w_orient, style.theta_d, style.temperature) == (0.0, 0.0, 0.0)
    assert (style.w_dur, style.w_rep, style.depth) == (1.0, 1.0, 3)


def test_every_style_value_is_authored_for_dccs_without_the_plugin():
    layer = Sdf.Layer.FindOrOpen(str(STYLES))
    for name in TABLE_1:
        spec = layer.GetPrimAtPath(f"/Styles/{name}")
        assert spec.typeName == "FightStyle"
        authored = set(spec.attributes.keys())
        assert set(STYLE_ATTRIBUTES.values()) <= authored, name


def test_styles_stage_authors_units_and_default_prim():
    layer = Sdf.Layer.FindOrOpen(str(STYLES))
    root = layer.pseudoRoot
    for key in ("upAxis", "metersPerUnit", "timeCodesPerSecond"):
        assert root.HasInfo(key), key
    assert layer.defaultPrim == "Styles"
    assert stage_units(open_stage(STYLES)) == ("Y", 1.0, 60.0)


def test_read_style_converts_heading_degrees_to_radians_and_keeps_overrides():
    stage = Usd.Stage.CreateInMemory()
    prim = stage.DefinePrim("/Custom", "FightStyle")
    prim.GetAttribute("fight:desiredHeading").Set(90.0)
    prim.GetAttribute("fight:preferredDistance").Set(1.25)
    prim.GetAttribute("fight:depth").Set(5)
    style = read_style(prim)
    assert style.name == "Custom"
    assert style.theta_d == pytest.approx(math.pi / 2)
    assert (style.r_d, style.depth) == (1.25, 5)
    assert style.w_r == 10.0, "unauthored values come from the schema fallbacks"


def test_read_style_refuses_a_prim_that_is_not_a_style():
    stage = Usd.Stage.CreateInMemory()
    prim = stage.DefinePrim("/NotAStyle", "Xform")
    with pytest.raises(MalformedStage, match="/NotAStyle"):
        read_style(prim)
