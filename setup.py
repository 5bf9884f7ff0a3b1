"""Build hook: ship the top-level ``schemas/usdFight`` plugin inside the wheel.

``schemas/usdFight`` stays the single source of truth (DESIGN.md); at build time its
``plugInfo.json`` and ``generatedSchema.usda`` (and ``schema.usda``, for reference) are
copied to ``usdfight/schemas/usdFight`` in the build tree, where
:func:`usdfight.usd.schemas.plugin_folder` finds them in an installed package. Everything
else is declared in ``pyproject.toml``.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

SCHEMA_FILES = ("plugInfo.json", "generatedSchema.usda", "schema.usda")


class BuildPyWithSchemas(build_py):
    """``build_py`` that also copies the schema plugin into the package."""

    def run(self):
        super().run()
        source = Path(__file__).resolve().parent / "schemas" / "usdFight"
        target = Path(self.build_lib) / "usdfight" / "schemas" / "usdFight"
        target.mkdir(parents=True, exist_ok=True)
        for name in SCHEMA_FILES:
            shutil.copyfile(source / name, target / name)


setup(cmdclass={"build_py": BuildPyWithSchemas})
