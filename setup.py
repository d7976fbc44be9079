"""The wheel's package data from outside the packages: the firmware sources, the scenarios
and the TEST public key go to ``hil/_data/`` (where ``hil.paths`` looks for them in an
installed copy), so that an installed forcehil builds its firmware and finds its suites.
Everything else is in pyproject.toml."""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
# (source, destination under hil/_data)
DATA = [("firmware_c", "firmware_c"), ("scenarios", "scenarios"),
        ("tests/data/keys/TEST_ONLY_ed25519.pub", "keys/TEST_ONLY_ed25519.pub")]
SKIP = shutil.ignore_patterns("__pycache__", "*.pyc", "build", "corpus*")


class BuildPyWithData(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):  # an editable install reads the tree
            return
        dest = Path(self.build_lib) / "hil" / "_data"
        for src, dst in DATA:
            s, d = HERE / src, dest / dst
            if d.exists():
                shutil.rmtree(d) if d.is_dir() else d.unlink()
            d.parent.mkdir(parents=True, exist_ok=True)
            if s.is_dir():
                shutil.copytree(s, d, ignore=SKIP)
            else:
                shutil.copy2(s, d)


# setuptools' own staging folder, apart from the firmware builds under build/
setup(cmdclass={"build_py": BuildPyWithData}, options={"build": {"build_base": "build/wheel"}})
