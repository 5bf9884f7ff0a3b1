"""``usdfight ingest`` end to end: readers, the library layer, composition, bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usdfight.cli import main
from usdfight.motion.bvh import write_bvh

synth = pytest.importorskip("usdfight.synth")


@pytest.fixture(scope="module")
def take_bvh(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("takes")
    clip, _ = synth.generate_take("energetic", 25.0, 5)
    path = folder / "energetic_25s.bvh"
    write_bvh(path, clip)
    return path


@pytest.fixture(scope="module")
def library_usdc(take_bvh, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lib") / "energetic.usdc"
    assert main(["ingest", str(take_bvh), "--performer", "energetic", "--style-tag",
                 "energetic", "-o", str(out), "--quiet"]) == 0
    return out


def _read(path):
    from usdfight.usd.library_io import read_library
    from usdfight.usd.stage import open_stage

    return read_library(open_stage(path))


def test_ingest_writes_a_library_that_reads_back_whole(library_usdc, take_bvh):
    from usdfight.motion.bvh import read_bvh

    library = _read(library_usdc)
    assert library.performer == "energetic" and library.style_tags == ("energetic",)
    assert len(library.actions) > 20 and library.nodes and library.counters
    take = read_bvh(take_bvh)
    assert library.takes[0].frame_count == take.frame_count
    error = np.abs(library.takes[0].global_transforms()[1] - take.global_transforms()[1]).max()
    assert error < 1e-4
    kinds = {a.kind for a in library.actions}
    assert {"attack", "defense"} <= kinds
    for action in library.actions:
        assert 0 <= action.start_node < len(library.nodes)
        assert 0 <= action.end_node < len(library.nodes)


def test_same_take_gives_byte_identical_library(library_usdc, take_bvh, tmp_path):
    again = tmp_path / "again.usdc"
    assert main(["ingest", str(take_bvh), "--performer", "energetic", "--style-tag",
                 "energetic", "-o", str(again), "--quiet"]) == 0
    assert again.read_bytes() == library_usdc.read_bytes()


def test_text_library_on_request(take_bvh, tmp_path):
    out = tmp_path / "lib.usda"
    assert main(["ingest", str(take_bvh), "--performer", "p", "-o", str(out), "--quiet"]) == 0
    assert out.read_text().startswith("#usda 1.0")


def test_usd_take_ingests_like_its_bvh(take_bvh, tmp_path):
    from usdfight.motion.bvh import read_bvh
    from usdfight.usd.skel import write_take

    usd_take = tmp_path / "take.usda"
    write_take(usd_take, read_bvh(take_bvh), up_axis="Z", metres_per_unit=0.01)
    out_usd, out_bvh = tmp_path / "from_usd.usdc", tmp_path / "from_bvh.usdc"
    assert main(["ingest", str(usd_take), "--performer", "p", "-o", str(out_usd), "--quiet"]) == 0
    assert main(["ingest", str(take_bvh), "--performer", "p", "-o", str(out_bvh), "--quiet"]) == 0
    a, b = _read(out_usd), _read(out_bvh)
    assert [x.label for x in a.actions] == [x.label for x in b.actions]


def test_stronger_layer_relabels_removes_and_adds_counter_rows_by_label(library_usdc, tmp_path):
    from usdfight.analysis.counters import CounterTable

    base = _read(library_usdc)
    attack = next(a for a in base.actions if a.kind == "attack")
    defense = next(a for a in base.actions if a.kind == "defense")
    root = f"/{base.name}"
    override = tmp_path / "expert.usda"
    override.write_text(f"""#usda 1.0
