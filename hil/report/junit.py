"""JUnit XML of a suite, as CI systems (GitLab, Jenkins, GitHub test reporters) read it.

One <testsuite> per suite; one <testcase> per scenario spec (classname suite.scenario)
and per suite check (classname suite.checks). A FAIL or UNSET spec is a <failure>
(UNSET means the value could not be measured, which fails the run); a broken rig is an
<error> on a testcase "(rig)". Informational claims pass and carry HOLDS / DOES NOT
HOLD in <system-out>, so they show without failing the build.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from hil.report.data import SuiteData


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    try:
        return f"{float(v):.6g} {unit}".rstrip()
    except (TypeError, ValueError):
        return str(v)


def _case(parent: ET.Element, classname: str, name: str, time_s: float = 0.0) -> ET.Element:
    return ET.SubElement(parent, "testcase", classname=classname, name=name,
                         time=f"{time_s:.3f}")


def build_junit(suite: SuiteData) -> ET.ElementTree:
    root = ET.Element("testsuites", name=suite.name)
    ts = ET.SubElement(root, "testsuite", name=suite.name)
    counts = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    total_time = 0.0
    for run in suite.runs:
        cls = f"{suite.name}.{run.name}"
        wall = float((run.summary.get("metrics") or {}).get("wall_s") or 0.0)
        total_time += wall
        if run.error or (run.verdict == "ERROR" and not run.measurements):
            c = _case(ts, cls, "(rig)", wall)
            part = run.summary.get("error_part")
            ET.SubElement(c, "error", message=str(run.error or "rig error"),
                          type=f"RigBroken.{part}" if part else "RigBroken").text = str(
                              run.error or "")
            counts["tests"] += 1
            counts["errors"] += 1
        for m in run.measurements:
            c = _case(ts, cls, str(m.get("name")))
            counts["tests"] += 1
            outcome = m.get("outcome")
            value = _fmt(m.get("value"), str(m.get("unit", "")))
            if outcome in ("PASS", "MEASURED"):  # a measurement without a limit judges nothing
                ET.SubElement(c, "system-out").text = (
                    f"{value} (limit {m.get('limit') or '-'}) {m.get('detail', '')}".strip())
                continue
            counts["failures"] += 1
            if outcome == "UNSET":
                msg = f"UNSET: {m.get('detail') or 'value could not be measured'}"
            else:
                msg = f"{outcome}: measured {value}, limit {m.get('limit') or '-'}"
            f = ET.SubElement(c, "failure", message=msg, type=str(outcome))
            f.text = "\n".join(x for x in (msg, str(m.get("detail") or "")) if x)
    for chk in suite.checks:
        c = _case(ts, f"{suite.name}.checks", str(chk.get("name")))
        counts["tests"] += 1
        outcome = str(chk.get("outcome"))
        detail = str(chk.get("detail") or "")
        if chk.get("informational") or outcome in ("HOLDS", "DOES NOT HOLD"):
            ET.SubElement(c, "system-out").text = f"claim {outcome}: {detail}"
        elif outcome == "PASS":
            ET.SubElement(c, "system-out").text = detail
        else:
            counts["failures"] += 1
            msg = f"{outcome}: {chk.get('kind')} {chk.get('spec')}: {detail}"
            ET.SubElement(c, "failure", message=msg, type=outcome).text = msg
    for k, v in counts.items():
        ts.set(k, str(v))
        root.set(k, str(v))
    ts.set("time", f"{total_time:.3f}")
    root.set("time", f"{total_time:.3f}")
    ET.indent(root)
    return ET.ElementTree(root)


def write_junit(suite: SuiteData, path: Path) -> Path:
    build_junit(suite).write(path, encoding="utf-8", xml_declaration=True)
    return path
