"""The drive as a node on a bus, tried from outside: raw frames from a second writer, a
stream that stops, a force command beyond the limit, the E2E attack rows (a flipped low
position bit, a second node's frames with a bad CRC or a stale counter), UDS TesterPresent
and functional requests. The real firmware process on vcan; the test is the other nodes."""

from __future__ import annotations

import socket
import struct
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

import protocols
from protocols.codec import MessageCodec

pytestmark = pytest.mark.hil

CHANNEL = "vcan3"
NODE = 2
FRAME = struct.Struct("=IB3x8s")
STATES = protocols.drive_states()
FAULTS = {str(n): int(v) for v, n in protocols.load_db().get_message_by_name("STATUS")
          .get_signal_by_name("fault_code").choices.items()}
POS = 5e-3
SPOOF = POS + 0.5e-3  # the second writer's position: 0.5 mm off
TICK_MASK = MessageCodec("SENSOR").signal("tick").mask


@dataclass
class Drive:
    proc: subprocess.Popen[str]
    sock: socket.socket
    codecs: dict[str, MessageCodec]
    ids: dict[str, int]
    seq: int = 0  # the host's COMMAND counter (E2E: it must advance)

    def frame(self, msg: str, **values: float) -> bytes:
        """The data of msg with its E2E CRC for this node; COMMAND seq advances if not given."""
        if msg == "COMMAND" and "seq" not in values:
            self.seq = (self.seq + 1) & 0xFF
            values["seq"] = self.seq
        return self.codecs[msg].encode(values)

    def send_raw(self, msg: str, data: bytes) -> float:
        self.sock.send(FRAME.pack(self.ids[msg], len(data), data))
        return time.monotonic()

    def send(self, msg: str, **values: float) -> float:
        return self.send_raw(msg, self.frame(msg, **values))

    def recv(self, timeout_s: float) -> tuple[int, bytes, float] | None:
        self.sock.settimeout(timeout_s)
        try:
            cid, dlc, data = FRAME.unpack(self.sock.recv(16))
        except TimeoutError:
            return None
        return cid, data[:dlc], time.monotonic()

    def until(self, msg: str, pred, timeout_s: float = 5.0) -> tuple[dict, float]:
        """The next frame of msg whose decoded values satisfy pred."""
        deadline = time.monotonic() + timeout_s
        while (rem := deadline - time.monotonic()) > 0:
            got = self.recv(rem)
            if got is None:
                break
            cid, data, t = got
            if cid == self.ids[msg]:
                v = self.codecs[msg].decode(data)
                if pred(v):
                    return v, t
        raise AssertionError(f"no {msg} as expected within {timeout_s} s")

    def drain(self, quiet_s: float = 0.05) -> list[tuple[str, dict]]:
        names = {v: k for k, v in self.ids.items()}
        out = []
        while (got := self.recv(quiet_s)) is not None:
            cid, data, _ = got
            if cid in names and names[cid] in self.codecs:
                out.append((names[cid], self.codecs[names[cid]].decode(data)))
        return out

    def enable(self, force_n: float = 0.1) -> None:
        self.send("COMMAND", mode=1, clear_fault=0, force_cmd_n=force_n)
        self.until("STATUS", lambda v: int(v["state"]) == STATES["ENABLED"])


def _start(firmware_exe: Path, *extra: str) -> Iterator[Drive]:
    sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    sock.bind((CHANNEL,))
    msgs = ("COMMAND", "SENSOR", "ACTUATION", "STATUS", "STATUS_COUNTERS")
    codecs = {m: MessageCodec(m, NODE) for m in msgs}
    ids = {m: protocols.frame_id(m, NODE) for m in (*msgs, "UDS_REQUEST", "UDS_RESPONSE")}
    proc = subprocess.Popen([str(firmware_exe), "--channel", CHANNEL, "--node-id", str(NODE),
                             *extra], text=True, stderr=subprocess.PIPE)
    d = Drive(proc, sock, codecs, ids)
    try:
        d.until("STATUS", lambda v: int(v["state"]) == STATES["IDLE"], timeout_s=30.0)
        yield d
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        sock.close()


@pytest.fixture
def drive(firmware_exe: Path) -> Iterator[Drive]:
    # generous: inside the test VM the drive runs 15-30 times slower than natively
    yield from _start(firmware_exe, "--watchdog-timeout-ms", "500")


