"""Preview rendering from arrays: frames, team colours, framing, flashes, images, movies."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from test_preview_data import FIRST_TIME_CODE, humanoid_shot

from usdfight.errors import BadUsage, MissingExtra
from usdfight.preview.camera import auto_camera, project
from usdfight.preview.dailies import PreviewOptions, parse_size, render_preview, select_frames
from usdfight.preview.images import read_image, write_exr
from usdfight.preview.render import TEAM_PALETTE, FrameRenderer, team_colours

SIZE = (320, 180)


def team_pixel_mask(image: np.ndarray, colour: tuple[float, float, float]) -> np.ndarray:
    """``(H, W)`` pixels whose hue lies within 12 degrees of ``colour``'s and are saturated."""
    rgb = image.astype(float) / 255.0
    top, bottom = rgb.max(axis=-1), rgb.min(axis=-1)
    saturation = np.where(top > 0, (top - bottom) / np.maximum(top, 1e-9), 0.0)
    hue = _hue(rgb)
    wanted = _hue(np.array(colour, dtype=float)[None, None, :])[0, 0]
    distance = np.abs((hue - wanted + 180.0) % 360.0 - 180.0)
    return (distance < 12.0) & (saturation > 0.35) & (top > 0.15)


def team_pixel_share(image: np.ndarray, colour: tuple[float, float, float]) -> float:
    """Share of the image's pixels in ``colour`` (see :func:`team_pixel_mask`)."""
    return float(team_pixel_mask(image, colour).mean())


def _hue(rgb: np.ndarray) -> np.ndarray:
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return np.degrees(np.arctan2(np.sqrt(3.0) * (g - b), 2 * r - g - b)) % 360.0


@pytest.fixture(scope="module")
def shot():
    return humanoid_shot(16)


@pytest.fixture(scope="module")
def rendered(shot, tmp_path_factory):
    folder = tmp_path_factory.mktemp("preview")
    options = PreviewOptions(folder / "frames", size=SIZE,
                             contact_sheet=folder / "sheet.png", sheet_frames=6)
    return render_preview(shot, options), folder


def test_every_frame_is_written_once_and_named_by_its_time_code(shot, rendered):
    outputs, folder = rendered
    names = [path.name for path in outputs.frames]
    assert names == [f"preview.{int(FIRST_TIME_CODE) + i}.png" for i in range(shot.frame_count)]
    assert sorted(p.name for p in (folder / "frames").iterdir()) == sorted(names)


def test_no_frame_is_blank_and_every_team_colour_shows_in_every_frame(shot, rendered):
    outputs, _ = rendered
    colours = team_colours(shot.teams())
    for path in outputs.frames:
        image, _ = read_image(path)
        assert image.shape == (SIZE[1], SIZE[0], 3)
        assert image.std() > 10.0, f"{path.name} is nearly uniform"
        for team, colour in colours.items():
            assert team_pixel_share(image, colour) > 0.005, f"{team} missing from {path.name}"


def test_automatic_camera_keeps_every_joint_of_every_fighter_in_frame(shot):
    points = np.concatenate([f.gpos for f in shot.fighters], axis=1)
    camera = auto_camera(points, shot.fps, SIZE[0] / SIZE[1])
    for frame in range(shot.frame_count):
        pixels, depth = project(camera, frame, points[frame], *SIZE)
        assert (depth > 0).all()
        assert (pixels >= 0).all() and (pixels[:, 0] <= SIZE[0]).all()
        assert (pixels[:, 1] <= SIZE[1]).all()


def test_smoothed_camera_still_frames_a_fighter_that_jumps_away_suddenly():
    frames = 60
    points = np.zeros((frames, 2, 3))
    points[:, 0] = (-1.0, 1.0, 0.0)
    points[:, 1] = (1.0, 1.0, 0.0)
    points[30:, 1] = (6.0, 1.5, 2.0)  # a teleport: the worst case for a low-pass
    camera = auto_camera(points, fps=24.0, aspect=16 / 9, smoothing_s=0.5)
    for frame in range(frames):
        pixels, depth = project(camera, frame, points[frame], 1600, 900)
        assert (depth > 0).all()
        assert ((pixels >= 0) & (pixels <= [1600, 900])).all(), frame
    steps = np.linalg.norm(np.diff(camera.position, axis=0), axis=-1)
    assert steps.max() < 0.6  # no cut: the camera glides


def test_struck_fighter_flashes_brighter_at_the_hit_frame(shot):
    quiet = humanoid_shot(16)
    quiet.events = [event for event in quiet.events if event.kind != "hit"]
    hit_frame = 9
    with FrameRenderer(shot, SIZE, overlay=False) as renderer:
        assert renderer.annotations.flash[1, hit_frame] == 1.0
        assert renderer.annotations.flash[1, hit_frame - 1] == 0.0
        assert renderer.annotations.flash[0].max() == 0.0
        assert renderer.annotations.bursts[hit_frame]
        struck = renderer.render(hit_frame).astype(float)
        camera = renderer.camera
    with FrameRenderer(quiet, SIZE, overlay=False, camera=camera) as renderer:
        calm = renderer.render(hit_frame)
    blue = team_colours(shot.teams())["blue"]
    body = team_pixel_mask(calm, blue)
    assert body.sum() > 100
    # Same pose, same camera: only the flash differs, and it lifts the body toward white.
    assert struck[body].mean() > calm[body].astype(float).mean() + 20.0


