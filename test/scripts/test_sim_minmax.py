#!/usr/bin/env python3
"""Side by side on the same simulated data: the board's ellipsoid fit (hard iron + full soft
iron) against per-axis min/max hard/soft iron, what the common Arduino libraries do. The board
is tumbled while streaming raw records; both calibrations are fitted by marg-magfit (the
board's fit code) to the same samples, then the tilt-compensated heading of each is compared
with the truth at 12 orientations (true roll and pitch are used for the tilt, so only the
magnetometer calibration differs). Prints both RMS errors; fails if the ellipsoid misses
1.0 deg RMS or does not beat min/max.   usage: test_sim_minmax.py firmware.elf [seed]"""
import json
import math
import os
import subprocess
import sys
import tempfile

ELF = sys.argv[1]
SEED = sys.argv[2] if len(sys.argv) > 2 else "4"
SIM = "build/sim/marg-sim"
MAGFIT = "build/host/marg-magfit"
POSES = [(0, 0, 0), (20, 0, 90), (0, 25, 180), (-30, 10, 270), (35, -20, 45), (-15, -35, 135),
         (10, 30, 225), (-35, 0, 315), (25, 25, 10), (0, -30, 100), (30, 15, 200), (-20, -20, 300)]

def main():
    tmp = tempfile.mkdtemp()
    scn = os.path.join(tmp, "mm.scn")
    log = os.path.join(tmp, "mm.log")
    with open(scn, "w") as f:
        f.write("board imu=mpu9250 errors=realistic seed=%s\nfield 48 dip 60 decl 0\n" % SEED)
        f.write("expect 2 @boot\nsend rate 100\nsend stream raw\nexpect 1 = stream raw\n")
        f.write("note tumble\ntumble 40\nnote poses\n")
        for (r, p, y) in POSES:
            f.write("orient %d %d %d\nhold 0.3\nnote pose %d %d %d\nhold 0.5\nnote gap\n"
                    % (r, p, y, r, p, y))
        f.write("note end\n")
    subprocess.run([SIM, "--quiet", "--scenario", scn, "--log", log, ELF], check=True,
                   stdout=subprocess.DEVNULL)
    tumble, poses, phase, pose = [], {}, None, None
    for line in open(log):
        if "* note: tumble" in line:
            phase = "tumble"
        elif "* note: poses" in line:
            phase = None
        elif "* note: pose " in line:
            pose = tuple(int(v) for v in line.split("pose ")[1].split())
            phase = "pose"
            poses[pose] = []
        elif "* note: end" in line or "* note: gap" in line:
            phase = None
        elif " < ax:" in line and phase:
            rec = dict(kv.split(":") for kv in line.split(" < ")[1].strip().split(","))
            m = [float(rec[k]) for k in ("mx", "my", "mz")]
            (tumble if phase == "tumble" else poses[pose]).append(m)
    csv = os.path.join(tmp, "mag.csv")
    with open(csv, "w") as f:
        for m in tumble:
            f.write("%g,%g,%g\n" % tuple(m))
    fit = json.loads(subprocess.run([MAGFIT, "--no-field-gate", csv], capture_output=True,
                                    text=True).stdout)
    if not fit.get("ok"):
        print("FAIL test_sim_minmax_vs_ellipsoid: the fit refused: %s" % fit)
        return 1
    c, w, mo, ms = fit["centre"], fit["matrix"], fit["minmax"]["offset"], fit["minmax"]["scale"]
    def ellipsoid(m):
        d = [m[i] - c[i] for i in range(3)]
        return [sum(w[i][j] * d[j] for j in range(3)) for i in range(3)]
    def minmax(m):
        return [(m[i] - mo[i]) * ms[i] for i in range(3)]
    def heading(v_ak, roll, pitch):
        b = (v_ak[1], -v_ak[0], v_ak[2])  # AK8963 frame to body (HARDWARE.md 3.4)
        ph, th = math.radians(roll), math.radians(pitch)
        xh = b[0] * math.cos(th) + (b[1] * math.sin(ph) + b[2] * math.cos(ph)) * math.sin(th)
        yh = b[1] * math.cos(ph) - b[2] * math.sin(ph)
        return math.degrees(math.atan2(-yh, xh)) % 360.0
    err = {"ellipsoid": [], "minmax": []}
    for (r, p, y), ms_ in poses.items():
        for m in ms_:
            for name, cal in (("ellipsoid", ellipsoid), ("minmax", minmax)):
                e = (heading(cal(m), r, p) - y + 180.0) % 360.0 - 180.0
                err[name].append(e)
    rms = {k: math.sqrt(sum(e * e for e in v) / len(v)) for k, v in err.items()}
    print("  heading RMS over %d records at 12 poses: ellipsoid %.2f deg, per-axis min/max %.2f deg"
          % (len(err["ellipsoid"]), rms["ellipsoid"], rms["minmax"]))
    ok = rms["ellipsoid"] <= 1.0 and rms["ellipsoid"] < rms["minmax"]
    print("%s test_sim_minmax_vs_ellipsoid_seed%s" % ("PASS" if ok else "FAIL", SEED))
    return 0 if ok else 1

sys.exit(main())
