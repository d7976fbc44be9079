"""Reading a run's MCAP trace in tests."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from hil.trace.format import ROS1_ENCODING
from hil.trace.ros1 import decode_many


def messages(path: Path, topic: str) -> list[dict[str, Any]]:
    """A topic's messages through mcap's own reader, decoded by the channel's encoding."""
    with path.open("rb") as f:
        got = list(make_reader(f).iter_messages(topics=[topic]))
    if got and got[0][1].message_encoding == ROS1_ENCODING:
        return decode_many(got[0][0].name, [m.data for _s, _c, m in got])
    return [json.loads(m.data) for _s, _c, m in got]


def topic_counts(path: Path) -> Counter[str]:
    with path.open("rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        assert summ is not None and summ.statistics is not None
        return Counter({summ.channels[cid].topic: n
                        for cid, n in summ.statistics.channel_message_counts.items()})
