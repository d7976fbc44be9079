"""The trace format, declared once: topics, schema names and schemas, metadata records,
the MCAP writer's settings. The writers (hil.recorder, hil.trace.canlog, recovery) and the
readers (hil.trace.model, verify, check) import it; nothing else spells a topic or a schema.

Light on purpose: python-can imports hil.trace.canlog, and with it this module, whenever
it looks up a log format.
"""

from __future__ import annotations

import copy
from typing import IO, Any

# -- topics ----------------------------------------------------------------------------
TRUTH_TOPIC = "/plant/truth"
TELEMETRY_TOPIC = "/drive/telemetry"
EVENTS_TOPIC = "/scenario/events"
VERDICTS_TOPIC = "/hil/verdicts"
LOG_TOPIC = "/hil/log"


def frames_topic(bus: str) -> str:
    return f"/can/{bus}/frames"


def decoded_topic(bus: str, message: str) -> str:
    return f"/can/{bus}/decoded/{message}"


DECODED_INFIX = "/decoded/"
DECODED_MESSAGES = ("COMMAND", "STATUS", "STATUS_COUNTERS")  # with a topic of their own

# -- metadata records ------------------------------------------------------------------
META_NAME = "forcehil"  # the run's metadata (hil.outcome.run_metadata)
BUS_META_NAME = "forcehil.bus"  # the bus listener's figures, when it recorded the bus
LOOP_META_NAME = "forcehil.loop"  # the tick loop's own counters, for `hil trace check`
RECOVERY_META_NAME = "forcehil.recovery"  # what a recovered trace came from and lost
DBC_ATTACHMENT = "forcehil.dbc"

# -- the MCAP writer -------------------------------------------------------------------
CHUNK_SIZE = 1024 * 1024
ZSTD_LEVEL = -1  # the per-tick records compress 5.7x at -1 (5.9x at 1, 15 % more CPU)
LIBRARY = "forcehil"
# log_time of a run trace = the run's start on CLOCK_REALTIME (ns since the Unix epoch,
# taken once, kept in META_NAME under this key) + the virtual time of the tick
TIME_ORIGIN_KEY = "log_time_origin_ns"

# -- message encodings -----------------------------------------------------------------
# The per-tick topics (frames, truth, telemetry) are ROS 1 messages of a fixed layout
# (Foxglove decodes them from the ros1msg schema; hil.trace.ros1 serializes whole blocks
# with numpy); the rare ones stay JSON. Traces of before that are JSON throughout.
JSON_ENCODING = "json"
ROS1_ENCODING = "ros1"
ROS1_SCHEMA_ENCODING = "ros1msg"
# (field, ROS 1 type) of the fixed-layout messages; the frame is ROS's can_msgs/Frame
FRAME_ROS1_FIELDS = (("header", "Header"), ("id", "uint32"), ("is_rtr", "bool"),
                     ("is_extended", "bool"), ("is_error", "bool"), ("dlc", "uint8"),
                     ("data", "uint8[8]"))
HEADER_ROS1 = "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
DRIVE_STATE_UNKNOWN = -1  # truth.drive_state of a loop that does not report the state

# -- schemas ---------------------------------------------------------------------------
FRAME_SCHEMA_NAME = "can_msgs/Frame"
_STAMP = {"type": "object", "properties": {"sec": {"type": "integer"},
                                           "nsec": {"type": "integer"}}}
FRAME_SCHEMA: dict[str, Any] = {
    "title": "can_msgs/Frame (field names as in ROS)",
    "type": "object",
    "properties": {
        "header": {"type": "object", "properties": {"stamp": _STAMP,
                                                    "frame_id": {"type": "string"}}},
        "id": {"type": "integer"},
        "is_rtr": {"type": "boolean"},
        "is_extended": {"type": "boolean"},
        "is_error": {"type": "boolean"},
        "dlc": {"type": "integer"},
        "data": {"type": "array", "items": {"type": "integer"}},
    },
    "required": ["header", "id", "is_rtr", "is_extended", "is_error", "dlc", "data"],
}
# python-can's log format (can.Logger to .mcap) adds the direction and the CAN FD flags
LOGGER_FRAME_SCHEMA: dict[str, Any] = copy.deepcopy(FRAME_SCHEMA)
LOGGER_FRAME_SCHEMA["title"] = ("can_msgs/Frame (field names as in ROS) with python-can's "
                                "direction and FD flags")
LOGGER_FRAME_SCHEMA["properties"].update({
    "is_rx": {"type": "boolean"}, "is_fd": {"type": "boolean"},
    "bitrate_switch": {"type": "boolean"}, "error_state_indicator": {"type": "boolean"}})

TRUTH_SCHEMA_NAME = "forcehil/PlantTruth"  # ROS 1 type names are package/Type
TRUTH_FIELDS = ("pos_m", "enc_pos_m", "vel_m_per_s", "current_a", "i_ref_a", "force_true_n",
                "force_cmd_n", "mass_kg")
# the drive's state per tick (ACTUATION.state, held while none arrives); not every loop has it
TRUTH_OPTIONAL = ("drive_state",)
TELEMETRY_SCHEMA_NAME = "forcehil/DriveTelemetry"
TELEMETRY_FIELDS = ("force_hat_n", "dist_hat_n", "acc_ref_m_per_s2", "exec_time_us")
TRUTH_ROS1_FIELDS = (("tick", "int64"), ("t_s", "float64"),
                     *((f, "float64") for f in TRUTH_FIELDS), ("in_contact", "bool"),
                     ("drive_state", "int32"))
TELEMETRY_ROS1_FIELDS = (("tick", "int64"), ("t_s", "float64"),
                         *((f, "float64") for f in TELEMETRY_FIELDS))

LOG_SCHEMA_NAME = "foxglove.Log"
LOG_SCHEMA: dict[str, Any] = {
    "title": LOG_SCHEMA_NAME,
    "type": "object",
    "properties": {
        "timestamp": _STAMP,
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer"},
    },
}
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}


def object_schema(title: str, fields: dict[str, str]) -> dict[str, Any]:
    return {"title": title, "type": "object",
            "properties": {k: {"type": t} for k, t in fields.items()},
            "required": list(fields)}


def decoded_schema_name(message: str) -> str:
    return f"forcehil.{message}"


def decoded_schema(message: str, signals: list[str]) -> dict[str, Any]:
    return object_schema(decoded_schema_name(message),
                         {"tick": "integer", **dict.fromkeys(signals, "number")})


EVENT_SCHEMA = object_schema("forcehil.Event", {"t_s": "number", "kind": "string",
                                                "label": "string"})
VERDICT_SCHEMA = object_schema("forcehil.Verdict", {
    "name": "string", "kind": "string", "signal": "string", "value": "number", "unit": "string",
    "limit": "string", "outcome": "string", "detail": "string"})
VERDICT_SCHEMA["properties"]["value"] = {"type": ["number", "null"]}  # null when UNSET


def stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def new_writer(f: IO[bytes], library: str = LIBRARY) -> Any:
    """An mcap Writer with the project's chunking and compression, started."""
    from mcap.writer import CompressionType, Writer

    w = Writer(f, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
    w.start(profile="", library=library)
    return w
