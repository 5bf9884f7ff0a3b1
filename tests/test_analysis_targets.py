"""Measured targets of the capture analysis: sample performers against their labels, real CMU
capture against the fixed reference metrics. Figures are those the benchmark
``benchmarks/bench_ingest.py`` prints; the pins sit a little below the measured values."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
import reference_metrics
from analysis_eval import score
from conftest import mocap_take

from usdfight.analysis.library import build_library
from usdfight.motion.bvh import read_bvh

synth = pytest.importorskip("usdfight.synth")

SEEDS = (1, 2, 3)


@pytest.fixture(scope="module")
def sample_scores() -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for performer in ("energetic", "tired", "runner"):
        out[performer] = []
        for seed in SEEDS:
            clip, segments = synth.generate_take(performer, 60.0, seed)
            library, _ = build_library([clip], "sample", performer)
            out[performer].append(score(library, segments, clip.fps, clip.frame_count))
    return out


def _mean(rows: list[dict], key: str) -> float:
    return float(np.nanmean([row[key] for row in rows]))


@pytest.mark.parametrize("performer", ["energetic", "tired"])
def test_boxing_performers_are_cut_and_labelled_like_their_answer_sheets(sample_scores, performer):
    # Measured (benchmarks/bench_ingest.py, seeds 1-3): energetic F1 0.95, kind 0.97, label
    # 0.88, height+direction 0.90; tired F1 0.94, kind 0.97, label 0.90, height+direction 0.93.
    # The targets: F1 >= 0.90, kind >= 0.90, label >= 0.80, height+direction >= 0.80.
    rows = sample_scores[performer]
    assert _mean(rows, "boundary_f1") >= 0.90
    assert _mean(rows, "kind") >= 0.90
    assert _mean(rows, "label") >= 0.80
    assert _mean(rows, "height_direction") >= 0.80


def test_runner_is_cut_stride_by_stride_and_labelled_as_running(sample_scores):
    # Measured: 2.0 actions a second, F1 0.92, kind 1.00, label 0.90 (the answer sheet cuts a
    # run at the centre of every support phase, as the segmenter does).
    rows = sample_scores["runner"]
    assert all(1.5 <= row["actions_per_second"] <= 3.0 for row in rows)
    assert _mean(rows, "boundary_f1") >= 0.90
    assert _mean(rows, "kind") >= 0.90
    assert _mean(rows, "label") >= 0.80


@pytest.fixture(scope="module")
def cmu_libraries():
    out = {}
    for key in ("14_01", "14_02", "13_17", "14_06"):
        path = mocap_take(key)
        clip = read_bvh(path)
        library, report = build_library([clip], "cmu", "cmu")
        out[key] = (path, clip, library, report)
    return out


@pytest.mark.parametrize("key", ["14_01", "14_02", "13_17"])
def test_cmu_boxing_gives_thirty_to_sixty_actions_a_minute_cut_in_double_support(cmu_libraries,
                                                                                  key):
    path, clip, library, _report = cmu_libraries[key]
    per_minute = len(library.actions) / (clip.duration / 60.0)
    assert 30.0 <= per_minute <= 60.0
    double = reference_metrics.double_support_mask(reference_metrics.load_bvh(path))
    cuts = sorted({a.start for a in library.actions} | {a.end for a in library.actions})[1:-1]
    assert np.mean(double[cuts]) >= 0.95
    seconds = np.array([(a.end - a.start) / clip.fps for a in library.actions])
    assert seconds.min() >= 0.2 and seconds.max() <= 3.0
    kinds = Counter(a.kind for a in library.actions)
    assert kinds["attack"] >= 0.25 * len(library.actions)


@pytest.mark.parametrize("key", ["14_01", "14_02", "13_17", "14_06"])
def test_cmu_graph_is_strongly_connected_before_repair_with_tight_nodes(cmu_libraries, key):
    _, _, library, report = cmu_libraries[key]
    assert report["lscc_share_before_repair"] >= 0.90
    assert max(node.rms_radius for node in library.nodes) <= 0.05


def test_cmu_warm_up_is_mostly_not_attacks(cmu_libraries):
    _, _, library, _ = cmu_libraries["14_06"]
    kinds = Counter(a.kind for a in library.actions)
    assert kinds["attack"] <= 0.10 * len(library.actions)


def test_any_frame_rate_is_cut_as_well_as_sixty():
    scores = {}
    for fps in (60.0, 30.0, 24.0):
        clip, segments = synth.generate_take("energetic", 30.0, 4, fps=fps)
        library, _ = build_library([clip], "rate", "energetic")
        scores[fps] = score(library, segments, clip.fps, clip.frame_count)
    for fps in (30.0, 24.0):
        assert scores[fps]["boundary_f1"] >= scores[60.0]["boundary_f1"] - 0.08
        assert scores[fps]["kind"] >= scores[60.0]["kind"] - 0.08
