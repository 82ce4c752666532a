#!/bin/sh
# make bench: measured figures of the firmware, printed as a table and written to
# build/bench.txt. Cycle counts come from the simulator (exact), bus time from bytes and bits
# (the simulator's bus timing is not real, SIMAVR.md), sizes from avr-size and a painted stack.
# Sizes and stacks are those of the image that is flashed; the cycle counts come from the same
# sources built with the profile markers (MARG_PROFILE: an OUT instruction, one cycle, each).
# usage: bench.sh sim_binary firmware.elf profiled.elf fusion_bench.elf
set -eu
sim=$1; elf=$2; prof=$3; fusion_elf=${4:-}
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

# a magnetometer calibration under a tumble, profiled, and its stack measured
"$sim" --quiet --profile --scenario sim/scenarios/bench_mag.scn "$prof" > "$tmp/prof" 2>&1 || {
    cat "$tmp/prof"; exit 1; }
grep -q "^PASS" "$tmp/prof" || { cat "$tmp/prof"; exit 1; }
add=$(awk '$2=="0x01" {print $4, $6, $3}' "$tmp/prof")
step=$(awk '$2=="0x02" {print $4, $6, $3}' "$tmp/prof")
"$sim" --quiet --stack --scenario sim/scenarios/bench_mag.scn "$elf" > "$tmp/magst" 2>&1 || {
    cat "$tmp/magst"; exit 1; }
stack=$(sed -n 's/^stack: peak \([0-9]*\) bytes used, \([0-9]*\) free.*/\1 \2/p' "$tmp/magst")
# the worst path of test_sim_stack.sh: the solve, compass pages, commands and packets at once
"$sim" --quiet --stack --scenario sim/tests/stack/worst_path.scn "$elf" > "$tmp/worst" 2>&1 || {
    cat "$tmp/worst"; exit 1; }
stack_worst=$(sed -n 's/^stack: peak \([0-9]*\) bytes used, \([0-9]*\) free.*/\1 \2/p' "$tmp/worst")
# the deepest run we have: the whole field calibration, then the fused attitude at 12
# orientations, shaking and a turn, with the OLED compass (about 2.5 minutes of simulation)
"$sim" --quiet --stack --scenario sim/tests/fusion_accuracy.scn "$elf" > "$tmp/acc" 2>&1 || {
    cat "$tmp/acc"; exit 1; }
stack_all=$(sed -n 's/^stack: peak \([0-9]*\) bytes used, \([0-9]*\) free.*/\1 \2/p' "$tmp/acc")

# bus, from the reader of firmware/main.c: per 2 samples one FIFO read (SLA+W, register,
# SLA+R, 24 data bytes), per 2 ms one count (SLA+W, register, SLA+R, 2 bytes), per 10 ms the
# field (SLA+W, register, SLA+R, 8 bytes); in bytes per 10 samples: 5 x 27 + 5 x 5 + 11. 9 bits
# a byte at (16 + 2 * 12) cycles a bit.
bus_bytes10=$((5 * 27 + 5 * 5 + 11))
bus_cycles=$((bus_bytes10 * 9 * (16 + 2 * 12) / 10))

# the firmware at work: stage cycles and rates from its profile markers (include/profile.h)
"$sim" --quiet --profile --scenario sim/scenarios/bench_run.scn "$prof" > "$tmp/run" 2>&1 || {
    cat "$tmp/run"; exit 1; }
stage() { awk -v m="$1" '$2==m {print $3, $4, $6}' "$tmp/run"; }

