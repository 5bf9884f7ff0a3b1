"""The usdFight schema plugin: committed files up to date, registration on import, loud
failure when a stage was opened first, and the plugin shipped inside the wheel."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import usdfight
from usdfight.usd import schemas

REPO = Path(__file__).resolve().parents[1]
SOURCE = REPO / "schemas" / "usdFight"


def _fresh_python(code: str, cwd: Path | str = REPO) -> subprocess.CompletedProcess:
    """Run ``code`` in a new interpreter whose environment does not name the plugin."""
    env = {k: v for k, v in os.environ.items() if k != schemas.PLUGIN_PATH_VARIABLE}
    env["PYTHONPATH"] = str(REPO)
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=120, check=False)


def test_committed_generated_files_match_a_fresh_usdgenschema_run(tmp_path):
    pytest.importorskip("jinja2", reason="usdGenSchema needs jinja2 (the dev/test extra)")
    out = schemas.generate(tmp_path / "usdFight", SOURCE)
    for name in ("generatedSchema.usda", "plugInfo.json"):
        assert (out / name).read_text() == (SOURCE / name).read_text(), (
            f"schemas/usdFight/{name} is stale: regenerate it with usdGenSchema (USD_NOTES.md)")


def test_plug_info_has_no_build_placeholders_and_finds_its_schema():
    text = (SOURCE / "plugInfo.json").read_text()
    assert "@PLUG_INFO" not in text
    body = "".join(line for line in text.splitlines(True) if not line.lstrip().startswith("#"))
    plugin = json.loads(body)["Plugins"][0]
    assert plugin["Type"] == "resource" and "LibraryPath" not in plugin
    assert (SOURCE / plugin["ResourcePath"] / "generatedSchema.usda").is_file()
    assert set(plugin["Info"]["Types"]) == {f"UsdFight{n}" for n in
                                            schemas.TYPED_SCHEMAS + schemas.API_SCHEMAS}


def test_import_sets_plugin_path_without_importing_pxr():
    run = _fresh_python(
        "import os, sys, usdfight\n"
        "print('pxr' in sys.modules)\n"
        "print(os.environ['PXR_PLUGINPATH_NAME'])\n")
    assert run.returncode == 0, run.stderr
    loaded, folder = run.stdout.split()
    assert loaded == "False"
    assert Path(folder) == schemas.plugin_folder()


SCHEMA_PROBE = """
import usdfight
from pxr import Usd, UsdSkel
from usdfight.usd.schemas import ensure_registered
ensure_registered()
stage = Usd.Stage.CreateInMemory()
style = stage.DefinePrim('/Style', 'FightStyle')
action = stage.DefinePrim('/Action', 'FightAction')
xform = stage.DefinePrim('/Plain', 'Xform')
root = stage.DefinePrim('/Fighter', 'SkelRoot')
print('IsA', style.IsA(Usd.Typed), action.IsA('FightAction'), xform.IsA('FightAction'))
print('CanApply', bool(xform.CanApplyAPI('FightAvatarAPI')), bool(root.CanApplyAPI('FightAvatarAPI')))
root.ApplyAPI('FightAvatarAPI')
print('HasAPI', root.HasAPI('FightAvatarAPI'), xform.HasAPI('FightAvatarAPI'))
print('wR', style.GetAttribute('fight:wR').Get())
print('depth', style.GetAttribute('fight:depth').Get())
print('kind', action.GetAttribute('fight:kind').Get())
print('team', repr(root.GetAttribute('fight:team').Get()))
"""


@pytest.mark.parametrize("pxr_first", [False, True], ids=["environment", "plug-registry"])
def test_fresh_interpreter_knows_types_api_and_fallbacks(pxr_first):
    code = ("from pxr import Tf, Usd\n" if pxr_first else "") + SCHEMA_PROBE
    run = _fresh_python(code)
    assert run.returncode == 0, run.stderr
    lines = dict(line.split(" ", 1) for line in run.stdout.strip().splitlines())
    assert lines["IsA"] == "True True False"
    assert lines["CanApply"] == "False True", "FightAvatarAPI must only apply to SkelRoot"
    assert lines["HasAPI"] == "True False"
    assert float(lines["wR"]) == 10.0
    assert lines["depth"] == "3"
    assert lines["kind"] == "unknown"
    assert lines["team"] == "''"


def test_stage_opened_before_import_fails_loudly_with_the_fix():
    run = _fresh_python(
        "from pxr import Usd\n"
        "Usd.Stage.CreateInMemory().DefinePrim('/X', 'Xform')\n"
        "import usdfight\n"
        "from usdfight.errors import SchemasNotRegistered\n"
        "from usdfight.usd.stage import open_stage\n"
        "try:\n"
        f"    open_stage({str(REPO / 'stages' / 'styles.usda')!r})\n"
        "except SchemasNotRegistered as exc:\n"
        "    print('raised', exc)\n")
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("raised ")
    message = run.stdout.strip()
    assert "\n" not in message
    assert f"PXR_PLUGINPATH_NAME={schemas.plugin_folder()}" in message
    assert "usdfight schemas --path" in message


def test_registration_problem_is_empty_in_this_process():
    assert usdfight.__version__
    schemas.ensure_registered()
    assert schemas.registration_problem() == ""


def test_wheel_ships_the_schema_plugin(tmp_path):
    pytest.importorskip("setuptools", reason="building a wheel needs setuptools")
    pytest.importorskip("wheel", reason="building a wheel offline needs the wheel package")
    run = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps",
                          "--no-build-isolation", "-q", "-w", str(tmp_path), str(REPO)],
                         capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    (wheel,) = tmp_path.glob("usdfight-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for name in ("plugInfo.json", "generatedSchema.usda"):
        assert f"usdfight/schemas/usdFight/{name}" in names
