#!/bin/sh
# The simulated board's EEPROM file outlives a run: what one run stores, the next one reads.
# usage: test_sim_eeprom.sh firmware.elf host_dir
elf=$1
sim=build/sim/marg-sim
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
cat > "$tmp/a.scn" <<'SCN'
expect 2 @boot
send decl -7.25
expect 2 = decl -7.25
SCN
cat > "$tmp/b.scn" <<'SCN'
expect 2 @boot
send info
expect_line 1 decl=-7.25
SCN
if "$sim" --quiet --scenario "$tmp/a.scn" --eeprom "$tmp/e.bin" "$elf" > "$tmp/a.out" 2>&1 &&
   "$sim" --quiet --scenario "$tmp/b.scn" --eeprom "$tmp/e.bin" "$elf" > "$tmp/b.out" 2>&1; then
    echo "PASS test_sim_eeprom_file_survives_between_runs"
else
    echo "FAIL test_sim_eeprom_file_survives_between_runs"
    sed 's/^/  /' "$tmp/a.out" "$tmp/b.out"
fi