{
    echo "marg-firmware benchmark (ATmega328P at 16 MHz; cycles from simavr, exact)"
    echo
    printf "%-52s %s\n" "flash (text + data)" "$flash of 32256 bytes"
    printf "%-52s %s\n" "  the profiled build, with the cycle markers" "$(avr-size -A "$prof" | awk '$1==".text"{t=$2} $1==".data"{d=$2} END{print t+d}') bytes"
    printf "%-52s %s\n" "static RAM (data + bss + noinit)" "$sram of 2048 bytes"
    set -- $stack
    printf "%-52s %s\n" "peak stack, magnetometer calibration (painted)" "$1 bytes ($2 free)"
    set -- $stack_all
    printf "%-52s %s\n" "peak stack, calibration + fused attitude (painted)" "$1 bytes ($2 free)"
    set -- $stack_worst
    printf "%-52s %s\n" "peak stack, worst path of test_sim_stack (painted)" "$1 bytes ($2 free)"
    printf "%-52s %s\n" "static RAM + the worst path's peak stack" "$((sram + $1)) of 2048 bytes"
    printf "%-52s %s\n" "calibration state: calp_t (in static RAM)" "$(hex calp_size) bytes"
    printf "%-52s %s\n" "  of which mag_fit_t, mag_fit_solver_t (overlaid)" "$(hex fit_size) + $(hex solver_size) bytes"
    printf "%-52s %s\n" "calibration record calib_t" "$(hex calib_size) bytes"
    set -- $add
    printf "%-52s %s\n" "mag fit: update per sample, mean / max cycles" "$1 / $2 ($3 samples)"
    set -- $step
    printf "%-52s %s\n" "mag fit: solve, steps x mean = total cycles" "$3 x $1 = $(( $3 * ${1%.*} ))"
    printf "%-52s %s\n" "mag fit: longest solve step, cycles" "$2 (sampling waits at most this long)"
    printf "%-52s %s\n" "IMU FIFO reads: bytes on the bus per 10 samples" "$bus_bytes10"
    printf "%-52s %s\n" "IMU FIFO reads: bus time per sample at 400 kHz" "$bus_cycles cycles = $((bus_cycles / 16)) us"
    echo
    echo "the firmware at work (sim/scenarios/bench_run.scn: angles at 10 Hz, OLED compass):"
    set -- $(stage 0x03); samples=$1
    secs=$(awk -v n="$samples" 'BEGIN { printf "%.3f", n / 1000 }')
    printf "%-52s %s\n" "samples read (all, at the MPU9250's 1 kHz)" "$samples in $secs s"
    busy=0
    idle=0
    for row in "0x0e FIFO transfer: decode 2 samples, their sample work" \
               "0x03 sample: window sums, prediction every 2nd" \
               "0x04 prediction (quaternion turn, in the above)" \
               "0x05 window: means, calibration, gyro-only, correction" \
               "0x06 correction (in the above)" \
               "0x07 record: Euler angles, formatting" \
               "0x08 Euler angles (records and compass frames)" \
               "0x09 OLED page render (128 columns)" \
               "0x0f OLED compass frame (all, incl. waits)" \
               "0x0b idle: asleep (with the interrupt that wakes it)"; do
        m=${row%% *}; name=${row#* }
        set -- $(stage "$m")
        [ $# -eq 3 ] || continue
        rate=$(awk -v n="$1" -v s="$secs" 'BEGIN { printf "%.1f", n / s }')
        share=$(awk -v n="$1" -v c="$2" -v s="$secs" 'BEGIN { printf "%.1f", n * c / (s * 16e6) * 100 }')
        case $m in 0x03|0x05|0x07|0x09) busy=$(awk -v b="$busy" -v x="$share" 'BEGIN { print b + x }');; esac
        [ "$m" = 0x0b ] && idle=$share
        printf "%-52s %s\n" "  $name" "$2 cycles mean (max $3), $rate /s, $share % CPU"
    done
    printf "%-52s %s\n" "  CPU in sample + window + record + page render" "$busy %"
    printf "%-52s %s\n" "  CPU idle (asleep)" "$idle %"
    printf "%-52s %s\n" "  the rest (loop, waits on the bus, interrupts)" "$(awk -v b="$busy" -v i="$idle" 'BEGIN { printf "%.1f %%", 100 - b - i }')"
    # frames start every BOARD_FRAME_MS from the last start, or back to back when one takes
    # longer: the steady rate is the lower of the two (the stage's rate above counts the boot
    # screen's seconds too)
    period=$(sed -n 's/^#define BOARD_FRAME_MS \([0-9]*\)u.*/\1/p' firmware/board.h)
    set -- $(stage 0x0f)
    printf "%-52s %s\n" "  OLED compass frames per second, steady" \
        "$(awk -v c="$2" -v p="$period" 'BEGIN { f = 16e6 / c; if (f > 1000 / p) f = 1000 / p; printf "%.2f", f }')"
    set -- $(stage 0x0d) 0
    printf "%-52s %s\n" "  FIFO resets (samples lost)" "$1"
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
