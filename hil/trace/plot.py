"""`plot`: signals of a trace against time, with the scenario's events as vertical lines."""

from __future__ import annotations

from pathlib import Path

from hil.trace.fields import resolve, series
from hil.trace.format import EVENTS_TOPIC
from hil.trace.model import Trace


def plot(trace: Trace, signals: list[str], out: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")  # files only; no display on CI or in the VM
    import matplotlib.pyplot as plt

    data = [(name, *resolve(trace, name)) for name in signals]
    events = [(r.log_time_s, str(r.data.get("label") or r.data.get("kind", "")))
              for r in trace.records(EVENTS_TOPIC)]
    fig, axes = plt.subplots(len(data), 1, sharex=True, squeeze=False,
                             figsize=(10, 2.2 + 2.0 * len(data)))
    for ax, (name, topic, field) in zip(axes[:, 0], data, strict=True):
        t, v = series(trace, topic, field)
        ax.plot(t, v, lw=1.0, label=name)
        ax.set_ylabel(name if len(name) < 22 else field)
        ax.grid(True, alpha=0.3)
        for te, _ in events:
            ax.axvline(te, color="tab:red", lw=0.8, ls="--", alpha=0.7)
    top = axes[0, 0]
    for te, label in events:
        top.annotate(label, (te, 1.0), xycoords=("data", "axes fraction"), rotation=90,
                     va="top", ha="right", fontsize=7, color="tab:red")
    axes[-1, 0].set_xlabel("time [s] (log time: tick x Ts)")
    title = trace.run_meta.get("scenario", trace.path.name)
    fig.suptitle(f"{title}: {', '.join(signals)}", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
