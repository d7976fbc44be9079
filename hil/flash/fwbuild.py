"""Build the firmware at a given version and make an image of it (tests, bench).

    python -m hil.flash.fwbuild 2.0.0 3.0.0     # build/fw-v2.0.0/forcehil-fw, ...

The payload is the stripped executable: what a slot holds and the boot stage execs.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from hil import paths
from hil.firmware import FIRMWARE_NAME, cmake_build


def build_dir(version: str) -> Path:
    return paths.build_root() / f"fw-v{version}"


def build_version(version: str) -> Path:
    """The stripped forcehil-fw of this version (built once, then kept up to date)."""
    bdir = build_dir(version)
    cmake_build(bdir, FIRMWARE_NAME, {"FORCEHIL_FW_VERSION": version}, f"firmware v{version}")
    exe, out = bdir / FIRMWARE_NAME, bdir / f"{FIRMWARE_NAME}.stripped"
    if not out.exists() or out.stat().st_mtime < exe.stat().st_mtime:
        strip = shutil.which("strip")
        if strip is None:
            shutil.copy2(exe, out)
        else:
            subprocess.run([strip, "-o", str(out), str(exe)], check=True)
    return out


def main(argv: list[str] | None = None) -> int:
    for v in argv if argv is not None else sys.argv[1:]:
        print(build_version(v))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
