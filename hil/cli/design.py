"""`hil design SPEC.toml --out DIR [--verify [--hil]]`: choose the nominal parameters
(Mn_rfob, Mn_dob, the lead of eq. 21, ...) for the ranges and the requirement of a design
file, beside the paper's rule; write the parameter table, a scenario, a sweep, the worst
cases as a suite and a report (docs/design.md)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def add_subparser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("design", help="choose nominal parameters for ranges of plant and "
                       "environment (docs/design.md)")
    p.add_argument("spec", type=Path, help="design file (TOML)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--verify", action="store_true",
                   help="then run the design's sweep as a SIL Monte Carlo, each case against "
                   "its prediction")
    p.add_argument("--hil", action="store_true",
                   help="with --verify: also run the worst cases as lockstep HIL (`hil suite`)")
    p.add_argument("--workers", type=int, default=None, help="SIL workers (default: cores)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hil.design.method import optimize
    from hil.design.output import (
        dump,
        envelope_plot,
        format_report,
        margins_plot,
        stability_map,
        summary_dict,
        write_files,
        write_html,
    )
    from hil.design.spec import load_design
    from hil.errors import ScenarioError

    spec = load_design(args.spec)  # bad input: exit 2, naming the file and key
    if args.hil and not args.verify:
        raise ScenarioError("--hil", "", "needs --verify")
    if args.verify and not spec.uncertain:
        raise ScenarioError(args.spec, "plant", "--verify: nothing varies, no Monte Carlo to "
                            "run (run the design_nominal.toml it writes with `hil run --mode "
                            "sil`)")
    t0 = time.monotonic()
    res = optimize(spec)
    t_opt = time.monotonic() - t0
    files = write_files(spec, res, args.out)
    summary = summary_dict(spec, res)
    summary["files"] = files
    summary["optimize_s"] = t_opt
    text = format_report(spec, res, summary)
    print(text)
    print(f"(design search {t_opt:.1f} s)")
    pngs = {}
    if not args.no_plots:
        pngs = {"stability map": stability_map(spec, res, args.out / "stability_map.png"),
                "margins over the range": margins_plot(spec, res, args.out / "margins.png"),
                "step envelopes": envelope_plot(spec, res, args.out / "envelopes.png")}
    code = 0 if res.feasible else 1
    if args.verify:
        from hil.design.verify import format_sil, verify_sil

        v = verify_sil(spec, res.design, files["sweep"], args.out / "verify" / "sil",
                       args.workers)
        summary["verify_sil"] = v
        vt = format_sil(v)
        print("\n" + vt)
        text += "\n\n" + vt
        if v["failed"] or v["errors"] or v["settling_within_tolerance"] < v["cases"]:
            code = max(code, 1)
        if args.hil:
            import subprocess

            print(f"\nHIL at the worst cases: hil suite {files['worst_suite']}", flush=True)
            # its own process: `hil suite` re-runs its command line inside the VM when the
            # kernel has no vcan, which must be the suite's, not this one
            rc = subprocess.run([sys.executable, "-m", "hil.cli", "suite",
                                 str(files["worst_suite"]), "--out",
                                 str(args.out / "verify" / "hil")]).returncode
            summary["verify_hil_exit"] = rc
            code = max(code, rc)
    write_html(spec, res, summary, args.out, pngs, text)
    dump(summary, args.out / "design.json")
    print(f"\nwrote {args.out / 'design.params'}, " + ", ".join(
        p.name for k, p in files.items() if k in ("scenario", "sweep"))
        + ", worst/suite.toml, report.html, design.json", file=sys.stdout)
    return code
