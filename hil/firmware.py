"""The firmware image as a process: find or build it, start it, watch it, stop it."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
from pathlib import Path

from hil import paths
from hil.errors import EnvironmentProblemError

FIRMWARE_SRC = paths.firmware_src()
BUILD_DIR = paths.fw_build_dir()
FIRMWARE_NAME = "forcehil-fw"
LOCKSTEP_TARGET = "forcehil_lockstep"
TRACE_WRITER_TARGET = "forcehil_mcapblock"  # hil/trace/mcapwrite.py's per-message work


def firmware_path(build: bool = True) -> Path:
    """The firmware executable: $FORCEHIL_FIRMWARE, or forcehil's build (built if needed)."""
    env = os.environ.get("FORCEHIL_FIRMWARE")
    if env:
        p = Path(env)
        if not (p.is_file() and os.access(p, os.X_OK)):
            raise EnvironmentProblemError(f"FORCEHIL_FIRMWARE={env}: not an executable file")
        return p
    exe = BUILD_DIR / FIRMWARE_NAME
    if build and os.environ.get("FORCEHIL_IN_VM") != "1":  # the host builds; cmake is slow there
        build_firmware()
    if not exe.exists():
        raise EnvironmentProblemError(f"firmware not built: {exe} is missing (run `make firmware`)")
    return exe


def cmake_build(build_dir: Path, target: str | tuple[str, ...],
                options: dict[str, str] | None = None, what: str = "firmware") -> None:
    """Configure ``build_dir`` (once, with ``options`` as -D settings) and build ``target``
    (or targets) of firmware_c; quiet when up to date. The one place the harness calls
    CMake."""
    if shutil.which("cmake") is None or shutil.which("cc") is None:
        raise EnvironmentProblemError(f"building the {what} needs cmake and a C compiler "
                                      "(apt-get install cmake gcc)")
    if not (build_dir / "CMakeCache.txt").exists():
        cfg = ["cmake", "-S", str(FIRMWARE_SRC), "-B", str(build_dir),
               "-DCMAKE_BUILD_TYPE=Release",
               *[f"-D{k}={v}" for k, v in
                 {**paths.cmake_source_options(), **(options or {})}.items()]]
        r = subprocess.run(cfg, capture_output=True, text=True)
        if r.returncode != 0:
            raise EnvironmentProblemError(f"cmake configure of the {what} failed:\n"
                                          f"{r.stdout}{r.stderr}")
    targets = (target,) if isinstance(target, str) else target
    r = subprocess.run(["cmake", "--build", str(build_dir), "--target", *targets, "-j2"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise EnvironmentProblemError(f"{what} build failed:\n{r.stdout}{r.stderr}")


def build_firmware(build_dir: Path = BUILD_DIR, sanitize: bool = False) -> None:
    """Configure (once) and build the firmware, the bus listener a HIL run records with
    (can_spool: an installed forcehil has no `make firmware`) and the libraries of the
    loop and the trace writer; quiet when up to date."""
    opts = {"FORCEHIL_SANITIZE": "ON" if sanitize else "OFF"}
    cmake_build(build_dir, FIRMWARE_NAME, opts)
    cmake_build(build_dir, "can_spool", opts, what="bus listener")
    cmake_build(build_dir, (LOCKSTEP_TARGET, TRACE_WRITER_TARGET), opts,
                what="lockstep and trace writer libraries")


def lockstep_library(build: bool = True) -> Path | None:
    """The C tick block of plant_emulator.lockstep, built with the firmware, and handed to it
    (an installed copy builds into the user cache, which plant_emulator does not know);
    None where it is not built (the lockstep loop then ticks in Python)."""
    from plant_emulator import lockstep_c

    lib = BUILD_DIR / lockstep_c.LIB_NAME
    if build and os.environ.get("FORCEHIL_IN_VM") != "1":
        try:
            cmake_build(BUILD_DIR, LOCKSTEP_TARGET, what="lockstep library")
        except EnvironmentProblemError:
            if not lib.exists():
                return None
    if not lib.exists():
        return None
    lockstep_c.use_library(lib)
    return lib


class FirmwareProcess:
    def __init__(self, exe: Path, args: list[str], log_path: Path) -> None:
        self.exe = exe
        self.argv = [str(exe), *args]
        self.log_path = log_path
        self._log = log_path.open("wb")
        self.proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=self._log,
                                     stderr=subprocess.STDOUT, start_new_session=True)

    def why_dead(self) -> str | None:
        """None while running; otherwise how it ended, with its last output line."""
        rc = self.proc.poll()
        if rc is None:
            return None
        how = (f"killed by signal {signal.Signals(-rc).name}" if rc < 0
               else f"exited with code {rc}")
        last = self.last_line()
        return f"firmware process (pid {self.proc.pid}) {how}" + (f": {last}" if last else "")

    def last_line(self) -> str:
        self._log.flush()
        try:
            lines = self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return lines[-1] if lines else ""

    def stop(self, timeout_s: float = 3.0) -> int | None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode
