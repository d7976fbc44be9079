"""HIL rigs as labgrid places, all real: a labgrid coordinator, two labgrid exporters each
exporting a rig (a vcan bus with a spawned drive) as a ForcehilCANPort, places made
through labgrid's client session, and `hil suite --places tag=forcehil` running the
Table 1 suite across both places. A place someone else holds is refused or waited for;
a SIGKILLed run's places are released (by its keeper)."""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
TABLE1 = ROOT / "scenarios" / "paper" / "table1"
# `lab`: `make test-lab`, not `make test`: about 30 min under TCG (docs/scale-out.md)
pytestmark = [pytest.mark.hil, pytest.mark.lab]
BIN = Path(sys.executable).parent
RIGS = {"rig-a": "vcan0", "rig-b": "vcan1"}
POWERED = ("rig-p", "vcan2")  # a drive the harness does not start, behind a power switch


class Relay:
    """The power switch of rig-p: an HTTP relay in the protocol of labgrid's `simplerest`
    power backend (GET /relay/0/1 on, /relay/0/0 off, /relay/0 state), switching the
    drive's power: the Linux firmware process on vcan2, as a network PDU switches a board.
    """

    def __init__(self, firmware: Path, log: Path) -> None:
        import http.server

        self.firmware, self.log = firmware, log
        self.proc: subprocess.Popen[bytes] | None = None
        self.switched: list[int] = []
        relay = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                parts = self.path.strip("/").split("/")
                if len(parts) == 3:
                    relay.set(parts[2] == "1")
                body = b"1" if relay.proc is not None else b"0"
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *a: object) -> None:
                pass

        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()
        self.set(True)

    def set(self, on: bool) -> None:
        if on and self.proc is None:
            with self.log.open("a") as f:
                self.proc = subprocess.Popen(
                    [str(self.firmware), "--channel", POWERED[1], "--node-id", "1",
                     "--watchdog-timeout-ms", "60000"], stdout=f, stderr=subprocess.STDOUT)
            self.switched.append(1)
        elif not on and self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None
            self.switched.append(0)

    def close(self) -> None:
        self.server.shutdown()
        self.set(False)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Lab:
    """Labgrid's own client session, as `labgrid-client` uses it, for one user."""

    def __init__(self, address: str, user: str) -> None:
        from labgrid.remote.client import start_session

        os.environ["LG_USERNAME"] = user  # read by the session at start and on acquire
        try:
            self.s = start_session(address, extra={"args": argparse.Namespace(
                place=None, allow_unmatched=False, kick=False, patterns=[], tags=[])})
        finally:
            del os.environ["LG_USERNAME"]
        self.user = user

    def do(self, what: str, place: str, **args: Any) -> None:
        os.environ["LG_USERNAME"] = self.user
        try:
            self.s.args.place = place
            for k, v in args.items():
                setattr(self.s.args, k, v)
            self.s.loop.run_until_complete(getattr(self.s, what)())
        finally:
            del os.environ["LG_USERNAME"]

    def holder(self, place: str) -> str | None:
        self.s.loop.run_until_complete(self.s.sync_with_coordinator())
        return self.s.places[place].acquired

    def resources(self) -> set[str]:
        self.s.loop.run_until_complete(self.s.sync_with_coordinator())
        return {f"{e}/{g}/{r.cls}" for e, gs in self.s.resources.items()
                for g, rs in gs.items() for r in rs.values()}


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory, firmware_exe: Path) -> Iterator[
        tuple[str, Lab, Path, Relay]]:
    d = tmp_path_factory.mktemp("lab")
    address = f"127.0.0.1:{_free_port()}"
    procs = []
    logs = []

    def start(argv: list[str], name: str) -> None:
        f = (d / f"{name}.log").open("w")
        logs.append(f)
        procs.append(subprocess.Popen(argv, cwd=d, stdout=f, stderr=subprocess.STDOUT,
                                      env=dict(os.environ, PYTHONUNBUFFERED="1")))

    start([str(BIN / "labgrid-coordinator"), "-l", address], "coordinator")
    # an exporter that finds no coordinator ends: they start once it listens
    host, port = address.split(":")
    deadline = time.monotonic() + 600
    while True:
        assert procs[0].poll() is None, (d / "coordinator.log").read_text()
        try:
            socket.create_connection((host, int(port)), timeout=1).close()
            break
        except OSError:
            assert time.monotonic() < deadline, "the coordinator never listened"
            time.sleep(0.5)
    relay = Relay(firmware_exe, d / "rig-p-firmware.log")
    for rig, channel in RIGS.items():
        exp = f"exp-{rig}"
        text = (f"{rig}:\n  ForcehilCANPort:\n    channel: {channel}\n    node_id: 1\n"
                "    drive: spawn\n")
        if rig == "rig-a":  # a second rig on the same exporter's host, with a power switch
            text += (f"{POWERED[0]}:\n  ForcehilCANPort:\n    channel: {POWERED[1]}\n"
                     "    node_id: 1\n    drive: external\n  NetworkPowerPort:\n"
                     "    model: simplerest\n"
                     f"    host: 'http://127.0.0.1:{relay.port}/relay/{{index}}/{{value}}'\n"
                     "    index: 0\n")
        (d / f"{exp}.yaml").write_text(text)
        start([str(BIN / "labgrid-exporter"), "-c", address, "-n", exp,
               str(d / f"{exp}.yaml")], exp)
    try:
        deadline = time.monotonic() + 600
        admin = None
        while admin is None:
            try:
                admin = Lab(address, "ci")
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(1)
        want = {f"exp-{r}/{r}/ForcehilCANPort" for r in RIGS}
        want |= {"exp-rig-a/rig-p/ForcehilCANPort", "exp-rig-a/rig-p/NetworkPowerPort"}
        while not want <= admin.resources():
            dead = [p.args for p in procs if p.poll() is not None]
            assert not dead and time.monotonic() < deadline, (admin.resources(), dead, [
                (d / f"{n}.log").read_text()[-1000:] for n in ("exp-rig-a", "exp-rig-b")])
            time.sleep(1)
        for rig in RIGS:
            admin.do("add_place", rig)
            admin.do("add_match", rig, patterns=[f"exp-{rig}/{rig}/ForcehilCANPort"])
            admin.do("set_tags", rig, tags=["tag=forcehil", f"bus={RIGS[rig]}"])
        admin.do("add_place", "rig-p")
        admin.do("add_match", "rig-p", patterns=["exp-rig-a/rig-p/*"])
        admin.do("set_tags", "rig-p", tags=["tag=powered"])  # not in --places tag=forcehil
        yield address, admin, d, relay
    finally:
        relay.close()
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(30)
        for f in logs:
            f.close()