def test_overlay_labels_follow_the_events(shot):
    with FrameRenderer(shot, SIZE) as renderer:
        annotations = renderer.annotations
        assert annotations.actions[0][1] == "" and annotations.actions[0][2] == "jab"
        assert annotations.damage_taken[1, 8] == 0.0 and annotations.damage_taken[1, 9] == 3.0
        renderer.render(10)
        assert renderer._labels[1].GetInput() == "Blue1\ndmg 3.0"
        assert renderer._labels[0].GetInput() == "Red1\njab"


def test_contact_sheet_opens_with_openimageio_and_holds_the_tiles(rendered):
    outputs, _ = rendered
    sheet, _ = read_image(outputs.contact_sheet)
    # 6 tiles in rows of 4: 2 rows of 180-pixel-high (320 wide) tiles, a title band, gutters
    assert sheet.shape == (28 + 2 * 180 + 3 * 4, 4 * 320 + 5 * 4, 3)
    assert sheet.std() > 10.0


def test_exr_frame_round_trips_shot_frame_and_version_as_half_float(tmp_path):
    import OpenImageIO as oiio

    import usdfight

    image = np.zeros((4, 6, 3), dtype=np.uint8)
    image[..., 0] = 255
    path = write_exr(tmp_path / "f.1001.exr",
                     image, {"usdfight:shot": "shotA", "usdfight:frame": 1001.0,
                             "usdfight:version": usdfight.__version__})
    pixels, header = read_image(path)
    assert header["usdfight:shot"] == "shotA"
    assert header["usdfight:frame"] == 1001.0
    assert header["usdfight:version"] == usdfight.__version__
    assert oiio.ImageInput.open(str(path)).spec().format == oiio.TypeDesc(oiio.HALF)
    assert np.allclose(pixels[..., 0], 1.0) and np.allclose(pixels[..., 1:], 0.0)


def test_exr_option_writes_exr_frames_with_metadata(shot, tmp_path):
    outputs = render_preview(shot, PreviewOptions(tmp_path, frames=(1003, 1004), size=SIZE,
                                                  exr=True))
    assert [p.name for p in outputs.frames] == ["preview.1003.exr", "preview.1004.exr"]
    _, header = read_image(outputs.frames[1])
    assert header["usdfight:shot"] == "testshot" and header["usdfight:frame"] == 1004.0


def test_mp4_holds_every_rendered_frame_and_opens_with_imageio(shot, tmp_path):
    imageio = pytest.importorskip("imageio.v2")
    pytest.importorskip("imageio_ffmpeg")
    outputs = render_preview(shot, PreviewOptions(tmp_path / "f", size=SIZE, every=2,
                                                  mp4=tmp_path / "movie.mp4"))
    reader = imageio.get_reader(str(outputs.movie))
    frames = [frame for frame in reader]
    reader.close()
    assert len(frames) == len(outputs.frames) == 8
    assert frames[0].shape == (SIZE[1], SIZE[0], 3)
    assert not [p for p in tmp_path.iterdir() if ".part" in p.name]


def test_missing_video_extra_names_the_extra_and_writes_nothing(shot, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import now raises ImportError
    with pytest.raises(MissingExtra, match=r"usdfight\[video\]"):
        render_preview(shot, PreviewOptions(tmp_path / "f", size=SIZE,
                                            mp4=tmp_path / "movie.mp4"))
    assert not (tmp_path / "f").exists() and not (tmp_path / "movie.mp4").exists()


def test_frame_range_and_every_select_time_codes(shot):
    assert select_frames(shot, (1003, 1008), 2).tolist() == [2, 4, 6]
    with pytest.raises(BadUsage, match="selects no frame"):
        select_frames(shot, (2000, 2010), 1)
    with pytest.raises(BadUsage, match="--every"):
        select_frames(shot, None, 0)


def test_size_parses_width_by_height():
    assert parse_size("1280x720") == (1280, 720)
    with pytest.raises(BadUsage, match="WIDTHxHEIGHT"):
        parse_size("wide")


def test_teams_named_for_a_colour_get_that_colour_and_others_the_rest():
    colours = team_colours(["Blue", "wolves", "red", "bears"])
    assert colours["Blue"] == TEAM_PALETTE[1] and colours["red"] == TEAM_PALETTE[0]
    assert colours["wolves"] == TEAM_PALETTE[2] and colours["bears"] == TEAM_PALETTE[3]
    assert len(set(colours.values())) == 4


def test_overlay_shows_the_action_label_rather_than_its_name():
    shot = humanoid_shot(12)
    shot.fighters[0].action_labels = {"jab": "straight"}  # the event names action "jab"
    with FrameRenderer(shot, SIZE) as renderer:
        assert renderer.annotations.actions[0][5] == "straight"


def test_same_shot_renders_to_identical_bytes(shot, tmp_path):
    first = render_preview(shot, PreviewOptions(tmp_path / "a", frames=(1008, 1010), size=SIZE))
    second = render_preview(shot, PreviewOptions(tmp_path / "b", frames=(1008, 1010), size=SIZE))
    assert [p.read_bytes() for p in first.frames] == [p.read_bytes() for p in second.frames]


def test_crowd_labels_show_only_around_hits(shot):
    from dataclasses import replace

    from usdfight.preview.render import CROWD_LABELS, annotate

    assert annotate(shot).labelled.all()  # two fighters: always labelled
    crowd = humanoid_shot(72)
    base = crowd.fighters[0]
    crowd.fighters = [replace(base, path=f"/World/F{i}") for i in range(CROWD_LABELS + 1)]
    crowd.events = [replace(crowd.events[1], time=1.0, actor="/World/F0", target="/World/F1")]
    labelled = annotate(crowd).labelled
    hit_frame = 24  # 1.0 s at 24 fps
    assert labelled[0, hit_frame] and labelled[1, hit_frame]
    assert not labelled[2].any()
    assert not labelled[0, 0] and not labelled[1, 71]
