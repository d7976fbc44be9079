"""mkdocs hook: the reference pages made from the registries at build time, so that they
are never a copy: spec kinds (hil.specs.SPEC_KINDS), signals (hil.signals.SIGNALS), drive
parameters (protocols/params.toml through protocols.load_params). Named in mkdocs.yml."""

from __future__ import annotations

from typing import Any

from mkdocs.structure.files import File, Files


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _keys(keys: frozenset[str]) -> str:
    return ", ".join(f"`{k}`" for k in sorted(keys)) or "-"


def specs_page() -> str:
    from hil.signals import SIGNALS
    from hil.specs import SPEC_COMMON, SPEC_KINDS

    out = ["# Spec kinds and signals", "",
           "Generated from `hil.specs.SPEC_KINDS` and `hil.signals.SIGNALS` when the site is "
           "built. A `[[specs]]` table in a scenario file names a `kind` below and its keys; "
           f"every kind also takes {_keys(SPEC_COMMON)}. A spec without a limit is "
           "`MEASURED`: reported, never a verdict.", "",
           "## Spec kinds", "",
           _row(["kind", "required keys", "optional keys", "default signal"]),
           _row(["---"] * 4)]
    for name, k in SPEC_KINDS.items():
        out.append(_row([f"`{name}`", _keys(k.required), _keys(k.optional),
                         f"`{k.default_signal}`"]))
    out += ["", "## Signals", "", "What a spec's `signal` (and `truth`, `input`) may name.", "",
            _row(["signal", "from", "unit", "what"]), _row(["---"] * 4)]
    for name, (src, unit, doc) in SIGNALS.items():
        out.append(_row([f"`{name}`", src, unit or "-", doc]))
    return "\n".join(out) + "\n"


def params_page() -> str:
    from protocols import load_params

    out = ["# Drive parameters", "",
           "Generated from `protocols/params.toml` when the site is built: the names a "
           "scenario's `[firmware]` table takes, the UDS data identifiers `hil param` reads "
           "and writes, their units and ranges. A value outside its range is refused by the "
           "scenario loader and, with a UDS negative response, by the drive.", "",
           _row(["parameter", "DID", "kind", "unit", "min", "max", "default", "what"]),
           _row(["---"] * 8)]
    for p in load_params().values():
        out.append(_row([f"`{p.name}`", f"0x{p.did:04X}", p.kind, p.unit or "-",
                         f"{p.min:g}", f"{p.max:g}", f"{p.default:g}", p.doc]))
    return "\n".join(out) + "\n"


def _schema_rows(topic: str, schema: dict[str, Any]) -> list[str]:
    props = schema.get("properties", {})
    fields = ", ".join(f"`{k}`" for k in props) or "-"
    return [_row([f"`{topic}`", f"`{schema.get('title', '')}`", "json", fields])]


def trace_page() -> str:
    from hil.trace import format as f
    from protocols.codec import MessageCodec

    bus = "BUS"
    out = ["# Trace topics and schemas", "",
           "Generated from `hil.trace.format`, the one home of the trace format, when the site "
           f"is built. `{bus}` is the run's bus (`vcan0`, `sil`, ...). The per-tick topics are "
           f"ROS 1 messages of a fixed layout (encoding `{f.ROS1_ENCODING}`, schema "
           f"`{f.ROS1_SCHEMA_ENCODING}`); the others are JSON with a JSON Schema.", "",
           _row(["topic", "schema", "encoding", "fields"]), _row(["---"] * 4)]

    def ros1(topic: str, name: str, fields: Any) -> list[str]:
        return [_row([f"`{topic}`", f"`{name}`", f.ROS1_ENCODING,
                      ", ".join(f"`{n}` ({t})" for n, t in fields)])]

    out += ros1(f.frames_topic(bus), f.FRAME_SCHEMA_NAME, f.FRAME_ROS1_FIELDS)
    for m in f.DECODED_MESSAGES:
        out += _schema_rows(f.decoded_topic(bus, m), f.decoded_schema(
            m, [s.name for s in MessageCodec(m).signals]))
    out += ros1(f.TRUTH_TOPIC, f.TRUTH_SCHEMA_NAME, f.TRUTH_ROS1_FIELDS)
    out += ros1(f.TELEMETRY_TOPIC, f.TELEMETRY_SCHEMA_NAME, f.TELEMETRY_ROS1_FIELDS)
    out += _schema_rows(f.EVENTS_TOPIC, f.EVENT_SCHEMA)
    out += _schema_rows(f.VERDICTS_TOPIC, f.VERDICT_SCHEMA)
    out += _schema_rows(f.LOG_TOPIC, f.LOG_SCHEMA)
    out += ["", f"`drive_state` in `{f.TRUTH_TOPIC}` is {f.DRIVE_STATE_UNKNOWN} where the loop "
            "does not report it. Log time = the run's start on the wall clock (metadata "
            f"`{f.META_NAME}.{f.TIME_ORIGIN_KEY}`) + virtual time.", "",
            "## Metadata records and attachments", "",
            _row(["name", "what"]), _row(["---"] * 2),
            _row([f"`{f.META_NAME}`", "the run's metadata"]),
            _row([f"`{f.BUS_META_NAME}`", "the bus listener's figures, when it recorded the bus"]),
            _row([f"`{f.LOOP_META_NAME}`", "the tick loop's own counters"]),
            _row([f"`{f.RECOVERY_META_NAME}`", "what a recovered trace came from and lost"]),
            _row([f"`{f.DBC_ATTACHMENT}` (attachment)", "the CAN database the run used"])]
    return "\n".join(out) + "\n"


PAGES = {"reference/specs.md": specs_page, "reference/params.md": params_page,
         "reference/trace.md": trace_page}


def on_files(files: Files, config: Any) -> Files:
    for uri, make in PAGES.items():
        files.append(File.generated(config, uri, content=make()))
    return files
