"""Production characters on stages (issue 17): the solved fighter carries the character's
Skeleton, skinned meshes and animation; validation, flattening and BVH export with them."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

from usdfight import api
from usdfight.usd.character import read_character
from usdfight.usd.validate import usd_validation_problems, validate_file, validate_stage

REPO = Path(__file__).resolve().parents[1]
SHOT = REPO / "stages" / "demo" / "characters.usda"


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """The character demo solved for one second without physics."""
    out = tmp_path_factory.mktemp("characters") / "characters_solved.usda"
    api.solve_shot(SHOT, out, frames="1:61", physics=False)
    return out


def _skin(stage: Usd.Stage, fighter: str, time_code: float) -> dict[str, np.ndarray]:
    """Skinned points of every mesh bound under ``fighter``, by mesh name (skeleton space)."""
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath(fighter))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    out = {}
    for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
        query = cache.GetSkelQuery(binding.GetSkeleton())
        transforms = query.ComputeSkinningTransforms(Usd.TimeCode(time_code))
        for target in binding.GetSkinningTargets():
            points = UsdGeom.Mesh(target.GetPrim()).GetPointsAttr().Get()
            assert target.ComputeSkinnedPoints(transforms, points, Usd.TimeCode(time_code))
            out[target.GetPrim().GetName()] = np.array(points)
    return out


def test_solved_fighters_carry_the_characters_skeleton_meshes_and_animation(solved):
    stage = Usd.Stage.Open(str(solved))
    assert usd_validation_problems(stage) == []
    for fighter, character in (("/Shot/Red", "/Shot/Characters/Brawler"),
                               ("/Shot/Blue", "/Shot/Characters/Scrapper")):
        skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath(f"{fighter}/FightCharacter/Skeleton"))
        source = UsdSkel.Skeleton(stage.GetPrimAtPath(f"{character}/Skeleton"))
        assert list(skeleton.GetJointsAttr().Get()) == list(source.GetJointsAttr().Get())
        animation = UsdSkel.BindingAPI(skeleton.GetPrim()).GetAnimationSourceRel().GetTargets()
        animation = UsdSkel.Animation(stage.GetPrimAtPath(animation[0]))
        assert list(animation.GetJointsAttr().Get()) == list(source.GetJointsAttr().Get())
        proxy = UsdGeom.Imageable(stage.GetPrimAtPath(f"{fighter}/FightProxy"))
        assert proxy.ComputePurpose() == UsdGeom.Tokens.proxy
        body = UsdGeom.Imageable(stage.GetPrimAtPath(f"{fighter}/FightCharacter/Body"))
        assert body.ComputeVisibility() == UsdGeom.Tokens.inherited


def test_skinned_points_move_with_the_skeleton_through_usdskel_cache(solved):
    stage = Usd.Stage.Open(str(solved))
    rest = np.array(UsdGeom.Mesh(stage.GetPrimAtPath("/Shot/Red/FightCharacter/Body"))
                    .GetPointsAttr().Get())
    early, late = _skin(stage, "/Shot/Red", 1), _skin(stage, "/Shot/Red", 61)
    assert set(early) == {"Body", "FightProxy"}
    assert np.abs(early["Body"] - rest).max() > 0.05
    assert np.abs(late["Body"] - early["Body"]).max() > 0.05
    # Points bound to the head move rigidly with the head joint.
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/Shot/Red")), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(
        stage.GetPrimAtPath("/Shot/Red/FightCharacter/Skeleton")))
    order = [str(t).rsplit("/", 1)[-1] for t in query.GetJointOrder()]
    head = order.index("mixamorig_Head")
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath("/Shot/Red/FightCharacter/Body"))
    indices = np.array(binding.GetJointIndicesPrimvar().Get()).reshape(-1, 2)
    weights = np.array(binding.GetJointWeightsPrimvar().Get()).reshape(-1, 2)
    on_head = (indices[:, 0] == head) & (weights[:, 0] > 0.999)
    assert on_head.sum() > 10
    heads = []
    for time_code in (1, 61):
        world = np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(time_code)))[head]
        heads.append(world[3, :3])
    spread = [np.linalg.norm(points[on_head] - centre, axis=-1)
              for points, centre in ((early["Body"], heads[0]), (late["Body"], heads[1]))]
    np.testing.assert_allclose(spread[0], spread[1], atol=1e-4)


def test_a_flattened_file_with_a_character_validates_on_its_own(solved, tmp_path):
    flat = tmp_path / "flat.usda"
    api.export(solved, flatten=flat)
    alone = tmp_path / "alone" / "flat.usda"
    alone.parent.mkdir()
    shutil.move(flat, alone)
    stage = Usd.Stage.Open(str(alone))
    assert validate_stage(stage) == []
    assert stage.GetPrimAtPath("/Shot/Red/FightCharacter/Body").IsA(UsdGeom.Mesh)
    assert _skin(stage, "/Shot/Red", 30)["Body"].shape[0] > 100


def test_bvh_export_uses_the_characters_joint_names(solved, tmp_path):
    files = api.export(solved, bvh=tmp_path / "bvh")
    text = {path.name: path.read_text() for path in files}
    red = next(body for name, body in text.items() if "Red" in name)
    blue = next(body for name, body in text.items() if "Blue" in name)
    assert "ROOT mixamorig_Hips" in red and "JOINT mixamorig_LeftHandIndex1" in red
    assert "ROOT root" in blue and "JOINT lowerarm_l" in blue


def test_the_solved_shot_reads_back_with_the_characters_joints(solved):
    from usdfight.usd.solved import read_solved

    shot = read_solved(solved)
    red = next(f for f in shot.fighters if f.path == "/Shot/Red")
    assert red.joint_tokens[0] == "mixamorig_Hips"
    assert red.gpos.shape[1] == 31
    assert 1.7 < red.gpos[0, :, 1].max() < 2.0  # the 1.9 m brawler's head


def _shot_text(character_line: str, joint_map: str = "") -> str:
    text = SHOT.read_text()
    text = text.replace("rel fight:character = </Shot/Characters/Brawler>", character_line)
    if joint_map:
        text = text.replace("rel fight:library = </Shot/Libraries/Energetic>",
                            "rel fight:library = </Shot/Libraries/Energetic>\n        "
                            f"uniform string[] fight:characterJointMap = {joint_map}")
    return text


@pytest.mark.parametrize(("character_line", "joint_map", "check"), [
    ("rel fight:character = </Shot/Settings>", "", "characterWithoutSkeleton"),
    ("rel fight:character = </Shot/Characters/Brawler>", '["Hips=mixamorig_Tail"]',
     "characterJointMap"),
    ("rel fight:character = </Shot/Characters/Brawler>", '["Nope=mixamorig_Hips"]',
     "characterJointMap"),
    ("rel fight:character = </Shot/Characters/Brawler>",
     '["LeftHand=", "LeftForeArm=", "LeftArm="]', "characterJointsUnmatched"),
])
def test_validate_reports_character_problems(tmp_path, character_line, joint_map, check):
    shot = tmp_path / "stages" / "demo" / "bad.usda"
    shutil.copytree(REPO / "stages", tmp_path / "stages",
                    ignore=shutil.ignore_patterns("crowd", "scenarios"))
    shot.write_text(_shot_text(character_line, joint_map))
    problems = validate_file(shot)
    assert any(p.check == check and p.path == "/Shot/Red" for p in problems), problems


def test_read_character_gives_rest_pose_and_meshes():
    stage = Usd.Stage.Open(str(SHOT))
    character = read_character(stage, "/Shot/Characters/Scrapper", "Y", 1.0)
    assert character.tokens[0] == "root"
    assert character.meshes == ("/Shot/Characters/Scrapper/Body",)
    from usdfight.motion.retarget import rest_world
    from usdfight.synth.character import character_skeleton

    rig = character_skeleton("unreal", 1.6, "T", 0.97)
    np.testing.assert_allclose(rest_world(character.skeleton, character.rest_lrot)[1],
                               rest_world(rig.skeleton, rig.rest_lrot)[1], atol=1e-6)


def test_inspect_prints_the_joint_map_the_unused_and_the_resting_joints():
    from usdfight.usd.inspect import summary_lines

    summary = api.inspect_stage(SHOT)
    red = next(f for f in summary["fighters"] if f["path"] == "/Shot/Red")
    assert "LeftForeArm -> mixamorig_LeftForeArm" in red["characterMatch"]["pairs"]
    assert "mixamorig_LeftHandThumb1" in red["characterMatch"]["atRest"]
    text = "\n".join(summary_lines(summary))
    assert "character joints following the hips: root" in text


def test_a_y_up_metre_character_in_a_z_up_centimetre_film_shot(tmp_path):
    """The character prim turns and scales the asset; body and proxy skin in place."""
    stages = tmp_path / "stages"
    shutil.copytree(REPO / "stages", stages, ignore=shutil.ignore_patterns("crowd", "scenarios"))
    text = (stages / "demo" / "film_zup_cm_24fps.usda").read_text()
    text = text.replace('    def SkelRoot "Blue" (', '''    def Scope "Characters"
    {
        token visibility = "invisible"

        def "Scrapper" (
            prepend references = @../characters/scrapper.usda@
        )
        {
            float3 xformOp:rotateXYZ = (90, 0, 0)
            float3 xformOp:scale = (100, 100, 100)
            uniform token[] xformOpOrder = ["xformOp:rotateXYZ", "xformOp:scale"]
        }
    }

    def SkelRoot "Blue" (''', 1)
    text = text.replace("rel fight:library = </Shot/Libraries/Tired>",
                        "rel fight:character = </Shot/Characters/Scrapper>\n"
                        "        rel fight:library = </Shot/Libraries/Tired>")
    shot = stages / "demo" / "film_character.usda"
    shot.write_text(text)
    out = tmp_path / "out" / "solved.usda"
    api.solve_shot(shot, out, frames="1001:1024", physics=False)
    stage = Usd.Stage.Open(str(out))
    assert validate_stage(stage) == []
    skeleton = stage.GetPrimAtPath("/Shot/Blue/FightCharacter/Skeleton")
    to_world = np.array(UsdGeom.Xformable(skeleton).ComputeLocalToWorldTransform(1020))
    extents = {}
    for name, points in _skin(stage, "/Shot/Blue", 1020).items():
        world = np.c_[points, np.ones(len(points))] @ to_world
        extents[name] = (world[:, :3].min(axis=0), world[:, :3].max(axis=0))
    assert 150.0 < extents["Body"][1][2] < 175.0  # centimetres, Z up: a 1.6 m character
    for body, proxy in zip(extents["Body"], extents["FightProxy"]):
        np.testing.assert_allclose(body, proxy, atol=8.0)


def test_committed_sample_characters_are_what_their_script_makes():
    import subprocess
    import sys

    run = subprocess.run([sys.executable, str(REPO / "stages" / "characters" /
                                              "make_characters.py"), "--check"],
                         capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stdout + run.stderr
    for name in ("brawler", "scrapper"):
        assert (REPO / "stages" / "characters" / f"{name}.usda").stat().st_size < 2_000_000
