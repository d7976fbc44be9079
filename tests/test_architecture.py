"""The layering and the single homes the architecture claims (docs/architecture.md):
packages import one way, no import circle (deferred imports count), and the wire and trace
constants are spelled only where they are defined."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bench", "hil", "plant_emulator", "protocols")
# who may import whom: bench -> hil -> plant_emulator -> protocols
LAYER = {"bench": 3, "hil": 2, "plant_emulator": 1, "protocols": 0}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = f.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = f
    return out


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for n in ast.walk(tree):
        if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test):
            for c in n.body:
                lines.update(range(c.lineno, (c.end_lineno or c.lineno) + 1))
    return lines


def _imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Every import a module makes at run time, at module level or inside a function."""
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, f in mods.items():
        tree = ast.parse(f.read_text())
        skip = _type_checking_lines(tree)
        for n in ast.walk(tree):
            if getattr(n, "lineno", None) in skip:
                continue
            if isinstance(n, ast.ImportFrom) and n.module and n.level == 0:
                cands = [n.module, *[f"{n.module}.{a.name}" for a in n.names]]
            elif isinstance(n, ast.Import):
                cands = [a.name for a in n.names]
            else:
                continue
            edges[m].update(c for c in cands if c in mods and c != m)
    return edges


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_no_import_circle() -> None:
    assert _cycles(_imports(_modules())) == []


def test_the_cycle_finder_finds_one() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_packages_import_one_way() -> None:
    wrong = [(m, t) for m, ts in _imports(_modules()).items() for t in ts
             if LAYER[t.split(".")[0]] > LAYER[m.split(".")[0]]]
    assert wrong == []


# literal -> the one module allowed to spell it
SINGLE_HOMES = {
    r"0xFFFFFF\b|\(1 << 24\) - 1|1 << 23": "the DBC (protocols.tick_mask)",
    r"IDLE, ENABLED, FAULT = \d": "the DBC (protocols.drive_states)",
    r"\"/plant/truth\"|\"/drive/telemetry\"|\"/scenario/events\"|\"/hil/verdicts\"|"
    r"\"/hil/log\"": "hil/trace/format.py",
    r"\"can_msgs/Frame\"|\"forcehil\.(bus|loop|recovery|dbc)\"": "hil/trace/format.py",
    r"chunk_size=1024": "hil/trace/format.py",
    r"^RX = |^TX = ": "plant_emulator/lockstep.py",
}
HOME_FILES = {"hil/trace/format.py", "plant_emulator/lockstep.py"}


def test_wire_and_trace_constants_have_one_home() -> None:
    bad = []
    for pkg in ("hil", "plant_emulator", "bench"):
        for f in (ROOT / pkg).rglob("*.py"):
            rel = f.relative_to(ROOT).as_posix()
            if rel in HOME_FILES:
                continue
            for i, line in enumerate(f.read_text().splitlines(), 1):
                for pat, home in SINGLE_HOMES.items():
                    if re.search(pat, line):
                        bad.append(f"{rel}:{i}: {line.strip()}  (belongs to {home})")
    assert bad == []
