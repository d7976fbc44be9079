"""A Foxglove WebSocket protocol client for the --live tests: a viewer as Foxglove is one,
over a real socket; the `websockets` package speaks WebSocket. foxglove-sdk's server (0.30)
accepts the subprotocol foxglove.sdk.v1 only (the successor of foxglove.websocket.v1, the
same advertise, subscribe and binary message data)."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
from collections import defaultdict
from collections.abc import Callable

import websockets

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode: subscription id u32, log time u64, payload


class Viewer(threading.Thread):
    """Connects to ``url`` (retrying until it listens), subscribes to every advertised channel
    whose topic ``wanted`` accepts, and keeps ``received[topic]`` = [(log_time, payload)]."""

    def __init__(self, url: str, wanted: Callable[[str], bool] = lambda _t: True,
                 connect_timeout_s: float = 60.0) -> None:
        super().__init__(daemon=True, name="foxglove-viewer")
        self.url, self.wanted, self.connect_timeout_s = url, wanted, connect_timeout_s
        self.received: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
        self.advertised: dict[str, dict[str, object]] = {}
        self.subscribed = threading.Event()  # at least one channel subscribed
        self.first: dict[str, threading.Event] = defaultdict(threading.Event)
        self.error: BaseException | None = None
        self._quit = threading.Event()

    def stop(self) -> None:
        self._quit.set()
        self.join(10)

    def run(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as e:  # the test reads it
            self.error = e

    async def _connect(self) -> websockets.ClientConnection:
        loop = asyncio.get_running_loop()
        end = loop.time() + self.connect_timeout_s
        while True:
            try:
                return await websockets.connect(self.url, subprotocols=[SUBPROTOCOL],
                                                max_size=None)
            except OSError:
                if loop.time() > end or self._quit.is_set():
                    raise
                await asyncio.sleep(0.2)

    async def _main(self) -> None:
        ws = await self._connect()
        subs: dict[int, str] = {}
        try:
            while not self._quit.is_set():
                try:
                    m = await asyncio.wait_for(ws.recv(), 0.2)
                except TimeoutError:
                    continue
                except websockets.ConnectionClosed:
                    return
                if isinstance(m, str):
                    op = json.loads(m)
                    if op.get("op") != "advertise":
                        continue
                    new = []
                    for ch in op["channels"]:
                        self.advertised[ch["topic"]] = ch
                        if self.wanted(ch["topic"]):
                            sid = len(subs) + 1
                            subs[sid] = ch["topic"]
                            new.append({"id": sid, "channelId": ch["id"]})
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                        self.subscribed.set()
                elif m[0] == MESSAGE_DATA:
                    sid, log_time = struct.unpack_from("<IQ", m, 1)
                    topic = subs[sid]
                    self.received[topic].append((log_time, bytes(m[13:])))
                    self.first[topic].set()
        finally:
            await ws.close()
