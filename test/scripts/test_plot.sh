#!/bin/sh
# tools/plot_cal.py turns a serial log into accel.png, gyro.png and mag.png: on a synthetic log
# with known errors (the calibration in the log must undo them), on a log captured from the
# simulated board (marg-sim --log form), and its refusals.
# usage: test_plot.sh firmware.elf host_dir       (one PASS/FAIL line per check)
abspath() { case $1 in /*) echo "$1" ;; *) echo "$PWD/$1" ;; esac; }
elf=$(abspath "${1:-build/avr/marg.elf}")
host_dir=$(abspath "${2:-build/host}")
cd "$(dirname "$0")/../.." || exit 1
sim=build/sim/marg-sim
build_dir=$(dirname "$host_dir")
tool=tools/plot_cal.py
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT

pass() { echo "PASS $1"; }
fail() { # name, then detail lines on stdin
    echo "FAIL $1"
    sed 's/^/  /'
}

# ---- python3-numpy and python3-matplotlib (the tool tries /usr/bin/python3 too)
deps=no
for py in python3 /usr/bin/python3; do
    if "$py" -c 'import numpy, matplotlib' 2>/dev/null; then deps=yes; break; fi
done
if [ "$deps" = yes ]; then
    pass test_plot_python_packages
else
    echo "numpy or matplotlib missing: apt-get install python3-matplotlib python3-numpy" |
        fail test_plot_python_packages
    exit 0
fi

# png_ok FILE: PNG signature, IHDR at least 400x300, more than 20 KB (a real plot, not a stub)
png_ok() {
    python3 - "$1" <<'PY'
import struct, sys, os
p = sys.argv[1]
try:
    b = open(p, "rb").read(33)
except OSError as e:
    sys.exit("%s: %s" % (p, e.strerror))
if b[:8] != b"\x89PNG\r\n\x1a\n" or b[12:16] != b"IHDR":
    sys.exit("%s: not a PNG (signature %r)" % (p, b[:16]))
w, h = struct.unpack(">II", b[16:24])
size = os.path.getsize(p)
if w < 400 or h < 300 or size < 20000:
    sys.exit("%s: %dx%d, %d bytes: too small to be a readable figure" % (p, w, h, size))
PY
}

# all_pngs DIR: details on stdout, status 1 if any figure is missing or bad
all_pngs() {
    st=0
    for f in accel gyro mag; do png_ok "$1/$f.png" 2>&1 || st=1; done
    return $st
}

# ---- synthetic log: known accel offset/matrix, gyro bias, hard/soft iron; the log's cal show
# reply holds the exact inverse, so after calibration |a| = g and the gyro reads 0 at rest
python3 - "$tmp/synth.log" <<'PY'
import math, random, sys
random.seed(7)
G = 9.80665
RATE = 50.0
DT = 1.0 / RATE

def mat_vec(m, v):
    return [sum(m[i][k] * v[k] for k in range(3)) for i in range(3)]

def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]

def transpose(m):
    return [[m[j][i] for j in range(3)] for i in range(3)]

def rodrigues(w_dps, dt):
    """Rotation matrix of turning at body rate w for dt."""
    wx, wy, wz = (math.radians(x) for x in w_dps)
    th = math.sqrt(wx * wx + wy * wy + wz * wz) * dt
    if th == 0.0:
        return [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]
    k = [wx * dt / th, wy * dt / th, wz * dt / th]
    K = [[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]]
    K2 = mat_mul(K, K)
    s, c = math.sin(th), 1.0 - math.cos(th)
    return [[(1.0 if i == j else 0.0) + s * K[i][j] + c * K2[i][j] for j in range(3)]
            for i in range(3)]

def inv3(m):
    a, b, c = m[0]; d, e, f = m[1]; g, h, i = m[2]
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return [[(e * i - f * h) / det, (c * h - b * i) / det, (b * f - c * e) / det],
            [(f * g - d * i) / det, (a * i - c * g) / det, (c * d - a * f) / det],
            [(d * h - e * g) / det, (b * g - a * h) / det, (a * e - b * d) / det]]

# errors of the part (body frame): calibrated = M (raw_body - offset)
acc_off = [0.35, -0.25, 0.45]
acc_m = [[1.030, 0.012, -0.008], [0.012, 0.965, 0.010], [-0.008, 0.010, 1.020]]
acc_m_inv = inv3(acc_m)
gyro_bias = [1.25, -0.80, 0.55]
# magnetometer in the AK8963 chip frame, counts: m = S u + centre, |u| = field / 0.15
centre = [150.0, -90.0, 220.0]
r0 = rodrigues([30.0, -20.0, 40.0], 1.0)
soft = mat_mul(mat_mul(r0, [[1.25, 0, 0], [0, 0.88, 0], [0, 0, 1.0]]), transpose(r0))
ut = 4912.0 / 32760.0
dip = math.radians(60.0)
m_ned = [48.0 * math.cos(dip), 0.0, 48.0 * math.sin(dip)]

# motion: still, then spins about many axes, still in between, still at the end
segs = [(3.0, (0, 0, 0))]
axes = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1), (0, 1, 1), (1, -1, 1),
        (-1, 1, 1), (1, 1, -1), (2, -1, 0), (0, 2, -1), (-1, 0, 2), (1, 2, 3), (3, -2, 1)]
for n, a in enumerate(axes):
    norm = math.sqrt(sum(x * x for x in a))
    segs.append((1.6, tuple(110.0 * x / norm for x in a)))
    if n % 5 == 4:
        segs.append((1.5, (0, 0, 0)))
segs.append((3.0, (0, 0, 0)))

out = ["# marg-firmware 0.1.0: help lists the commands",
       "@boot fw=0.1.0 imu=mpu9250 mag=ak8963 cal=loaded reset=power",
       "roll:0.12,pitch:-0.40,yaw:12.00,heading:12.00",
       "= cal status=loaded",
       "= cal gyro bias=%s source=measured" % ",".join("%.3f" % v for v in gyro_bias),
       "= cal accel offset=%s matrix=%s source=measured" % (
           ",".join("%.4f" % v for v in acc_off),
           ",".join("%.4f" % acc_m[i][j] for i in range(3) for j in range(3))),
       "= cal mag offset=1.000,2.000,3.000 matrix=1.0000,0.0000,0.0000,0.0000,1.0000,0.0000,"
       "0.0000,0.0000,1.0000 field=48.00 source=measured",
       "= decl 0.00",
       "= stream raw",
       "= rate 50"]
R = [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]  # body to NED
k = 0
for dur, w in segs:
    for _ in range(int(round(dur * RATE))):
        R = mat_mul(R, rodrigues(w, DT))
        rt = transpose(R)
        f = mat_vec(rt, [0.0, 0.0, -G])
        raw_b = [v + o for v, o in zip(mat_vec(acc_m_inv, f), acc_off)]
        acc = [raw_b[0], -raw_b[1], -raw_b[2]]
        gyr_b = [wi + bi for wi, bi in zip(w, gyro_bias)]
        gyr = [gyr_b[0], -gyr_b[1], -gyr_b[2]]
        mb = mat_vec(rt, m_ned)
        chip = [-mb[1] / ut, mb[0] / ut, mb[2] / ut]
        mag = [v + c for v, c in zip(mat_vec(soft, chip), centre)]
        v = ([round(x * 8192.0 / G + random.gauss(0, 4)) for x in acc] +
             [round(x * 32.8 + random.gauss(0, 1.5)) for x in gyr] +
             [round(x + random.gauss(0, 0.7)) for x in mag])
        out.append(",".join("%s:%d" % (l, x) for l, x in
                            zip(("ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz"), v)))
        k += 1
        if k == 300:
            out.append("ax:12,ay:-4,az:81")           # cut short
        if k == 600:
            out.append("ax:12,ay:-4,az:8190,gx:3,gy:x2,gz:1,mx:-120,my:300,mz:-450")
out.append("= stream off")
open(sys.argv[1], "w").write("\r\n".join(out) + "\r\n")
PY

if python3 "$tool" --build "$build_dir" --out "$tmp/synth" "$tmp/synth.log" \
        > "$tmp/synth.out" 2> "$tmp/synth.err"; then
    if all_pngs "$tmp/synth" > "$tmp/synth.png.txt"; then
        pass test_plot_synthetic_log_writes_three_pngs
    else
        fail test_plot_synthetic_log_writes_three_pngs < "$tmp/synth.png.txt"
    fi
else
    cat "$tmp/synth.out" "$tmp/synth.err" | fail test_plot_synthetic_log_writes_three_pngs
fi

# the summary lines the tool prints say whether the log's calibration undid the known errors
if python3 - "$tmp/synth.out" > "$tmp/synth.check" 2>&1 <<'PY'
import re, sys
text = open(sys.argv[1]).read()
bad = []
m = re.search(r"accel: \|a\|-g rms \(at rest\) before=([\d.]+) after=([\d.]+)", text)
if not m or not (float(m.group(1)) > 0.2 and float(m.group(2)) < 0.03):
    bad.append("accel: want |a|-g rms at rest > 0.2 before and < 0.03 m/s^2 after")
m = re.search(r"gyro: mean \(at rest\) before=(\S+) after=(\S+) deg/s", text)
if m:
    before = [float(x) for x in m.group(1).split(",")]
    after = [float(x) for x in m.group(2).split(",")]
    want = [1.25, -0.80, 0.55]
    if any(abs(b - w) > 0.1 for b, w in zip(before, want)) or any(abs(a) > 0.1 for a in after):
        bad.append("gyro: want the mean at rest %s before (body frame) and 0 after" % want)
else:
    bad.append("gyro: no summary line")
m = re.search(r"mag: fit centre=(\S+) field=([\d.]+)", text)
if m:
    c = [float(x) for x in m.group(1).split(",")]
    if any(abs(a - b) > 3.0 for a, b in zip(c, [150.0, -90.0, 220.0])):
        bad.append("mag: want the fitted centre within 3 counts of 150,-90,220")
else:
    bad.append("mag: no fitted centre")
if bad:
    print("\n".join(bad))
    print(text)
    sys.exit(1)
PY
then
    pass test_plot_synthetic_calibration_applied_in_body_frame
else
    fail test_plot_synthetic_calibration_applied_in_body_frame < "$tmp/synth.check"
fi

if grep -q "skipped 2 malformed data lines" "$tmp/synth.err"; then
    pass test_plot_malformed_lines_skipped_and_counted
else
    { echo "want 'skipped 2 malformed data lines' on stderr, got:"; cat "$tmp/synth.err"; } |
        fail test_plot_malformed_lines_skipped_and_counted
fi

# ---- a log without raw records: exit 1 with a message
printf '@boot fw=0.1.0 imu=mpu9250 mag=ak8963 cal=none reset=power\r\n# hello\r\n%s\r\n' \
    "roll:1.00,pitch:2.00,yaw:3.00,heading:3.00" > "$tmp/none.log"
python3 "$tool" --build "$build_dir" --out "$tmp/none" "$tmp/none.log" > "$tmp/none.out" 2>&1
st=$?
if [ $st -eq 1 ] && grep -q "no raw records" "$tmp/none.out" && [ ! -e "$tmp/none/mag.png" ]; then
    pass test_plot_no_raw_records_exit_1
else
    { echo "exit $st (want 1 and 'no raw records'):"; cat "$tmp/none.out"; } |
        fail test_plot_no_raw_records_exit_1
fi

# ---- marg-magfit missing: exit 1 saying how to build it
python3 "$tool" --build "$tmp/nowhere" --out "$tmp/nofit" "$tmp/synth.log" > "$tmp/nofit.out" 2>&1
st=$?
if [ $st -eq 1 ] && grep -q "make $tmp/nowhere/host/marg-magfit" "$tmp/nofit.out"; then
    pass test_plot_missing_magfit_says_how_to_build
else
    { echo "exit $st (want 1 and the make line):"; cat "$tmp/nofit.out"; } |
        fail test_plot_missing_magfit_says_how_to_build
fi

# ---- a fit the project's fit refuses (too few samples): raw cloud only, reason on stderr
head -n 120 "$tmp/synth.log" > "$tmp/few.log"
python3 "$tool" --build "$build_dir" --out "$tmp/few" "$tmp/few.log" > "$tmp/few.out" 2>&1
st=$?
if [ $st -eq 0 ] && grep -q "refused the fit (samples:" "$tmp/few.out" &&
        png_ok "$tmp/few/mag.png" >> "$tmp/few.out" 2>&1; then
    pass test_plot_refused_fit_plots_raw_cloud_and_reason
else
    { echo "exit $st (want 0, the refusal reason and mag.png):"; cat "$tmp/few.out"; } |
        fail test_plot_refused_fit_plots_raw_cloud_and_reason
fi

# ---- a log captured from the simulated board (`<seconds> < text` form), board turned through
# many orientations with still stretches between
if [ ! -x "$sim" ] || [ ! -f "$elf" ]; then
    echo "needs $sim and $elf: make sim-build firmware" | fail test_plot_simulated_board_log
    exit 0
fi
cat > "$tmp/capture.scn" <<'SCN'
expect 2 @boot
send cal show
send stream raw
send rate 50
expect 2 = rate 50
hold 2
rotate 0.8 60 30 40
rotate 0.8 120 -20 100
rotate 0.8 170 50 160
rotate 0.8 -130 10 220
rotate 0.8 -60 -60 280
rotate 0.8 0 70 340
rotate 0.8 80 -10 30
hold 1
rotate 0.8 150 -45 90
rotate 0.8 -150 30 150
rotate 0.8 -90 60 210
rotate 0.8 -20 -30 270
rotate 0.8 40 20 330
rotate 0.8 100 80 10
rotate 0.8 -170 -70 70
rotate 0.8 -100 0 130
rotate 0.8 30 -80 190
rotate 0.8 0 0 0
hold 1.5
send stream off
SCN
if ! "$sim" --quiet --errors realistic --max-time 25 --scenario "$tmp/capture.scn" \
        --log "$tmp/sim.log" "$elf" > "$tmp/sim.out" 2>&1; then
    fail test_plot_simulated_board_log < "$tmp/sim.out"
elif ! python3 "$tool" --build "$build_dir" --out "$tmp/sim" "$tmp/sim.log" \
        > "$tmp/simplot.out" 2>&1; then
    fail test_plot_simulated_board_log < "$tmp/simplot.out"
elif ! all_pngs "$tmp/sim" > "$tmp/sim.png.txt"; then
    cat "$tmp/sim.png.txt" "$tmp/simplot.out" | fail test_plot_simulated_board_log
elif ! grep -Eq "^plot_cal: ([5-9][0-9]{2}|[0-9]{4,}) raw records" "$tmp/simplot.out"; then
    { echo "want at least 500 raw records read from the --log form:"; cat "$tmp/simplot.out"; } |
        fail test_plot_simulated_board_log
else
    pass test_plot_simulated_board_log
fi
