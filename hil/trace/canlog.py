"""MCAP as a python-can log format (`.mcap` in can.Logger, can.LogReader, can.logger,
can.player), registered through the `can.io.message_writer` / `can.io.message_reader`
entry points.

The writer puts every frame on `/can/<channel>/frames` with the trace's `can_msgs/Frame`
schema, plus `is_rx` and the CAN FD flags. The reader yields the frames of every
`can_msgs/Frame` channel; in a forcehil run trace, whose frames carry no direction, a
frame is received (is_rx) unless the plant/host side sent it (SENSOR, COMMAND).
python-can imports this module whenever it looks up a log format, so it imports
nothing heavy at module level.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import can
from can.io.generic import BinaryIOMessageReader, BinaryIOMessageWriter

from hil.trace.format import (
    FRAME_SCHEMA_NAME,
    LOGGER_FRAME_SCHEMA,
    ROS1_ENCODING,
    frames_topic,
    new_writer,
    stamp,
)


class McapWriter(BinaryIOMessageWriter):
    """python-can listener writing an MCAP file; finished by stop()."""

    def __init__(self, file: str | Path | BinaryIO, append: bool = False,
                 **kwargs: Any) -> None:
        if append:
            raise ValueError(f"{file}: MCAP files cannot be appended to; write a new file")
        super().__init__(file, mode="wb")
        self._w = new_writer(self.file, library="forcehil canlog")
        # registered with the first frame: the writer puts a schema in the data section
        # only with a message, and a summary must not name one the data does not hold
        self._schema: int | None = None
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._done = False

    def on_message_received(self, msg: can.Message) -> None:
        bus = str(msg.channel) if msg.channel is not None else "can"
        ch = self._channels.get(bus)
        if ch is None:
            if self._schema is None:
                self._schema = self._w.register_schema(
                    name=FRAME_SCHEMA_NAME, encoding="jsonschema",
                    data=json.dumps(LOGGER_FRAME_SCHEMA).encode())
            ch = self._w.register_channel(topic=frames_topic(bus), message_encoding="json",
                                          schema_id=self._schema)
            self._channels[bus] = ch
        ns = round(msg.timestamp * 1e9)
        doc = {"header": {"stamp": stamp(ns), "frame_id": bus},
               "id": msg.arbitration_id, "is_rtr": msg.is_remote_frame,
               "is_extended": msg.is_extended_id, "is_error": msg.is_error_frame,
               "dlc": msg.dlc, "data": list(msg.data), "is_rx": msg.is_rx,
               "is_fd": msg.is_fd, "bitrate_switch": msg.bitrate_switch,
               "error_state_indicator": msg.error_state_indicator}
        seq = self._seq.get(ch, 0)
        self._seq[ch] = seq + 1
        self._w.add_message(channel_id=ch, log_time=ns, publish_time=ns, sequence=seq,
                            data=json.dumps(doc, separators=(",", ":")).encode())

    def stop(self) -> None:
        if not self._done:
            self._done = True
            self._w.finish()
        super().stop()


class McapReader(BinaryIOMessageReader):
    """Yields can.Message for every frame of an MCAP file, in file order (per channel in
    time order). A file cut short yields what it holds."""

    def __init__(self, file: str | Path | BinaryIO, **kwargs: Any) -> None:
        super().__init__(file, mode="rb")

    def __iter__(self) -> Iterator[can.Message]:
        from hil.trace.mcapfile import scan_bytes

        name = getattr(self.file, "name", "<stream>")
        scan = scan_bytes(self.file.read(), Path(str(name)), salvage=True)
        frame_schemas = {i for i, s in scan.schemas.items() if s.name == FRAME_SCHEMA_NAME}
        channels = {i for i, c in scan.channels.items() if c.schema_id in frame_schemas}
        plant_side = _plant_side_ids(scan)
        # a run trace's frames are fixed-layout ROS 1 messages: decoded per channel at once
        ros1: dict[int, Iterator[dict[str, Any]]] = {}
        for cid in channels:
            if scan.channels[cid].message_encoding == ROS1_ENCODING:
                from hil.trace.ros1 import decode_many
                ros1[cid] = iter(decode_many(FRAME_SCHEMA_NAME, [
                    m.data for m in scan.messages if m.channel_id == cid]))
        for m in scan.messages:
            if m.channel_id not in channels:
                continue
            d = next(ros1[m.channel_id]) if m.channel_id in ros1 else json.loads(m.data)
            cid = int(d["id"])
            is_rx = d.get("is_rx")
            if is_rx is None:
                is_rx = cid not in plant_side
            data = bytes(d.get("data", []))
            yield can.Message(
                timestamp=m.log_time / 1e9, arbitration_id=cid,
                is_extended_id=bool(d.get("is_extended", False)),
                is_remote_frame=bool(d.get("is_rtr", False)),
                is_error_frame=bool(d.get("is_error", False)),
                dlc=int(d.get("dlc", len(data))), data=data, is_rx=bool(is_rx),
                is_fd=bool(d.get("is_fd", False)),
                bitrate_switch=bool(d.get("bitrate_switch", False)),
                error_state_indicator=bool(d.get("error_state_indicator", False)),
                channel=d.get("header", {}).get("frame_id"), check=False)
        self.stop()


def _plant_side_ids(scan: Any) -> set[int]:
    meta = next((m.metadata for m in scan.metadata if m.name == "forcehil"), None)
    if meta is None:
        return set()
    from protocols import frame_id  # cantools: only for forcehil run traces
    try:
        node = int(meta.get("node_id", "1"))
        return {frame_id(n, node) for n in ("SENSOR", "COMMAND")}
    except ValueError:
        return set()
