"""Regenerate the bad-input corpus of ``tests/data/bad`` (run from anywhere).

Every file here is small and wrong in one way (see :data:`CASES` in
``tests/test_bad_input.py`` for what each must make every verb say). Files whose names start
with ``_`` are good helpers the bad shots use: ``_library_small.usdc`` (an 8-second energetic
sample take ingested) and ``_library_runner.usdc`` (a 6-second runner take, no attacks),
made with the project's own ``synth`` and ``ingest``. The text files are written by this
script from :func:`bvh_text` and :func:`shot_text`; running it again gives the same bytes.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

JOINTS = [  # name, parent, offset in centimetres
    ("Hips", None, (0, 95, 0)), ("LeftUpLeg", "Hips", (9, -6, 0)),
    ("LeftLeg", "LeftUpLeg", (0, -42, 0)), ("LeftFoot", "LeftLeg", (0, -41, 0)),
    ("LeftToeBase", "LeftFoot", (0, -6, 13)), ("RightUpLeg", "Hips", (-9, -6, 0)),
    ("RightLeg", "RightUpLeg", (0, -42, 0)), ("RightFoot", "RightLeg", (0, -41, 0)),
    ("RightToeBase", "RightFoot", (0, -6, 13)), ("Spine", "Hips", (0, 12, 0)),
    ("Neck", "Spine", (0, 40, 0)), ("Head", "Neck", (0, 10, 0)),
    ("LeftArm", "Spine", (18, 35, 0)), ("LeftForeArm", "LeftArm", (28, 0, 0)),
    ("LeftHand", "LeftForeArm", (25, 0, 0)), ("RightArm", "Spine", (-18, 35, 0)),
    ("RightForeArm", "RightArm", (-28, 0, 0)), ("RightHand", "RightForeArm", (-25, 0, 0)),
]


def bvh_text(joints=JOINTS, frames: int = 4, frame_time: str = "0.0166667",
             channels: str = "Zrotation Yrotation Xrotation", value: str = "0.0") -> str:
    """A BVH of ``joints`` (6-channel root, 3-channel joints) with ``frames`` rest frames."""
    children: dict = {}
    for name, parent, _ in joints:
        children.setdefault(parent, []).append(name)
    offsets = {name: offset for name, _, offset in joints}
    lines = ["HIERARCHY"]
    count = 0

    def emit(name: str, depth: int) -> None:
        nonlocal count
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{v:.2f}' for v in offsets[name])}")
        if depth == 0:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition {channels}")
            count += 6
        else:
            lines.append(f"{pad}  CHANNELS 3 {channels}")
            count += 3
        for child in children.get(name, []):
            emit(child, depth + 1)
        if name not in children:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET 0.00 5.00 0.00",
                          f"{pad}  }}"])
        lines.append(f"{pad}}}")

    emit(joints[0][0], 0)
    lines += ["MOTION", f"Frames: {frames}", f"Frame Time: {frame_time}"]
    row = ["0.0", "95.0", "0.0"] + [value] * (count - 3)
    lines += [" ".join(row)] * max(frames, 0)
    return "\n".join(lines) + "\n"


def bvh_cases() -> dict[str, str | bytes]:
    good = bvh_text()
    lines = good.splitlines()
    motion = lines.index("MOTION")
    no_feet = [(name.replace("Foot", "Paw").replace("Toe", "Claw"), parent and
                parent.replace("Foot", "Paw").replace("Toe", "Claw"), offset)
               for name, parent, offset in JOINTS]
    cases: dict[str, str | bytes] = {
        "bvh_empty.bvh": "",
        "bvh_truncated_hierarchy.bvh": "\n".join(lines[:motion // 2]) + "\n",
        "bvh_truncated_motion.bvh": "\n".join(lines[:-2]) + "\n",
        "bvh_cut_mid_row.bvh": good[:len(good) - len(lines[-1]) // 2],
        "bvh_binary_garbage.bvh": bytes(range(256)) * 4,
        "bvh_utf16.bvh": good.encode("utf-16"),
        "bvh_latin1_noise.bvh": bytes(range(128, 256)) * 8,
        "bvh_channel_count_4.bvh": good.replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation", 1),
        "bvh_row_too_short.bvh": "\n".join(lines[:-1] + [" ".join(lines[-1].split()[:-5])]) + "\n",
        "bvh_nan.bvh": "\n".join(lines[:-1] + [lines[-1].replace("0.0", "nan", 2)]) + "\n",
        "bvh_infinite_offset.bvh": good.replace("OFFSET 0.00 -42.00 0.00", "OFFSET 0.00 inf 0.00", 1),
        "bvh_huge_values.bvh": "\n".join(lines[:-1] + [lines[-1].replace("0.0", "1e12", 1)]) + "\n",
        "bvh_zero_frames.bvh": bvh_text(frames=0),
        "bvh_negative_frames.bvh": bvh_text(frames=0).replace("Frames: 0", "Frames: -3"),
        "bvh_frame_time_zero.bvh": bvh_text(frame_time="0"),
        "bvh_unknown_rotation_channel.bvh": bvh_text(channels="Zrotation Wrotation Xrotation"),
        "bvh_two_rotation_channels.bvh": good.replace("CHANNELS 3 Zrotation Yrotation Xrotation",
                                                      "CHANNELS 3 Zrotation Yrotation Xposition", 1),
        "bvh_duplicate_joint.bvh": good.replace("JOINT RightLeg", "JOINT LeftLeg", 1),
        "bvh_two_roots.bvh": good.replace("MOTION", "ROOT Extra\n{\n}\nMOTION", 1),
        "bvh_missing_brace.bvh": good.replace("  End Site\n", "  End Site\n  OFFSET\n", 1),
        "bvh_no_feet.bvh": bvh_text(joints=no_feet, frames=30),
        "bvh_single_frame.bvh": bvh_text(frames=1),
        "bvh_static_short.bvh": bvh_text(frames=40),
    }
    return cases


HEADER = """#usda 1.0
(
    defaultPrim = "Shot"
    endTimeCode = 60
    framesPerSecond = 60
    metersPerUnit = 1
    startTimeCode = 1
    subLayers = [
        @../../../stages/styles.usda@
    ]
    timeCodesPerSecond = 60
    upAxis = "Y"
)
"""


def fighter(name: str, x: float, heading: float, library: str | None = "Small",
            style: str | None = "</Styles/GeneralBoxer>", extra: str = "",
            kind: str = "SkelRoot", api: str = '["FightAvatarAPI"]') -> str:
    lines = [f'    def {kind} "{name}" (', f"        prepend apiSchemas = {api}", "    )", "    {"]
    if library is not None:
        lines.append(f"        rel fight:library = </Shot/Libraries/{library}>"
                     if not library.startswith("<") else f"        rel fight:library = {library}")
    if style is not None:
        lines.append(f"        rel fight:style = {style}")
    lines += [f'        uniform token fight:team = "{name.lower()}"',
              f"        double3 xformOp:translate = ({x}, 0, 0)",
              f"        float xformOp:rotateY = {heading}",
              '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]']
    if extra:
        lines.append(extra)
    lines.append("    }")
    return "\n".join(lines)


def shot_text(header: str = HEADER, red: str | None = None, blue: str | None = None,
              settings: str = "uniform double fight:startFrame = 1\n        uniform double "
                              "fight:endFrame = 60", libraries: str | None = None,
              after: str = "") -> str:
    """A small two-fighter shot using the helper libraries and the repository's styles."""
    red = red if red is not None else fighter("Red", -0.6, 90)
    blue = blue if blue is not None else fighter("Blue", 0.6, -90)
    libraries = libraries if libraries is not None else (
        '        def "Small" (\n            prepend references = @./_library_small.usdc@\n'
        "        )\n        {\n        }\n"
        '        def "Runner" (\n            prepend references = @./_library_runner.usdc@\n'
        "        )\n        {\n        }\n")
    return (header + '\ndef Xform "Shot"\n{\n    def FightShot "Settings"\n    {\n        '
            + settings + "\n    }\n\n    def Scope \"Libraries\"\n    {\n" + libraries
            + "    }\n\n" + red + "\n\n" + blue + "\n}\n" + after)


