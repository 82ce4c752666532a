#!/bin/sh
# Run every host unit test and every simulated-board scenario test; print each result and end
# with "N passed, N failed".  usage: run_tests.sh host_dir sim_binary firmware.elf
set -u
host_dir=$1; sim=$2; elf=$3
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

for t in "$host_dir"/test_*; do
    [ -x "$t" ] || continue
    name=$(basename "$t")
    if ! "$t" > "$out/$name.log" 2>&1; then
        grep -q '^FAIL ' "$out/$name.log" || echo "FAIL $name: exited abnormally" >> "$out/$name.log"
    fi
    cat "$out/$name.log"
done > "$out/host.txt"
for t in test/scripts/test_*.sh; do
    [ -x "$t" ] && "$t" "$elf" "$host_dir"
done >> "$out/host.txt" 2>&1
cat "$out/host.txt"

# Scenario tests run two at a time; each prints one PASS/FAIL line (details on failure).
ls sim/tests/*.scn 2>/dev/null | xargs -r -P 2 -I{} sh -c '
    name=$(basename {} .scn)
    log="'"$out"'/sim_$name.log"
    if ! timeout 600 "'"$sim"'" --quiet --scenario {} --eeprom "'"$out"'/$name.eeprom" "'"$elf"'" > "$log" 2>&1; then
        grep -q "^FAIL " "$log" || echo "FAIL $name: simulator exited abnormally" >> "$log"
    fi
    grep -q "^PASS \|^FAIL " "$log" || echo "FAIL $name: no result line" >> "$log"
'
for l in "$out"/sim_*.log; do [ -f "$l" ] && cat "$l"; done > "$out/sim.txt"
cat "$out/sim.txt"

passed=$(cat "$out/host.txt" "$out/sim.txt" | grep -c '^PASS ')
failed=$(cat "$out/host.txt" "$out/sim.txt" | grep -c '^FAIL ')
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