def _alive_in_group(pgid: int) -> list[str]:
    """Processes of a process group that are not zombies (an orphan's zombie may wait for
    the VM's init to reap it)."""
    out = []
    for st in Path("/proc").glob("[0-9]*/stat"):
        try:
            comm, rest = st.read_text().rsplit(")", 1)
        except OSError:
            continue
        f = rest.split()
        if int(f[2]) == pgid and f[0] != "Z":
            out.append(comm.split("(", 1)[1])
    return out


def _hil(args: list[str], d: Path, name: str, **kw: Any) -> subprocess.Popen[bytes]:
    out, err = (d / f"{name}.stdout").open("w"), (d / f"{name}.stderr").open("w")
    return subprocess.Popen([sys.executable, "-m", "hil.cli", *args], cwd=ROOT, stdout=out,
                            stderr=err, **kw)


def _tiny_suite(d: Path, duration_s: float, power_cycle: bool = False) -> Path:
    """One short Table 1 scenario, its specs needing no model prediction."""
    f = d / f"tiny_{duration_s:g}_{power_cycle}" / "suite.toml"
    f.parent.mkdir(exist_ok=True)
    (f.parent / "step.toml").write_text(
        f'[scenario]\nbase = "{(TABLE1 / "base.toml").as_posix()}"\nname = "step"\n'
        f"duration_s = {duration_s}\npower_cycle = {str(power_cycle).lower()}\n"
        '[firmware]\nmass_rfob_kg = 1.0\n'
        '[[specs]]\nname = "reaches"\nkind = "steady_state"\nsignal = "force_true_n"\n'
        f'window_s = [{duration_s * 0.8:g}, {duration_s:g}]\nexpected = 0.1\n'
        'tolerance_pct = 50.0\n')
    f.write_text('[suite]\nname = "tiny"\nscenarios = ["step.toml"]\n')
    return f


def test_table1_suite_across_two_places(lab: tuple[str, Lab, Path, Relay]) -> None:
    address, admin, d, _ = lab
    out = d / "t1"
    t0 = time.monotonic()
    p = _hil(["suite", "paper/table1", "--out", str(out), "--no-report",
              "--places", "tag=forcehil", "--coordinator", address], d, "t1")
    rc = p.wait(1800)
    stdout = (d / "t1.stdout").read_text()
    assert rc == 0, stdout + (d / "t1.stderr").read_text()
    assert "suite table1: PASS" in stdout
    used: dict[str, int] = {}
    for s in sorted((out / "table1").glob("*/summary.json")):
        md = json.loads(s.read_text())["metadata"]
        assert md["labgrid_place"] in RIGS and md["channel"] == RIGS[md["labgrid_place"]]
        assert "/" in md["labgrid_holder"]  # host/user, as the coordinator knows it
        used[md["labgrid_place"]] = used.get(md["labgrid_place"], 0) + 1
    assert sum(used.values()) == 9 and set(used) == set(RIGS), used  # both places ran
    # the trace itself says where it ran (the MCAP's run metadata record)
    from mcap.reader import make_reader
    with (out / "table1" / "table1_ktn1.0_mn1.0" / "trace.mcap").open("rb") as f:
        md = {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}["forcehil"]
    assert md["labgrid_place"] in RIGS and md["labgrid_exporter"] == f"exp-{md['labgrid_place']}"
    assert admin.holder("rig-a") is None and admin.holder("rig-b") is None
    print(f"table1 across two places: {time.monotonic() - t0:.0f} s")


