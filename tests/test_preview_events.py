"""Preview bursts for blocks and dodges: their own colour, at the event point, for a few frames."""

from __future__ import annotations

import numpy as np
import pytest
from test_preview_data import FPS, humanoid_shot
from test_preview_render import SIZE, team_pixel_mask

from usdfight.preview.camera import project
from usdfight.preview.render import BURST_STYLES, FLASH_SECONDS, FrameRenderer
from usdfight.records import Event

BLOCK_FRAME, HIT_FRAME, DODGE_FRAME, FRAMES = 2, 9, 17, 24
"""The block, the test shot's own hit and the dodge, far enough apart not to overlap."""
NEAR_PX = 12.0
"""How close to the projected event point a burst's pixels must lie, pixels."""


@pytest.fixture(scope="module")
def shot():
    """The two test fighters; Blue1 blocks Red1's right fist at frame 2 and dodges it at 17."""
    shot = humanoid_shot(FRAMES)
    fist = shot.fighters[0].gpos[:, 20]  # Red1's RightHand
    shot.events += [
        Event(BLOCK_FRAME / FPS, "block", "/World/Blue1", "/World/Red1", "block", 0.0,
              tuple(fist[BLOCK_FRAME].tolist())),
        Event(DODGE_FRAME / FPS, "dodge", "/World/Blue1", "/World/Red1", "slipLeft", 0.0,
              tuple(fist[DODGE_FRAME].tolist())),
    ]
    return shot


def burst_frames(shot, renderer, kind: str) -> list[int]:
    return [f for f in range(shot.frame_count)
            if any(b.kind == kind for b in renderer.annotations.bursts[f])]


def test_block_and_dodge_burst_in_their_own_colours_at_the_event_point(shot):
    lasting = round(FLASH_SECONDS * FPS)
    colours = {kind: BURST_STYLES[kind].colour for kind in ("hit", "block", "dodge")}
    assert len(set(colours.values())) == 3
    points = {"block": (BLOCK_FRAME, shot.events[-2].point),
              "dodge": (DODGE_FRAME, shot.events[-1].point)}
    with FrameRenderer(shot, SIZE) as renderer:
        assert burst_frames(shot, renderer, "block") == list(range(BLOCK_FRAME,
                                                                   BLOCK_FRAME + lasting))
        assert burst_frames(shot, renderer, "dodge") == list(range(DODGE_FRAME,
                                                                   DODGE_FRAME + lasting))
        # A block or a dodge is not a hit: nobody flashes and no damage is counted before it.
        assert renderer.annotations.flash[:, :HIT_FRAME].max() == 0.0
        assert renderer.annotations.damage_taken[:, :HIT_FRAME].max() == 0.0
        rows, cols = np.mgrid[0:SIZE[1], 0:SIZE[0]]
        for kind, (event_frame, point) in points.items():
            other = "dodge" if kind == "block" else "block"
            for frame in (event_frame, event_frame + 2):
                image = renderer.render(frame)
                assert renderer._title.GetInput().endswith(kind)
                pixel, depth = project(renderer.camera, frame, np.array([point]), *SIZE)
                assert depth[0] > 0
                near = np.hypot(cols - pixel[0, 0], rows - pixel[0, 1]) < NEAR_PX
                assert (team_pixel_mask(image, colours[kind]) & near).sum() >= 20, (kind, frame)
                assert not team_pixel_mask(image, colours[other]).any(), (kind, frame)
                assert not team_pixel_mask(image, colours["hit"]).any(), (kind, frame)
        # Far from both (before the block, at the hit, after the dodge has faded): neither shows.
        for frame in (0, HIT_FRAME + 2, FRAMES - 1):
            image = renderer.render(frame)
            for kind in ("block", "dodge"):
                assert not team_pixel_mask(image, colours[kind]).any(), (kind, frame)
                assert kind not in renderer._title.GetInput()
        assert team_pixel_mask(renderer.render(HIT_FRAME + 3), colours["hit"]).any()
