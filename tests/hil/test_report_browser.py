"""report.html opened in a real headless Chromium (Debian's chromium, driven by
Playwright): it renders with no console error, every figure loads, and the verdict table
says what the runs' summary.json files say. A second test breaks a figure on purpose, so
the check is seen to fail.

Needs the system chromium (scripts/install-system-deps.sh) and playwright (the dev
extra); a missing one fails the test, it is not skipped.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from hil.report import write_suite_report
from tests.hil.test_report import suite_dir  # noqa: F401  (the made-up suite folder)

CHROMIUM = "chromium"


@dataclass
class PageCheck:
    """What the browser saw on the page."""

    title: str = ""
    errors: list[str] = field(default_factory=list)  # console errors, page errors, failed loads
    images: list[dict[str, object]] = field(default_factory=list)
    verdicts: list[list[str]] = field(default_factory=list)  # the verdict table's rows

    @property
    def broken_images(self) -> list[str]:
        return [str(i["src"]) for i in self.images if not i["loaded"]]


def open_in_chromium(page_path: Path) -> PageCheck:
    from playwright.sync_api import sync_playwright

    exe = shutil.which(CHROMIUM)
    assert exe, f"{CHROMIUM} is not installed (scripts/install-system-deps.sh installs it)"
    seen = PageCheck()
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe)
        try:
            page = browser.new_page()
            page.on("console", lambda m: seen.errors.append(f"console: {m.text}")
                    if m.type == "error" else None)
            page.on("pageerror", lambda e: seen.errors.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: seen.errors.append(f"failed: {r.url}"))
            page.goto(page_path.resolve().as_uri(), wait_until="load")
            seen.title = page.title()
            seen.images = page.eval_on_selector_all("img", """imgs => imgs.map(i => ({
                src: i.getAttribute('src'), loaded: i.complete && i.naturalWidth > 0,
                width: i.naturalWidth}))""")
            seen.verdicts = page.eval_on_selector_all("#verdicts tr", """rows => rows.slice(1)
                .map(r => Array.from(r.cells).map(c => c.innerText.trim()))""")
        finally:
            browser.close()
    return seen


def expected_verdicts(suite: Path) -> list[tuple[str, str, str]]:
    """(scenario, spec, outcome) per measurement, from each run's summary.json (suite.json
    for a run that left none), and a rig row for a run that ended in error."""
    rows = []
    for name, entry in json.loads((suite / "suite.json").read_text())["runs"].items():
        summary = Path(entry["out_dir"]) / "summary.json"
        run = json.loads(summary.read_text()) if summary.exists() else entry
        if run.get("error"):
            rows.append((name, "(rig)", "ERROR"))
        rows += [(name, m["name"], m["outcome"]) for m in run["measurements"]]
    return rows


@pytest.fixture(scope="module")
def report_copy(suite_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:  # noqa: F811
    d = tmp_path_factory.mktemp("browser") / "suite"
    shutil.copytree(suite_dir, d)
    summary = d / "suite.json"  # the runs' folders, moved with the copy
    summary.write_text(summary.read_text().replace(str(suite_dir), str(d)))
    write_suite_report(d)
    return d


def test_report_renders_in_chromium_and_matches_summary_json(report_copy: Path) -> None:
    seen = open_in_chromium(report_copy / "report.html")
    assert seen.errors == []
    assert seen.title == "forcehil suite table1"
    pngs = sorted(p.name for p in report_copy.rglob("*.png"))
    assert len(seen.images) == len(pngs) >= 3
    assert seen.broken_images == []
    assert all(int(str(i["width"])) >= 300 for i in seen.images)
    got = [(r[0], r[1], r[5].split(" ")[0]) for r in seen.verdicts]
    assert got == expected_verdicts(report_copy)


def test_a_missing_figure_is_seen(report_copy: Path, tmp_path: Path) -> None:
    d = tmp_path / "suite"
    shutil.copytree(report_copy, d)
    gone = sorted(d.rglob("*.png"))[0]
    gone.unlink()
    seen = open_in_chromium(d / "report.html")
    assert [Path(s).name for s in seen.broken_images] == [gone.name]
    assert any(gone.name in e for e in seen.errors)