def usd_cases() -> dict[str, str | bytes]:
    good = shot_text()
    depth = lambda value: good + ('\nover "Styles"\n{\n    over "GeneralBoxer"\n    {\n'
                                  f"        uniform int fight:depth = {value}\n    }}\n}}\n")
    cases: dict[str, str | bytes] = {
        "usd_empty_file.usda": "",
        "usd_truncated.usda": good[: len(good) * 2 // 3],
        "usd_garbage.usdc": bytes((i * 37 + 11) % 256 for i in range(2048)),
        "usd_garbage_text.usda": "#usda 1.0\n(\n  this is { not ] usd @@@\n",
        "usd_header_only.usda": "#usda 1.0\n",
        "usd_missing_metadata.usda": good.replace(HEADER, "#usda 1.0\n(\n    subLayers = [\n"
                                                  "        @../../../stages/styles.usda@\n    ]\n)\n"),
        "usd_no_fighters.usda": shot_text(red="", blue=""),
        "usd_fighter_without_library.usda": shot_text(red=fighter("Red", -0.6, 90, library=None)),
        "usd_fighter_without_style.usda": shot_text(red=fighter("Red", -0.6, 90, style=None)),
        "usd_missing_library_target.usda": shot_text(red=fighter("Red", -0.6, 90, library="Nope")),
        "usd_library_is_a_style.usda": shot_text(
            red=fighter("Red", -0.6, 90, library="</Styles/Infighter>")),
        "usd_cyclic_relationships.usda": shot_text(
            red=fighter("Red", -0.6, 90, library="</Shot/Red.fight:style>",
                        style="</Shot/Red.fight:library>")),
        "usd_fighter_is_an_xform.usda": shot_text(red=fighter("Red", -0.6, 90, kind="Xform")),
        "usd_unknown_api.usda": shot_text(red=fighter("Red", -0.6, 90, api='["FightAvatarAPIX"]')),
        "usd_missing_sublayer.usda": good.replace("@../../../stages/styles.usda@",
                                                  "@./no_such_styles.usda@"),
        "usd_self_reference.usda": good.replace(
            "@./_library_small.usdc@", "@./usd_self_reference.usda@</Shot>", 1),
        "usd_depth_zero.usda": depth(0),
        "usd_depth_absurd.usda": depth(1000000),
        "usd_depth_wrong_type.usda": depth(0).replace("uniform int fight:depth = 0",
                                                      'uniform string fight:depth = "deep"'),
        "usd_weight_wrong_type.usda": good + (
            '\nover "Styles"\n{\n    over "GeneralBoxer"\n    {\n'
            '        uniform token fight:wR = "heavy"\n    }\n}\n'),
        "usd_negative_weight.usda": good + (
            '\nover "Styles"\n{\n    over "GeneralBoxer"\n    {\n'
            "        uniform float fight:wDamageReceived = -5\n    }\n}\n"),
        "usd_nan_temperature.usda": good + (
            '\nover "Styles"\n{\n    over "GeneralBoxer"\n    {\n'
            "        uniform float fight:temperature = nan\n    }\n}\n"),
        "usd_reversed_range.usda": shot_text(settings="uniform double fight:startFrame = 60\n"
                                                      "        uniform double fight:endFrame = 1"),
        "usd_empty_range.usda": shot_text(settings="uniform double fight:startFrame = 5\n"
                                                   "        uniform double fight:endFrame = 5"),
        "usd_range_wrong_type.usda": shot_text(settings='uniform string fight:startFrame = "one"\n'
                                                        "        uniform double fight:endFrame = 60"),
        "usd_overlapping_fighters.usda": shot_text(blue=fighter("Blue", -0.5, -90)),
        "usd_nan_position.usda": shot_text(blue=fighter("Blue", "nan", -90)),
        "usd_huge_position.usda": shot_text(blue=fighter("Blue", "1e30", -90)),
        "usd_library_without_attacks.usda": shot_text(
            red=fighter("Red", -0.6, 90, library="Runner"),
            blue=fighter("Blue", 0.6, -90, library="Runner")),
        "usd_library_empty_graph.usda": shot_text(libraries='        def FightMotionLibrary "Small"\n'
                                                            "        {\n        }\n"),
        "usd_unknown_action_token.usda": shot_text(libraries=(
            '        def "Small" (\n            prepend references = @./_library_small.usdc@\n'
            "        )\n        {\n            over \"Actions\"\n            {\n"
            '                over "a0003"\n                {\n'
            '                    uniform token fight:kind = "banana"\n                }\n'
            "            }\n        }\n")),
        "take_without_animation.usda": "#usda 1.0\n(\n    upAxis = \"Y\"\n    metersPerUnit = 1\n"
                                       "    timeCodesPerSecond = 60\n)\n\ndef SkelRoot \"Take\"\n{\n"
                                       "    def Skeleton \"Skeleton\"\n    {\n"
                                       '        uniform token[] joints = ["Hips"]\n    }\n}\n',
        "take_nan_rotations.usda": take_text("(nan, 0, 0, 1)"),
        "take_joints_mismatch.usda": take_text("(1, 0, 0, 0)", animated="Elbow"),
        "take_cyclic_joints.usda": take_text("(1, 0, 0, 0)", joints='["Hips/Spine", "Hips"]'),
        "solved_missing_fighter_layer.usda": (
            "#usda 1.0\n(\n    defaultPrim = \"Shot\"\n    endTimeCode = 40\n"
            "    metersPerUnit = 1\n    startTimeCode = 1\n    subLayers = [\n"
            "        @./no_such_solve.usda@,\n        @./usd_no_fighters.usda@\n    ]\n"
            "    timeCodesPerSecond = 60\n    upAxis = \"Y\"\n)\n"),
    }
    return cases


def take_text(rotation: str, animated: str = "Hips", joints: str = '["Hips"]') -> str:
    """A one-joint UsdSkel take whose animation has ``rotation`` on two time codes."""
    return ("#usda 1.0\n(\n    defaultPrim = \"Take\"\n    metersPerUnit = 1\n"
            "    timeCodesPerSecond = 60\n    upAxis = \"Y\"\n)\n\n"
            'def SkelRoot "Take"\n{\n    def Skeleton "Skeleton" (\n'
            '        prepend apiSchemas = ["SkelBindingAPI"]\n    )\n    {\n'
            f"        uniform token[] joints = {joints}\n"
            "        uniform matrix4d[] restTransforms = [((1, 0, 0, 0), (0, 1, 0, 0), "
            "(0, 0, 1, 0), (0, 1, 0, 1))" + (", ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), "
                                              "(0, 1, 0, 1))" if "," in joints else "") + "]\n"
            "        rel skel:animationSource = </Take/Animation>\n    }\n\n"
            '    def SkelAnimation "Animation"\n    {\n'
            f'        uniform token[] joints = ["{animated}"]\n'
            f"        quatf[] rotations.timeSamples = {{\n            1: [{rotation}],\n"
            f"            2: [{rotation}],\n        }}\n"
            "        float3[] translations.timeSamples = {\n            1: [(0, 1, 0)],\n"
            "            2: [(0, 1, 0)],\n        }\n"
            "        half3[] scales = [(1, 1, 1)]\n    }\n}\n")


def make_libraries() -> None:
    """The helper libraries, from the project's own synth and ingest."""
    with tempfile.TemporaryDirectory() as folder:
        for name, performer, seconds in (("small", "energetic", "8"), ("runner", "runner", "6")):
            take = Path(folder) / f"{name}.bvh"
            cli = [sys.executable, "-m", "usdfight.cli"]
            subprocess.run(cli + ["synth", "--performer", performer, "--seconds", seconds,
                                  "--seed", "3", "-o", str(take), "--quiet"], check=True)
            subprocess.run(cli + ["ingest", str(take), "--performer", name, "--no-source-files",
                                  "-o", str(HERE / f"_library_{name}.usdc"), "--quiet"],
                           check=True, stdout=subprocess.DEVNULL)


def main() -> None:
    for name, content in {**bvh_cases(), **usd_cases()}.items():
        data = content.encode("utf-8") if isinstance(content, str) else content
        (HERE / name).write_bytes(data)
    if "--libraries" in sys.argv:
        make_libraries()


if __name__ == "__main__":
    main()
