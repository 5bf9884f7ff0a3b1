"""Directable fights (issue 19): FightBeat reading and validation, beats met by the planner,
pins, and the exit code of an unmet required beat."""

from __future__ import annotations

import json

import pytest
from conftest import REPO

from usdfight import cli
from usdfight.errors import MalformedStage
from usdfight.plan import solve_bout
from usdfight.records import Beat
from usdfight.usd.shot import read_shot
from usdfight.usd.validate import validate_file

DEMO = REPO / "stages" / "demo" / "shot.usda"
RED, BLUE = "/Shot/Red", "/Shot/Blue"


def beat_layer(path, beats: str, frames=(1, 600)):
    """A stronger layer over the demo shot holding ``beats`` (FightBeat prims, usda text)."""
    path.write_text(f"""#usda 1.0
(
    subLayers = [@{DEMO.as_posix()}@]
    defaultPrim = "Shot"
    metersPerUnit = 1
    upAxis = "Y"
    timeCodesPerSecond = 60
    startTimeCode = {frames[0]}
    endTimeCode = {frames[1]}
)
over "Shot"
{{
{beats}
}}
""")
    return path


def beat_prim(name, actor=RED, target=BLUE, event="hit", label="hook", frame=90,
              tolerance=12, required=False, extra=""):
    rels = ""
    if actor:
        rels += f"        rel fight:actor = <{actor}>\n"
    if target:
        rels += f"        rel fight:target = <{target}>\n"
    return f"""    def FightBeat "{name}"
    {{
{rels}        uniform token fight:event = "{event}"
        uniform token fight:label = "{label}"
        uniform double fight:frame = {frame}
        uniform double fight:tolerance = {tolerance}
        uniform bool fight:required = {"true" if required else "false"}
{extra}    }}
"""


@pytest.fixture(scope="module")
def demo():
    return read_shot(DEMO, frames=(1, 181))


def test_beat_read_as_record(tmp_path):
    shot = beat_layer(tmp_path / "beat.usda", beat_prim("Hook", frame=91, required=True))
    setup = read_shot(shot, frames=(1, 181))
    assert setup.beats == (Beat("/Shot/Hook", RED, BLUE, "hit", "hook", 90.0, 12.0, None, True),)
    assert setup.beats[0].window == (78.0, 102.0)


def test_beat_validation_names_the_prim(tmp_path):
    beats = (beat_prim("NoActor", actor="")
             + beat_prim("BadEvent", event="punch")
             + beat_prim("NoSuchLabel", label="roundKick")  # the tired boxer kicks not
             .replace(f"<{RED}>", f"<{BLUE}>", 1).replace(f"target = <{BLUE}>",
                                                        f"target = <{RED}>")
             + beat_prim("Late", frame=900))
    shot = beat_layer(tmp_path / "bad.usda", beats)
    found = {(p.path, p.check) for p in validate_file(shot)}
    assert {("/Shot/NoActor", "beatActor"), ("/Shot/BadEvent", "beatEvent"),
            ("/Shot/NoSuchLabel", "beatLabel"), ("/Shot/Late", "beatFrame")} <= found
    with pytest.raises(MalformedStage, match=r"^/Shot/BadEvent: fight:event is 'punch'"):
        read_shot(shot)


def test_beat_on_a_hand_made_position_is_met(demo):
    """The demo's two boxers, 1.2 m apart facing each other: Red lands a hook on Blue
    around frame 119 (2 s in), which the beat-free fight does not do there."""
    window = (107, 131)
    labels = {a.name: a.label for a in demo.libraries[demo.fighters[1].library].actions}

    def hooks(result):
        return [e for e in result.events if e.kind == "hit" and e.actor == RED
                and labels.get(e.action) == "hook"
                and window[0] <= e.time * demo.fps <= window[1]]

    free = solve_bout(demo.fighters, demo.libraries, demo.frame_count, demo.fps, demo.seed)
    assert not hooks(free) and not free.beats
    beat = Beat("/Shot/Hook", RED, BLUE, "hit", "hook", 119.0, 12.0, required=True)
    result = solve_bout(demo.fighters, demo.libraries, demo.frame_count, demo.fps, demo.seed,
                        beats=[beat])
    done = result.beats[0]
    assert done.met and window[0] <= done.frame <= window[1]
    assert hooks(result)
    beat_events = [e for e in result.events if e.kind == "beat"]
    assert [(e.action, e.attack) for e in beat_events] == [("/Shot/Hook", "met")]


def test_pin_starts_its_action_on_its_frame(demo):
    beat = Beat("/Shot/Pin", BLUE, RED, "launch", "uppercut", 70.0, 0.0)
    result = solve_bout(demo.fighters, demo.libraries, demo.frame_count, demo.fps, demo.seed,
                        beats=[beat])
    blue = next(m for m in result.motions if m.fighter == BLUE)
    labels = {a.name: a.label for a in demo.libraries[demo.fighters[0].library].actions}
    assert any(launch.frame == 70 and labels[launch.action] == "uppercut"
               for launch in blue.launches)
    assert result.beats[0].met and result.beats[0].frame == 70


def test_contradictory_required_beats_exit_4_and_both_reported(tmp_path, capsys):
    """One strike cannot be a hook and an uppercut on the same frame."""
    beats = (beat_prim("Hook", label="hook", frame=80, tolerance=0, required=True)
             + beat_prim("Uppercut", label="uppercut", frame=80, tolerance=0, required=True))
    shot = beat_layer(tmp_path / "both.usda", beats)
    out = tmp_path / "out" / "shot_solved.usda"
    code = cli.main(["solve", str(shot), "-o", str(out), "--frames", "1:121", "--no-physics",
                     "--json", "--quiet"])
    captured = capsys.readouterr()
    assert code == 4
    assert out.exists() and (out.parent / "events.usda").exists()
    summary = json.loads(captured.out)
    lines = {b["beat"]: b for b in summary["beats"]}
    assert set(lines) == {"/Shot/Hook", "/Shot/Uppercut"}
    assert not all(b["met"] for b in lines.values())
    for b in lines.values():
        assert b["required"] and set(b) >= {"met", "happened", "nearest_miss", "off_by_frames"}
    unmet = [path for path, b in lines.items() if not b["met"]]
    assert "required beat" in captured.err and all(path in captured.err for path in unmet)
    events = (out.parent / "events.usda").read_text()
    assert events.count('fight:kind = "beat"') == 2