@pytest.mark.parametrize("offset", [-1000, -3, 0, 1, 3, 10, 19])
def test_second_sensor_writer_faults_with_zero_current(drive: Drive, offset: int) -> None:
    drive.enable()
    k = 1000
    for _ in range(20):  # the plant's stream, answered
        drive.send("SENSOR", tick=k, pos_m=POS)
        drive.until("ACTUATION", lambda v, t=k: int(v["tick"]) == t)
        k += 1
    acted_on_spoof = 0
    faulted = None
    for step in range(10):
        drive.send("SENSOR", tick=k, pos_m=POS)
        drive.send("SENSOR", tick=(k + offset) & TICK_MASK, pos_m=SPOOF)
        for name, v in drive.drain(0.05):
            if name == "ACTUATION" and int(v["state"]) == STATES["ENABLED"] and \
                    int(v["tick"]) == (k + offset) & TICK_MASK and offset > 0:
                acted_on_spoof += 1
            if name == "STATUS" and int(v["state"]) == STATES["FAULT"]:
                faulted = (step, int(v["fault_code"]))
            if name == "ACTUATION" and int(v["state"]) == STATES["FAULT"]:
                assert float(v["i_ref_a"]) == 0.0
        if faulted:
            break
        k += 1
    assert faulted is not None, "two SENSOR streams and the drive stayed ENABLED"
    assert faulted[1] == FAULTS["SENSOR_CONFLICT"]
    assert faulted[0] <= 4  # the STATUS may come a step late in the emulated machine
    assert acted_on_spoof <= 3  # DRIVE_REORDER_TICKS + 1 of the other stream, at most
    # and the next SENSOR of either stream gets zero current
    drive.send("SENSOR", tick=k + 50, pos_m=POS)
    v, _ = drive.until("ACTUATION", lambda v: int(v["tick"]) == k + 50)
    assert int(v["state"]) == STATES["FAULT"] and float(v["i_ref_a"]) == 0.0


def test_lost_sensor_stream_commands_zero_at_once(firmware_exe: Path) -> None:
    timeout_ms = 100.0  # the test's own round trips must fit it in the emulated machine
    delays = []
    for drive in _start(firmware_exe, "--watchdog-timeout-ms", f"{timeout_ms:g}"):
        for run in range(3):
            drive.enable(force_n=5.0)  # a large current: i_ref saturates
            k = 100 + 5 * run  # one stream: a gap at the re-enable would be SENSOR_GAP
            last = 0.0
            for i in range(5):
                last = drive.send("SENSOR", tick=k + i, pos_m=POS - 1e-3 * run)
                v, _ = drive.until("ACTUATION", lambda v, t=k + i: int(v["tick"]) == t)
                assert int(v["state"]) == STATES["ENABLED"], (run, i, v)
                assert float(v["i_ref_a"]) != 0.0
            # silence: the drive must send a zero-current ACTUATION for the last tick
            v, t = drive.until("ACTUATION", lambda v: int(v["state"]) == STATES["FAULT"],
                               timeout_s=5.0)
            assert int(v["tick"]) == k + 4 and float(v["i_ref_a"]) == 0.0
            delays.append((t - last) * 1e3)
            st, _ = drive.until("STATUS", lambda v: int(v["state"]) == STATES["FAULT"])
            assert int(st["fault_code"]) == FAULTS["SENSOR_TIMEOUT"]
            drive.send("COMMAND", mode=0, clear_fault=1, force_cmd_n=0.0)
            drive.until("STATUS", lambda v: int(v["state"]) == STATES["IDLE"])
    print(f"zero ACTUATION after the last SENSOR, watchdog {timeout_ms:g} ms: "
          + ", ".join(f"{d:.2f}" for d in delays) + " ms")
    assert all(d >= timeout_ms for d in delays)
    # the port wakes at the watchdog's deadline; allow the emulated machine's latency
    assert all(d < timeout_ms + 50.0 for d in delays), delays


