#!/usr/bin/env bash
# The wheel as a user gets it: build it, install it (not the source tree) into a fresh
# virtual environment with the tested pins, and outside the repository run a shipped
# scenario in SIL, verify its trace and run the example project's tests with the plugin.
#   scripts/check-wheel.sh [WORKDIR]      (default: a temporary folder, removed after)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
py="${PYTHON:-python3}"
work="${1:-$(mktemp -d -t forcehil-wheel.XXXXXX)}"
[ $# -ge 1 ] || trap 'rm -rf "$work"' EXIT
mkdir -p "$work"
t0=$(date +%s)
step() { echo "check-wheel: $* ($(( $(date +%s) - t0 )) s)"; }

rm -rf "$repo/build/wheel"  # setuptools' staging folder: nothing stale goes in
PIP_CONSTRAINT="$repo/constraints.txt" "$py" -m pip wheel -q --no-deps -w "$work/dist" "$repo"
whl=$(ls "$work"/dist/forcehil-*.whl)
step "built $(basename "$whl"), $(( $(stat -c %s "$whl") / 1024 )) KiB"

"$py" -m venv "$work/venv"
# --no-compile: byte-compiling scipy and matplotlib costs a third of the install here
"$work/venv/bin/pip" install -q --no-compile -c "$repo/constraints.txt" "$whl" pytest
step "installed into a fresh venv"

# outside the repository, with a cache of its own (the user's would be ~/.cache/forcehil)
cd "$work"
export FORCEHIL_CACHE_DIR="$work/cache"
"$work/venv/bin/python" - <<'PY'
import hil.paths as p
assert not p.source_checkout(), "the installed hil reads the source tree"
PY
"$work/venv/bin/hil" run --mode sil paper/table1/ktn1.0_mn1.0.toml --out "$work/run" \
  > "$work/run.log" 2>&1 || { cat "$work/run.log"; exit 1; }
grep -q "ktn1.0_mn1.0" "$work/run.log"
step "hil run --mode sil: $(grep -c PASS "$work/run.log") specs PASS"
"$work/venv/bin/hil" trace verify "$work/run/trace.mcap" > "$work/verify.log" 2>&1 \
  || { cat "$work/verify.log"; exit 1; }
step "hil trace verify: $(tail -1 "$work/verify.log")"

# HIL needs vcan, which this machine may not have: build what a HIL run starts, from the
# shipped sources, and see it is there
"$work/venv/bin/python" - <<'PY'
from hil.firmware import firmware_path, lockstep_library
from hil.recorder.spool import spool_tool
from plant_emulator.lockstep_c import library_path, load_library
fw = firmware_path()
assert fw.is_file() and spool_tool().is_file(), (fw, spool_tool())
# the lockstep loop's C tick block: found in the cache, loaded, its ABI checked (no bus)
lib = lockstep_library()
assert lib is not None and library_path() == lib and load_library() is not None, lib
# the trace writer's library (the SIL run above built it): loaded, its ABI checked
from hil.trace.mcapwrite import native_library
assert native_library() is not None
PY
step "the firmware, the bus listener, the lockstep and trace writer libraries built from the shipped sources"

cp -r "$repo/examples/pytest-project" "$work/example"
(cd "$work/example" && "$work/venv/bin/python" -m pytest -q -p no:cacheprovider -rs) \
  > "$work/example.log" 2>&1 || { cat "$work/example.log"; exit 1; }
step "example project: $(tail -1 "$work/example.log")"
