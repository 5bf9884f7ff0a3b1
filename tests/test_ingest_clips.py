"""Motion libraries from many short clips at several frame rates (issue 16): short clips made
with ``usdfight synth --clip`` (punches at 30 fps, a run at 60 fps, side steps at 30 and 60
fps) are all kept when ingested together, through blended transitions that start and end on
their source poses and keep the feet planted."""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from usdfight.analysis.bodyframe import headings, local_poses
from usdfight.analysis.library import build_library
from usdfight.cli import main
from usdfight.motion.bvh import read_bvh
from usdfight.physics.metrics import bone_length_error, support_drift
from usdfight.usd.library_io import read_library
from usdfight.usd.stage import open_stage

CLIPS = {  # file: (performer, clip, seconds, fps, seed)
    "punches30.bvh": ("energetic", "punches", 5.0, 30.0, 0),
    "run60.bvh": ("runner", "run", 5.0, 60.0, 0),
    "side30.bvh": ("runner", "sidestep", 3.0, 30.0, 1),
    "steps60.bvh": ("energetic", "sidestep", 4.0, 60.0, 0),
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The short clips, written by the command line."""
    where = tmp_path_factory.mktemp("clips")
    for name, (performer, clip, seconds, fps, seed) in CLIPS.items():
        assert main(["synth", "--performer", performer, "--clip", clip, "--seconds",
                     str(seconds), "--fps", str(fps), "--seed", str(seed), "-o",
                     str(where / name), "--quiet"]) == 0
    return where


def test_all_clips_are_kept_when_ingested_together_from_a_folder(folder, capsys):
    out = folder.parent / "together.usda"
    assert main(["ingest", str(folder), "--performer", "studio", "-o", str(out), "--json",
                 "--quiet"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [take["fps"] for take in report["takes"]] == [30.0, 60.0, 30.0, 60.0]
    assert report["fps"] == 60.0
    assert all(take["kept"] == take["segments"] for take in report["takes"])
    assert report["lscc_share_after_repair"] >= 0.95 and report["trimmed"] == 0
    assert report["lscc_share_before_repair"] < 1.0 and report["blends"] >= 1
    assert all(0.2 - 1e-9 <= s <= 0.5 + 1e-9 for s in report["blend_seconds"])
    library = read_library(open_stage(str(out)))
    assert library.fps == 60.0
    by_take = {}
    for action in library.actions:
        by_take.setdefault(action.take, []).append(action)
    names = [take["take"] for take in report["takes"]]
    # No locomotion clip gives an attack; runs are run, side steps stepLeft/stepRight.
    for take_index, name in enumerate(names):
        kinds = {a.kind for a in by_take[take_index]}
        labels = {a.label for a in by_take[take_index]}
        if name.startswith("punches"):
            assert "attack" in kinds
        else:
            assert "attack" not in kinds, (name, labels)
        if name.startswith("run"):
            assert "run" in labels
        if name.startswith(("side", "steps")):
            assert labels & {"stepLeft", "stepRight"}, (name, labels)
    blends = [a for a in library.actions if a.label == "blend"]
    assert len(blends) == report["blends"]
    for blend in blends:
        assert blend.kind == "transition" and blend.take >= len(names)
        assert all(source in {a.name for a in library.actions} for source in blend.blend_sources)
        assert blend.blend_seconds == pytest.approx(blend.frame_count / 60.0 - 1 / 60.0,
                                                    abs=1e-6)
    # The 30 fps punches keep their length in seconds at the library's 60 fps.
    punches = library.takes[names.index("punches30")]
    assert punches.duration == pytest.approx(read_bvh(str(folder / "punches30.bvh")).duration,
                                             abs=1 / 30)


def test_a_glob_takes_the_matching_clips(folder, capsys):
    out = folder.parent / "glob.usdc"
    assert main(["ingest", str(folder / "*30.bvh"), "--performer", "studio", "-o", str(out),
                 "--json", "--quiet"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [take["take"] for take in report["takes"]] == ["punches30", "side30"]
    assert main(["ingest", str(folder / "*.nothing"), "--performer", "studio", "-o",
                 str(folder.parent / "none.usdc"), "--quiet"]) == 2
    assert "matches no take" in capsys.readouterr().err


def test_a_run_alone_warns_that_the_library_can_only_move(folder, caplog):
    run = read_bvh(str(folder / "run60.bvh"))
    with caplog.at_level(logging.WARNING, logger="usdfight.analysis.library"):
        library, report = build_library([run], "runner", "runner")
    assert library.actions and {a.kind for a in library.actions} == {"transition"}
    assert any("can only move" in w and run.name in w for w in report["warnings"])
    assert any("can only move" in record.getMessage() for record in caplog.records)


def test_an_empty_result_exits_2_and_writes_nothing(folder, monkeypatch, capsys):
    from tests.test_ingest_lost import trim_everything

    trim_everything(monkeypatch)
    out = folder.parent / "empty.usdc"
    assert main(["ingest", str(folder / "side30.bvh"), "--performer", "p", "-o", str(out),
                 "--quiet"]) == 2
    assert "no action is left" in capsys.readouterr().err
    assert not out.exists()


def test_blends_are_continuous_and_keep_the_feet_planted(folder):
    clips = [read_bvh(str(folder / name)) for name in CLIPS]
    library, _ = build_library(clips, "studio", "studio")
    joints = library.joints
    by_name = {a.name: a for a in library.actions}
    blends = [a for a in library.actions if a.label == "blend"]
    assert blends
    for blend in blends:
        take = library.takes[blend.take]
        _, gpos = take.global_transforms()
        before, after = (by_name[n] for n in blend.blend_sources)
        _, source = library.takes[before.take].global_transforms()
        _, target = library.takes[after.take].global_transforms()
        # No jump at the start (A's end pose, in place) nor at the end (B's start pose).
        assert np.abs(gpos[0] - source[before.end]).max() < 1e-6
        end_pose = local_poses(gpos[-1:], joints.hips, headings(gpos[-1:], joints))
        start_pose = local_poses(target[after.start:after.start + 1], joints.hips,
                                 headings(target[after.start:after.start + 1], joints))
        assert np.abs(end_pose - start_pose).max() < 0.01
        # Planted feet stay where they are; bones keep their lengths.
        planted = take.meta["planted"]
        drift = support_drift(gpos, planted, joints, joint="toe")
        assert drift.size == 0 or drift.max() < 0.034, drift
        assert bone_length_error(gpos, take.skeleton.parents,
                                 take.skeleton.bone_lengths()) < 1e-6
        # Joint speeds stay within the sources' (no pop from the blend or the IK).
        step = np.linalg.norm(np.diff(gpos, axis=0), axis=-1).max() * library.fps
        fastest = max(np.linalg.norm(np.diff(g, axis=0), axis=-1).max() * library.fps
                      for g in (source, target))
        assert step <= fastest * 1.05


def test_only_the_transitions_the_graph_needs_are_added_cheapest_first():
    from usdfight.analysis.transitions import needed_transitions

    rng = np.random.default_rng(0)
    poses = rng.normal(size=(6, 4, 3))
    # A cycle 0 -> 1 -> 0 needs nothing.
    assert needed_transitions(2, np.array([0, 1]), np.array([1, 0]), poses[:2], poses[:2]) == []
    # A cycle 0 <-> 1 and a chain 2 -> 3: one transition into the chain, one out of it.
    starts, ends = np.array([0, 1, 2]), np.array([1, 0, 3])
    start_poses = poses[:3]
    end_poses = poses[3:6].copy()
    end_poses[2] = start_poses[0] + 0.01  # the chain's end is near action 0's start
    added = needed_transitions(4, starts, ends, start_poses, end_poses)
    assert len(added) == 2
    assert (added[0].source, added[0].target) == (2, 0)  # the cheap way back first
    assert added[1].target == 2 and added[1].source in (0, 1)
