#!/usr/bin/env bash
# Make each target in turn, as `make test` lists them, and say how long each took, so
# that CI's log says where its time went: a line after each, all of them again at the end.
# Stops at the first that fails, as make does.
#   scripts/timed-make.sh MAKE TARGET...
set -uo pipefail
make=$1
shift
t0=$(date +%s)
summary=""
for target in "$@"; do
  s=$(date +%s)
  $make --no-print-directory "$target"
  rc=$?
  if [ $rc -ne 0 ]; then
    line="make: $target FAILED after $(( $(date +%s) - s )) s"
  else
    line="make: $target took $(( $(date +%s) - s )) s"
  fi
  echo "$line"
  summary+="$line"$'\n'
  [ $rc -eq 0 ] || break
done
printf '%s' "$summary"
echo "make: total $(( $(date +%s) - t0 )) s"
exit $rc
