#!/bin/sh
# A short run of the fuzz target (make fuzz runs 10 million): 100,000 executions from the
# seeds of test/fuzz, sanitizers on; any finding fails.
# usage: test_fuzz.sh firmware.elf host_dir       (one PASS/FAIL line)
abspath() { case $1 in /*) echo "$1" ;; *) echo "$PWD/$1" ;; esac; }
host_dir=$(abspath "${2:-build/host}")
cd "$(dirname "$0")/../.." || exit 1
bin=$(dirname "$host_dir")/fuzz/fuzz_serial
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
if [ ! -x "$bin" ]; then
    echo "FAIL test_fuzz_serial_short: $bin not built"
elif "$bin" -runs=100000 -max_len=256 -dict=test/fuzz/serial.dict -seed=1 \
        -artifact_prefix="$tmp/" "$tmp" test/fuzz/seeds > "$tmp/log" 2>&1; then
    echo "# fuzz: 100000 executions of the serial input and samples, no findings"
    echo "PASS test_fuzz_serial_short"
else
    tail -20 "$tmp/log"
    echo "FAIL test_fuzz_serial_short: a finding (see above)"
fi