def test_force_beyond_the_limit_is_refused(drive: Drive) -> None:
    drive.enable(force_n=0.1)
    drive.send("SENSOR", tick=7, pos_m=POS)
    drive.until("ACTUATION", lambda v: int(v["tick"]) == 7)
    drive.send("COMMAND", mode=1, clear_fault=0, force_cmd_n=2147.0)
    v, _ = drive.until("ACTUATION", lambda v: int(v["state"]) == STATES["FAULT"])
    assert float(v["i_ref_a"]) == 0.0 and int(v["tick"]) == 7
    st, _ = drive.until("STATUS", lambda v: int(v["state"]) == STATES["FAULT"])
    assert int(st["fault_code"]) == FAULTS["COMMAND_INVALID"]


# -- E2E (protocols/e2e.toml): the attack table's frame rows ------------------------------
POS_BIT0 = MessageCodec("SENSOR").signal("pos_m").start  # SENSOR's lowest position bit


@pytest.fixture
def chatty(firmware_exe: Path) -> Iterator[Drive]:
    """A drive that sends STATUS and STATUS_COUNTERS after every SENSOR it takes; its wall
    watchdog outlasts the test's pauses (a loaded emulated machine stalls for 100s of ms;
    three VMs on two CPUs once stalled one for more than 5 s between enable and SENSOR)."""
    yield from _start(firmware_exe, "--watchdog-timeout-ms", "60000",
                      "--set", "status_decimation=1")


def _flip(data: bytes, bit: int) -> bytes:
    return (int.from_bytes(data, "little") ^ (1 << bit)).to_bytes(len(data), "little")


def _tick(drive: Drive, k: int, *extra: bytes, extra_msg: str = "SENSOR",
          pos_m: float = POS) -> tuple[list[dict], dict]:
    """The plant's SENSOR(k) and then other nodes' frames; (ACTUATIONs, last counters)."""
    drive.send("SENSOR", tick=k, pos_m=pos_m)
    for d in extra:
        drive.send_raw(extra_msg, d)
    acts, counters = [], {}
    for name, v in drive.drain(0.1):
        if name == "ACTUATION":
            acts.append(v)
        elif name == "STATUS_COUNTERS":
            counters = v
        elif name == "STATUS":
            assert int(v["state"]) == STATES["ENABLED"], v
    return acts, counters


def test_flipped_low_position_bit_is_never_acted_on(chatty: Drive) -> None:
    """A flip of one of the lowest position bits (10 pm to 40 pm: far inside the plausible
    step) is caught by the CRC: no answer, counted malformed; three in a row fault."""
    d = chatty
    d.enable()
    k = 1000
    for _ in range(5):
        acts, c0 = _tick(d, k)
        k += 1
    for bit in range(POS_BIT0, POS_BIT0 + 3):
        good = d.frame("SENSOR", tick=k, pos_m=POS)
        d.send_raw("SENSOR", _flip(good, bit))
        assert [v for n, v in d.drain(0.1) if n == "ACTUATION"] == [], bit  # not answered
        d.send_raw("SENSOR", good)
        v, _ = d.until("ACTUATION", lambda v, t=k: int(v["tick"]) == t)
        assert int(v["state"]) == STATES["ENABLED"]
        k += 1
    acts, c1 = _tick(d, k)
    assert [int(v["tick"]) for v in acts] == [k]
    assert int(c1["malformed"]) == int(c0["malformed"]) + 3
    assert int(c1["late"]) == int(c0["late"])
    k += 1
    # a link that corrupts every frame: SENSOR_CRC, a zero ACTUATION for the last good tick
    for i in range(3):
        d.send_raw("SENSOR", _flip(d.frame("SENSOR", tick=k + i, pos_m=POS), POS_BIT0))
    v, _ = d.until("ACTUATION", lambda v: int(v["state"]) == STATES["FAULT"])
    assert float(v["i_ref_a"]) == 0.0 and int(v["tick"]) == k - 1
    st, _ = d.until("STATUS", lambda v: int(v["state"]) == STATES["FAULT"])
    assert int(st["fault_code"]) == FAULTS["SENSOR_CRC"]


