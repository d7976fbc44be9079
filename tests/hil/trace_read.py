"""Reading a run's MCAP trace in tests."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

from mcap.reader import make_reader


def messages(path: Path, topic: str) -> list[dict[str, Any]]:
    with path.open("rb") as f:
        return [json.loads(m.data) for _s, _c, m in make_reader(f).iter_messages(topics=[topic])]


def topic_counts(path: Path) -> Counter[str]:
    with path.open("rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        assert summ is not None and summ.statistics is not None
        return Counter({summ.channels[cid].topic: n
                        for cid, n in summ.statistics.channel_message_counts.items()})
