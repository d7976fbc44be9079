"""`--live`: a run's trace topics served to Foxglove as they are written (WebSocket protocol).

Two halves, so that a viewer never costs the run anything it cannot afford:

- ``LiveServer``: a process of its own (forked before the run starts) holding the
  foxglove-sdk WebSocket server. One serves a whole suite: a channel of the same topic,
  encoding and schema in the next run is the same Foxglove channel, so a viewer stays
  subscribed; the scenario's name goes out as a server status.
- ``LiveTap``: the writer's side (``RunRecorder.tap``), in whichever process writes the
  trace (the recorder process of a HIL run, the harness itself in SIL). It hands message
  batches to the server over a non-blocking datagram socket: when the server is behind,
  the socket is full and the batch is dropped and counted, never waited for. With no
  viewer subscribed it sends nothing at all. Each topic is thinned to ``RATE_PER_TOPIC``
  messages per wall second (a SIL trace is written at about a million messages a second;
  a viewer draws at tens of frames a second).

The tap only reads what the writer hands it: the trace is the same with or without a viewer.
"""

from __future__ import annotations

import contextlib
import itertools
import mmap
import multiprocessing as mp
import os
import pickle
import socket
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

from hil.errors import EnvironmentProblemError, ScenarioError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
RATE_PER_TOPIC = 200.0  # messages per wall second and topic: a plot drawn at tens of fps
LIVE_NICE = 19  # the server process's niceness (the lowest priority)
_CHUNK = 48 * 1024  # bytes of payload per datagram (a datagram's limit is the socket buffer)
_SOCK_BUF = 4 * 1024 * 1024  # asked for; the kernel caps it at net.core.[rw]mem_max
_MSGS = struct.Struct("<BIII")  # kind, tap, channel, count
_CHANNEL, _MESSAGES, _OPEN, _CLOSE, _STOP = b"C", b"M", b"O", b"E", b"S"


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` as given to --live."""
    host, sep, port_s = text.rpartition(":")
    host = host if sep and host else DEFAULT_HOST
    try:
        port = int(port_s)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise ScenarioError("--live", text, "expected [HOST:]PORT with a port 0..65535, "
                            f"e.g. {DEFAULT_PORT} or 0.0.0.0:{DEFAULT_PORT}")
    return host, port


@dataclass
class LiveStats:
    served: int = 0  # messages handed to the Foxglove server
    thinned: int = 0  # left out to keep each topic at RATE_PER_TOPIC
    dropped: int = 0  # the server was behind: its socket was full
    runs: int = 0

    def line(self) -> str:
        return (f"live: {self.served:,} messages served over {self.runs} run(s); "
                f"{self.thinned:,} thinned to {RATE_PER_TOPIC:g}/s per topic, "
                f"{self.dropped:,} dropped (viewer behind)")


class LiveTap:
    """The writer's side: ``channel`` at each registration, ``messages`` as they are written.
    Cheap when nobody watches (one byte read) and never blocking."""

    def __init__(self, sock: socket.socket, viewers: mmap.mmap, tap_id: int, name: str) -> None:
        self._sock = sock
        self._viewers = viewers
        self._id = tap_id
        self._budget: dict[int, tuple[float, float]] = {}  # channel: (tokens, at)
        self.thinned = self.dropped = 0
        self._control(_OPEN, (tap_id, name))

    def _control(self, kind: bytes, obj: Any) -> None:
        # rare (registrations, open, close): worth a short wait rather than a lost channel
        self._sock.settimeout(2.0)
        with contextlib.suppress(OSError):
            self._sock.send(kind + pickle.dumps(obj))
        self._sock.setblocking(False)

    def channel(self, channel_id: int, topic: str, message_encoding: str, schema_name: str,
                schema_encoding: str, schema_data: bytes) -> None:
        self._control(_CHANNEL, (self._id, channel_id, topic, message_encoding, schema_name,
                                 schema_encoding, bytes(schema_data)))

    def messages(self, channel_id: int, log_times_ns: Sequence[int],
                 payloads: Sequence[bytes]) -> None:
        if not self._viewers[0]:
            return
        n = len(payloads)
        now = time.monotonic()
        tokens, at = self._budget.get(channel_id, (RATE_PER_TOPIC, now))
        tokens = min(RATE_PER_TOPIC, tokens + (now - at) * RATE_PER_TOPIC)
        if tokens < 1.0:
            self._budget[channel_id] = (tokens, now)
            self.thinned += n
            return
        if n > tokens:  # an even subset of the batch, not its head
            step = -(-n // int(tokens))
            log_times_ns, payloads = log_times_ns[::step], payloads[::step]
            self.thinned += n - len(payloads)
        self._budget[channel_id] = (tokens - len(payloads), now)
        i, m = 0, len(payloads)
        while i < m:
            j, size = i, 0
            while j < m and (size < _CHUNK or j == i):
                size += len(payloads[j])
                j += 1
            k = j - i
            dgram = b"".join((_MSGS.pack(_MESSAGES[0], self._id, channel_id, k),
                              struct.pack(f"<{k}q{k}I", *log_times_ns[i:j],
                                          *map(len, payloads[i:j])), *payloads[i:j]))
            try:
                self._sock.send(dgram)
            except OSError:  # full (the server is behind) or gone: the run goes on
                self.dropped += m - i
                return
            i = j

    def close(self) -> None:
        """The end of the run: its counts go to the server's totals."""
        self._control(_CLOSE, (self._id, self.thinned, self.dropped))


class LiveServer:
    """The Foxglove WebSocket server in a process of its own; ``tap(name)`` per run."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> None:
        self._rx, self._tx = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        for s, opt in ((self._rx, socket.SO_RCVBUF), (self._tx, socket.SO_SNDBUF)):
            with contextlib.suppress(OSError):
                s.setsockopt(socket.SOL_SOCKET, opt, _SOCK_BUF)
        self._tx.setblocking(False)
        self._viewers = mmap.mmap(-1, 1)  # shared with every process forked from here
        self._ids = itertools.count(1)
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self._rx, self._viewers, host, port),
                                 daemon=True, name="forcehil-live")
        self._proc.start()
        child.close()
        ok = self._conn.poll(30) and self._conn.recv()
        if not ok or ok[0] != "ok":
            self._proc.join(5)
            why = ok[1] if ok else "did not start"
            raise EnvironmentProblemError(f"--live {host}:{port}: the Foxglove server {why}")
        self.host, self.port = host, int(ok[1])
        self.stats: LiveStats | None = None

    @property
    def url(self) -> str:
        local = self.host in ("127.0.0.1", "0.0.0.0")
        return f"ws://{'localhost' if local else self.host}:{self.port}"

    def tap(self, name: str) -> LiveTap:
        return LiveTap(self._tx, self._viewers, next(self._ids), name)

    @property
    def watched(self) -> bool:
        """A viewer is subscribed, as the taps see it (the server notes it on its loop)."""
        return bool(self._viewers[0])

    def close(self) -> LiveStats:
        if self.stats is None:
            self._tx.setblocking(True)
            self._tx.send(_STOP)
            self.stats = self._conn.recv() if self._conn.poll(30) else LiveStats()
            self._proc.join(10)
            if self._proc.is_alive():
                self._proc.kill()
            self._tx.close()
            self._rx.close()
        return self.stats


def _serve(conn: Connection, rx: socket.socket, viewers: mmap.mmap, host: str,
           port: int) -> None:
    # the viewer waits, the run does not: on a machine with few CPUs the drive and the plant
    # hand each tick to each other, and a server thread that wakes between them delays both
    os.nice(LIVE_NICE)
    try:
        import foxglove
        from foxglove.websocket import StatusLevel

        foxglove.set_log_level("ERROR")
        ctx = foxglove.Context()
        server = foxglove.start_server(name="forcehil", host=host, port=port, context=ctx)
    except Exception as e:  # port taken, bad host: the parent says so and exits
        conn.send(("error", f"cannot start: {e}"))
        return
    conn.send(("ok", server.port))
    stats = LiveStats()
    chans: dict[tuple[Any, ...], foxglove.Channel] = {}  # one per topic, encoding, schema
    by_tap: dict[tuple[int, int], foxglove.Channel] = {}
    names: dict[int, str] = {}
    rx.settimeout(0.1)
    try:
        while True:
            viewers[0] = any(c.has_sinks() for c in chans.values())
            try:
                d = rx.recv(1 << 20)
            except TimeoutError:
                continue
            kind = d[:1]
            if kind == _MESSAGES:
                _, tap, cid, k = _MSGS.unpack_from(d)
                ch = by_tap.get((tap, cid))
                if ch is None:
                    continue
                head = struct.unpack_from(f"<{k}q{k}I", d, _MSGS.size)
                pos = _MSGS.size + 12 * k
                for t, size in zip(head[:k], head[k:], strict=True):
                    ch.log(d[pos:pos + size], log_time=t)
                    pos += size
                stats.served += k
            elif kind == _CHANNEL:
                tap, cid, topic, enc, sname, senc, sdata = pickle.loads(d[1:])
                key = (topic, enc, sname, senc, sdata)
                if key not in chans:
                    schema = foxglove.Schema(name=sname, encoding=senc, data=sdata) \
                        if sname or sdata else None
                    chans[key] = foxglove.Channel(topic, message_encoding=enc, schema=schema,
                                                  context=ctx)
                by_tap[(tap, cid)] = chans[key]
            elif kind == _OPEN:
                tap, name = pickle.loads(d[1:])
                names[tap] = name
                stats.runs += 1
                server.publish_status(f"run {stats.runs}: {name}", StatusLevel.Info, id="run")
            elif kind == _CLOSE:
                tap, thinned, dropped = pickle.loads(d[1:])
                stats.thinned += thinned
                stats.dropped += dropped
                for key in [k for k in by_tap if k[0] == tap]:
                    del by_tap[key]
                server.publish_status(f"run {names.pop(tap, tap)} finished", StatusLevel.Info,
                                      id="run")
            elif kind == _STOP:
                break
    finally:
        conn.send(stats)
        server.stop()
        os._exit(0)  # nothing of the parent's (atexit, buffers) runs twice
