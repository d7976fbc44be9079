"""The place keeper: a child process that holds a run's labgrid places.

It acquires the places through the coordinator (labgrid's own client session), tells the
run what each place's rig is (one JSON line on stdout), power-cycles a place's drive on
request, and releases every place it acquired when the run says so, when the run dies
(its stdin closes, or its parent is gone: a SIGKILLed run cannot release anything itself)
or on SIGTERM. Ctrl-C reaches the whole process group: the keeper ignores it and lets the
run end first and say "release". The run itself never loads grpc, so its forked workers
(recorders, per-place runners) do not inherit grpc's threads.

    python -m hil.scale.keeper --coordinator HOST:PORT (--place NAME ... | --places FILTER)
                               [--wait S]
    stdin:  {"cmd": "power_cycle", "place": NAME} | {"cmd": "release"}
    stdout: {"ok": true, "places": [...]} | {"ok": false, "error": "..."}, one per request
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import socket
import sys
import time
from typing import Any

POLL_S = 0.5


def _matches(tags: dict[str, str], filt: dict[str, str]) -> bool:
    return all(tags.get(k) == v for k, v in filt.items())


def parse_filter(text: str) -> dict[str, str]:
    """'tag=forcehil' or 'tag=forcehil,site=lab2': every key must have its value."""
    out = {}
    for part in text.split(","):
        k, sep, v = part.strip().partition("=")
        if not sep or not k or not v:
            raise ValueError(f"--places {text!r}: expected KEY=VALUE[,KEY=VALUE], e.g. "
                             "tag=forcehil")
        out[k] = v
    return out


class Keeper:
    def __init__(self, coordinator: str) -> None:
        from labgrid.remote.client import start_session

        self.me: str = ""
        self.held: list[str] = []
        self.targets: dict[str, Any] = {}
        try:
            self.session = start_session(coordinator, extra={"args": argparse.Namespace(
                place=None, allow_unmatched=False, kick=False)})
        except Exception as e:  # labgrid raises its own or grpc's: say where and why
            raise RuntimeError(f"--coordinator {coordinator}: no labgrid coordinator answers "
                               f"there ({type(e).__name__}: {e})") from None
        self.me = f"{self.session.gethostname()}/{self.session.getuser()}"

    def _sync(self) -> None:
        self.session.loop.run_until_complete(self.session.sync_with_coordinator())

    def choose(self, names: list[str], filt: dict[str, str] | None) -> list[str]:
        places = self.session.places
        if filt is not None:
            found = sorted(n for n, p in places.items() if _matches(p.tags, filt))
            if not found:
                known = ", ".join(f"{n} ({' '.join(f'{k}={v}' for k, v in p.tags.items())})"
                                  for n, p in sorted(places.items())) or "none"
                raise RuntimeError(f"--places {','.join(f'{k}={v}' for k, v in filt.items())}"
                                   f": no place has these tags (places: {known})")
            return found
        for n in names:
            if n not in places:
                raise RuntimeError(f"--place {n}: unknown place (known: "
                                   f"{', '.join(sorted(places)) or 'none'})")
        return names

    def acquire(self, names: list[str], wait_s: float, all_needed: bool) -> None:
        """All of ``names`` (or, for a tag filter, those free), waiting up to ``wait_s``
        for places held by someone else; else an error naming the holder."""
        deadline = time.monotonic() + wait_s
        todo = list(names)
        while True:
            busy = []
            for n in list(todo):
                p = self.session.places[n]
                if p.acquired:  # by someone else, or by another run of ours
                    busy.append(f"place {n} is held by {p.acquired}")
                    continue
                self.session.args.place = n
                try:
                    self.session.loop.run_until_complete(self.session.acquire())
                except Exception:  # labgrid's Error: someone took it since our last sync?
                    self._sync()
                    if not self.session.places[n].acquired:
                        raise
                    busy.append(f"place {n} is held by {self.session.places[n].acquired}")
                    continue
                self.held.append(n)
                todo.remove(n)
            if not todo or (not all_needed and self.held):
                return
            if time.monotonic() >= deadline:
                raise RuntimeError("; ".join(busy) + (
                    f" (waited {wait_s:g} s; --wait S to wait longer)" if wait_s else
                    " (--wait S to wait for it)"))
            time.sleep(POLL_S)
            self._sync()

    def describe(self, name: str) -> dict[str, Any]:
        """The place's rig, from its ForcehilCANPort; its power switch, if any."""
        from labgrid import Target
        from labgrid.resource.remote import RemotePlace, RemotePlaceManager

        import hil.scale.lab  # noqa: F401  (registers the resource and driver)

        manager = RemotePlaceManager.get()  # labgrid's client does the same (_prepare_manager)
        manager.session, manager.loop = self.session, self.session.loop
        target = Target(name)
        RemotePlace(target, name=name)
        self.targets[name] = target
        from hil.scale.lab import ForcehilCANDriver, ForcehilCANPort
        ports = [r for r in target.resources if isinstance(r, ForcehilCANPort)]
        if len(ports) != 1:
            raise RuntimeError(f"place {name}: needs exactly one ForcehilCANPort resource, "
                               f"has {len(ports)} (labgrid-client -p {name} show)")
        drv = ForcehilCANDriver(target, name=None)
        target.activate(drv)
        rig = drv.rig()
        place = self.session.places[name]
        exporters = sorted({p[0] for p in place.acquired_resources})
        return {"name": name, **rig, "exporter": ",".join(exporters),
                "tags": dict(place.tags), "power": self._power(target) is not None}

    def _power(self, target: Any) -> Any:
        """labgrid's power driver for the first power resource of the place (by the
        drivers' own bindings), or None: the rig has no power switch."""
        from labgrid.factory import target_factory
        from labgrid.protocol import PowerProtocol

        from hil.scale.lab import ForcehilCANPort
        for res in target.resources:
            if isinstance(res, ForcehilCANPort) or type(res).__name__ == "RemotePlace":
                continue
            for cls in target_factory.drivers.values():
                if not issubclass(cls, PowerProtocol):
                    continue
                for want in getattr(cls, "bindings", {}).values():
                    names = want if isinstance(want, set) else {want}
                    if any(w == type(res).__name__ or w is type(res) for w in names):
                        try:
                            return target.get_driver(PowerProtocol)
                        except Exception:
                            drv = cls(target, name=None)
                            target.activate(drv)
                            return drv
        return None

    def power_cycle(self, name: str) -> None:
        drv = self._power(self.targets[name])
        if drv is None:
            raise RuntimeError(f"place {name} has no power switch (no labgrid power resource "
                               "in its group)")
        drv.cycle()

    def release(self) -> list[str]:
        done = []
        for n in list(self.held):
            self.session.args.place = n
            try:
                self.session.loop.run_until_complete(self.session.release())
                done.append(n)
            except Exception as e:  # released by someone (--kick) already: say, go on
                print(f"keeper: releasing {n}: {e}", file=sys.stderr)
            self.held.remove(n)
        return done


