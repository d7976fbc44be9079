"""A run's trace as the trace commands see it: topics, decoded messages, metadata."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from hil.trace.errors import TraceError
from hil.trace.format import (
    FRAME_SCHEMA_NAME,
    META_NAME,
    RECOVERY_META_NAME,
    ROS1_ENCODING,
    TIME_ORIGIN_KEY,
)
from hil.trace.mcapfile import McapScan, Msg, scan_mcap
from protocols import frame_id

# frames the plant/host side sends; every other identifier of the node is the drive's
PLANT_SIDE_MESSAGES = ("SENSOR", "COMMAND")


def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Nested objects and arrays as dotted keys: header.stamp.sec, data.0, ..."""
    out: dict[str, Any] = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out.update(flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = d
    return out


@dataclass
class Record:
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: dict[str, Any]
    origin_ns: int = 0  # the run's start on the wall clock (0 in traces before it)

    @property
    def log_time_s(self) -> float:
        """Virtual time: seconds since the run's start."""
        return (self.log_time_ns - self.origin_ns) / 1e9


class Trace:
    def __init__(self, scan: McapScan) -> None:
        self.scan = scan
        self.path = scan.path
        self._by_channel: dict[int, list[Msg]] = {}
        for m in scan.messages:
            self._by_channel.setdefault(m.channel_id, []).append(m)

    @property
    def topics(self) -> list[str]:
        return [c.topic for c in self.scan.channels.values()]

    def schema_name(self, topic: str) -> str:
        ch = self.scan.channel_by_topic()[topic]
        s = self.scan.schemas.get(ch.schema_id)
        return s.name if s else ""

    def raw(self, topic: str) -> list[Msg]:
        ch = self.scan.channel_by_topic().get(topic)
        return [] if ch is None else self._by_channel.get(ch.id, [])

    def count(self, topic: str) -> int:
        return len(self.raw(topic))

    def decode(self, topic: str, msgs: list[Msg]) -> list[dict[str, Any]]:
        """Messages of ``topic`` as dicts, by the channel's message encoding (TraceError if
        one does not decode)."""
        ch = self.scan.channel_by_topic().get(topic)
        if ch is not None and ch.message_encoding == ROS1_ENCODING:
            from hil.trace.ros1 import decode_many
            try:
                return decode_many(self.schema_name(topic), [m.data for m in msgs])
            except ValueError as e:
                raise TraceError(self.path, f"{topic}: {e}") from e
        out = []
        for m in msgs:
            try:
                out.append(json.loads(m.data))
            except (json.JSONDecodeError, UnicodeDecodeError) as e:
                raise TraceError(self.path, f"{topic}: message at log time {m.log_time} ns "
                                 f"is not JSON: {e}") from e
        return out

    def records(self, topic: str) -> list[Record]:
        msgs = self.raw(topic)
        origin = self.origin_ns
        return [Record(m.log_time, m.publish_time, m.sequence, d, origin)
                for m, d in zip(msgs, self.decode(topic, msgs), strict=True)]

    def records_head(self, topic: str) -> dict[str, Any]:
        """The first message of a topic, flattened to dotted fields ({} if none)."""
        msgs = self.raw(topic)
        if not msgs:
            return {}
        try:
            return flatten(self.decode(topic, msgs[:1])[0])
        except TraceError:
            return {}

    @cached_property
    def origin_ns(self) -> int:
        """log_time of virtual time 0: the run's start on the wall clock (0 before it was)."""
        v = self.run_meta.get(TIME_ORIGIN_KEY, "0")
        try:
            return int(v)
        except ValueError as e:
            raise TraceError(self.path, f"metadata {META_NAME}.{TIME_ORIGIN_KEY} is not a "
                             f"number: {v!r}") from e

    @cached_property
    def metadata(self) -> dict[str, dict[str, str]]:
        return {m.name: dict(m.metadata) for m in self.scan.metadata}

    @property
    def run_meta(self) -> dict[str, str]:
        return self.metadata.get(META_NAME, {})

    @property
    def recovered(self) -> bool:
        return RECOVERY_META_NAME in self.metadata

    @property
    def frame_topics(self) -> list[str]:
        return [t for t in self.topics if self.schema_name(t) == FRAME_SCHEMA_NAME]

    @property
    def node_id(self) -> int:
        try:
            return int(self.run_meta.get("node_id", "1"))
        except ValueError as e:
            raise TraceError(self.path, f"metadata {META_NAME}.node_id is not a number: "
                             f"{self.run_meta['node_id']!r}") from e

    @property
    def period_s(self) -> float:
        v = self.run_meta.get("period_s")
        if v is None:
            raise TraceError(self.path, f"no metadata {META_NAME}.period_s: not a forcehil run "
                             "trace?")
        try:
            return float(v)
        except ValueError as e:
            raise TraceError(self.path, f"metadata {META_NAME}.period_s is not a number: "
                             f"{v!r}") from e

    def plant_side_ids(self) -> set[int]:
        return {frame_id(m, self.node_id) for m in PLANT_SIDE_MESSAGES}

    def time_range_ns(self) -> tuple[int, int] | None:
        if not self.scan.messages:
            return None
        times = [m.log_time for m in self.scan.messages]
        return min(times), max(times)


def open_trace(path: Path, *, need_finished: bool = True) -> Trace:
    """Read a trace; TraceError if it is not one, or (``need_finished``) was never finished."""
    scan = scan_mcap(path)
    if need_finished and not scan.finished:
        why = "; ".join(scan.problems) or "no footer"
        raise TraceError(path, f"the trace is not finished ({why}); "
                         f"`hil trace recover {path}` copies what it holds into a new file")
    if scan.problems and need_finished:
        raise TraceError(path, f"damaged: {'; '.join(scan.problems)} (see `hil trace verify`)")
    return Trace(scan)
