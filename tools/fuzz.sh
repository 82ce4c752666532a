#!/bin/sh
# Run the serial/sample fuzz target for a number of executions, from the seeds of test/fuzz
# and the corpus kept in the work directory (it grows from run to run).
# usage: fuzz.sh fuzz_binary runs work_dir        (exit status 0: no findings)
set -eu
bin=$1; runs=$2; dir=$3
mkdir -p "$dir/corpus"
log="$dir/fuzz.log"
echo "fuzz: $runs executions of $bin (log: $log)"
if "$bin" -runs="$runs" -max_len=256 -dict=test/fuzz/serial.dict -print_final_stats=1 \
        -artifact_prefix="$dir/" "$dir/corpus" test/fuzz/seeds > "$log" 2>&1; then
    done_runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")
    secs=$(sed -n 's/^Done [0-9]* runs in \([0-9]*\) second.*/\1/p' "$log")
    echo "fuzz: $done_runs executions in $secs s, no findings (corpus $(ls "$dir/corpus" | wc -l) inputs)"
else
    tail -30 "$log"
    echo "fuzz: FINDING (the input is in $dir/, replay it with: $bin FILE)"
    exit 1
fi
