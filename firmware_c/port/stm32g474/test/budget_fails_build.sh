#!/usr/bin/env sh
# A budget exceeded fails the build: configure the application with a RAM budget below its
# RAM, build it, and expect the build to fail with the budget's message and no ELF left.
#   budget_fails_build.sh PORT_DIR PROBE_DIR TOOLCHAIN_FILE PYTHON DEPS_DIR
set -u
port=$1 probe=$2 toolchain=$3 python=$4 deps=$5
cmake -S "$port" -B "$probe" -DCMAKE_TOOLCHAIN_FILE="$toolchain" -DFH_PYTHON="$python" \
  -DFORCEHIL_PRODUCTION=OFF \
    -DFH_DEPS_DIR="$deps" -DFORCEHIL_MCU_TESTS=OFF -DMCU_APP_RAM_BUDGET=8192 >/dev/null || exit 1
if cmake --build "$probe" -j2 --target forcehil-app-a.elf >"$probe/build.txt" 2>&1; then
    echo "the build passed with an 8192 B RAM budget: the budget is not enforced"
    exit 1
fi
grep "BUDGET EXCEEDED" "$probe/build.txt"
grep -q "BUDGET EXCEEDED (application-a): RAM [0-9]* B over the budget 8192 B" "$probe/build.txt" \
    || { echo "the build failed for another reason:"; tail -20 "$probe/build.txt"; exit 1; }
[ ! -f "$probe/forcehil-app-a.elf" ] || { echo "the over-budget ELF was kept"; exit 1; }
echo "the build failed on the budget, as it must"
