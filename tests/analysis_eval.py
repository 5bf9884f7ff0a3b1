"""Scoring an ingested library against a sample take's answer sheet (tests and benchmarks only).

The analysis never sees labels; this module compares its output with them afterwards:

- **boundary F1**: predicted internal cuts against label boundaries, one-to-one matches
  within a tolerance (0.1 s). Every cut counts: the runner's labels cut a run step by step
  at the centre of each support phase, as the paper's rule does.
- **kind, label, height/direction accuracy**: each predicted action is compared with the
  labelled segment it overlaps most; height and direction are scored on labelled attacks and
  defenses.
"""

from __future__ import annotations

import numpy as np


def boundary_f1(predicted: list[int], truth: list[int], tolerance: int) -> float:
    """F1 of one-to-one matches between predicted and true boundary frames within ``tolerance``."""
    used: set[int] = set()
    matched = 0
    truth_arr = np.asarray(sorted(truth))
    for frame in sorted(predicted):
        if truth_arr.size == 0:
            break
        order = np.argsort(np.abs(truth_arr - frame), kind="stable")
        for index in order:
            if abs(int(truth_arr[index]) - frame) > tolerance:
                break
            if int(index) not in used:
                used.add(int(index))
                matched += 1
                break
    precision = matched / max(len(predicted), 1)
    recall = matched / max(len(truth), 1)
    return 0.0 if matched == 0 else 2 * precision * recall / (precision + recall)


def score(library, segments: list[dict], fps: float, frame_count: int) -> dict[str, float]:
    """Boundary F1 and accuracies of ``library`` (one take) against its label ``segments``."""
    truth = [s["start"] for s in segments[1:]]
    cuts = sorted({a.start for a in library.actions} | {a.end for a in library.actions}
                  - {0, frame_count - 1})
    tolerance = round(0.1 * fps)
    kind = label = placed = placed_total = 0
    for action in library.actions:
        overlaps = [min(action.end, s["end"]) - max(action.start, s["start"]) for s in segments]
        segment = segments[int(np.argmax(overlaps))]
        kind += action.kind == segment["kind"]
        label += action.label == segment["label"]
        if segment["kind"] in ("attack", "defense"):
            placed_total += 1
            placed += (action.height == segment["height"]
                       and action.direction == segment["direction"])
    count = max(len(library.actions), 1)
    return {"boundary_f1": boundary_f1(cuts, truth, tolerance), "kind": kind / count,
            "label": label / count,
            "height_direction": placed / placed_total if placed_total else float("nan"),
            "actions_per_second": len(library.actions) / max((frame_count - 1) / fps, 1e-9)}
