#!/bin/sh
# make bench: measured figures of the firmware, printed as a table and written to
# build/bench.txt. Cycle counts come from the simulator (exact), bus time from bytes and bits
# (the simulator's bus timing is not real, SIMAVR.md), sizes from avr-size and a painted stack.
# usage: bench.sh sim_binary firmware.elf fusion_bench.elf
set -eu
sim=$1; elf=$2; fusion_elf=${3:-}
out=build/bench.txt
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

# sizes of the calibration state, as the AVR compiler lays them out
cat > "$tmp/sz.c" <<'C'
#include "cal_proc.h"
#include "calib.h"
char calp_size[sizeof(calp_t)];
char fit_size[sizeof(mag_fit_t)];
char solver_size[sizeof(mag_fit_solver_t)];
char calib_size[sizeof(calib_t)];
C
avr-gcc -mmcu=atmega328p -Os -fshort-enums -Iinclude -c "$tmp/sz.c" -o "$tmp/sz.o"
hex() { printf "%d" "0x$(avr-nm -S "$tmp/sz.o" | awk -v n="$1" '$4==n {print $2}')"; }

flash=$(avr-size -A "$elf" | awk '$1==".text"{t=$2} $1==".data"{d=$2} END{print t+d}')
sram=$(avr-size -A "$elf" | awk '$1==".data"{d=$2} $1==".bss"{b=$2} $1==".noinit"{n=$2} END{print d+b+n}')

# a magnetometer calibration under a tumble, profiled, with the stack measured
"$sim" --quiet --profile --stack --scenario sim/scenarios/bench_mag.scn "$elf" > "$tmp/prof" 2>&1 || {
    cat "$tmp/prof"; exit 1; }
grep -q "^PASS" "$tmp/prof" || { cat "$tmp/prof"; exit 1; }
add=$(awk '$2=="0x01" {print $4, $6, $3}' "$tmp/prof")
step=$(awk '$2=="0x02" {print $4, $6, $3}' "$tmp/prof")
stack=$(sed -n 's/^stack: peak \([0-9]*\) bytes used, \([0-9]*\) free.*/\1 \2/p' "$tmp/prof")

# bus: one sample = SLA+W, register, SLA+R, 23 data bytes; 9 bits each at (16 + 2 * 12) cycles
bus_bytes=26
bus_cycles=$((bus_bytes * 9 * (16 + 2 * 12)))

{
    echo "marg-firmware benchmark (ATmega328P at 16 MHz; cycles from simavr, exact)"
    echo
    printf "%-52s %s\n" "flash (text + data)" "$flash of 32256 bytes"
    printf "%-52s %s\n" "static RAM (data + bss + noinit)" "$sram of 2048 bytes"
    set -- $stack
    printf "%-52s %s\n" "peak stack, magnetometer calibration (painted)" "$1 bytes ($2 free)"
    printf "%-52s %s\n" "calibration state: calp_t (in static RAM)" "$(hex calp_size) bytes"
    printf "%-52s %s\n" "  of which mag_fit_t, mag_fit_solver_t (overlaid)" "$(hex fit_size) + $(hex solver_size) bytes"
    printf "%-52s %s\n" "calibration record calib_t" "$(hex calib_size) bytes"
    set -- $add
    printf "%-52s %s\n" "mag fit: update per sample, mean / max cycles" "$1 / $2 ($3 samples)"
    set -- $step
    printf "%-52s %s\n" "mag fit: solve, steps x mean = total cycles" "$3 x $1 = $(( $3 * ${1%.*} ))"
    printf "%-52s %s\n" "mag fit: longest solve step, cycles" "$2 (sampling waits at most this long)"
    printf "%-52s %s\n" "IMU burst per sample: bytes on the bus" "$bus_bytes (one transfer)"
    printf "%-52s %s\n" "IMU burst per sample: bus time at 400 kHz" "$bus_cycles cycles = $((bus_cycles / 16)) us"
    if [ -n "$fusion_elf" ]; then
        "$sim" --quiet --profile --max-time 10 "$fusion_elf" > "$tmp/fus" 2>&1 || true
        f_pred=$(awk '$2=="0x06" {print $4}' "$tmp/fus")
        f_pred_max=$(awk '$2=="0x06" {print $6}' "$tmp/fus")
        f_mag=$(awk '$2=="0x03" {print $4 " (max " $6 ")"}' "$tmp/fus")
        f_cmag=$(awk '$2=="0x03" {print $4}' "$tmp/fus")
        f_nomag=$(awk '$2=="0x04" {print $4 " (max " $6 ")"}' "$tmp/fus")
        f_euler=$(awk '$2=="0x05" {print $4 " (max " $6 ")"}' "$tmp/fus")
        printf "%-52s %s\n" "fusion prediction per sample, mean cycles" "$f_pred (max $f_pred_max)"
        printf "%-52s %s\n" "fusion correction with magnetometer, mean cycles" "$f_mag"
        printf "%-52s %s\n" "fusion correction without magnetometer, mean cycles" "$f_nomag"
        printf "%-52s %s\n" "fusion quaternion to Euler, mean cycles" "$f_euler"
        printf "%-52s %s\n" "fusion at 1 kHz + 100 Hz corrections, CPU share" \
            "$(awk -v p="$f_pred" -v c="$f_cmag" 'BEGIN { printf "%.1f %%", (1000 * p + 100 * c) / 16e6 * 100 }')"
        printf "%-52s %s\n" "fusion code (text of the bench program)" "$(avr-size "$fusion_elf" | awk 'NR==2 {print $1}') bytes"
    fi
} > "$out"
cat "$out"