def test_place_held_by_someone_else_is_refused_then_waited_for(
        lab: tuple[str, Lab, Path, Relay]) -> None:
    address, admin, d, _ = lab

    def alice(what: str) -> None:  # another engineer, with labgrid's own command line
        subprocess.run([str(BIN / "labgrid-client"), "-x", address, "-p", "rig-a", what],
                       env=dict(os.environ, LG_USERNAME="alice"), check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    suite = _tiny_suite(d, 0.2)
    alice("acquire")
    try:
        p = _hil(["suite", str(suite), "--out", str(d / "refused"), "--runs-only",
                  "--place", "rig-a", "--coordinator", address], d, "refused")
        assert p.wait(600) == 2
        err = (d / "refused.stderr").read_text()
        assert "place rig-a is held by" in err and "/alice" in err, err
        assert "--wait" in err and "Traceback" not in err
        assert not (d / "refused" / "tiny" / "suite.json").exists()

        # --wait: alice lets go while the run waits; it then runs on rig-a
        p = _hil(["suite", str(suite), "--out", str(d / "waited"), "--runs-only",
                  "--place", "rig-a", "--coordinator", address, "--wait", "300"], d, "waited")
        threading.Timer(20.0, alice, ("release",)).start()
        assert p.wait(1200) == 0, (d / "waited.stderr").read_text()
        md = json.loads((d / "waited" / "tiny" / "step" / "summary.json").read_text())
        assert md["metadata"]["labgrid_place"] == "rig-a"
    finally:
        if (admin.holder("rig-a") or "").endswith("/alice"):
            alice("release")
    assert admin.holder("rig-a") is None


def test_unknown_place_is_named(lab: tuple[str, Lab, Path, Relay]) -> None:
    address, _, d, _ = lab
    p = _hil(["suite", str(_tiny_suite(d, 0.2)), "--out", str(d / "unknown"), "--runs-only",
              "--place", "rig-z", "--coordinator", address], d, "unknown")
    assert p.wait(600) == 2
    err = (d / "unknown.stderr").read_text()
    assert "--place rig-z: unknown place (known: rig-a, rig-b, rig-p)" in err, err


def test_killed_run_releases_its_places(lab: tuple[str, Lab, Path, Relay]) -> None:
    address, admin, d, _ = lab
    p = _hil(["suite", str(_tiny_suite(d, 5.0)), "--out", str(d / "killed"), "--runs-only",
              "--place", "rig-b", "--coordinator", address], d, "killed",
             start_new_session=True)
    try:
        deadline = time.monotonic() + 900  # the keeper imports labgrid: minutes under TCG
        while admin.holder("rig-b") is None:
            assert p.poll() is None, (d / "killed.stderr").read_text()
            assert time.monotonic() < deadline
            time.sleep(0.5)
        p.send_signal(signal.SIGKILL)
        p.wait(30)
        deadline = time.monotonic() + 60
        while admin.holder("rig-b") is not None:
            assert time.monotonic() < deadline, "the killed run's place was never released"
            time.sleep(0.5)
        # and nothing of the run goes on using the rig (its runner, the drive it spawned)
        while left := _alive_in_group(p.pid):
            assert time.monotonic() < deadline, f"still running after the kill: {left}"
            time.sleep(0.5)
    finally:
        try:  # the run's own children (firmware, recorder, runner): its process group
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_scenario_asking_for_a_power_cycle_gets_one(lab: tuple[str, Lab, Path, Relay]) -> None:
    """rig-p: an external drive behind a power switch. The scenario asks for a power cycle:
    the place's labgrid power driver (NetworkPowerDriver, simplerest) switches the drive
    off and on before the run, and the run meets the drive that booted anew."""
    address, admin, d, relay = lab
    suite = _tiny_suite(d, 0.2, power_cycle=True)
    before = list(relay.switched)
    pid_before = relay.proc.pid if relay.proc else None
    p = _hil(["suite", str(suite), "--out", str(d / "powered"), "--runs-only",
              "--place", "rig-p", "--coordinator", address], d, "powered")
    assert p.wait(600) == 0, (d / "powered.stderr").read_text()
    assert relay.switched[len(before):] == [0, 1]  # off, then on: one cycle
    assert relay.proc is not None and relay.proc.pid != pid_before
    md = json.loads((d / "powered" / "tiny" / "step" / "summary.json").read_text())["metadata"]
    assert md["labgrid_place"] == "rig-p" and md["drive"] == "external"
    assert admin.holder("rig-p") is None

    # a place without a power switch cannot give one: refused before any run
    p = _hil(["suite", str(suite), "--out", str(d / "unpowered"), "--runs-only",
              "--place", "rig-a", "--coordinator", address], d, "unpowered")
    assert p.wait(600) == 2
    err = (d / "unpowered.stderr").read_text()
    assert "asks for a power cycle" in err and "rig-a have no power switch" in err, err
    assert admin.holder("rig-a") is None
