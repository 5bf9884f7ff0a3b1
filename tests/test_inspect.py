"""inspect summarises fighters, libraries with their action graphs, counters and styles."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import usdfight  # noqa: F401 - registers the schemas
from usdfight.errors import UnreadableFile
from usdfight.usd.inspect import graph_connectivity, inspect_file, summary_lines

REPO = Path(__file__).resolve().parents[1]
CLEAN = REPO / "tests" / "data" / "fight_clean.usda"


@pytest.fixture(scope="module")
def summary() -> dict:
    return inspect_file(CLEAN)


def test_fighters_list_team_style_and_library(summary):
    assert summary["fighters"] == [
        {"path": "/World/Red", "team": "red", "style": "/World/Boxer",
         "library": "/World/Library", "reactionLibrary": ""},
        {"path": "/World/Blue", "team": "blue", "style": "/World/Boxer",
         "library": "/World/Library", "reactionLibrary": ""},
    ]


def test_library_counts_actions_by_kind_and_label_and_pose_nodes(summary):
    (library,) = summary["libraries"]
    assert library["path"] == "/World/Library"
    assert library["actions"] == 3 and library["poseNodes"] == 3 and library["counters"] == 1
    assert library["actionsByKind"] == {"attack": 1, "defense": 1, "transition": 1}
    assert library["actionsByLabel"] == {"block": 1, "jab": 1, "stepBack": 1}


def test_library_graph_finds_the_cycle_and_the_dead_end(summary):
    # n000 -> n001 -> n000 is a cycle; n000 -> n002 leads to a dead end.
    graph = summary["libraries"][0]["graph"]
    assert graph == {"nodes": 3, "edges": 3, "components": 2, "largestComponent": 2,
                     "actionsWithoutNodes": 0}


def test_counter_table_size_and_style_weights(summary):
    assert summary["counters"] == 1
    (style,) = summary["styles"]
    assert style["path"] == "/World/Boxer"
    assert (style["wR"], style["depth"], style["preferredDistance"]) == (10.0, 2, 0.8)
    assert summary["units"] == {"upAxis": "Y", "metersPerUnit": 1.0, "timeCodesPerSecond": 60.0}


def test_summary_is_json_ready_and_renders_as_lines(summary):
    assert json.loads(json.dumps(summary)) == summary
    text = "\n".join(summary_lines(summary))
    assert "/World/Red: team red, style /World/Boxer, library /World/Library" in text
    assert "largest 2 nodes" in text


def test_graph_connectivity_of_a_ring_with_a_tail():
    ring = [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")]
    assert graph_connectivity(["a", "b", "c", "d", "e"], ring) == {
        "nodes": 5, "edges": 4, "components": 3, "largestComponent": 3}
    assert graph_connectivity([], [])["largestComponent"] == 0


def test_styles_stage_lists_six_styles():
    summary = inspect_file(REPO / "stages" / "styles.usda")
    assert [s["path"].rsplit("/", 1)[1] for s in summary["styles"]] == [
        "GeneralBoxer", "PathFollower", "Infighter", "Outboxer", "Chaser", "Runaway"]
    assert summary["fighters"] == [] and summary["libraries"] == []


def test_inspect_of_a_garbage_file_raises_unreadable():
    with pytest.raises(UnreadableFile, match="garbage.usda"):
        inspect_file(REPO / "tests" / "data" / "garbage.usda")
