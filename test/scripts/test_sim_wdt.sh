#!/bin/sh
# The watchdog: the test build with a deliberate hang (the Makefile's build/avr-hang/marg.elf,
# the same sources with MARG_TEST_HANG; built here if needed) is reset by it, with interrupts on
# and off, and the next @boot says reset=wdt (sim/tests/hang/watchdog_hang.scn). The normal
# image has no such command and keeps running.
# usage: test_sim_wdt.sh firmware.elf host_dir       (one PASS/FAIL line per check)
elf=$1
build=$(dirname "$(dirname "$elf")")
sim=$build/sim/marg-sim
hang_elf=$build/avr-hang/marg.elf
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

name=test_sim_wdt_hang_resets_and_boot_says_wdt
if ! make --no-print-directory BUILD="$build" "$hang_elf" > "$tmp/make.out" 2>&1; then
    echo "FAIL $name: the hang build failed"
    sed 's/^/  /' "$tmp/make.out"
elif "$sim" --quiet --scenario sim/tests/hang/watchdog_hang.scn "$hang_elf" > "$tmp/hang.out" 2>&1; then
    echo "PASS $name"
else
    echo "FAIL $name"
    sed 's/^/  /' "$tmp/hang.out"
fi

cat > "$tmp/normal.scn" <<'SCN'
board imu=mpu9250 errors=noise
expect_line 2 ^@boot .* reset=power$
send hang
expect_line 1 ^! unknown-command
reject 1 marg-firmware
send info
expect_line 1 ^= info
SCN
name=test_sim_wdt_normal_image_has_no_hang
if "$sim" --quiet --scenario "$tmp/normal.scn" "$elf" > "$tmp/normal.out" 2>&1; then
    echo "PASS $name"
else
    echo "FAIL $name"
    sed 's/^/  /' "$tmp/normal.out"
fi
