"""Shared fixtures. HIL tests (marker `hil`) need real SocketCAN: run them with
`python -m hil.vcan exec -- python -m pytest -m hil` (the README's test command does)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("hil") is not None:
            item.fixturenames.insert(0, "_needs_vcan")


@pytest.fixture(scope="session")
def _needs_vcan() -> None:
    missing = [c for c in ("vcan0", "vcan1") if not Path(f"/sys/class/net/{c}").exists()]
    if missing:
        pytest.fail(f"HIL test needs SocketCAN interfaces {', '.join(missing)}: run it through "
                    "`python -m hil.vcan exec -- python -m pytest -m hil`", pytrace=False)


@pytest.fixture(scope="session")
def firmware_exe() -> Path:
    import os

    from hil.firmware import firmware_path
    # inside the test VM the build was done on the host (make test-hil); cmake there is slow
    return firmware_path(build=os.environ.get("FORCEHIL_IN_VM") != "1")
