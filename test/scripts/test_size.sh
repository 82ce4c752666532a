#!/bin/sh
# The orientation issue's flash budget: the image that is flashed (text + data, everything of
# every issue in it) at most 28 KB, 28,672 bytes. Prints the figure.
# usage: test_size.sh firmware.elf host_dir       (one PASS/FAIL line)
elf=$1
budget=28672
flash=$(avr-size -A "$elf" | awk '$1==".text"{t=$2} $1==".data"{d=$2} END{print t+d}')
name=test_size_flash_within_28_kb
if [ -n "$flash" ] && [ "$flash" -le "$budget" ]; then
    echo "PASS $name ($flash of $budget bytes)"
else
    echo "FAIL $name: ${flash:-?} of $budget bytes"
fi
