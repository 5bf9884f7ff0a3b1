"""``usdfight solve --preview`` renders the result in the same run, off-screen."""

from __future__ import annotations

from conftest import REPO

from usdfight import cli
from usdfight.preview.images import read_image


def test_solve_with_preview_writes_one_frame_per_time_code_and_a_contact_sheet(tmp_path):
    out = tmp_path / "out" / "shot_solved.usda"
    code = cli.main(["solve", str(REPO / "stages" / "demo" / "shot.usda"), "-o", str(out),
                     "--frames", "1:12", "--quiet", "--preview"])
    assert code == 0
    preview = out.parent / "preview"
    frames = sorted(preview.glob("preview.*.png"), key=lambda p: int(p.name.split(".")[1]))
    assert [f.name for f in frames] == [f"preview.{n:04d}.png" for n in range(1, 13)]
    sheet, _ = read_image(preview / "contact_sheet.png")
    assert sheet.shape[0] > 100 and sheet.shape[1] > 100
    assert sheet.std() > 5.0  # not a blank image