(
    subLayers = [@{library_usdc}@]
)
over "{base.name}"
{{
    over "Actions"
    {{
        over "{attack.name}"
        {{
            uniform token fight:label = "uppercut"
        }}
    }}
    over "Counters"
    {{
        over "{base.counters[0].name}" (
            active = false
        )
        {{
        }}

        def FightCounter "expertUppercut"
        {{
            uniform token[] fight:attackLabels = ["uppercut"]
            uniform token[] fight:defenseLabels = ["{defense.label}"]
            uniform float2 fight:window = (-0.9, 0.9)
            uniform float fight:effectiveness = 0.5
            uniform token fight:source = "expert"
        }}
    }}
}}
""")
    composed = _read(override)
    assert base.counters[0].name not in {c.name for c in composed.counters}
    relabelled = next(a for a in composed.actions if a.name == attack.name)
    assert relabelled.label == "uppercut"
    expert = next(c for c in composed.counters if c.name == "expertUppercut")
    assert attack.name in expert.attacks and defense.name in expert.defenses
    index = composed.action_index()
    table = CounterTable(composed)
    assert table.effectiveness(index[attack.name], index[defense.name], 0.0) == pytest.approx(0.5)
    assert root in str(override.read_text())


def test_every_automatic_counter_row_survives_a_kinematic_replay(library_usdc):
    """A defense launched mid-window makes the attack miss or lose at least e of its damage."""
    library = _read(library_usdc)
    index = library.action_index()
    joints = library.joints
    fps = library.fps
    take_positions = [clip.global_transforms()[1] for clip in library.takes]

    def body_path(action, joint):
        gpos = take_positions[action.take][action.start:action.end + 1]
        floor = np.percentile(np.min(take_positions[action.take][:, list(joints.feet()), 1],
                                     axis=1), 2.0)
        left = (gpos[0, joints.left_hip] - gpos[0, joints.right_hip]
                + gpos[0, joints.left_shoulder] - gpos[0, joints.right_shoulder])
        left[1] = 0.0
        left /= np.linalg.norm(left)
        forward = np.cross(left, [0.0, 1.0, 0.0])
        rel = gpos[:, joint] - [gpos[0, joints.hips][0], floor, gpos[0, joints.hips][2]]
        return np.stack([rel @ left, rel[:, 1], rel @ forward], axis=-1)

    checked = 0
    for row in library.counters:
        if row.source != "automatic":
            continue
        middle = 0.5 * (row.window[0] + row.window[1])
        for attack_name in row.attacks:
            attack = library.actions[index[attack_name]]
            target_joint = {"high": joints.head, "low": joints.hips}.get(attack.height)
            for defense_name in row.defenses:
                defense = library.actions[index[defense_name]]
                frame = round((attack.hit_frame / fps - middle) * fps)
                assert 0 <= frame <= defense.end - defense.start
                if target_joint is None:  # middle: the torso between hips and shoulders
                    paths = [body_path(defense, j) for j in
                             (joints.hips, joints.left_shoulder, joints.right_shoulder)]
                    target = 0.5 * paths[0] + 0.25 * (paths[1] + paths[2])
                else:
                    target = body_path(defense, target_joint)
                # The defender's start target sits on the strike point; what matters is how
                # far the target (or a hand) is from that point at the hit frame.
                moved = target[frame] - target[0]
                hands = [body_path(defense, h)[frame] - target[0]
                         for h in (joints.left_hand, joints.right_hand)]
                missed = np.linalg.norm(moved) > 0.09
                blocked = min(np.linalg.norm(h) for h in hands) < 0.14
                assert missed or (blocked and row.effectiveness <= 0.7 + 1e-6), \
                    (row.name, attack_name, defense_name)
                checked += 1
    assert checked > 0


def _fails_cleanly(args, output: Path, capsys) -> str:
    code = main(args + ["-o", str(output), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert not output.exists()
    assert len(err.splitlines()) == 1
    return err


def test_truncated_bvh_is_one_line_exit_two_and_no_output(take_bvh, tmp_path, capsys):
    broken = tmp_path / "broken.bvh"
    broken.write_text(take_bvh.read_text()[:3000])
    err = _fails_cleanly(["ingest", str(broken), "--performer", "p"], tmp_path / "o.usdc", capsys)
    assert "broken.bvh" in err


def test_nan_values_and_zero_frames_are_refused(take_bvh, tmp_path, capsys):
    lines = take_bvh.read_text().splitlines()
    motion = lines.index("MOTION")
    nan = tmp_path / "nan.bvh"
    values = lines[motion + 3].split()
    values[4] = "nan"
    nan.write_text("\n".join(lines[:motion + 3] + [" ".join(values)] + lines[motion + 4:]) + "\n")
    _fails_cleanly(["ingest", str(nan), "--performer", "p"], tmp_path / "a.usdc", capsys)
    empty = tmp_path / "empty.bvh"
    empty.write_text("\n".join(lines[:motion] + ["MOTION", "Frames: 0", lines[motion + 2]]) + "\n")
    _fails_cleanly(["ingest", str(empty), "--performer", "p"], tmp_path / "b.usdc", capsys)


def test_skeleton_without_feet_names_the_joint_map_option(take_bvh, tmp_path, capsys):
    text = take_bvh.read_text()
    for side in ("Left", "Right"):
        text = text.replace(f"{side}Foot", f"{side}Paw").replace(f"{side}ToeBase", f"{side}Claw")
    odd = tmp_path / "odd.bvh"
    odd.write_text(text)
    err = _fails_cleanly(["ingest", str(odd), "--performer", "p"], tmp_path / "c.usdc", capsys)
    assert "--joint-map" in err and "LeftFoot" in err
    joint_map = tmp_path / "map.txt"
    joint_map.write_text("leftFoot = LeftPaw\nrightFoot = RightPaw\nleftToe = LeftClaw\n"
                         "rightToe = RightClaw\n")
    assert main(["ingest", str(odd), "--performer", "p", "--joint-map", str(joint_map),
                 "-o", str(tmp_path / "d.usdc"), "--quiet"]) == 0


def test_usd_file_without_animation_is_refused(tmp_path, capsys):
    stage = tmp_path / "empty.usda"
    stage.write_text('#usda 1.0\ndef Xform "World"\n{\n}\n')
    err = _fails_cleanly(["ingest", str(stage), "--performer", "p"], tmp_path / "e.usdc", capsys)
    assert "SkelAnimation" in err


def test_ingest_runs_as_a_subprocess_with_a_summary_table(take_bvh, tmp_path):
    out = tmp_path / "sub.usdc"
    result = subprocess.run([sys.executable, "-m", "usdfight.cli", "ingest", str(take_bvh),
                             "--performer", "p", "-o", str(out)], capture_output=True, text=True,
                            cwd=Path(__file__).resolve().parents[1], check=False)
    assert result.returncode == 0, result.stderr
    assert "largest strongly connected component" in result.stdout
    assert "attack" in result.stdout and "%" in result.stderr


def test_several_takes_go_into_one_library(take_bvh, tmp_path):
    from usdfight.motion.bvh import read_bvh

    second = tmp_path / "second.bvh"
    clip, _ = synth.generate_take("energetic", 12.0, 9)
    write_bvh(second, clip)
    out = tmp_path / "two.usdc"
    assert main(["ingest", str(take_bvh), str(second), "--performer", "p", "-o", str(out),
                 "--quiet"]) == 0
    library = _read(out)
    assert len(library.takes) == 2
    assert {a.take for a in library.actions} == {0, 1}
    assert library.takes[1].frame_count == read_bvh(second).frame_count
    assert all(a.end < library.takes[a.take].frame_count for a in library.actions)


def test_sample_library_regenerates_byte_for_byte():
    script = Path(__file__).resolve().parents[1] / "stages" / "libraries" / "regenerate.py"
    result = subprocess.run([sys.executable, str(script), "--check", "tired"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0, (
        "stages/libraries/tired.usdc is stale: run python stages/libraries/regenerate.py "
        f"({result.stderr.strip()})")


@pytest.mark.parametrize(("old", "new"), [
    ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 3 Zrotation Yrotation Wrotation"),
    ("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 4 Zrotation Yrotation Xrotation"),
])
def test_unknown_rotation_order_or_channel_count_names_the_line(take_bvh, tmp_path, capsys, old,
                                                                new):
    broken = tmp_path / "channels.bvh"
    broken.write_text(take_bvh.read_text().replace(old, new, 1))
    err = _fails_cleanly(["ingest", str(broken), "--performer", "p"], tmp_path / "f.usdc", capsys)
    assert "channels.bvh:" in err
