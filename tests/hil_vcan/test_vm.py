"""hil.vcan end to end: commands run where vcan exists (natively, or in the QEMU VM).

These boot a VM per test where the kernel has no CAN (a few seconds each). They are
skipped when neither mode is available here (`python -m hil.vcan check` says why).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.vcan import choose_mode, project_root

HERE = Path(__file__).resolve().parent
ROOT = project_root()
MODE, WHY = choose_mode(1)

pytestmark = pytest.mark.skipif(MODE == "none", reason=f"no vcan here: {WHY}")


def vexec(*cmd: str, n: int = 1, extra: tuple[str, ...] = (), timeout: float = 300,
          env: dict[str, str] | None = None):
    argv = [sys.executable, "-m", "hil.vcan", "exec", "-n", str(n), *extra, "--", *cmd]
    return subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else {**os.environ, **env})


def qemu_pids(marker: str | None = None) -> set[int]:
    """qemu processes; with ``marker``, only those whose environment holds it (so that
    another VM on a shared machine is not taken for ours)."""
    out = subprocess.run(["pgrep", "-f", "qemu-system"], capture_output=True, text=True)
    pids = {int(p) for p in out.stdout.split()}
    if marker is None:
        return pids
    mine = set()
    for p in pids:
        try:
            if marker.encode() in Path(f"/proc/{p}/environ").read_bytes().split(b"\0"):
                mine.add(p)
        except OSError:
            continue  # gone already
    return mine


def test_raw_can_burst_in_order() -> None:
    res = vexec(sys.executable, str(HERE / "can_burst.py"), "1000")
    assert res.returncode == 0, res.stderr
    assert "1000 frames on vcan0 in order" in res.stdout
    print(f"[{MODE}] {res.stdout.strip()}")


def test_pingpong_rate_and_boot_time() -> None:
    res = vexec(sys.executable, str(HERE / "can_pingpong.py"), "3000", extra=("--boot-time",))
    assert res.returncode == 0, res.stderr
    assert "round trips/s" in res.stdout
    print(f"[{MODE}] {res.stdout.strip()} {res.stderr.strip()}")


def test_exit_code_comes_back() -> None:
    assert vexec("sh", "-c", "exit 3").returncode == 3
    assert vexec("false").returncode == 1


def test_stdout_and_stderr_both_come_back() -> None:
    script = "echo to-out; echo to-err >&2; printf 'no newline'"
    res = vexec("sh", "-c", script)
    assert res.returncode == 0
    assert res.stdout == "to-out\nno newline"
    assert res.stderr == "to-err\n"


def test_writable_share_and_environment(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "result.txt"
    script = (
        f'mkdir -p {out.parent} && echo "$FORCEHIL_IN_VM:$FORCEHIL_PROBE:$PWD" > {out}'
        f" && ip link show vcan1 >/dev/null"
    )
    env = {**os.environ, "FORCEHIL_PROBE": "pass-through"}
    argv = [sys.executable, "-m", "hil.vcan", "exec", "-n", "2", "-w", str(tmp_path)]
    res = subprocess.run(
        [*argv, "--", "sh", "-c", script],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    in_vm = "1" if MODE == "vm" else ""
    assert out.read_text() == f"{in_vm}:pass-through:{ROOT}\n"


@pytest.mark.skipif(MODE != "vm", reason="VM mode only")
def test_timeout_kills_the_vm() -> None:
    marker = f"FORCEHIL_TEST_VM={os.getpid()}-{time.monotonic_ns()}"
    t0 = time.monotonic()
    res = vexec("sleep", "600", extra=("--timeout", "20"),
                env=dict([marker.split("=", 1)]))
    assert res.returncode == 125
    assert "did not finish within 20 s" in res.stderr
    assert time.monotonic() - t0 < 60
    assert qemu_pids(marker) == set()


@pytest.mark.skipif(MODE != "vm", reason="VM mode only")
def test_sigterm_leaves_no_qemu_behind() -> None:
    marker = f"FORCEHIL_TEST_VM={os.getpid()}-{time.monotonic_ns()}"
    argv = [sys.executable, "-m", "hil.vcan", "exec", "--", "sh", "-c", "echo started; sleep 600"]
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, text=True,
                            env={**os.environ, **dict([marker.split("=", 1)])})
    assert proc.stdout is not None
    assert proc.stdout.readline() == "started\n"
    # (this also shows the marker reaches QEMU, which the timeout test relies on)
    assert qemu_pids(marker), "no QEMU of ours while the command runs?"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 128 + signal.SIGTERM
    time.sleep(0.5)
    assert qemu_pids(marker) == set()
