#!/usr/bin/env bash
# Run every fuzzer for SECONDS each (in parallel, JOBS at a time), seeded from the
# checked-in corpus/<name>/; new inputs go to BUILD/corpus/<name>/, crashes to
# BUILD/artifacts/. Prints executions and exec/s per fuzzer; exit 1 on any crash.
#   run.sh BUILD_DIR SECONDS [JOBS]
set -uo pipefail
build=$1 seconds=$2 jobs=${3:-2}
here=$(cd "$(dirname "$0")" && pwd)
names=(fuzz_drive_frames fuzz_isotp fuzz_uds fuzz_image_header)
mkdir -p "$build/artifacts" "$build/logs"
run_one() {
  local n=$1
  mkdir -p "$build/corpus/$n"
  "$build/fuzz/$n" -max_total_time="$seconds" -print_final_stats=1 -timeout=10 \
    -rss_limit_mb=1024 -artifact_prefix="$build/artifacts/$n-" \
    "$build/corpus/$n" "$here/corpus/$n" >"$build/logs/$n.log" 2>&1
  local rc=$?
  echo "$rc" >"$build/logs/$n.rc"  # the verdict below reads these: wait -n loses some codes
  local execs rate
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$build/logs/$n.log")
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$build/logs/$n.log")
  if [ $rc -eq 0 ]; then
    echo "$n: ok, ${execs:-?} executions in ${seconds} s (${rate:-?} exec/s)"
  else
    echo "$n: FAILED (exit $rc), see $build/logs/$n.log and $build/artifacts/"
  fi
  return $rc
}
status=0
rm -f "$build"/logs/*.rc
for n in "${names[@]}"; do
  run_one "$n" &
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
done
wait
# every fuzzer's own exit status: a missing one (killed before it wrote it) counts as failed
for n in "${names[@]}"; do
  rc=$(cat "$build/logs/$n.rc" 2>/dev/null || echo missing)
  [ "$rc" = 0 ] || { [ "$rc" = missing ] && echo "$n: no exit status recorded"; status=1; }
done
# a crash leaves an artifact even when wait missed the exit code
if compgen -G "$build/artifacts/*" >/dev/null; then status=1; fi
exit $status
