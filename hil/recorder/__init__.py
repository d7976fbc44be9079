"""The run recorder: decodes what crossed the bus and writes the MCAP trace as the run goes.

It runs in a process of its own (RecorderProcess), fed the plant truth in blocks of ticks
by the tick loop, so a run cut short leaves complete chunks behind, and it is finished on
every exit path. On a SocketCAN bus it records the frames itself: a listener that the
harness starts (firmware_c/tools/can_spool.c, like candump) spools every frame with the
kernel's receive time, so recording costs the tick loop nothing and the writer may lag
behind; the harness journals what it sends (hil/journal.py), so a recorder that dies costs
nothing either: the trace is written anew from the journal and the spool (rebuild()). Log time
is the harness's virtual time (tick x Ts): a frame goes in the last tick that started
before the kernel received it. Publish time is the frame's wall-clock (CLOCK_REALTIME)
receive time. Topics are documented in the README and kept stable.
"""

from hil.recorder.listener import BusListener, BusTimeline
from hil.recorder.process import RecorderProcess, rebuild
from hil.recorder.spool import (
           SPOOL_END,
           SPOOL_HEAD,
           SPOOL_MAGIC,
           SPOOL_REC,
           SpoolReader,
           spool_tool,
)
from hil.recorder.writer import RecorderResult, RunRecorder

__all__ = ["SPOOL_END", "SPOOL_HEAD", "SPOOL_MAGIC", "SPOOL_REC", "BusListener", "BusTimeline",
           "RecorderProcess", "RecorderResult", "RunRecorder", "SpoolReader", "rebuild",
           "spool_tool"]
