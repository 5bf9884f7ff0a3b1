"""Nothing silently lost at ingest (issue 16, item 2): a take whose actions are all trimmed by
the action graph's repair is a warning naming it, and a library with no action left is an
error (exit 2) with nothing written. Blended transitions now join takes whose poses never
meet, so these tests take them away (as when no blend could be made) to reach the trims."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from usdfight.analysis import graph, transitions
from usdfight.analysis.library import build_library
from usdfight.cli import main
from usdfight.errors import EmptyLibrary
from usdfight.motion.bvh import write_bvh
from usdfight.synth.take import generate_take


@pytest.fixture(scope="module")
def takes():
    """A boxing take and a running take of the sample performers (same skeleton): the
    runner's poses never meet the boxer's guard."""
    boxing, _ = generate_take("energetic", 20.0, seed=1)
    running, _ = generate_take("runner", 6.0, seed=1)
    return boxing, running


def trim_everything(monkeypatch) -> None:
    """Make the action graph's repair trim every action and make no blended transition."""
    repair = graph.repair_graph

    def trims_everything(centres, starts, ends, *args, **kwargs):
        new_starts, new_ends, keep, report = repair(centres, starts, ends, *args, **kwargs)
        return new_starts, new_ends, np.zeros_like(keep), report

    monkeypatch.setattr(graph, "repair_graph", trims_everything)
    monkeypatch.setattr(transitions, "needed_transitions", lambda *args, **kwargs: [])


def test_a_take_whose_actions_are_all_trimmed_is_a_warning_naming_it(takes, caplog,
                                                                      monkeypatch):
    boxing, running = takes
    monkeypatch.setattr(transitions, "needed_transitions", lambda *args, **kwargs: [])
    with caplog.at_level(logging.WARNING, logger="usdfight.analysis.library"):
        library, report = build_library([boxing, running], "mixed", "mixed")
    assert library.actions and all(a.take == 0 for a in library.actions)
    assert [t["kept"] for t in report["takes"]] == [len(library.actions), 0]
    assert report["blends"] == 0
    assert len(report["warnings"]) == 1 and report["warnings"][0].startswith(f"{running.name}:")
    assert "trimmed" in report["warnings"][0]
    assert any(running.name in record.getMessage() for record in caplog.records)


def test_a_library_with_no_action_left_is_an_error_and_nothing_is_written(takes, tmp_path,
                                                                          monkeypatch, capsys):
    boxing, _ = takes
    trim_everything(monkeypatch)
    with pytest.raises(EmptyLibrary, match="no action is left"):
        build_library([boxing], "boxer", "boxer")
    take = tmp_path / "boxing.bvh"
    write_bvh(str(take), boxing)
    out = tmp_path / "boxer.usdc"
    assert main(["ingest", str(take), "--performer", "boxer", "-o", str(out), "--quiet"]) == 2
    assert "no action is left" in capsys.readouterr().err
    assert not out.exists()
