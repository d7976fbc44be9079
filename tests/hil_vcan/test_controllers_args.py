"""`python -m hil.vcan exec --can-controllers/--can-bitrate`: bad values are refused with
the option named, before any VM starts (no VM needed here)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from hil.vcan import project_root


@pytest.mark.parametrize(("args", "said"), [
    (["--can-controllers", "9"], "--can-controllers must lie in [0, 8], got 9"),
    (["--can-controllers", "-1"], "--can-controllers must lie in [0, 8], got -1"),
    (["--can-controllers", "2", "--can-bitrate", "2000000"],
     "--can-bitrate must lie in [1, 1000000] bit/s (classic CAN), got 2000000"),
])
def test_bad_controller_options_are_named(args: list[str], said: str) -> None:
    r = subprocess.run([sys.executable, "-m", "hil.vcan", "exec", *args, "--", "true"],
                       cwd=project_root(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 125
    assert r.stderr.strip() == f"hil.vcan: {said}"


def test_controllers_refused_where_the_vm_is_not_allowed() -> None:
    r = subprocess.run([sys.executable, "-m", "hil.vcan", "exec", "--can-controllers", "2",
                        "--", "true"], cwd=project_root(), capture_output=True, text=True,
                       timeout=60, env={**os.environ, "FORCEHIL_IN_VM": "1"})
    assert r.returncode == 125
    assert "--can-controllers: already inside the VM" in r.stderr
