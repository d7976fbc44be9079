"""`hil suite NAME|PATH --out DIR`: run every scenario and search of one or more suites.

The host computes the model predictions first (python-control is slow inside the test
VM), the runs happen where vcan is (here, or in the VM), and the host writes the reports
(JUnit XML, HTML with figures) from what the runs left behind.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.cli.common import (
    add_bus_args,
    add_live_arg,
    check_bus_bitrate,
    live_server,
    run_target,
    run_where_vcan,
)

if TYPE_CHECKING:
    from hil.modes import RunTarget
    from hil.outcome import RunOutcome
    from hil.scale.places import PlaceLease
    from hil.scenario import Scenario


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("suite", help="run a suite (a folder under scenarios/, or a suite.toml)")
    p.add_argument("suite", help="suite name (e.g. paper) or path")
    p.add_argument("--out", type=Path, default=Path("runs"), help="output folder (default runs)")
    p.add_argument("--no-report", action="store_true", help="skip the JUnit and HTML reports")
    add_live_arg(p)
    add_bus_args(p)
    p.add_argument("--parallel", type=int, default=0, metavar="N",
                   help="scenarios at a time, each on its own vcan (vcan0..): default one "
                   "per CPU; 1 runs them one after another on the rig's channel")
    g = p.add_argument_group("labgrid places (instead of --channel; docs/scale-out.md)")
    g.add_argument("--place", action="append", metavar="NAME",
                   help="run on this labgrid place (repeat for more: runs in parallel)")
    g.add_argument("--places", metavar="FILTER",
                   help="run on every free place with these tags, e.g. tag=forcehil")
    g.add_argument("--coordinator", metavar="HOST:PORT",
                   help="labgrid coordinator (default: $LG_COORDINATOR, else 127.0.0.1:20408)")
    g.add_argument("--wait", type=float, default=0.0, metavar="S",
                   help="wait up to S s for a place someone else holds (default: refuse)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil import predictions
    from hil.scenario import check_disk
    from hil.search import predicted_boundary
    from hil.suite import find_suites, load_suite

    since = time.time()
    host: dict[str, float] = {}
    t = time.monotonic()
    suites = [load_suite(p) for p in find_suites(args.suite)]  # all checked before any run
    # every scenario's rig too (a scenario may name its own: [rig])
    target = run_target(args)
    own = {scn.name: run_target(args, scn) for suite in suites for scn in suite.scenarios
           if scn.rig}
    # where --channel is a controller here (in the VM: after the hand-over)
    # one look at each bus (`ip link` for a SocketCAN one), not one per scenario
    all_scns = [s for suite in suites for s in suite.scenarios]
    check_bus_bitrate([s for s in all_scns if s.name not in own], target, realtime=False)
    for s in all_scns:
        if s.name in own:
            check_bus_bitrate([s], own[s.name], realtime=False)
    if args.live is not None:
        from hil.live import parse_address
        parse_address(args.live)
    check_disk([s for suite in suites for s in suite.scenarios]
               + [sd.probe_scenario(sd.lo) for suite in suites for sd in suite.searches
                  for _ in range(sd.probes)], args.out)
    if not args.runs_only:
        for suite in suites:
            for scn in suite.scenarios:
                predictions.prepare(scn, args.out / suite.name / scn.name)
            for sd in suite.searches:
                f = args.out / suite.name / sd.name / "predicted.json"
                f.parent.mkdir(parents=True, exist_ok=True)
                f.write_text(json.dumps(predicted_boundary(sd)))
    host["predictions"] = time.monotonic() - t
    t = time.monotonic()
    code = run_where_vcan(args, [args.out], target.channel)
    if code is None:  # vcan is here
        code = _run_suites(args, suites, target, own)
        host["runs"] = time.monotonic() - t
    else:
        host["VM (boot and runs)"] = time.monotonic() - t
    if not (args.no_report or args.runs_only or os.environ.get("FORCEHIL_IN_VM") == "1"):
        t = time.monotonic()
        _reports(args, suites)
        host["reports"] = time.monotonic() - t
    if not args.runs_only:
        from hil.report.phases import phase_table
        print("\n" + phase_table(host, args.out, since))
    return code


def _run_suites(args: argparse.Namespace, suites: list,  # type: ignore[type-arg]
                target: RunTarget, own: dict[str, RunTarget]) -> int:
    from hil.scale.places import held

    with held(args) as lease, live_server(args) as live:
        return _run_suites_on(args, suites, lease, dataclasses.replace(target, live=live),
                              own)


def _run_suites_on(args: argparse.Namespace, suites: list,  # type: ignore[type-arg]
                   lease: PlaceLease | None, target: RunTarget,
                   own: dict[str, RunTarget]) -> int:
    from hil.modes import RunTarget
    from hil.modes import run as run_in
    from hil.report import checks_table, verdict_table
    from hil.report.progress import Progress
    from hil.search import run_search
    from hil.suite import evaluate_checks, write_suite_summary

    # the rig's node id applies to every run of the suite, the search's probes too; a
    # scenario with a [rig] of its own runs on it (own), one after another
    # --live: the runs on this host, one server for all (runs on labgrid places are not served)
    if lease is not None:  # searches probe one after another: on the first place
        from hil.scale.places import run_on_places
        first = lease.places[0]
        target = RunTarget("lockstep", first.channel, first.drive, target.node_id)
        print("places: " + ", ".join(f"{p.name} ({p.channel}, node {p.node_id}, {p.drive})"
                                     for p in lease.places))
    worst = 0
    for suite in suites:
        out = args.out / suite.name
        outcomes = {}
        total = len(suite.scenarios) + sum(sd.probes for sd in suite.searches)
        bar = Progress(total, f"suite {suite.name}")
        done = 0
        if lease is not None and suite.scenarios:
            def ended(name: str, place: str, o: RunOutcome, b: Progress = bar) -> None:
                nonlocal done
                done += 1
                b.update(done, f"{name} on {place}: {o.verdict}")
            outcomes = run_on_places(lease, suite.scenarios, out, ended)
            if any(o.summary.get("interrupted") for o in outcomes.values()):
                bar.close()
                print("interrupted", file=sys.stderr)
                return 130
        buses = (_parallel_buses(args, target, len(suite.scenarios))
                 if lease is None and not own else [])
        if len(buses) > 1:
            from hil.parallel import run_parallel

            def finished(name: str, channel: str, o: RunOutcome, b: Progress = bar) -> None:
                nonlocal done
                done += 1
                m = o.summary["metrics"]
                b.update(done, f"{name} on {channel}: {o.verdict} ({m['ticks']} ticks)")

            def ticking(name: str, k: int, n: int, b: Progress = bar) -> None:
                b.detail(f"{name}: tick {k}/{n} ({k / n * 100:.0f} %)")

            outcomes = run_parallel(suite.scenarios, out, [
                dataclasses.replace(target, channel=c) for c in buses], finished, ticking)
            if any(o.summary.get("interrupted") for o in outcomes.values()):
                bar.close()
                print("interrupted", file=sys.stderr)
                return 130
        for scn in suite.scenarios if lease is None and len(buses) <= 1 else []:
            bar.update(done, f"{scn.name}: starting the rig")
            o = run_in(scn, out / scn.name, dataclasses.replace(
                own.get(scn.name, target), live=target.live,
                progress=_run_progress(bar, scn.name)))
            outcomes[scn.name] = o
            m = o.summary["metrics"]
            rate = m.get("ticks_per_s")
            done += 1
            bar.update(done, f"{scn.name}: {o.verdict} ({m['ticks']} ticks, "
                       f"{'-' if rate is None else f'{rate:.0f}'} ticks/s)")
            if o.summary.get("interrupted"):
                bar.close()
                print("interrupted", file=sys.stderr)
                return 130
        searches = []
        for sd in suite.searches:
            pf = out / sd.name / "predicted.json"
            predicted = json.loads(pf.read_text()) if pf.exists() else {}

            def step(text: str, b: Progress = bar) -> None:
                nonlocal done
                done += 1
                b.update(done, text)

            # the bracket's two ends at once, where there are two buses
            pair = _parallel_buses(args, target, 2) if lease is None else []
            two: Callable[[list[tuple[Scenario, Path]]], list[RunOutcome]] | None = None
            if len(pair) == 2:
                from hil.parallel import run_each

                def two_at_once(jobs: list[tuple[Scenario, Path]], buses: list[str] = pair
                                ) -> list[RunOutcome]:
                    return run_each(jobs, [dataclasses.replace(target, channel=c)
                                           for c in buses])
                two = two_at_once

            searches.append(run_search(
                sd, out / sd.name, lambda s, d: run_in(s, d, target),
                predicted, step, two))
        bar.close()
        checks = evaluate_checks(suite, outcomes)
        codes = [o.exit_code for o in outcomes.values()]
        codes += [1 if c.fails_suite else 0 for c in checks]
        codes += [0 if r.outcome == "PASS" else 1 for r in searches]
        code = max(codes) if codes else 0
        verdict = {0: "PASS", 1: "FAIL"}.get(code, "ERROR")
        write_suite_summary(out / "suite.json", suite, outcomes, checks, verdict, searches)
        print(f"\nsuite {suite.name}: {verdict}\n")
        if outcomes:
            print(verdict_table(list(outcomes.values())))
        if checks:
            print()
            print(checks_table(checks))
        for r in searches:
            print(f"\nsearch {r.name} ({r.parameter}): {r.outcome}: {r.detail}")
            for p in r.probes:
                g = "-" if p.growth_per_s is None else f"{p.growth_per_s:+.4g} 1/s"
                print(f"  {p.value:.6g}: growth {g}, {'unstable' if p.unstable else 'stable'}")
        print(f"\ntraces: {out}/<scenario>/trace.mcap\nsummary: {out / 'suite.json'}\n")
        worst = max(worst, code)
    return worst


def _parallel_buses(args: argparse.Namespace, target: RunTarget,
                    n_scenarios: int) -> list[str]:
    """The buses a suite's scenarios share: vcan0, vcan1, ... (those the harness made) up
    to --parallel (default: one per CPU), when the drives are the harness's own; else the
    one channel of the rig."""
    want = args.parallel or os.cpu_count() or 1
    if (target.drive != "spawn" or target.channel != "vcan0" or want <= 1
            or n_scenarios <= 1):
        return [target.channel]
    buses = []
    for i in range(min(want, n_scenarios)):
        if not Path(f"/sys/class/net/vcan{i}").exists():
            break
        buses.append(f"vcan{i}")
    return buses or [target.channel]


def _run_progress(bar: Any, name: str) -> Callable[[int, int], None]:
    """A run's ticks on the suite's progress line, with the time the run has left."""
    t0 = time.monotonic()

    def tick(k: int, n: int) -> None:
        left = (time.monotonic() - t0) / k * (n - k) if k else 0.0
        bar.detail(f"{name}: tick {k}/{n} ({k / n * 100:.0f} %), about {left:.0f} s left")
    return tick


def _reports(args: argparse.Namespace, suites: list) -> None:  # type: ignore[type-arg]
    from hil.report import write_suite_report

    for suite in suites:
        d = args.out / suite.name
        if (d / "suite.json").exists():
            paths = write_suite_report(d)
            print(f"report: {paths.get('html')}  junit: {paths.get('junit')}")
