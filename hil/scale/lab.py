"""A forcehil rig in labgrid's terms: the CAN resource and its driver.

labgrid has no CAN resource. ``ForcehilCANPort`` is ours, registered with labgrid's
``target_factory`` as labgrid documents for resources and drivers of one's own (an attrs
class, ``@target_factory.reg_resource`` / ``reg_driver``, a driver's ``bindings``). An
exporter names it in its YAML like any resource; as the exporter has no export class
for it, it goes to the coordinator as plain data (what a network resource is), and the
client turns it back into this class once this module is imported. A rig's power switch
is one of labgrid's own power resources in the same group (NetworkPowerPort, ...), driven
by labgrid's power drivers.

    rig-a:                       # exporter YAML: one group per rig
      ForcehilCANPort:
        channel: vcan0           # the SocketCAN interface on the exporter's host
        node_id: 1
        drive: spawn             # spawn: the harness starts the Linux firmware per run;
                                 # external: a drive already on the bus (a board)
"""

from __future__ import annotations

from typing import Any

import attr
from labgrid.driver.common import Driver
from labgrid.factory import target_factory
from labgrid.resource.common import Resource

DRIVES = ("spawn", "external")


@target_factory.reg_resource
@attr.s(eq=False)
class ForcehilCANPort(Resource):
    """A drive on a CAN bus: the bus (python-can interface and channel), the drive's node
    id, and whether the harness spawns the drive or meets one already there."""

    channel = attr.ib(validator=attr.validators.instance_of(str))
    interface = attr.ib(default="socketcan", validator=attr.validators.instance_of(str))
    node_id = attr.ib(default=1, converter=int)
    drive = attr.ib(default="spawn", validator=attr.validators.in_(DRIVES))
    bitrate = attr.ib(default=None, converter=attr.converters.optional(int))


@target_factory.reg_driver
@attr.s(eq=False)
class ForcehilCANDriver(Driver):
    """What a run needs of a place's rig: where its bus is and how to meet its drive."""

    bindings = {"port": "ForcehilCANPort"}  # noqa: RUF012  (labgrid's class attribute)

    def rig(self) -> dict[str, Any]:
        p = self.port
        extra = getattr(p, "extra", None) or {}
        return {"channel": p.channel, "interface": p.interface, "node_id": p.node_id,
                "drive": p.drive, "bitrate": p.bitrate, "host": extra.get("proxy")}
