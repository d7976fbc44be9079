"""`info`: what a trace holds, in one screen."""

from __future__ import annotations

from collections import Counter

from hil.textfmt import table, value_text
from hil.trace.format import VERDICTS_TOPIC
from hil.trace.model import Trace


def info_text(trace: Trace) -> str:
    scan = trace.scan
    lines = [f"file: {trace.path} ({scan.size} bytes, {len(scan.chunks)} chunks, "
             f"{'finished' if scan.finished else 'NOT finished'})"]
    if scan.header is not None:
        lines.append(f"writer: {scan.header.library or '-'}  profile: "
                     f"{scan.header.profile or '-'}")
    rng = trace.time_range_ns()
    o = trace.origin_ns
    if rng:
        if o:
            lines.append(f"run start: {o} ns since the Unix epoch (log time = start + "
                         "virtual time; the times below are virtual)")
        rng = (rng[0] - o, rng[1] - o)
        lines.append(f"log time: {rng[0] / 1e9:.6g} s .. {rng[1] / 1e9:.6g} s "
                     f"(duration {(rng[1] - rng[0]) / 1e9:.6g} s), "
                     f"{len(scan.messages)} messages")
    rows = [["topic", "schema", "messages", "first s", "last s", "rate /s"]]
    for ch in scan.channels.values():
        msgs = trace.raw(ch.topic)
        s = scan.schemas.get(ch.schema_id)
        if msgs:
            t0, t1 = msgs[0].log_time - o, max(m.log_time for m in msgs) - o
            span = (t1 - t0) / 1e9
            rate = f"{(len(msgs) - 1) / span:.6g}" if span > 0 and len(msgs) > 1 else "-"
            rows.append([ch.topic, s.name if s else "-", str(len(msgs)), f"{t0 / 1e9:.6g}",
                         f"{t1 / 1e9:.6g}", rate])
        else:
            rows.append([ch.topic, s.name if s else "-", "0", "-", "-", "-"])
    lines += ["", table(rows)]

    if trace.frame_topics:
        plant = trace.plant_side_ids()
        by_id: Counter[int] = Counter()
        for t in trace.frame_topics:
            for r in trace.records(t):
                by_id[int(r.data.get("id", -1))] += 1
        tx = sum(n for i, n in by_id.items() if i in plant)
        lines += ["", f"frames: {tx} from the plant/host side, {sum(by_id.values()) - tx} from "
                  "the drive; by id: " + ", ".join(f"0x{i:03x}: {n}"
                                                  for i, n in sorted(by_id.items()))]

    for m in scan.metadata:
        lines += ["", f"metadata {m.name}:"]
        lines += [f"  {k} = {v}" for k, v in m.metadata.items()]
    if scan.attachments:
        lines += ["", "attachments:"]
        lines += [f"  {a.name} ({a.media_type}, {len(a.data)} bytes)" for a in scan.attachments]

    verdicts = trace.records(VERDICTS_TOPIC)
    if verdicts:
        rows = [["spec", "kind", "signal", "measured", "limit", "verdict"]]
        for r in verdicts:
            d = r.data
            rows.append([str(d.get("name")), str(d.get("kind")), str(d.get("signal")),
                         value_text(d.get("value"), str(d.get("unit", ""))),
                         str(d.get("limit") or "-"), str(d.get("outcome"))])
        lines += ["", "verdicts:", table(rows)]
    else:
        lines += ["", "verdicts: none (the run ended before the specs were judged?)"]
    return "\n".join(lines)
