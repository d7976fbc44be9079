"""The recorder at 20,000 frames/s: does it record every frame, and what CPU does it take?

`python -m bench.recorder_bench [--seconds S] [--rate PAIRS_PER_S] [--channel CH]`

10 kHz lockstep (SENSOR + ACTUATION per tick = 20,000 frames/s) cannot run in the TCG
VM this project's machines use for vcan (its C <-> C round trip tops out near 6,400
frames/s), so the bus load comes from a paced C sender instead (firmware_c/tools/
can_spool.c `pace`): SENSOR- and ACTUATION-shaped frame pairs at 10 kHz on an absolute
schedule, into the real recorder (RecorderProcess with its bus listener), which is fed
plant-truth blocks as a run feeds it. Printed: frames sent, frames recorded (listener and
trace), kernel drops, the recorder's CPU share (CPU seconds of the recorder process and
its listener / wall seconds from start to a finished trace) and how long the writer took
to catch up after the sender stopped. For comparison, a Python raw-socket reader
(recvmsg with the same timestamp and drop options) at the same rate.

Where the host has no vcan, the command runs itself in the VM (hil.vcan). Figures on a
shared 2-core machine, and in a VM 15-30x slower than native, are noisy.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
NOTE = ("10 kHz lockstep cannot run in the TCG VM (C<->C round-trip floor ~6.4k frames/s): "
        "a paced C sender puts SENSOR/ACTUATION-shaped pairs on the bus at the rate, "
        "into the real recorder")


def _children_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _pace(channel: str, rate: float, seconds: float, burst: int) -> subprocess.Popen[str]:
    from hil.recorder import spool_tool
    return subprocess.Popen([str(spool_tool()), "pace", "--channel", channel, "--rate",
                             repr(rate), "--seconds", repr(seconds), "--burst", str(burst)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _pace_result(p: subprocess.Popen[str]) -> dict[str, Any]:
    out, err = p.communicate(timeout=600)
    if p.returncode != 0:
        raise RuntimeError(f"paced sender failed (exit code {p.returncode}): {err.strip()}")
    return json.loads(out)


def _recorder(channel: str, rate: float, seconds: float, burst: int,
              tmp: Path) -> dict[str, Any]:
    from hil.recorder import RecorderProcess
    from plant_emulator.lockstep import TickRecord

    period = 1.0 / rate
    path = tmp / "bench.mcap"
    cpu0 = _children_cpu_s()
    t0 = time.monotonic()
    rec = RecorderProcess(path, listen=channel, bus=channel, node_id=1, period_s=period,
                          metadata={"scenario": "recorder_bench"}, attachments={})
    pacer = _pace(channel, rate, seconds, burst)
    wall0 = time.time_ns() + 1_000_000  # the sender starts its schedule ~1 ms after launch
    rec.window(start_ns=wall0 - 1_000_000)
    done = 0
    block = 2000  # ticks per feed, as the lockstep loop's on_block
    r = TickRecord()
    while pacer.poll() is None:  # truth rows for the ticks elapsed, stamped on the schedule
        time.sleep(block * period)
        n = min(int((time.time_ns() - wall0) * rate / 1e9), int(rate * seconds))
        if n > done:
            for k in range(done, n):
                r.append_at_rest(k, wall0 + round(k * period * 1e9))
            rec.feed([], r)
            done = n
    c_before = _children_cpu_s()
    sent = _pace_result(pacer)
    pacer_cpu = _children_cpu_s() - c_before  # only the sender was reaped in between
    t_sent = time.monotonic()
    rec.window(end_ns=time.time_ns())
    res = rec.end_of_bus()
    rec.finish()
    t_done = time.monotonic()
    wall = t_done - t0
    cpu = _children_cpu_s() - cpu0 - pacer_cpu  # the recorder and its listener
    from hil.trace.model import open_trace
    in_trace = open_trace(path).count(f"/can/{channel}/frames")
    bus = res.bus or {}
    return {"frames_sent": sent["frames_sent"], "sender_wall_s": sent["wall_s"],
            "sender_frames_per_s": sent["frames_sent"] / sent["wall_s"],
            "sender_late_pairs": sent["late_pairs"],
            "frames_recorded_listener": bus.get("frames_recorded"),
            "frames_in_trace": in_trace, "frames_in_window": bus.get("window_frames_plant", 0)
            + bus.get("window_frames_drive", 0),
            "kernel_drops": bus.get("kernel_drops"),
            "recorder_cpu_s": cpu, "recorder_wall_s": wall,
            "recorder_cpu_share": cpu / wall if wall > 0 else None,
            "catch_up_s": t_done - t_sent,
            "trace_bytes": path.stat().st_size}


def _python_reader(channel: str, rate: float, seconds: float, burst: int) -> dict[str, Any]:
    """A plain Python raw-socket reader at the same rate: frames read, drops, CPU."""
    s = socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    try:
        s.setsockopt(socket.SOL_SOCKET, 33, 1 << 20)  # SO_RCVBUFFORCE, 1 MiB like a default
    except OSError:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    s.setsockopt(socket.SOL_SOCKET, 35, 1)  # SO_TIMESTAMPNS
    s.setsockopt(socket.SOL_SOCKET, 40, 1)  # SO_RXQ_OVFL
    s.bind((channel,))
    s.settimeout(1.0)
    c0 = os.times()
    pacer = _pace(channel, rate, seconds, burst)
    n = drops = 0
    anc = socket.CMSG_SPACE(16) + socket.CMSG_SPACE(4)
    while True:
        try:
            _, ancdata, _, _ = s.recvmsg(16, anc)
        except TimeoutError:
            if pacer.poll() is not None:
                break
            continue
        n += 1
        for level, kind, data in ancdata:
            if level == socket.SOL_SOCKET and kind == 40:
                drops = struct.unpack("I", data[:4])[0]
    sent = _pace_result(pacer)
    c1 = os.times()
    s.close()
    cpu = (c1.user + c1.system) - (c0.user + c0.system)
    return {"frames_sent": sent["frames_sent"], "frames_read": n, "kernel_drops": drops,
            "reader_cpu_s": cpu, "reader_cpu_share": cpu / sent["wall_s"]}


def _has_vcan(channel: str) -> bool:
    return os.environ.get("FORCEHIL_IN_VM") == "1" or Path(f"/sys/class/net/{channel}").exists()


def measure(seconds: float = 10.0, rate: float = 10_000.0, channel: str = "vcan0",
            python_reader: bool = True, burst: int = 10) -> dict[str, Any]:
    """The figures as a dict; measured in the VM (this module's command) when the host has
    no vcan ``channel``."""
    if not _has_vcan(channel):
        from hil.vcan import exec_command
        with tempfile.TemporaryDirectory(prefix="forcehil-recbench-", dir=ROOT / "build") as d:
            out_json = Path(d) / "recorder_bench.json"
            args = ["--seconds", repr(seconds), "--rate", repr(rate), "--channel", channel,
                    "--burst", str(burst), "--json", str(out_json), "--quiet"]
            args += [] if python_reader else ["--no-python-reader"]
            code = exec_command([sys.executable, "-m", "bench.recorder_bench", *args],
                                n_interfaces=4, writable=[Path(d)], cwd=ROOT)
            if not out_json.exists():
                raise RuntimeError(f"recorder bench in the VM failed (exit code {code})")
            return json.loads(out_json.read_text())
    return _measure_here(seconds, rate, channel, python_reader, burst)


def _measure_here(seconds: float, rate: float, channel: str, python_reader: bool,
                  burst: int) -> dict[str, Any]:
    out: dict[str, Any] = {"note": NOTE, "rate_frames_per_s": 2 * rate, "seconds": seconds,
                           "burst_pairs": burst,
                           "in_vm": os.environ.get("FORCEHIL_IN_VM") == "1",
                           "load_average_at_start": os.getloadavg()}
    with tempfile.TemporaryDirectory(prefix="forcehil-recbench-") as tmp:
        out["recorder"] = _recorder(channel, rate, seconds, burst, Path(tmp))
    if python_reader:
        out["python_reader"] = _python_reader(channel, rate, seconds, burst)
    r = out["recorder"]
    out["no_frame_lost"] = (r["kernel_drops"] == 0 and r["frames_recorded_listener"]
                            == r["frames_in_trace"] == r["frames_sent"])
    out["load_average_at_end"] = os.getloadavg()
    return out


def report(res: dict[str, Any]) -> str:
    """The figures of measure() as printed lines."""
    lines: list[str] = []
    put = lines.append
    r = res["recorder"]
    put(f"recorder bench ({'in the vcan VM' if res['in_vm'] else 'native vcan'}): "
          f"{res['rate_frames_per_s']:,.0f} frames/s for {res['seconds']:g} s")
    put(f"  note: {res['note']}")
    put(f"  sender: {r['frames_sent']} frames in {r['sender_wall_s']:.2f} s = "
          f"{r['sender_frames_per_s']:,.0f} frames/s achieved, {r['sender_late_pairs']} pairs "
          "more than a period late")
    if r["sender_frames_per_s"] < 0.99 * res["rate_frames_per_s"]:
        put(f"  the sender did NOT reach {res['rate_frames_per_s']:,.0f} frames/s here "
            f"(it got {r['sender_frames_per_s']:,.0f}): the figures hold for that rate")
    put(f"  frames sent {r['frames_sent']}, recorded by the listener "
          f"{r['frames_recorded_listener']}, in the trace {r['frames_in_trace']}, "
          f"kernel drops {r['kernel_drops']}")
    put(f"  recorder CPU {r['recorder_cpu_s']:.2f} s over {r['recorder_wall_s']:.2f} s wall"
          f" = CPU share {r['recorder_cpu_share']:.2f}; the MCAP writer caught up "
          f"{r['catch_up_s']:.2f} s after the sender stopped")
    if "python_reader" in res:
        p = res["python_reader"]
        put(f"  a Python recvmsg reader instead: read {p['frames_read']} of "
              f"{p['frames_sent']}, kernel drops {p['kernel_drops']}, CPU share "
              f"{p['reader_cpu_share']:.2f}")
    put(f"  no frame lost: {res['no_frame_lost']}; load average "
          f"{res['load_average_at_start']} -> {res['load_average_at_end']} (shared machine: "
          "figures are noisy)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.recorder_bench")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=10_000.0, help="frame pairs per second")
    ap.add_argument("--channel", default="vcan0")
    ap.add_argument("--burst", type=int, default=10,
                    help="pairs per send (sendmmsg) at each due time, same mean rate "
                    "(default 10: the VM cannot make 20,000 system calls a second)")
    ap.add_argument("--no-python-reader", action="store_true")
    ap.add_argument("--json", type=Path, help="also write the figures to this file")
    ap.add_argument("--quiet", action="store_true", help="print nothing (with --json)")
    a = ap.parse_args(argv)
    if not _has_vcan(a.channel):  # the whole command in the VM, which prints the figures
        from hil.vcan import exec_command
        args = list(sys.argv[1:] if argv is None else argv)
        writable = [ROOT / "build"] + ([a.json.resolve().parent] if a.json else [])
        return exec_command([sys.executable, "-m", "bench.recorder_bench", *args],
                            n_interfaces=4, writable=writable, cwd=ROOT)
    res = _measure_here(a.seconds, a.rate, a.channel, not a.no_python_reader, a.burst)
    if not a.quiet:
        print(report(res), flush=True)
    if a.json is not None:
        a.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0 if res["no_frame_lost"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