def test_second_node_sensor_bad_crc_or_stale_counter_is_not_acted_on(chatty: Drive) -> None:
    """A second node sends, after each of the plant's SENSORs, the next tick with another
    position and a bad CRC, and a replay of the plant's frame of 5 ticks before (a stale
    counter, a valid CRC): neither is answered, both are counted, the drive stays ENABLED."""
    d = chatty
    d.enable()
    k = 2000
    sent: dict[int, bytes] = {}
    for _ in range(6):
        sent[k] = d.frame("SENSOR", tick=k, pos_m=POS)
        _tick(d, k)
        k += 1
    sent[k] = d.frame("SENSOR", tick=k, pos_m=POS)
    _, c0 = _tick(d, k)
    k += 1
    for _ in range(10):
        bad = _flip(d.frame("SENSOR", tick=k + 1, pos_m=SPOOF), 63)  # a CRC bit
        acts, c1 = _tick(d, k, bad, sent[k - 7])
        assert [(int(v["tick"]), int(v["state"])) for v in acts] == [(k, STATES["ENABLED"])]
        sent[k] = d.frame("SENSOR", tick=k, pos_m=POS)
        k += 1
    _, c1 = _tick(d, k)
    assert int(c1["malformed"]) - int(c0["malformed"]) == 10
    assert int(c1["late"]) - int(c0["late"]) == 10


def test_second_node_command_bad_crc_or_stale_counter_is_not_acted_on(chatty: Drive) -> None:
    """Frames on the COMMAND identifier that the drive would fault on if it took them (a
    force beyond the limit): with a bad CRC, as a copy of the host's last seq, behind it,
    or too far ahead of it. None is taken; the host's next command is."""
    d = chatty
    d.enable()  # the host's seq 1
    k = 3000
    _, c0 = _tick(d, k)
    cmd = d.codecs["COMMAND"]
    attacks = [
        _flip(cmd.encode({"mode": 1, "seq": 2, "force_cmd_n": 2147.0}), 20),  # bad CRC
        cmd.encode({"mode": 1, "seq": 1, "force_cmd_n": 2147.0}),  # the host's last seq
        cmd.encode({"mode": 1, "seq": 0, "force_cmd_n": 2147.0}),  # behind it
        cmd.encode({"mode": 1, "seq": 129, "force_cmd_n": 2147.0}),  # 128 ahead: stale
    ]
    for a in attacks:
        k += 1
        acts, _ = _tick(d, k, a, extra_msg="COMMAND")
        assert [int(v["state"]) for v in acts] == [STATES["ENABLED"]]
    k += 1
    _, c1 = _tick(d, k)
    assert int(c1["malformed"]) - int(c0["malformed"]) == 1
    assert int(c1["late"]) - int(c0["late"]) == 3
    d.send("COMMAND", mode=1, clear_fault=0, force_cmd_n=2147.0)  # the host's seq 2
    st, _ = d.until("STATUS", lambda v: int(v["state"]) == STATES["FAULT"])
    assert int(st["fault_code"]) == FAULTS["COMMAND_INVALID"]


def _uds(drive: Drive, can_id: int, payload: bytes, timeout_s: float = 2.0) -> bytes | None:
    """A single-frame request on can_id; the single-frame response on the node's id."""
    sf = bytes([len(payload)]) + payload
    drive.sock.send(FRAME.pack(can_id, 8, sf.ljust(8, b"\xcc")))
    deadline = time.monotonic() + timeout_s
    while (rem := deadline - time.monotonic()) > 0:
        got = drive.recv(rem)
        if got is not None and got[0] == drive.ids["UDS_RESPONSE"]:
            data = got[1]
            return data[1:1 + (data[0] & 0x0F)]
    return None


def test_uds_tester_present_echo_and_functional_addressing(drive: Drive) -> None:
    functional = int(protocols.load_uds()["addressing"]["functional_request"])
    physical = drive.ids["UDS_REQUEST"]
    assert _uds(drive, physical, b"\x22\xf1\x86") is not None  # leaves 0xF1 in its buffer
    assert _uds(drive, physical, b"\x3e\x00") == b"\x7e\x00"
    assert _uds(drive, physical, b"\x3e\x80", timeout_s=0.3) is None
    assert _uds(drive, functional, b"\x3e\x00") == b"\x7e\x00"
    resp = _uds(drive, functional, b"\x10\x01")
    assert resp is not None and resp[:2] == b"\x50\x01"
    assert _uds(drive, functional, b"\x22\x99\x99", timeout_s=0.3) is None  # 0x31: silent
    assert _uds(drive, physical, b"\x22\x99\x99") == b"\x7f\x22\x31"
