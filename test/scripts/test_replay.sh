#!/bin/sh
# build/host/marg-replay: the firmware's filter (src/fusion.c) over CSV logs. BROAD trial 02
# against its optical truth at one rate and at the firmware's two rates (bar: the published
# Madgwick figure for the trial, 1.4968 deg total RMS), a synthetic still log with known angles,
# and its refusals of bad input.
# usage: test_replay.sh firmware.elf host_dir       (one PASS/FAIL line per check)
abspath() { case $1 in /*) echo "$1" ;; *) echo "$PWD/$1" ;; esac; }
host_dir=$(abspath "${2:-build/host}")
cd "$(dirname "$0")/../.." || exit 1
tool=$host_dir/marg-replay
broad=../shared/datasets/broad-trial02/02_undisturbed_slow_rotation_B.csv
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

pass() { echo "PASS $1"; }
fail() { echo "FAIL $1: $2"; }

# ---- BROAD: total RMS error from the JSON line
# 1: one rate; 3: about 95 Hz; 6: about 48 Hz, the firmware's correction rate
for every in 1 3 6; do
    name=test_replay_broad_correct_every_$every
    if "$tool" --broad --correct-every "$every" --json "$tmp/e.json" "$broad" > "$tmp/out.csv"; then
        tot=$(sed 's/.*"total_rmse_deg": \([0-9.]*\).*/\1/' "$tmp/e.json")
        rows=$(wc -l < "$tmp/out.csv")
        echo "# BROAD trial 02, correction every $every samples: total RMS $tot deg over $rows rows (Madgwick 1.4968, Mahony 2.9662)"
        if [ "$rows" -eq 53240 ] && awk -v t="$tot" 'BEGIN { exit !(t > 0 && t <= 1.5) }'; then
            pass "$name"
        else
            fail "$name" "total $tot deg, rows $rows"
        fi
    else
        fail "$name" "exit status $?"
    fi
done

# ---- synthetic: still at roll 20, pitch -10, yaw 90 (NED, field 20 uT north, 45 uT down)
python3 - "$tmp/still.csv" <<'PY'
import math, sys
r, p, y = (math.radians(a) for a in (20.0, -10.0, 90.0))
cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
# R(body -> NED), aerospace ZYX; body vectors are R^T v
R = [[cp*cy, sr*sp*cy - cr*sy, cr*sp*cy + sr*sy],
     [cp*sy, sr*sp*sy + cr*cy, cr*sp*sy - sr*cy],
     [-sp, sr*cp, cr*cp]]
def body(v): return [sum(R[i][j] * v[i] for i in range(3)) for j in range(3)]
f = body([0.0, 0.0, -9.80665]); m = body([20.0, 0.0, 45.0])
with open(sys.argv[1], "w") as out:
    out.write("t,ax,ay,az,gx,gy,gz,mx,my,mz\n")
    for k in range(1000):
        out.write("%.3f,%.5f,%.5f,%.5f,0,0,0,%.4f,%.4f,%.4f\n" % ((k * 0.01,) + tuple(f) + tuple(m)))
PY
if "$tool" --time-col 0 --acc-col 1 --gyr-col 4 --mag-col 7 --gyr-unit deg "$tmp/still.csv" \
        > "$tmp/still.out" 2>&1 &&
   tail -1 "$tmp/still.out" | awk -F, '{ d = $4 - 90; exit !(($2 - 20)^2 < 0.01 && ($3 + 10)^2 < 0.01 && d * d < 0.01) }'; then
    pass test_replay_synthetic_still_angles
else
    fail test_replay_synthetic_still_angles "last line: $(tail -1 "$tmp/still.out")"
fi

# ---- refusals: each must exit with status 2 and say why on stderr, never crash
check_refusal() { # name, expected message part, args...
    name=$1; want=$2; shift 2
    "$tool" "$@" > /dev/null 2> "$tmp/err"; rc=$?
    if [ "$rc" -eq 2 ] && grep -q "$want" "$tmp/err"; then
        pass "$name"
    else
        fail "$name" "rc $rc, stderr: $(head -1 "$tmp/err")"
    fi
}
printf 't,ax,ay,az,gx,gy,gz\n0,0,0,-9.8,0,0,0\n0.01,0,x,-9.8,0,0,0\n' > "$tmp/bad.csv"
check_refusal test_replay_refuses_missing_file "cannot open" --broad "$tmp/none.csv"
check_refusal test_replay_refuses_text_column "not a number" --time-col 0 --acc-col 1 --gyr-col 4 "$tmp/bad.csv"
check_refusal test_replay_refuses_short_rows "columns, need" --time-col 0 --acc-col 1 --gyr-col 9 "$tmp/still.csv"
check_refusal test_replay_refuses_bad_window "correct-every" --broad --correct-every 0 "$broad"
check_refusal test_replay_refuses_unknown_option "unknown option" --broad --nonsense "$broad"
