"""HIL runs on labgrid places: ``hil suite ... --place NAME`` / ``--places tag=forcehil``.

A lease (the keeper child, hil.scale.keeper) acquires the places through the coordinator
and releases them on every exit path: the run's own end, an exception, Ctrl-C, SIGTERM,
and a SIGKILLed run (the keeper sees its parent gone). Scenarios then run in parallel, one
forked runner per place, each taking the next scenario off a shared queue, on its place's
bus and drive; each trace's metadata names the place, its exporter and its holder.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.errors import HilError
from hil.scenario import Scenario

DEFAULT_COORDINATOR = "127.0.0.1:20408"  # labgrid's own default (LG_COORDINATOR unset)
KEEPER_START_S = 600.0  # the keeper imports grpc and labgrid: a minute or more under TCG


class PlaceError(HilError):
    """A place cannot be had: unknown, held by someone else, no coordinator, no rig."""


@dataclass(frozen=True)
class Place:
    name: str
    channel: str
    node_id: int
    drive: str
    exporter: str
    power: bool
    interface: str = "socketcan"
    tags: dict[str, str] = dataclasses.field(default_factory=dict)

    def metadata(self, holder: str) -> dict[str, str]:
        """What each trace records of where it ran."""
        return {"labgrid_place": self.name, "labgrid_exporter": self.exporter,
                "labgrid_holder": holder,
                "labgrid_tags": json.dumps(self.tags, sort_keys=True)}


class PlaceLease:
    """The places held for one run (a context manager: released on exit)."""

    def __init__(self, coordinator: str, names: list[str], filt: str | None,
                 wait_s: float) -> None:
        self.coordinator = coordinator
        self.places: list[Place] = []
        self.holder = ""
        argv = [sys.executable, "-m", "hil.scale.keeper", "--coordinator", coordinator,
                "--wait", repr(wait_s)]
        for n in names:
            argv += ["--place", n]
        if filt is not None:
            argv += ["--places", filt]
        self._log = tempfile.TemporaryFile(mode="w+")
        # its own session: a terminal's Ctrl-C goes to the run, which then says release
        self._proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      stderr=self._log, text=True, start_new_session=True)

    def _ask(self, req: dict[str, Any] | None, timeout_s: float) -> dict[str, Any]:
        assert self._proc.stdin is not None and self._proc.stdout is not None
        if req is not None:
            self._proc.stdin.write(json.dumps(req) + "\n")
            self._proc.stdin.flush()
        import select
        ready, _, _ = select.select([self._proc.stdout], [], [], timeout_s)
        line = self._proc.stdout.readline() if ready else ""
        if not line:
            self._log.seek(0)
            tail = self._log.read()[-2000:].strip()
            raise PlaceError(f"the place keeper ({self.coordinator}) "
                             f"{'did not answer' if not ready else 'ended'}"
                             f"{': ' + tail if tail else ''}")
        return dict(json.loads(line))

    def __enter__(self) -> PlaceLease:
        try:
            r = self._ask(None, KEEPER_START_S)
            if not r.get("ok"):
                raise PlaceError(str(r.get("error")))
        except BaseException:
            self.close()
            raise
        self.holder = str(r["holder"])
        self.places = [Place(p["name"], p["channel"], int(p["node_id"]), p["drive"],
                             p["exporter"], bool(p["power"]), p["interface"], p["tags"])
                       for p in r["places"]]
        return self

    def power_cycle(self, name: str) -> None:
        r = self._ask({"cmd": "power_cycle", "place": name}, 60.0)
        if not r.get("ok"):
            raise PlaceError(str(r.get("error")))

    def close(self) -> None:
        if self._proc.poll() is None:
            try:
                self._ask({"cmd": "release"}, 60.0)
            except (PlaceError, BrokenPipeError, OSError):
                pass
            with contextlib.suppress(BrokenPipeError, OSError):
                assert self._proc.stdin is not None
                self._proc.stdin.close()
            try:
                self._proc.wait(60.0)
            except subprocess.TimeoutExpired:
                self._proc.terminate()  # SIGTERM: it releases, then ends
                self._proc.wait(60.0)
        self._log.close()

    def __exit__(self, *exc: object) -> None:
        self.close()


def _runner(place: Place, holder: str, jobs: Any, results: Any, reply: Any, out: str,
            parent: int) -> None:
    from hil.run import RunOutcome, run_scenario

    # a SIGKILLed run's keeper releases the place at once: its runners must not go on
    # using the rig. SIGTERM stops the current run between two ticks (run_scenario).
    with contextlib.suppress(Exception):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    while os.getppid() == parent:
        item = jobs.get()
        if item is None or os.getppid() != parent:
            return
        scn: Scenario = dataclasses.replace(item, node_id=place.node_id)
        if scn.power_cycle:  # the keeper's pipe is the parent's: it asks for us
            results.put(("power_cycle", place.name, scn.name, None))
            error = reply.get()
            if error is not None:
                results.put(("done", place.name, item.name, RunOutcome(
                    scn.name, Path(out) / scn.name, "ERROR", error=error)))
                continue
        o = run_scenario(scn, Path(out) / scn.name, channel=place.channel, drive=place.drive,
                         metadata=place.metadata(holder))
        o.summary.setdefault("labgrid_place", place.name)
        results.put(("done", place.name, item.name, o))


def run_on_places(lease: PlaceLease, scenarios: list[Scenario], out: Path,
                  done: Callable[[str, str, Any], None]) -> dict[str, Any]:
    """Every scenario once, on whichever place is free next; ``done(name, place, outcome)``
    as each ends. Returns the outcomes by scenario name, in the scenarios' order."""
    unpowered = [p.name for p in lease.places if not p.power]
    asking = [s.name for s in scenarios if s.power_cycle]
    if asking and unpowered:
        raise PlaceError(f"scenario {asking[0]} asks for a power cycle; place(s) "
                         f"{', '.join(unpowered)} have no power switch (a labgrid power "
                         "resource in the rig's group)")
    ctx = mp.get_context("fork")
    jobs, results = ctx.Queue(), ctx.Queue()
    replies = {p.name: ctx.Queue() for p in lease.places}
    for scn in scenarios:
        jobs.put(scn)
    for _ in lease.places:
        jobs.put(None)
    procs = [ctx.Process(target=_runner, args=(p, lease.holder, jobs, results,
                                               replies[p.name], str(out), os.getpid()),
                         name=f"place-{p.name}") for p in lease.places]
    for p in procs:
        p.start()
    got: dict[str, Any] = {}
    try:
        while len(got) < len(scenarios):
            try:
                kind, place, name, o = results.get(timeout=1.0)
            except Exception:  # queue.Empty: is anyone still running?
                if not any(p.is_alive() for p in procs):
                    dead = [f"{p.name} (exit {p.exitcode})" for p in procs]
                    raise PlaceError(f"the place runners ended with scenarios left: "
                                     f"{', '.join(dead)}") from None
                continue
            if kind == "power_cycle":
                try:
                    lease.power_cycle(place)
                    replies[place].put(None)
                except PlaceError as e:
                    replies[place].put(f"power cycle on place {place}: {e}")
                continue
            got[name] = o
            done(name, place, o)
    finally:
        for p in procs:
            if p.is_alive() and len(got) < len(scenarios):
                p.terminate()  # SIGTERM: run_scenario stops its parts between two ticks
            p.join()
    return {s.name: got[s.name] for s in scenarios}


def lease_from_args(args: Any) -> PlaceLease | None:
    """The lease the command line asks for (--place / --places), or None."""
    names = list(getattr(args, "place", None) or [])
    filt = getattr(args, "places", None)
    if not names and filt is None:
        return None
    if names and filt is not None:
        raise PlaceError("--place and --places: give one of them")
    coordinator = (getattr(args, "coordinator", None) or os.environ.get("LG_COORDINATOR")
                   or DEFAULT_COORDINATOR)
    return PlaceLease(coordinator, names, filt, float(getattr(args, "wait", 0.0) or 0.0))


@contextlib.contextmanager
def held(args: Any) -> Iterator[PlaceLease | None]:
    lease = lease_from_args(args)
    if lease is None:
        yield None
        return
    with lease as lz:
        yield lz
