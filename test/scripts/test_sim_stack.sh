#!/bin/sh
# Memory: static RAM (.data + .bss + .noinit, from avr-size) plus the peak stack painted over the
# worst path (sim/tests/stack/worst_path.scn under marg-sim --stack: the magnetometer's solve,
# compass and calibration pages, the longest commands and MotionCal packets) leave at least
# 256 of the ATmega328P's 2,048 bytes of SRAM free, and together take at most 1,700. Prints the
# figures.
# usage: test_sim_stack.sh firmware.elf host_dir       (one PASS/FAIL line per check)
elf=$1
build=$(dirname "$(dirname "$elf")")
sim=$build/sim/marg-sim
sram=2048
need=256
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

set -- $(avr-size -A "$elf" | awk '$1==".data"{d=$2} $1==".bss"{b=$2} $1==".noinit"{n=$2}
    END{print d+0, b+0, n+0}')
data=$1; bss=$2; noinit=$3
static=$((data + bss + noinit))

"$sim" --quiet --stack --log "$tmp/log" --scenario sim/tests/stack/worst_path.scn "$elf" \
    > "$tmp/out" 2>&1
peak=$(sed -n 's/^stack: peak \([0-9]*\) bytes used.*/\1/p' "$tmp/out")

name=test_sim_stack_worst_path_runs
if grep -q "^PASS " "$tmp/out" && ! grep -q "reset by the watchdog" "$tmp/log"; then
    echo "PASS $name"
else
    echo "FAIL $name: the scenario failed or the watchdog reset the board"
    grep -v "^stack:" "$tmp/out" | sed 's/^/  /'
    grep "reset by the watchdog" "$tmp/log" | sed 's/^/  /'
fi

name=test_sim_stack_worst_path_leaves_${need}_bytes_free
if [ -z "$peak" ]; then
    echo "FAIL $name: no stack measurement"
    sed 's/^/  /' "$tmp/out"
else
    left=$((sram - static - peak))
    echo "# SRAM: static $static (data $data + bss $bss + noinit $noinit) + peak stack $peak" \
         "(worst path) = $((static + peak)) of $sram bytes, $left free (at least $need)"
    if grep -q "^PASS " "$tmp/out" && [ "$left" -ge "$need" ]; then
        echo "PASS $name"
    else
        echo "FAIL $name: $left bytes free (the scenario must pass too)"
    fi
fi

# The orientation issue's budget: static RAM plus the worst path's peak stack at most 1,700
# bytes of the 2,048.
budget=1700
name=test_sim_stack_static_plus_worst_path_within_${budget}_bytes
if [ -n "$peak" ] && grep -q "^PASS " "$tmp/out" && [ $((static + peak)) -le "$budget" ]; then
    echo "PASS $name ($((static + peak)) bytes)"
else
    echo "FAIL $name: static $static + peak ${peak:-?} bytes"
fi
