"""Reading a solved shot stage for the preview, and the ``usdfight preview`` verb."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO
from test_preview_data import FIRST_TIME_CODE, FPS, fighter_specs, humanoid, write_solved_stage

from usdfight import cli
from usdfight.errors import BadInput
from usdfight.motion.skeleton import fk
from usdfight.preview.camera import project
from usdfight.preview.images import read_image

FRAMES = 12


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    return write_solved_stage(tmp_path_factory.mktemp("solved") / "shot_solved.usda", FRAMES)


def test_fighters_come_back_in_metres_y_up_from_a_z_up_centimetre_stage(solved):
    from usdfight.usd.solved import read_solved

    shot = read_solved(solved)
    assert shot.name == "shot"
    assert shot.fps == FPS
    assert shot.time_codes.tolist() == [FIRST_TIME_CODE + i for i in range(FRAMES)]
    assert [f.path for f in shot.fighters] == ["/World/Blue1", "/World/Red1"]
    assert [f.team for f in shot.fighters] == ["blue", "red"]
    expected = {path: fk(lrot, lpos, humanoid().parents)[1]
                for path, _, lrot, lpos in fighter_specs(FRAMES)}
    for fighter in shot.fighters:
        assert np.abs(fighter.gpos - expected[fighter.path]).max() < 1e-4
        assert humanoid().names[fighter.head] == "Head"
        assert fighter.capsule_joints.shape[0] >= 15


def test_events_come_back_in_seconds_from_the_first_frame_and_metres(solved):
    from usdfight.usd.solved import read_solved

    shot = read_solved(solved)
    kinds = [(event.kind, event.actor, event.target) for event in shot.events]
    assert kinds == [("launch", "/World/Red1", "/World/Blue1"),
                     ("hit", "/World/Red1", "/World/Blue1")]
    hit = shot.events[1]
    assert hit.time == pytest.approx(9 / FPS)
    assert hit.damage == pytest.approx(3.0)
    blue = next(f for f in shot.fighters if f.path == "/World/Blue1")
    assert np.allclose(hit.point, blue.gpos[9, blue.head], atol=1e-4)


def test_frame_range_limits_what_is_read(solved):
    from usdfight.usd.solved import read_solved

    shot = read_solved(solved, frames=(1004, 1006))
    assert shot.time_codes.tolist() == [1004.0, 1005.0, 1006.0]
    assert shot.fighters[0].gpos.shape[0] == 3
    assert shot.events[1].time == pytest.approx((1010 - 1004) / FPS)


def test_named_stage_camera_is_read_in_metres_y_up_and_frames_the_fighters(solved):
    from usdfight.usd.solved import read_solved

    shot = read_solved(solved, camera="/World/Cam")
    camera = shot.camera
    assert camera.name == "/World/Cam"
    assert np.allclose(camera.position[0], [0.0, 1.5, 6.0], atol=1e-6)
    assert np.allclose(camera.target[0], [0.0, 1.5, 0.0], atol=1e-6)
    assert np.allclose(camera.up[0], [0.0, 1.0, 0.0], atol=1e-6)
    assert 20.0 < camera.fov_deg[0] < 60.0
    points = np.concatenate([f.gpos for f in shot.fighters], axis=1)
    pixels, depth = project(camera, 0, points[0], 640, 360)
    assert (depth > 0).all() and ((pixels >= 0) & (pixels <= [640, 360])).all()


def test_camera_path_that_is_no_camera_names_the_cameras_there(solved):
    from usdfight.usd.solved import read_solved

    with pytest.raises(BadInput, match="/World/Cam"):
        read_solved(solved, camera="/World/Red1")


def test_preview_verb_writes_the_frames_asked_for(solved, tmp_path):
    out = tmp_path / "preview"
    code = cli.main(["preview", str(solved), "-o", str(out), "--frames", "1002:1007",
                     "--every", "2", "--size", "160x90", "--quiet",
                     "--contact-sheet", str(tmp_path / "sheet.png")])
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "preview.1002.png", "preview.1004.png", "preview.1006.png"]
    image, header = read_image(out / "preview.1004.png")
    assert image.shape == (90, 160, 3)
    assert header["usdfight:frame"] == "1004" and header["usdfight:shot"] == "shot"
    assert (tmp_path / "sheet.png").is_file()


def test_preview_verb_through_a_stage_camera(solved, tmp_path):
    code = cli.main(["preview", str(solved), "-o", str(tmp_path), "--frames", "1001:1001",
                     "--size", "160x90", "--camera", "/World/Cam", "--quiet"])
    assert code == 0
    assert (tmp_path / "preview.1001.png").is_file()


def test_preview_verb_refuses_a_bad_range_with_exit_2(solved, tmp_path, capsys):
    code = cli.main(["preview", str(solved), "-o", str(tmp_path / "p"), "--frames", "3000:3010"])
    assert code == 2
    assert "selects no frame" in capsys.readouterr().err
    assert not (tmp_path / "p").exists()


def test_show_without_a_display_is_a_one_line_usage_error(solved, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code = cli.main(["preview", str(solved), "-o", str(tmp_path), "--show"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert "--show needs a display" in err and len(err.splitlines()) == 1


def test_event_times_are_plain_floats(solved):
    from usdfight.usd.solved import read_solved

    assert all(type(event.time) is float for event in read_solved(solved).events)


def test_show_plays_the_shot_once_in_a_window_on_a_virtual_display(tmp_path):
    import os
    import shutil
    import subprocess
    import sys

    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb (a virtual X display) is not installed")
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "800x600x24"],
                              pass_fds=(write,), stderr=subprocess.DEVNULL)
    os.close(write)
    try:
        display = os.read(read, 16).decode().strip()
        # A fresh process: VTK picks its window type when first imported.
        script = ("import sys; sys.path.insert(0, 'tests');"
                  "from test_preview_data import humanoid_shot;"
                  "from usdfight.preview.viewer import show;"
                  "print(show(humanoid_shot(12), (320, 180), loop=False))")
        env = dict(os.environ, DISPLAY=f":{display}")
        env.pop("VTK_DEFAULT_OPENGL_WINDOW", None)
        done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                              text=True, timeout=60, cwd=str(REPO), check=False)
    finally:
        server.terminate()
        server.wait(timeout=10)
        os.close(read)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "12"
