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
pids=() status=0
for n in "${names[@]}"; do
  run_one "$n" & pids+=($!)
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || status=1; done
done
for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
# a crash leaves an artifact even when wait missed the exit code
if compgen -G "$build/artifacts/*" >/dev/null; then status=1; fi
exit $status
