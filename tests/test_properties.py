"""Property-based tests (hypothesis): mutated BVH files and mutated shot stages never make
the readers raise anything but the project's own errors (``UsdFightError`` subclasses).

The examples are derandomized so CI is reproducible; to explore new ones, run with
``USDFIGHT_HYPOTHESIS_RANDOM=1``."""

from __future__ import annotations

import importlib.util
import os
import tempfile
from pathlib import Path

from conftest import REPO
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pxr import Sdf

from usdfight.errors import UsdFightError
from usdfight.motion.bvh import read_bvh
from usdfight.usd.shot import read_shot
from usdfight.usd.validate import validate_file

BAD = REPO / "tests" / "data" / "bad"
_spec = importlib.util.spec_from_file_location("make_corpus", BAD / "make_corpus.py")
corpus = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(corpus)

GOOD_BVH = corpus.bvh_text(frames=6)
GOOD_SHOT = corpus.shot_text()
SCRATCH = Path(tempfile.mkdtemp(prefix="usdfight-properties-"))
# Keep the helper library layers open so every mutated shot reuses them (speed only).
_KEEP = [Sdf.Layer.FindOrOpen(str(BAD / "_library_small.usdc")),
         Sdf.Layer.FindOrOpen(str(BAD / "_library_runner.usdc"))]

TOKENS = ["nan", "inf", "-1", "0", "1e308", "{", "}", "CHANNELS", "JOINT", "ROOT", "End Site",
          "OFFSET", "MOTION", "Frames:", "Frame Time:", "\x00", "\n", " ", "3", "6", "é",
          "Xrotation", "Yposition", "@", "<", ">", "(", ")", "=", '"', "def", "over", "rel",
          "uniform", "token", "int", "double", "float", "string", "/Shot/Red", "</Styles/Chaser>",
          "fight:depth", "fight:library", "fight:startFrame", "SkelRoot", "FightShot", "Xform"]


@st.composite
def mutated(draw, text: str) -> bytes:
    """``text`` with a few random edits: cuts, deletions, duplications and token inserts."""
    data = text
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["truncate", "delete", "insert", "duplicate", "replace"]))
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        span = draw(st.integers(1, 40))
        if kind == "truncate":
            data = data[:at]
        elif kind == "delete":
            data = data[:at] + data[at + span:]
        elif kind == "insert":
            data = data[:at] + draw(st.sampled_from(TOKENS)) + data[at:]
        elif kind == "duplicate":
            data = data[:at] + data[at:at + span] + data[at:]
        else:
            words = data.split(" ")
            index = draw(st.integers(0, max(len(words) - 1, 0)))
            words[index] = draw(st.sampled_from(TOKENS))
            data = " ".join(words)
    return data.encode("utf-8", "surrogatepass")


def _write(name: str, data: bytes) -> Path:
    path = SCRATCH / name
    path.write_bytes(data)
    return path


@settings(max_examples=1500, deadline=None, derandomize=not os.environ.get("USDFIGHT_HYPOTHESIS_RANDOM"),
          suppress_health_check=list(HealthCheck))
@given(mutated(GOOD_BVH))
def test_mutated_bvh_reads_or_raises_only_project_errors(data):
    path = _write("take.bvh", data)
    try:
        clip = read_bvh(path)
    except UsdFightError:
        return
    assert clip.frame_count >= 1 and clip.lrot.shape[1] == clip.skeleton.joint_count


@settings(max_examples=60, deadline=None, derandomize=not os.environ.get("USDFIGHT_HYPOTHESIS_RANDOM"),
          suppress_health_check=list(HealthCheck))
@given(st.binary(max_size=600))
def test_random_bytes_as_bvh_raise_only_project_errors(data):
    try:
        read_bvh(_write("noise.bvh", data))
    except UsdFightError:
        pass


_COUNT = [0]


@settings(max_examples=500, deadline=None, derandomize=not os.environ.get("USDFIGHT_HYPOTHESIS_RANDOM"),
          suppress_health_check=list(HealthCheck))
@given(mutated(GOOD_SHOT))
def test_mutated_shot_validates_and_reads_or_raises_only_project_errors(data):
    _COUNT[0] += 1  # a new name each time: USD keeps layers it has opened by identifier
    path = BAD / f".property_shot_{_COUNT[0]}.usda"  # beside the corpus: relative paths resolve
    path.write_bytes(data)
    try:
        try:
            validate_file(path)
        except UsdFightError:
            pass
        try:
            read_shot(path)
        except UsdFightError:
            pass
    finally:
        path.unlink()
