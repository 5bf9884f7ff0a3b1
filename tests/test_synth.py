"""The sample performers: physical plausibility, label sheet, determinism, CLI and isolation."""

from __future__ import annotations

import ast
import itertools
import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import reference_metrics as rm

from usdfight.cli import main
from usdfight.motion.bvh import read_bvh
from usdfight.records import ALL_LABELS, DIRECTIONS, HEIGHTS, LABELS_BY_KIND
from usdfight.synth import generate_take, sample_skeleton

PERFORMERS = ("energetic", "tired", "runner")


@cache
def _take(performer: str, seconds: float = 45.0, seed: int = 7):
    clip, segments = generate_take(performer, seconds, seed)
    _, gpos = clip.global_transforms()
    return clip, segments, gpos


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, stop) frame ranges where ``mask`` is true."""
    edges = np.diff(np.r_[0, mask.astype(int), 0])
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _flexion(gpos: np.ndarray, names, chain) -> np.ndarray:
    a, b, c = (gpos[:, names.index(n)] for n in chain)
    upper, lower = b - a, c - b
    cos = np.sum(upper * lower, -1) / np.linalg.norm(upper, axis=-1) / np.linalg.norm(lower, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def test_sample_skeleton_is_an_adult_with_mocap_names():
    skeleton = sample_skeleton()
    assert 20 <= skeleton.joint_count <= 25
    for name in ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "Spine", "Spine1",
                 "Neck", "Head", "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
                 "RightHand", "RightToeBase"):
        assert name in skeleton.names
    _clip, _, gpos = _take("energetic")
    standing_top = np.percentile(gpos[:, skeleton.index("Head"), 1], 90) + 0.12  # crown over head joint
    assert 1.6 < standing_top < 1.85


@pytest.mark.parametrize("performer", PERFORMERS)
def test_bone_lengths_stay_constant(performer):
    clip, _, gpos = _take(performer)
    parents = clip.skeleton.parents
    lengths = np.linalg.norm(gpos[:, 1:] - gpos[:, parents[1:]], axis=-1)
    assert np.max(np.abs(lengths - clip.skeleton.bone_lengths()[1:])) < 1e-9


@pytest.mark.parametrize("performer", PERFORMERS)
def test_planted_toe_slides_less_than_a_centimetre_over_each_contact(performer):
    clip, _, gpos = _take(performer)
    contacts = clip.meta["contacts"]
    phases = 0
    for foot, toe in enumerate(("LeftToeBase", "RightToeBase")):
        position = gpos[:, clip.skeleton.index(toe)]
        for first, stop in _runs(contacts[:, foot]):
            drift = np.linalg.norm(position[first:stop] - position[first], axis=-1)
            assert drift.max() < 0.01, f"{toe} slides {drift.max():.4f} m over {first}-{stop}"
            phases += 1
    assert phases > 10


@pytest.mark.parametrize("performer", PERFORMERS)
def test_no_foot_joint_goes_below_the_floor(performer):
    clip, _, gpos = _take(performer)
    feet = [clip.skeleton.index(n) for n in ("LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase")]
    assert gpos[:, feet, 1].min() >= 0.0


@pytest.mark.parametrize("performer", PERFORMERS)
def test_knees_and_elbows_stay_within_human_flexion(performer):
    clip, _, gpos = _take(performer)
    names = clip.skeleton.names
    for side in ("Left", "Right"):
        for chain in ((f"{side}UpLeg", f"{side}Leg", f"{side}Foot"),
                      (f"{side}Arm", f"{side}ForeArm", f"{side}Hand")):
            flexion = _flexion(gpos, names, chain)
            assert flexion.min() >= 0.0 and flexion.max() <= 160.0, chain


@pytest.mark.parametrize("performer", PERFORMERS)
def test_planted_knees_bend_forward_over_the_toes_never_backward(performer):
    clip, _, gpos = _take(performer)
    names = clip.skeleton.names
    for foot, side in enumerate(("Left", "Right")):
        hip, knee, ankle, toe = (gpos[:, names.index(side + n)]
                                 for n in ("UpLeg", "Leg", "Foot", "ToeBase"))
        forward = toe - ankle
        forward[:, 1] = 0.0
        forward /= np.linalg.norm(forward, axis=-1, keepdims=True)
        knee_out = np.sum((knee - 0.5 * (hip + ankle)) * forward, axis=-1)
        bent = (_flexion(gpos, names, (side + "UpLeg", side + "Leg", side + "Foot")) > 15.0) \
            & clip.meta["contacts"][:, foot]
        assert bent.any()
        assert knee_out[bent].min() > 0.0


@pytest.mark.parametrize("performer", PERFORMERS)
def test_velocity_does_not_jump_at_action_boundaries(performer):
    clip, segments, gpos = _take(performer)
    velocity = np.gradient(gpos, axis=0) * clip.fps
    change = np.linalg.norm(np.diff(velocity, axis=0), axis=-1).max(axis=1)  # m/s per frame
    # Joins of authored actions are in double support (a runner's stride cuts lie inside
    # its continuous running, where the swinging leg brakes hard; the bound below covers them).
    contacts = clip.meta["contacts"]
    boundaries = np.array([s["start"] for s in segments[1:] if contacts[s["start"]].all()])
    assert change[boundaries - 1].max() < 1.5  # 90 m/s^2: no step change of velocity
    assert change.max() < 12.0  # nowhere does a joint's velocity jump (a kick peaks ~9)


@pytest.mark.parametrize("performer", ("energetic", "tired"))
def test_every_boundary_lies_inside_a_double_support_hold(performer):
    clip, segments, gpos = _take(performer)
    contacts = clip.meta["contacts"]
    take = rm.Take(clip.skeleton.names, gpos, clip.fps)
    for segment in segments[1:]:
        assert contacts[segment["start"]].all()
        assert rm.in_double_support(take, segment["start"])


def test_runner_never_has_both_feet_planted_while_running():
    clip, segments, _ = _take("runner", 60.0)
    contacts = clip.meta["contacts"]
    runs = [s for s in segments if s["label"] == "run"]
    assert runs
    for segment in runs:
        both = contacts[segment["start"]:segment["end"] + 1].all(axis=1)
        single = np.flatnonzero(~both)
        # After the first step leaves the standing stance, no frame has double support.
        assert both[single[0] + 1:].sum() <= 2


@pytest.mark.parametrize("performer", PERFORMERS)
def test_labels_tile_the_take_in_the_design_vocabulary(performer):
    clip, segments, _ = _take(performer)
    assert segments[0]["start"] == 0 and segments[-1]["end"] == clip.frame_count - 1
    for before, after in itertools.pairwise(segments):
        assert after["start"] == before["end"] + 1
    for segment in segments:
        assert segment["end"] > segment["start"]
        assert segment["label"] in LABELS_BY_KIND[segment["kind"]]
        assert segment["height"] in HEIGHTS and segment["direction"] in DIRECTIONS
        assert segment["effector"] == "" or segment["effector"] in clip.skeleton.names
        if segment["kind"] == "attack":
            assert segment["start"] <= segment["hit_frame"] <= segment["end"]
            assert segment["height"] != "none" and segment["direction"] != "none"
        else:
            assert segment["hit_frame"] is None


def test_boxers_act_the_whole_vocabulary_and_only_the_kickboxer_kicks():
    wanted = {"jab", "straight", "hook", "uppercut", "parry", "block", "duck", "swayBack",
              "slipLeft", "slipRight", "stepForward", "stepBack", "stepLeft", "stepRight",
              "guard", "headSnap", "bodyHit", "stagger", "knockdown", "getUp"}
    energetic = {s["label"] for s in _take("energetic", 90.0, 3)[1]}
    # Seed 3's tired take slips only to its left (4 slips), seed 1's only to its right (5).
    tired = {s["label"] for s in _take("tired", 90.0, 4)[1]}
    assert wanted | {"frontKick", "roundKick"} <= energetic
    assert energetic & {"turnLeft", "turnRight"}
    assert wanted <= tired and not tired & {"frontKick", "roundKick"}
    hooks = {(s["effector"], s["direction"]) for s in _take("energetic", 90.0, 3)[1]
             if s["label"] == "hook"}
    assert hooks == {("LeftHand", "right"), ("RightHand", "left")}  # the defender's frame
    runner = {s["label"] for s in _take("runner", 90.0, 3)[1]}
    assert {"run", "stop"} <= runner and runner & {"turnLeft", "turnRight"}
    assert runner & {"stepLeft", "stepRight"}
    assert set().union(energetic, tired, runner) <= set(ALL_LABELS)


def _strike_peaks(performer: str, label: str, relative: bool = True) -> list[float]:
    clip, segments, gpos = _take(performer, 90.0, 3)
    hips = gpos[:, 0]
    peaks = []
    for s in segments:
        if s["label"] != label:
            continue
        path = gpos[s["start"]:s["end"] + 1, clip.skeleton.index(s["effector"])]
        if relative:
            path = path - hips[s["start"]:s["end"] + 1]
        peaks.append(float(np.max(np.linalg.norm(np.gradient(path, axis=0), axis=-1)) * clip.fps))
    return peaks


# Upper bounds: published maxima of trained fighters (see usdfight.synth.boxing). Lower
# bounds: shadow boxing is sub-maximal; CMU subject 14's strike peaks have a 10th percentile
# of 4.1 m/s, and kicks stay above the fastest punches.
@pytest.mark.parametrize("label,low,high", [("jab", 4.0, 10.0), ("straight", 4.0, 10.0),
                                            ("hook", 4.0, 11.0), ("uppercut", 4.0, 10.0),
                                            ("frontKick", 8.0, 16.0), ("roundKick", 9.0, 16.0)])
def test_energetic_strike_peak_speeds_lie_in_published_ranges(label, low, high):
    peaks = _strike_peaks("energetic", label, relative=label not in ("frontKick", "roundKick"))
    assert peaks, label
    assert low <= min(peaks) and max(peaks) <= high, (label, min(peaks), max(peaks))


def test_tired_strikes_are_clearly_slower():
    for label in ("jab", "straight", "hook"):
        energetic = np.median(_strike_peaks("energetic", label))
        tired = np.median(_strike_peaks("tired", label))
        assert tired <= 0.85 * energetic, label


def test_every_instance_varies_in_speed_and_target_height():
    clip, segments, gpos = _take("energetic", 90.0, 3)
    jabs = [s for s in segments if s["label"] == "jab"]
    heights = [gpos[s["hit_frame"], clip.skeleton.index("LeftHand"), 1] for s in jabs]
    speeds = _strike_peaks("energetic", "jab")
    assert len(jabs) > 5 and np.std(heights) > 0.01
    assert np.std(speeds) > 0.1
    durations = [s["end"] - s["start"] for s in segments if s["label"] == "stepForward"]
    assert len(set(durations)) > 1


def test_same_seed_gives_identical_bytes_and_another_seed_differs(tmp_path):
    paths = []
    for name, seed in (("a", 11), ("b", 11), ("c", 12)):
        path = tmp_path / name / "take.bvh"
        assert main(["synth", "--performer", "energetic", "--seconds", "6", "--seed", str(seed),
                     "-o", str(path), "--quiet"]) == 0
        paths.append(path)
    a, b, c = (p.read_bytes() for p in paths)
    assert a == b and a != c
    labels = [json.loads((p.parent / "take.labels.json").read_text()) for p in paths]
    assert labels[0] == labels[1] != labels[2]


def test_cli_writes_a_bvh_in_centimetres_that_reads_back_exactly(tmp_path):
    path = tmp_path / "take.bvh"
    assert main(["synth", "--performer", "tired", "--seconds", "4", "--seed", "2", "-o",
                 str(path), "--fps", "30", "--quiet"]) == 0
    document = json.loads((tmp_path / "take.labels.json").read_text())
    assert document["performer"] == "tired" and document["seed"] == 2
    assert document["fps"] == 30 and document["frames"] == 120
    assert document["skeleton"] == list(sample_skeleton().names)
    clip, _ = generate_take("tired", 4, 2, fps=30)
    back = read_bvh(path)
    assert back.meta["units_to_metres"] == 0.01 and back.fps == 30
    _, expected = clip.global_transforms()
    _, got = back.global_transforms()
    assert np.max(np.abs(expected - got)) < 1e-5


def test_cli_refuses_an_unknown_output_format_and_writes_nothing(tmp_path, capsys):
    path = tmp_path / "take.fbx"
    assert main(["synth", "--performer", "runner", "--seconds", "2", "-o", str(path)]) == 2
    assert "take.fbx" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def _imports(folder: Path) -> set[str]:
    found: set[str] = set()
    for file in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(file.read_text())):
            if isinstance(node, ast.Import):
                found.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module:
                found.add(node.module)
    return found


def test_synth_and_analysis_never_import_each_other(repo):
    synth = _imports(repo / "usdfight" / "synth")
    analysis = _imports(repo / "usdfight" / "analysis")
    assert not any(name.startswith("usdfight.analysis") for name in synth)
    assert not any(name.startswith("usdfight.synth") for name in analysis)
    assert not any(name.startswith(("pxr", "usdfight.usd")) for name in synth)


def test_reference_metrics_imports_nothing_from_usdfight(repo):
    tree = ast.parse((repo / "tests" / "reference_metrics.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert not (node.module or "").startswith("usdfight")
        elif isinstance(node, ast.Import):
            assert not any(a.name.startswith("usdfight") for a in node.names)


def test_cli_writes_a_usd_take_that_reads_back_to_the_same_pose(tmp_path):
    pytest.importorskip("pxr")
    from usdfight.usd.skel import read_animation

    path = tmp_path / "take.usda"
    assert main(["synth", "--performer", "runner", "--seconds", "3", "--seed", "4", "-o",
                 str(path), "--quiet"]) == 0
    assert (tmp_path / "take.labels.json").is_file()
    clip, _ = generate_take("runner", 3, 4)
    back = read_animation(path)
    assert back.skeleton.names == clip.skeleton.names and back.frame_count == clip.frame_count
    assert np.max(np.abs(back.global_transforms()[1] - clip.global_transforms()[1])) < 1e-5


@pytest.mark.parametrize("fps", (24.0, 30.0))
def test_film_frame_rates_keep_boundaries_in_double_support_and_feet_fixed(fps):
    clip, segments = generate_take("energetic", 30.0, 5, fps=fps)
    contacts = clip.meta["contacts"]
    assert clip.frame_count == int(30 * fps)
    assert all(contacts[s["start"]].all() for s in segments[1:])
    _, gpos = clip.global_transforms()
    for foot, toe in enumerate(("LeftToeBase", "RightToeBase")):
        position = gpos[:, clip.skeleton.index(toe)]
        for first, stop in _runs(contacts[:, foot]):
            assert np.linalg.norm(position[first:stop] - position[first], axis=-1).max() < 0.01


def test_a_given_boxer_style_replaces_the_named_one_and_keeps_its_random_stream():
    import dataclasses

    from usdfight.synth.boxing import STYLES

    plain, plain_segments = generate_take("tired", 4, 2, fps=30)
    same, same_segments = generate_take("tired", 4, 2, fps=30, style=STYLES["tired"])
    assert np.array_equal(plain.lrot, same.lrot)
    assert plain_segments == same_segments
    pausing = dataclasses.replace(STYLES["tired"], hold=(0.45, 1.30))  # issue 5's tired holds
    _, pausing_segments = generate_take("tired", 4, 2, fps=30, style=pausing)
    assert len(pausing_segments) < len(plain_segments)
