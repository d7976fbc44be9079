"""Where forcehil finds its sources and puts what it builds: the one home for both.

Two layouts, told apart by whether the firmware sources sit beside the packages:

- a source checkout (``make setup``, an editable install): the firmware, the scenarios and
  the test keys are the repository's folders, builds go to ``build/`` as the Makefile's do;
- an installed wheel: they ship as package data under ``hil/_data/`` (``setup.py`` copies
  them in), and builds and caches go to the user's cache directory (platformdirs), in a
  folder per installed copy, because CMake ties a build folder to one source folder.

``FORCEHIL_CACHE_DIR`` moves the builds and caches of either layout.
"""

from __future__ import annotations

import hashlib
import os
from functools import cache
from pathlib import Path

CACHE_ENV = "FORCEHIL_CACHE_DIR"
_PACKAGES = Path(__file__).resolve().parent.parent  # the folder holding hil/
_DATA = Path(__file__).resolve().parent / "_data"  # package data of a wheel (setup.py)


def source_checkout() -> bool:
    """True when running from the repository (the firmware sources beside the packages)."""
    return (_PACKAGES / "firmware_c" / "CMakeLists.txt").is_file()


def _data_root() -> Path:
    return _PACKAGES if source_checkout() else _DATA


def firmware_src() -> Path:
    """The firmware's CMake source folder."""
    return _data_root() / "firmware_c"


def scenarios_dir() -> Path:
    """The shipped scenarios and suites (``paper/``, ``sweeps/``, ...)."""
    return _data_root() / "scenarios"


def test_pubkey() -> Path:
    """The TEST public key the default firmware build trusts (never for a real drive)."""
    rel = Path("tests") / "data" / "keys" / "TEST_ONLY_ed25519.pub"
    return _PACKAGES / rel if source_checkout() else _DATA / "keys" / rel.name


@cache
def build_root() -> Path:
    """Where the firmware, the SIL and lockstep libraries and the caches are built."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser().resolve()
    if source_checkout():
        return _PACKAGES / "build"
    from importlib.metadata import version

    from platformdirs import user_cache_dir

    # one folder per installed copy: a second venv with the same version gets its own build
    tag = hashlib.sha256(str(_DATA).encode()).hexdigest()[:10]
    return Path(user_cache_dir("forcehil")) / f"{version('forcehil')}-{tag}"


def fw_build_dir() -> Path:
    """The firmware build (forcehil-fw, the SIL and lockstep libraries, can_spool)."""
    return build_root() / "fw"


def cmake_source_options() -> dict[str, str]:
    """-D settings a build of an installed copy needs: the key file is not at the
    CMakeLists.txt default (``../tests/...``) there."""
    return {} if source_checkout() else {"FORCEHIL_PUBKEY_FILE": str(test_pubkey())}


def resolve_scenario(path: Path | str) -> Path:
    """A scenario path as given when it exists, else the shipped scenario of that name
    (``paper/table1/ktn1.0_mn1.0.toml``); as given when neither exists (the caller's
    error then names the path the user wrote)."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    shipped = scenarios_dir() / p
    if not shipped.exists() and p.parts and p.parts[0] == "scenarios":
        shipped = scenarios_dir().joinpath(*p.parts[1:])  # "scenarios/paper/...": the repo's
    return shipped if shipped.exists() else p