def _parent_gone(ppid: int) -> bool:
    return os.getppid() != ppid


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hil.scale.keeper")
    ap.add_argument("--coordinator", required=True)
    ap.add_argument("--place", action="append", default=[])
    ap.add_argument("--places", default=None)
    ap.add_argument("--wait", type=float, default=0.0)
    args = ap.parse_args(argv)
    ppid = os.getppid()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the run's Ctrl-C: it says release
    stop: list[int] = []
    signal.signal(signal.SIGTERM, lambda s, f: stop.append(s))
    # our own stdout is the channel to the run: labgrid's prints go to stderr
    out, sys.stdout = sys.stdout, sys.stderr
    keeper: Keeper | None = None

    def reply(obj: dict[str, Any]) -> None:
        out.write(json.dumps(obj) + "\n")
        out.flush()

    try:
        try:
            filt = None if args.places is None else parse_filter(args.places)
            keeper = Keeper(args.coordinator)
            names = keeper.choose(args.place, filt)
            keeper.acquire(names, args.wait, all_needed=filt is None)
            places = [keeper.describe(n) for n in keeper.held]
            here = {socket.gethostname(), socket.getfqdn()}
            for p in places:
                if p["host"] and p["host"] not in here and p["interface"] == "socketcan":
                    raise RuntimeError(f"place {p['name']}: its CAN bus {p['channel']} is on "
                                       f"the exporter's host {p['host']}, not here (SocketCAN "
                                       "is local): run hil on that host")
        except Exception as e:
            reply({"ok": False, "error": str(e)})
            return 2
        reply({"ok": True, "places": places, "holder": keeper.me})
        while not stop and not _parent_gone(ppid):
            ready, _, _ = select.select([sys.stdin], [], [], POLL_S)
            if not ready:
                continue
            line = sys.stdin.readline()
            if not line:  # the run's end of the pipe closed: it died
                break
            req = json.loads(line)
            if req.get("cmd") == "release":
                reply({"ok": True, "released": keeper.release()})
                return 0
            if req.get("cmd") == "power_cycle":
                try:
                    keeper.power_cycle(str(req.get("place")))
                    reply({"ok": True})
                except Exception as e:
                    reply({"ok": False, "error": str(e)})
        return 0
    finally:
        if keeper is not None and keeper.held:
            released = keeper.release()
            print(f"keeper: released {', '.join(released)} (the run ended without saying "
                  "so)", file=sys.stderr)


if __name__ == "__main__":
    raise SystemExit(main())
