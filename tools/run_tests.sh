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

# Scenario tests run two at a time; each prints one PASS/FAIL line (details on failure). A
# scenario whose first line is "# seeds: a b c" runs once per seed (--seed overrides its board).
for f in sim/tests/*.scn; do
    seeds=$(sed -n '1s/^# seeds: *//p' "$f")
    if [ -z "$seeds" ]; then echo "$f -"; else for s in $seeds; do echo "$f $s"; done; fi
done | xargs -r -P 2 -L 1 sh -c '
    f=$0; seed=$1
    name=$(basename "$f" .scn); [ "$seed" = "-" ] || name="$name.seed$seed"
    opt=""; [ "$seed" = "-" ] || opt="--seed $seed"
    log="'"$out"'/sim_$name.log"
    if ! timeout 900 "'"$sim"'" --quiet --scenario "$f" $opt --eeprom "'"$out"'/$name.eeprom" \
        "'"$elf"'" > "$log" 2>&1; then
        grep -q "^FAIL " "$log" || echo "FAIL $name: simulator exited abnormally" >> "$log"
    fi
    [ "$seed" = "-" ] || sed -i "s/^\(PASS\|FAIL\) $(basename "$f")/\1 $name/" "$log"
    grep -q "^PASS \|^FAIL " "$log" || echo "FAIL $name: no result line" >> "$log"
'
for l in "$out"/sim_*.log; do [ -f "$l" ] && cat "$l"; done > "$out/sim.txt"
cat "$out/sim.txt"

passed=$(cat "$out/host.txt" "$out/sim.txt" | grep -c '^PASS ')
failed=$(cat "$out/host.txt" "$out/sim.txt" | grep -c '^FAIL ')
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
