#!/bin/sh
# forcehil-fw command line without a CAN bus: help, version, bad input -> exit 2 with a
# one-line message naming the culprit, missing interface -> exit 2.
# usage: test_cli.sh PATH/TO/forcehil-fw X.Y.Z
fw="$1"; version="$2"; fails=0
tmp=$(mktemp -d) || exit 1
trap 'rm -rf "$tmp"' EXIT

check() { # name expected_rc pattern -- args...
    name="$1"; want="$2"; pat="$3"; shift 4
    "$fw" "$@" >"$tmp/out" 2>"$tmp/err"; rc=$?
    if [ "$rc" != "$want" ] || ! grep -q -- "$pat" "$tmp/out" "$tmp/err"; then
        echo "FAIL $name: rc=$rc (want $want), output:"; cat "$tmp/out" "$tmp/err"
        fails=$((fails + 1))
    fi
}

check help 0 "usage: forcehil-fw" -- --help
check version 0 "^forcehil-fw $version\$" -- --version
check no_channel 2 "missing --channel" --
check unknown_opt 2 "unknown option '--bogus'" -- --channel vcan0 --bogus
check bad_node 2 "--node-id 16" -- --channel vcan0 --node-id 16
check bad_set_key 2 "unknown parameter 'nope'" -- --channel vcan0 --set nope=1
check bad_set_range 2 "g_dob_rad_per_s: 2e+06 is outside" -- --channel vcan0 --set g_dob_rad_per_s=2e6
check bad_set_whole 2 "lead_enabled: 0.5 is not a whole number" -- --channel vcan0 --set lead_enabled=0.5
check bad_combo 2 "g_dob_rad_per_s \* period_s" -- --channel vcan0 --set period_s=0.001 --set g_dob_rad_per_s=2000
printf 'kt_rfob_n_per_a = 12\n\n# comment\nmass_rfob_kg = banana\n' >"$tmp/p.txt"
check bad_file 2 "p.txt: line 4: mass_rfob_kg: 'banana' is not a number" -- --channel vcan0 --params "$tmp/p.txt"
check missing_file 2 "--params $tmp/none.txt" -- --channel vcan0 --params "$tmp/none.txt"
check no_interface 2 "--channel forcehil-none0" -- --channel forcehil-none0
[ "$(wc -l <"$tmp/err")" -le 1 ] || { echo "FAIL: error message is more than one line"; fails=$((fails + 1)); }

if [ "$fails" = 0 ]; then echo "test_cli: ok"; else echo "test_cli: FAIL ($fails)"; exit 1; fi
