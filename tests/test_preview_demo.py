"""End to end: solve the first 48 frames of the demo shot, then preview them."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO
from test_preview_render import team_pixel_share

from usdfight import cli
from usdfight.preview.camera import project
from usdfight.preview.images import read_image

SIZE = (320, 180)
FRAMES = 48


@pytest.fixture(scope="module")
def previewed(tmp_path_factory):
    shot = REPO / "stages" / "demo" / "shot.usda"
    if not shot.is_file():
        pytest.skip(f"no demo shot at {shot}")
    folder = tmp_path_factory.mktemp("demo")
    solved = folder / "shot_solved.usda"
    assert cli.main(["solve", str(shot), "-o", str(solved), "--frames", f"1:{FRAMES}",
                     "--quiet"]) == 0
    arguments = ["preview", str(solved), "-o", str(folder / "frames"), "--size",
                 f"{SIZE[0]}x{SIZE[1]}", "--contact-sheet", str(folder / "sheet.png"),
                 "--quiet"]
    try:
        import imageio_ffmpeg  # noqa: F401
        arguments += ["--mp4", str(folder / "movie.mp4")]
    except ImportError:
        pass
    assert cli.main(arguments) == 0
    return solved, folder


def test_demo_preview_has_one_image_per_frame_none_blank_both_teams_in_each(previewed):
    from usdfight.preview.render import team_colours
    from usdfight.usd.solved import read_solved

    solved, folder = previewed
    names = sorted(p.name for p in (folder / "frames").iterdir())
    assert names == [f"preview.{frame:04d}.png" for frame in range(1, FRAMES + 1)]
    colours = team_colours(read_solved(solved).teams())
    assert set(colours) == {"red", "blue"}
    for name in names:
        image, header = read_image(folder / "frames" / name)
        assert header["usdfight:shot"] == "shot"
        assert image.std() > 10.0, name
        for team, colour in colours.items():
            assert team_pixel_share(image, colour) > 0.005, f"{team} missing from {name}"


def test_demo_camera_keeps_every_joint_of_every_fighter_in_frame(previewed):
    from usdfight.preview.render import FrameRenderer
    from usdfight.usd.solved import read_solved

    shot = read_solved(previewed[0])
    with FrameRenderer(shot, SIZE) as renderer:  # the camera the verb rendered through
        camera = renderer.camera
    for frame in range(shot.frame_count):
        points = np.concatenate([f.gpos[frame] for f in shot.fighters])
        pixels, depth = project(camera, frame, points, *SIZE)
        assert (depth > 0).all()
        assert ((pixels >= 0) & (pixels <= SIZE)).all(), frame


def test_demo_movie_and_contact_sheet_open(previewed):
    _, folder = previewed
    sheet, _ = read_image(folder / "sheet.png")
    assert sheet.ndim == 3 and sheet.std() > 10.0
    if not (folder / "movie.mp4").exists():
        pytest.skip("the video extra (imageio-ffmpeg) is not installed")
    import imageio.v2 as imageio

    reader = imageio.get_reader(str(folder / "movie.mp4"))
    assert sum(1 for _ in reader) == FRAMES
    reader.close()
