"""Naming fields of a trace's messages: `force_true_n` (a field of /plant/truth or
/drive/telemetry) or `TOPIC.FIELD` (dots go into nested fields), and flattening."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hil.trace.errors import TraceError
from hil.trace.format import TELEMETRY_TOPIC, TRUTH_TOPIC
from hil.trace.model import Trace, flatten

SIGNAL_TOPICS = (TRUTH_TOPIC, TELEMETRY_TOPIC)


def resolve(trace: Trace, name: str) -> tuple[str, str]:
    """(topic, dotted field) for a signal name."""
    if name.startswith("/"):
        topics = sorted(trace.topics, key=len, reverse=True)
        for t in topics:
            if name.startswith(t + "."):
                return t, name[len(t) + 1:]
        raise TraceError(trace.path, f"signal {name!r}: no topic of the trace is a prefix "
                         f"(topics: {', '.join(trace.topics)})")
    for t in SIGNAL_TOPICS:
        recs = trace.raw(t)
        if recs and name in trace.records_head(t):
            return t, name
    known = sorted({k for t in SIGNAL_TOPICS for k in trace.records_head(t)})
    raise TraceError(trace.path, f"unknown signal {name!r}: not a field of "
                     f"{' or '.join(SIGNAL_TOPICS)} (fields: {', '.join(known)}); other "
                     "topics take TOPIC.FIELD")


def series(trace: Trace, topic: str, field: str) -> tuple[np.ndarray, np.ndarray]:
    """(log time s, values) of one field; non-numbers become NaN."""
    t, v = [], []
    for r in trace.records(topic):
        x = flatten(r.data).get(field)
        t.append(r.log_time_s)
        v.append(_number(x))
    if not t:
        raise TraceError(trace.path, f"{topic} has no messages")
    vals = np.array(v, dtype=float)
    if np.all(np.isnan(vals)):
        raise TraceError(trace.path, f"{topic}.{field}: no numeric values")
    return np.array(t), vals


def _number(x: Any) -> float:
    if isinstance(x, bool):
        return float(x)
    if isinstance(x, (int, float)):
        return float(x)
    return math.nan
