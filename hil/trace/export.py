"""`export --csv`: one topic's JSON messages as CSV rows (log_time_s, then dotted fields)."""

from __future__ import annotations

import csv
from typing import TextIO

from hil.trace.errors import TraceError
from hil.trace.model import Trace, flatten


def write_csv(trace: Trace, topic: str, out: TextIO) -> int:
    if topic not in trace.topics:
        raise TraceError(trace.path, f"no topic {topic!r} (topics: {', '.join(trace.topics)})")
    rows = [(r.log_time_s, flatten(r.data)) for r in trace.records(topic)]
    columns: dict[str, None] = {}  # first-seen order, union over all messages
    for _, d in rows:
        columns.update(dict.fromkeys(d))
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["log_time_s", *columns])
    for t, d in rows:
        w.writerow([repr(t), *(_cell(d.get(c)) for c in columns)])
    return len(rows)


def _cell(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)  # round-trips exactly
    return str(v)
