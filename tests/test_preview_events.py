"""Preview bursts for blocks, dodges and misses: their own look, at the event point, for a few
frames."""

from __future__ import annotations

import numpy as np
import pytest
from test_preview_data import FPS, humanoid_shot
from test_preview_render import SIZE, team_pixel_mask

from usdfight.preview.camera import project
from usdfight.preview.render import BURST_STYLES, FLASH_SECONDS, FrameRenderer
from usdfight.records import Event

BLOCK_FRAME, HIT_FRAME, DODGE_FRAME, MISS_FRAME, FRAMES = 2, 9, 17, 24, 32
"""The block, the test shot's own hit, the dodge and the miss, far enough apart not to
overlap."""
NEAR_PX = 12.0
"""How close to the projected event point a burst's pixels must lie, pixels."""
JAB_VELOCITY = (5.0, 0.0, 0.0)
"""Red1's fist velocity at the miss, toward Blue1, metres per second."""


@pytest.fixture(scope="module")
def shot():
    """The two test fighters; Blue1 blocks Red1's right fist at frame 2 and dodges it at 17;
    Red1's jab at frame 24 reaches nothing."""
    shot = humanoid_shot(FRAMES)
    fist = shot.fighters[0].gpos[:, 20]  # Red1's RightHand
    shot.events += [
        Event(BLOCK_FRAME / FPS, "block", "/World/Blue1", "/World/Red1", "block", 0.0,
              tuple(fist[BLOCK_FRAME].tolist())),
        Event(DODGE_FRAME / FPS, "dodge", "/World/Blue1", "/World/Red1", "slipLeft", 0.0,
              tuple(fist[DODGE_FRAME].tolist())),
        Event(MISS_FRAME / FPS, "miss", "/World/Red1", "/World/Blue1", "jab", 0.0,
              tuple(fist[MISS_FRAME].tolist()), JAB_VELOCITY),
    ]
    return shot


def burst_frames(shot, renderer, kind: str) -> list[int]:
    return [f for f in range(shot.frame_count)
            if any(b.kind == kind for b in renderer.annotations.bursts[f])]


def pale_pixel_mask(image: np.ndarray) -> np.ndarray:
    """``(H, W)`` bright, nearly grey pixels: the miss streak (fighters, floor and sky are
    either saturated or darker)."""
    rgb = image.astype(float) / 255.0
    top, bottom = rgb.max(axis=-1), rgb.min(axis=-1)
    return (top > 0.62) & (top - bottom < 0.12 * top)


def mark_mask(image: np.ndarray, kind: str) -> np.ndarray:
    """``(H, W)`` pixels showing the burst of ``kind``."""
    if kind == "miss":
        return pale_pixel_mask(image)
    return team_pixel_mask(image, BURST_STYLES[kind].colour)


def test_block_dodge_and_miss_burst_in_their_own_looks_at_the_event_point(shot):
    lasting = round(FLASH_SECONDS * FPS)
    kinds = ("hit", "block", "dodge", "miss")
    assert len({BURST_STYLES[kind].colour for kind in kinds}) == 4
    assert len({BURST_STYLES[kind].shape for kind in ("block", "dodge", "miss")}) == 3
    points = {"block": (BLOCK_FRAME, shot.events[-3].point),
              "dodge": (DODGE_FRAME, shot.events[-2].point),
              "miss": (MISS_FRAME, shot.events[-1].point)}
    with FrameRenderer(shot, SIZE) as renderer:
        for kind, (event_frame, _) in points.items():
            assert burst_frames(shot, renderer, kind) == list(range(event_frame,
                                                                    event_frame + lasting))
        # A block, a dodge or a miss is not a hit: nobody flashes and no damage is counted
        # for it (Blue1 keeps the hit's 3.0 to the end).
        flash, damage = renderer.annotations.flash, renderer.annotations.damage_taken
        assert flash[:, :HIT_FRAME].max() == 0.0 and flash[:, DODGE_FRAME:].max() == 0.0
        assert damage[:, :HIT_FRAME].max() == 0.0
        assert damage[:, -1].tolist() == [0.0, 3.0]
        rows, cols = np.mgrid[0:SIZE[1], 0:SIZE[0]]
        for kind, (event_frame, point) in points.items():
            others = [other for other in points if other != kind]
            for frame in (event_frame, event_frame + 2):
                image = renderer.render(frame)
                assert renderer._title.GetInput().endswith(kind)
                pixel, depth = project(renderer.camera, frame, np.array([point]), *SIZE)
                assert depth[0] > 0
                near = np.hypot(cols - pixel[0, 0], rows - pixel[0, 1]) < NEAR_PX
                assert (mark_mask(image, kind) & near).sum() >= 20, (kind, frame)
                for other in others:  # the caption's white text is pale too: miss near only
                    assert not (mark_mask(image, other) & (near if other == "miss" else True)
                                ).any(), (kind, other, frame)
                assert not team_pixel_mask(image, BURST_STYLES["hit"].colour).any(), (kind, frame)
        # Far from all three (before the block, at the hit, after the miss has faded): none
        # shows.
        for frame in (0, HIT_FRAME + 2, FRAMES - 1):
            image = renderer.render(frame)
            for kind, (_, point) in points.items():
                pixel, _ = project(renderer.camera, frame, np.array([point]), *SIZE)
                # The caption's white text is pale too: look for a miss near its point only.
                near = np.hypot(cols - pixel[0, 0], rows - pixel[0, 1]) < 3 * NEAR_PX \
                    if kind == "miss" else True
                assert not (mark_mask(image, kind) & near).any(), (kind, frame)
                assert kind not in renderer._title.GetInput()
        assert team_pixel_mask(renderer.render(HIT_FRAME + 3), BURST_STYLES["hit"].colour).any()


def test_a_miss_streak_trails_the_point_against_the_strike(shot):
    point = np.array([shot.events[-1].point])
    with FrameRenderer(shot, SIZE) as renderer:
        image = renderer.render(MISS_FRAME)
        ends, _ = project(renderer.camera, MISS_FRAME,
                          np.concatenate([point, point + 0.1 * np.asarray(JAB_VELOCITY) / 5.0]),
                          *SIZE)
    forward = (ends[1] - ends[0]) / np.linalg.norm(ends[1] - ends[0])  # pixels, x right, y down
    rows, cols = np.mgrid[0:SIZE[1], 0:SIZE[0]]
    near = np.hypot(cols - ends[0, 0], rows - ends[0, 1]) < 3 * NEAR_PX
    ys, xs = np.nonzero(pale_pixel_mask(image) & near)
    offsets = np.stack([xs, ys], axis=1) - ends[0]
    along, across = offsets @ forward, offsets @ [-forward[1], forward[0]]
    # The speed lines lie behind the fist (against its velocity) ...
    assert len(xs) >= 40 and along.max() < 0.0
    # ... and run along the strike: the streak is longer than it is wide.
    assert np.ptp(along) > 1.2 * np.ptp(across)
