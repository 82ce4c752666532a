#!/bin/sh
# The ellipsoid fit against per-axis min/max on the same simulated data (test_sim_minmax.py),
# for two seeds.  usage: test_sim_minmax.sh firmware.elf host_dir
for seed in 1 2; do
    out=$(python3 test/scripts/test_sim_minmax.py "$1" "$seed" 2>&1)
    echo "$out"
    echo "$out" | grep -q "^PASS \|^FAIL " || echo "FAIL test_sim_minmax_vs_ellipsoid_seed$seed: no result"
done
