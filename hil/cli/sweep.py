"""`hil sweep SCENARIO --out DIR`: the scenario's [sweep], cases in parallel on own buses."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.cli.common import add_bus_args, rig_of, run_where_vcan


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("sweep", help="run a scenario's grid or Monte Carlo sweep")
    p.add_argument("scenario", type=Path, help="scenario file with a [sweep] table")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--parallel", type=int, default=None,
                   help="buses (workers) in parallel, 1-4 (default: the file's, else 2)")
    p.add_argument("--mode", choices=("lockstep", "sil"), default="lockstep",
                   help="lockstep HIL over vcan (default) or sil: the C core in process, "
                   "one worker per core (--parallel sets the number)")
    p.add_argument("--traces", choices=("none", "failed", "all"), default="none",
                   help="sil: write trace.mcap for no case (default), the cases that did "
                   "not pass, or every case")
    p.add_argument("--cluster", metavar="ADDRESS", default=None,
                   help="sil: run the cases on a Dask cluster (a scheduler address, "
                   "tcp://HOST:PORT, or local:N for N workers here); docs/scale-out.md")
    p.add_argument("--batch", type=int, default=None, metavar="N",
                   help="--cluster: cases per Dask task (default: about a second of work)")
    p.add_argument("--traces-to", type=Path, default=None, metavar="DIR",
                   help="--cluster: the workers write the case folders (traces) into DIR, "
                   "a folder they all see; default: sent back to the client, under --out")
    add_bus_args(p, drive=False)  # each worker spawns the drive on its own vcan<i>
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.errors import ScenarioError
    from hil.report.progress import Progress
    from hil.sweep import exit_code, load_sweep, matrix_table, run_sweep

    sd = load_sweep(args.scenario)  # every case checked before anything starts
    cluster = getattr(args, "cluster", None)
    if cluster is None and (args.batch is not None or args.traces_to is not None):
        raise ScenarioError("--batch/--traces-to", "", "only with --cluster")
    if getattr(args, "mode", "lockstep") == "sil":
        from hil.sil_sweep import run_sweep_sil
        executor = None
        if cluster is not None:
            from hil.scale.dask_sweep import make_executor
            executor = make_executor(cluster, batch=args.batch, traces_to=args.traces_to)
        bar = Progress(len(sd.cases), f"sil sweep {args.scenario.stem}")
        summary = run_sweep_sil(sd, args.out, args.parallel, case_dirs=True,
                                traces=args.traces, progress=bar.update, executor=executor)
        bar.close()
        print(matrix_table(summary).replace(" buses ", " workers "))
        if cluster is not None:
            print(f"dask {cluster}: {summary['batches']} batches of {summary['batch_cases']}"
                  f" cases (connected in {summary['cluster_start_s']:.1f} s); "
                  f"{summary['workers_lost']} worker(s) lost, "
                  f"{summary['retried_cases']} case(s) retried elsewhere")
        print(f"\nsummary: {args.out / 'sweep.json'}")
        return exit_code(summary)
    if cluster is not None:
        raise ScenarioError("--cluster", "", "only with --mode sil (HIL rigs are shared as "
                            "labgrid places: hil suite --place, docs/scale-out.md)")
    parallel = args.parallel or sd.parallel
    if not 1 <= parallel <= 4:
        raise ScenarioError("--parallel", "", f"must be 1 to 4, got {parallel}")
    rig = rig_of(args)
    if rig.drive != "spawn":
        raise ScenarioError(rig.origin.get("drive", "rig"), "drive",
                            "a sweep spawns the drive of each worker on its own bus: "
                            "drive = spawn only")
    code = run_where_vcan(args, [args.out], rig.run_channel("a sweep"))
    if code is not None:
        return code
    bar = Progress(len(sd.cases), f"sweep {args.scenario.stem}")
    summary = run_sweep(sd, args.out, parallel, bar.update)
    bar.close()
    print(matrix_table(summary))
    print(f"\nsummary: {args.out / 'sweep.json'}")
    return 0 if summary["failed"] == 0 and summary["errors"] == 0 else (
        1 if summary["errors"] == 0 else 2)
