#!/usr/bin/env python3
"""Print an image's flash, RAM and worst-case stack and fail (exit 1) above the budgets.

Sizes come from arm-none-eabi-size. The stack is the call graph of GCC's
-fcallgraph-info=su (.ci files, with each function's frame from -fstack-usage), walked
from each entry point. A call through a pointer (the HAL, UDS and crypto ops) is taken to
reach the deepest address-taken function (an ops table entry) that its call site can
reach (SITE_TARGETS: the HAL wrappers reach the port's drivers, boot.c the crypto ops,
...), other than those already on the path or calling back into it. A recursive cycle, a
dynamically sized frame or a call into code without a frame size fails the check, unless
it is a C library or libgcc leaf (LIBC_LEAF, counted at its stated bound). Interrupts share
one priority (they do not nest), so the worst case is the main loop's frames plus the
deepest interrupt plus a fault, each exception with the 104-byte FPU stack frame; main
initialises with interrupts masked (--masked-init), so its initialisation path counts
alone. The image must not contain the C library's allocator.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

EXC_FRAME = 104  # 8 core + 18 FPU words, aligned: the extended frame of lazy FP stacking
# newlib-nano leaf routines (no calls, a few pushed registers): bound in bytes
LIBC_LEAF = {"memcpy": 16, "memset": 16, "memcmp": 16, "strcmp": 16, "strlen": 8,
             "memmove": 16, "__aeabi_memcpy": 16, "__aeabi_memset": 16, "__aeabi_memclr": 16,
             "__aeabi_uldivmod": 48, "__aeabi_ldivmod": 48, "__udivmoddi4": 48,
             "__aeabi_l2f": 16, "__aeabi_ul2f": 16, "__aeabi_f2lz": 16, "__aeabi_f2ulz": 16,
             "__aeabi_d2lz": 16, "__aeabi_l2d": 16, "__aeabi_ul2d": 16, "floorf": 16,
             "floor": 24, "__aeabi_dmul": 24, "__aeabi_ddiv": 24, "__aeabi_dadd": 24,
             "__aeabi_dsub": 24, "__aeabi_f2d": 16, "__aeabi_d2f": 16, "__aeabi_dcmplt": 16,
             "__aeabi_dcmpgt": 16, "__aeabi_dcmpeq": 16, "__aeabi_dcmple": 16,
             "__aeabi_dcmpge": 16, "__aeabi_i2d": 16, "__aeabi_ui2d": 16, "__aeabi_d2iz": 16,
             "__aeabi_d2uiz": 16, "__aeabi_llsl": 8, "__aeabi_llsr": 8, "__aeabi_lmul": 16,
             "sqrtf": 16, "tanf": 64, "expf": 64, "roundf": 16, "lroundf": 16}
AEABI_BOUND = 64
ALLOCATOR = {"malloc", "free", "calloc", "realloc", "_sbrk", "_malloc_r", "_free_r"}
FLASH_SECTIONS = {".isr_vector", ".text", ".ARM.exidx", ".init_array", ".fini_array", ".data"}
RAM_SECTIONS = {".stack", ".data", ".bss"}

NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
FRAME = re.compile(r'\\n(\d+) bytes \((\w+)')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)" label: "([^":]+)')
# Where a call through a pointer is written decides which ops it calls: the file of the
# call site -> the files whose address-taken functions it can reach. A site not listed
# reaches every address-taken function of the image.
SITE_TARGETS = {
    "hal.h": {"hw.c", "can_fake.c", "flash_fake.c"},           # the HAL ops of the port
    "boot.c": {"crypto_mcu.c", "crypto_sodium_common.c"},      # boot_crypto_ops
    "uds_server.c": {"boot_uds.c"},                            # uds_server_ops
    "boot_uds.c": {"drive_uds_hooks.c", "board_boot.c"},       # boot_uds_app hooks
}


class BudgetError(Exception):
    pass


class RecursionFoundError(BudgetError):
    pass


def run(cmd: list[str]) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def elf_sections(size: str, elf: Path) -> dict[str, int]:
    out: dict[str, int] = {}
    for line in run([size, "-A", "-d", str(elf)]).splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0].startswith(".") and parts[1].isdigit():
            out[parts[0]] = int(parts[1])
    return out


def elf_functions(objdump: str, elf: Path) -> set[str]:
    names = set()
    for line in run([objdump, "-t", str(elf)]).splitlines():
        parts = line.split()
        if len(parts) >= 6 and " F " in line:
            names.add(parts[-1])
    return names


class Graph:
    def __init__(self) -> None:
        self.frame: dict[str, int] = {}          # title -> bytes
        self.kind: dict[str, str] = {}           # title -> static/dynamic/bounded
        self.calls: dict[str, set[str]] = {}
        self.by_name: dict[str, list[str]] = {}  # plain name -> titles
        self.address_taken: set[str] = set()     # titles
        self.source: dict[str, str] = {}         # title -> file name of its definition
        self.sites: dict[str, set[str]] = {}     # title -> files of its indirect call sites

    def load(self, ci_dir: Path, objdump: str) -> None:
        for ci in sorted(ci_dir.rglob("*.ci")):
            text = ci.read_text()
            for m in NODE.finditer(text):
                title = m.group(1)
                f = FRAME.search(m.group(2))
                if f is None:
                    continue  # a callee declared elsewhere
                nbytes, kind = f.group(1), f.group(2)
                self.frame[title] = int(nbytes)
                self.kind[title] = kind
                self.by_name.setdefault(title.split(":")[-1], []).append(title)
                self.calls.setdefault(title, set())
                self.source[title] = Path(m.group(2).split("\\n")[1].split(":")[0]).name
            for m in EDGE.finditer(text):
                self.calls.setdefault(m.group(1), set()).add(m.group(2))
                if m.group(2) == "__indirect_call":
                    self.sites.setdefault(m.group(1), set()).add(Path(m.group(3)).name)
            obj = ci.with_suffix(".o")
            if not obj.exists():
                obj = ci.with_suffix(".obj")
            head = re.match(r'graph: \{ title: "([^"]+)"', text)
            if obj.exists() and head is not None:
                self._address_taken(obj, head.group(1), objdump)

    def _address_taken(self, obj: Path, source: str, objdump: str) -> None:
        section = ""
        for line in run([objdump, "-r", str(obj)]).splitlines():
            if line.startswith("RELOCATION RECORDS FOR ["):
                section = line[len("RELOCATION RECORDS FOR ["):-2]
                continue
            parts = line.split()
            if len(parts) != 3 or section.startswith((".text", ".ARM", ".debug", ".isr_vector")):
                continue
            sym = parts[2].split("+")[0]
            if sym.startswith(".text."):
                sym = sym[len(".text."):]
            self.address_taken.add(f"{source}:{sym}")
            self.address_taken.add(sym)

    def resolve(self, title: str, caller: str) -> str | None:
        if title in self.frame:
            return title
        here = caller.rsplit(":", 1)[0] + ":" + title if ":" in caller else None
        if here in self.frame:
            return here
        cands = self.by_name.get(title, [])
        return cands[0] if len(cands) == 1 else None


def worst(g: Graph, linked: set[str], entry: str) -> tuple[int, list[str]]:
    memo: dict[str, tuple[int, list[str]]] = {}
    indirect: list[str] = []
    onpath: set[str] = set()

    def visit(t: str) -> tuple[int, list[str]]:
        if t in memo:
            return memo[t]
        if t in onpath:
            raise RecursionFoundError(f"recursion through {t}: the stack is unbounded")
        if g.kind.get(t) == "dynamic":
            raise BudgetError(f"{t}: a dynamically sized frame")
        onpath.add(t)
        try:
            return visit_calls(t)
        finally:
            onpath.discard(t)

    def visit_calls(t: str) -> tuple[int, list[str]]:
        best: tuple[int, list[str]] = (0, [])
        for callee in g.calls.get(t, ()):
            if callee == "__indirect_call":
                sub = max(indirect_worst(site) for site in g.sites.get(t, {""}))
            elif callee in LIBC_LEAF or callee.startswith("__aeabi_"):
                # libgcc's run-time ABI helpers are leaves of a few pushed registers
                sub = (LIBC_LEAF.get(callee, AEABI_BOUND), [callee])
            else:
                r = g.resolve(callee, t)
                if r is None:
                    if callee.split(":")[-1] not in linked:
                        continue  # not in this image (a branch the linker dropped)
                    raise BudgetError(f"{t} calls {callee}: no frame size known")
                sub = visit(r)
            if sub[0] > best[0]:
                best = sub
        memo[t] = (g.frame[t] + best[0], [t.split(":")[-1]] + best[1])
        return memo[t]

    def indirect_worst(site: str) -> tuple[int, list[str]]:
        # a call through a pointer reaches any address-taken function of the image but
        # those already on the path (the ops here never call back into their caller)
        if not indirect:
            indirect.extend(sorted(t for t in g.address_taken
                                   if t in g.frame and t.split(":")[-1] in linked))
        w: tuple[int, list[str]] = (0, [])
        files = SITE_TARGETS.get(site)
        for t in indirect:
            if t in onpath or (files is not None and g.source.get(t) not in files):
                continue
            try:
                sub = visit(t)
            except RecursionFoundError:
                continue  # a target that would call back into the path: not an op of it
            w = max(w, sub)
        return (w[0], ["(indirect)"] + w[1])

    r = g.resolve(entry, "")
    if r is None:
        raise BudgetError(f"entry point {entry}: not in the call graph")
    return visit(r)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elf", type=Path, required=True)
    ap.add_argument("--name", required=True)
    ap.add_argument("--size", default="arm-none-eabi-size")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    ap.add_argument("--ci-dir", type=Path, action="append", required=True,
                    help="a folder of the image's .ci and object files (repeatable)")
    ap.add_argument("--flash-budget", type=int, required=True)
    ap.add_argument("--ram-budget", type=int, required=True)
    ap.add_argument("--stack-budget", type=int, required=True)
    ap.add_argument("--stack-reserved", type=int, required=True)
    ap.add_argument("--irq", action="append", default=[])
    ap.add_argument("--fault", default="Default_Handler", help="the fault handler")
    ap.add_argument("--masked-init", action="store_true",
                    help="main runs its initialisation with interrupts masked, then loops")
    a = ap.parse_args(argv)

    sections = elf_sections(a.size, a.elf)
    linked = elf_functions(a.objdump, a.elf)
    flash = sum(v for k, v in sections.items() if k in FLASH_SECTIONS)
    ram = sum(v for k, v in sections.items() if k in RAM_SECTIONS)
    problems = []
    allocator = sorted(ALLOCATOR & linked)
    if allocator:
        problems.append(f"the image links the allocator: {', '.join(allocator)}")
    g = Graph()
    for d in a.ci_dir:
        g.load(d, a.objdump)
    print(f"{a.name}: {a.elf.name}")
    print(f"  flash  {flash:7d} B of {a.flash_budget:7d} B budget")
    print(f"  RAM    {ram:7d} B of {a.ram_budget:7d} B budget "
          f"(.data {sections.get('.data', 0)}, .bss {sections.get('.bss', 0)}, "
          f".stack {sections.get('.stack', 0)})")
    try:
        reset, path = worst(g, linked, "Reset_Handler")
        print(f"  stack  {reset:7d} B  Reset_Handler: {' > '.join(path)}")
        loop = g.frame[g.resolve("Reset_Handler", "") or ""] + g.frame[g.resolve("main", "") or ""]
        deepest_irq = 0
        for e in a.irq:
            n, path = worst(g, linked, e)
            n += EXC_FRAME
            print(f"  stack  {n:7d} B  {e} (+{EXC_FRAME} B frame): {' > '.join(path)}")
            deepest_irq = max(deepest_irq, n)
        fault, path = worst(g, linked, a.fault)
        fault += EXC_FRAME
        print(f"  stack  {fault:7d} B  {a.fault} (+{EXC_FRAME} B frame): {' > '.join(path)}")
        if a.masked_init:
            total = max(reset, loop + deepest_irq) + fault
            print(f"  stack  {loop:7d} B  main loop (Reset_Handler + main frames)")
        else:
            total = reset + deepest_irq + fault
    except BudgetError as e:
        problems.append(f"stack: {e}")
        total = -1
    if total >= 0:
        print(f"  stack  {total:7d} B worst case of {a.stack_budget:7d} B budget "
              f"({a.stack_reserved} B reserved)")
        if total > a.stack_budget or total > a.stack_reserved:
            problems.append(f"worst-case stack {total} B over the budget {a.stack_budget} B "
                            f"or the reservation {a.stack_reserved} B")
    if flash > a.flash_budget:
        problems.append(f"flash {flash} B over the budget {a.flash_budget} B")
    if ram > a.ram_budget:
        problems.append(f"RAM {ram} B over the budget {a.ram_budget} B")
    for p in problems:
        print(f"  BUDGET EXCEEDED ({a.name}): {p}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
