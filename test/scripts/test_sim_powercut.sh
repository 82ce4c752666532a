#!/bin/sh
# On the simulated board, cut the power after every single EEPROM byte of a calibration save
# (the harness stops the CPU the moment byte n is written) and check that the board always
# boots with a valid calibration, the old one or the new one, never garbage or none.
# usage: test_sim_powercut.sh firmware.elf host_dir
elf=$1
sim=build/sim/marg-sim
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
scn="$tmp/cut.scn"
{
    echo "board imu=mpu9250 errors=ideal"
    echo "expect 2 @boot"
    echo "send stream off"
    echo "expect 1 = stream off"
    n=1
    while [ $n -le 40 ]; do
        echo "note cut after $n byte(s)"
        echo "send cal mag set offset 1 2 3"
        echo "expect 2 = cal mag offset 1.0000"
        echo "cut_power_after_eeprom_writes $n"
        echo "send cal mag set offset 4 5 6"
        # either the power went (the board boots: it must find a calibration) or the save
        # was shorter than n bytes and completed
        echo "expect_line 3 (^@boot .* cal=loaded )|(^= cal mag offset 4)"
        echo "reject 0.1 cal=invalid"
        echo "cut_power_after_eeprom_writes 0"
        echo "send stream off"
        echo "send cal show"
        echo "expect_line 2 ^= cal mag offset=(1\.000,2\.000,3\.000|4\.000,5\.000,6\.000) "
        n=$((n + 1))
    done
} > "$scn"
if "$sim" --quiet --scenario "$scn" --eeprom "$tmp/e.bin" "$elf" > "$tmp/out" 2>&1 &&
   ! grep -q "cal=invalid\|cal=none" "$tmp/out"; then
    echo "PASS test_sim_power_cut_at_every_byte_of_a_save_keeps_a_calibration"
else
    echo "FAIL test_sim_power_cut_at_every_byte_of_a_save_keeps_a_calibration"
    sed 's/^/  /' "$tmp/out" | tail -30
fi
