#!/usr/bin/env python3
"""Plot a captured serial log of the firmware before and after calibration (paper figs. 4, 5, 7).

    tools/plot_cal.py [--out DIR] [--build BUILD] LOG

LOG is text from the Serial Monitor (plain lines, also with the Arduino IDE's "Show timestamp"
prefix `hh:mm:ss.mmm -> `) or from the simulated board (`marg-sim --log FILE`: `<seconds> < text`
for the firmware's output; input `>` and harness `*` entries are skipped). It must hold records
of `stream raw` (PROTOCOL.md, "Data records"): ax..mz raw counts in the chip frames. The last
`cal show` reply in the log (`= cal gyro|accel|mag ...` lines) supplies the calibration.

Writes into DIR (default build/plots):
  accel.png  accelerometer, body frame, m/s^2: before (raw / 8192 LSB/g) and after
             calibrated = M (raw_body - offset), and |a| before/after against g
  gyro.png   gyro, body frame, deg/s: before (raw / 32.8 LSB/(deg/s)) and after minus the bias
  mag.png    magnetometer counts (AK8963 chip frame) on XY, XZ, YZ with the ellipsoid fitted by
             BUILD/host/marg-magfit --no-field-gate (the board's own fit, src/mag_fit.c); below,
             the fitted points W (m - centre) with the circle of radius = field

Exit status: 0 figures written (also when the magnetometer fit is refused: then mag.png shows
the raw cloud only and the reason goes to stderr); 1 no raw records, unreadable log, missing
marg-magfit or missing Python packages; 2 usage.
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import textwrap

G_MPS2 = 9.80665
ACCEL_LSB_PER_G = 8192.0       # +-4 g full scale (HARDWARE.md 1.6)
GYRO_LSB_PER_DPS = 32.8        # +-1000 deg/s full scale
MAG_UT_PER_LSB = 4912.0 / 32760.0  # AK8963 16-bit output, about 0.15 uT per count
AXES = ("x", "y", "z")
RAW_LABELS = ("ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz")
APT_LINE = "apt-get install python3-matplotlib python3-numpy"

# `<seconds> < text` (marg-sim --log); `<seconds> > text` and `<seconds> * text` are not output
SIM_PREFIX = re.compile(r"^\s*(\d+(?:\.\d*)?)\s([<>*])\s?(.*)$")
# Arduino IDE Serial Monitor with "Show timestamp": `12:34:56.789 -> text`
IDE_PREFIX = re.compile(r"^(\d\d):(\d\d):(\d\d)\.(\d{3}) -> ?(.*)$")
RAW_RECORD = re.compile(r"^" + ",".join(r"%s:(-?\d+)" % k for k in RAW_LABELS) + r"$")
NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
FLOAT_RECORD = re.compile(r"^" + ",".join(r"%s:%s" % (k, NUMBER) for k in RAW_LABELS) + r"$")
KEY_VALUE = re.compile(r"(\w+)=(\S+)")


def fail(msg):
    """Print an error for a person and exit 1."""
    print("plot_cal: " + msg, file=sys.stderr)
    sys.exit(1)


def floats(text, n):
    """n comma-separated numbers, or None."""
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        return None
    return v if len(v) == n else None


class Log:
    """What the plots need from a log: raw records with their times and the cal show reply."""

    def __init__(self):
        self.t = []              # seconds, or None when the line had no time
        self.raw = []            # 9 ints each
        self.rate_hz = None      # from `= rate <hz>`
        self.clock = False       # times are the IDE's time of day, not simulated seconds
        self.cal = {}            # 'status', 'gyro', 'accel', 'mag' -> dict of parsed values
        self.malformed = []      # (line number, text)
        self.other_records = 0   # data records of other streams


def parse_cal(text, log, lineno):
    """`= cal ...` reply lines of `cal show`; anything else under `= cal` is ignored."""
    words = text.split()
    if len(words) < 3 or words[1] != "cal":
        return
    kv = dict(KEY_VALUE.findall(text))
    what = words[2]
    if what.startswith("status="):
        log.cal["status"] = kv.get("status")
        return
    if what == "gyro" and "bias" in kv:
        bias = floats(kv["bias"], 3)
        if bias is not None:
            log.cal["gyro"] = {"bias": bias, "source": kv.get("source", "?")}
            return
    elif what in ("accel", "mag") and "offset" in kv and "matrix" in kv:
        off = floats(kv["offset"], 3)
        mat = floats(kv["matrix"], 9)
        if off is not None and mat is not None:
            entry = {"offset": off, "matrix": mat, "source": kv.get("source", "?")}
            if what == "mag" and "field" in kv:
                entry["field"] = kv["field"]
            log.cal[what] = entry
            return
    else:
        return
    log.malformed.append((lineno, text))


def read_log(path):
    """Parse the log; PROTOCOL.md "Output line classes": the first character decides."""
    log = Log()
    stream = None  # the active stream when a `= stream` reply or `@boot` said so
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as fp:
            lines = fp.read().splitlines()
    except OSError as e:
        fail("cannot read %s: %s" % (path, e.strerror))
    for lineno, line in enumerate(lines, 1):
        t = None
        m = SIM_PREFIX.match(line)
        if m:
            if m.group(2) != "<":
                continue
            t = float(m.group(1))
            line = m.group(3)
        else:
            m = IDE_PREFIX.match(line)
            if m:
                h, mi, s, ms = (int(x) for x in m.group(1, 2, 3, 4))
                t = h * 3600.0 + mi * 60.0 + s + ms / 1000.0
                log.clock = True
                line = m.group(5)
        line = line.strip()
        if not line:
            continue
        first = line[0]
        if first == "=":
            words = line.split()
            if len(words) >= 3 and words[1] == "stream":
                stream = words[2]
            elif len(words) >= 3 and words[1] == "rate":
                try:
                    log.rate_hz = float(words[2])
                except ValueError:
                    pass
            elif len(words) >= 2 and words[1] == "cal":
                parse_cal(line, log, lineno)
            continue
        if first == "@":
            if line.startswith("@boot"):
                stream = "angles"  # stream and rate are not stored (PROTOCOL.md)
            continue
        if first in "#!":
            continue
        m = RAW_RECORD.match(line)
        if m:
            v = [int(x) for x in m.groups()]
            if all(-32768 <= x <= 32767 for x in v):
                log.t.append(t)
                log.raw.append(v)
            else:
                log.malformed.append((lineno, line))
        elif stream == "raw" or (line.startswith("ax:") and not FLOAT_RECORD.match(line)):
            log.malformed.append((lineno, line))
        else:
            log.other_records += 1  # angles, sensors, cal, motioncal (Raw:, Cal1: ...)
    return log


def find_magfit(build):
    """BUILD/host/marg-magfit, relative to the working directory or else to the repository."""
    rel = os.path.join(build, "host", "marg-magfit")
    cands = [rel]
    if not os.path.isabs(build):
        repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        cands.append(os.path.join(repo, rel))
    for c in cands:
        if os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    return None


def run_magfit(magfit, mag):
    """The board's fit on the mx,my,mz columns: the parsed JSON (ok true or false)."""
    fd, csv = tempfile.mkstemp(prefix="plot_cal_", suffix=".csv")
    try:
        with os.fdopen(fd, "w") as fp:
            for row in mag:
                fp.write("%d,%d,%d\n" % tuple(row))
        p = subprocess.run([magfit, "--no-field-gate", csv], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, universal_newlines=True)
    finally:
        os.unlink(csv)
    if p.returncode not in (0, 1):
        fail("%s failed (exit %d): %s" % (magfit, p.returncode, p.stderr.strip()))
    try:
        res = json.loads(p.stdout)
    except ValueError:
        fail("%s printed no JSON: %r" % (magfit, p.stdout[:200]))
    if p.returncode == 0 and res.get("ok") is True:
        return res
    res["ok"] = False
    return res


def still_mask(np, t, acc_b, gyr_b):
    """Records taken at rest: over about 0.5 s around them no axis of the accelerometer moves by
    more than 0.15 m/s^2 (rms) nor of the gyro by more than 1 deg/s, and no gyro axis reads
    10 deg/s or more (twice the zero-rate offset at 25 degC, HARDWARE.md 1.7): a steady turn
    about the vertical keeps both sensors steady, yet it is no rest."""
    n = len(t)
    dt = np.diff(t)
    dt = dt[dt > 0]
    step = float(np.median(dt)) if len(dt) else 0.02
    half = max(2, int(round(0.25 / step)))
    still = np.zeros(n, dtype=bool)
    if n < 2 * half + 1:
        return still
    both = np.hstack((acc_b / 0.15, gyr_b / 1.0))
    # moving standard deviation over 2 half + 1 records, from running sums
    c1 = np.vstack((np.zeros((1, 6)), np.cumsum(both, axis=0)))
    c2 = np.vstack((np.zeros((1, 6)), np.cumsum(both ** 2, axis=0)))
    w = 2 * half + 1
    s1 = c1[w:] - c1[:-w]
    s2 = c2[w:] - c2[:-w]
    var = np.maximum(s2 / w - (s1 / w) ** 2, 0.0)
    still[half:n - half] = np.all(var < 1.0, axis=1)
    return still & np.all(np.abs(gyr_b) < 10.0, axis=1)


def rest_label(np, name, v, still):
    """Legend text: the mean at rest when the log has a still stretch, else the overall mean."""
    if still.sum() >= 10:
        return "%s (mean at rest %.3f)" % (name, v[still].mean())
    return "%s (mean %.3f)" % (name, v.mean())


def shade_rest(np, a, t, still):
    """Grey bands behind the records taken at rest."""
    if still.sum() < 10:
        return
    edges = np.diff(np.concatenate(([0], still.astype(int), [0])))
    for b, e in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]):
        a.axvspan(t[b], t[e - 1], color="0.85", alpha=0.6, lw=0, zorder=0)


def main():
    ap = argparse.ArgumentParser(
        description="PNG figures of a firmware serial log before/after calibration "
                    "(accel.png, gyro.png, mag.png).")
    ap.add_argument("--out", default=os.path.join("build", "plots"),
                    help="output directory (default build/plots)")
    ap.add_argument("--build", default="build",
                    help="build directory holding host/marg-magfit (default build)")
    ap.add_argument("log", metavar="LOG", help="captured serial log (plain or marg-sim --log)")
    args = ap.parse_args()

    try:
        import numpy as np
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.lines import Line2D
    except ImportError as e:
        # Debian's packages belong to /usr/bin/python3; a python3 first on PATH (pyenv, venv)
        # may not see them: try the system interpreter once before giving up.
        system = "/usr/bin/python3"
        if (os.path.exists(system) and not os.environ.get("PLOT_CAL_REEXEC")
                and os.path.realpath(sys.executable) != os.path.realpath(system)):
            os.environ["PLOT_CAL_REEXEC"] = "1"
            os.execv(system, [system, os.path.abspath(__file__)] + sys.argv[1:])
        fail("needs numpy and matplotlib (%s): %s" % (e, APT_LINE))

    magfit = find_magfit(args.build)
    if magfit is None:
        fail("%s not found: build it with `make %s`"
             % (os.path.join(args.build, "host", "marg-magfit"),
                os.path.join(args.build, "host", "marg-magfit")))

    log = read_log(args.log)
    if log.malformed:
        ln, text = log.malformed[0]
        print("plot_cal: skipped %d malformed data line%s (first: line %d: %.60s)"
              % (len(log.malformed), "" if len(log.malformed) == 1 else "s", ln, text),
              file=sys.stderr)
    if not log.raw:
        fail("%s holds no raw records (ax:..,ay:..,...,mz:.. integer lines): capture the log "
             "after sending `stream raw` (and `cal show` for the calibration)" % args.log)

    raw = np.array(log.raw, dtype=float)
    n = len(raw)
    if all(t is not None for t in log.t):
        t = np.array(log.t, dtype=float)
        t_label = "time in the log (s)"
        if log.clock:
            t0 = int(t[0])
            t = t - t0
            t_label = "time since %02d:%02d:%02d (s)" % (t0 // 3600, t0 // 60 % 60, t0 % 60)
    elif log.rate_hz:
        t = np.arange(n) / log.rate_hz
        t_label = "time (s, record count at %g Hz)" % log.rate_hz
    else:
        t = np.arange(n, dtype=float)
        t_label = "record number"

    # Body frame (PROTOCOL.md): body = (chip x, -chip y, -chip z) for the accelerometer and gyro.
    flip = np.array([1.0, -1.0, -1.0])
    acc_b = raw[:, 0:3] * flip * (G_MPS2 / ACCEL_LSB_PER_G)
    gyr_b = raw[:, 3:6] * flip / GYRO_LSB_PER_DPS
    mag_c = raw[:, 6:9]
    still = still_mask(np, t, acc_b, gyr_b)

    # A stop of the stream (or a rate change) shows as a gap, not as a straight line across it.
    def with_gaps(tt, yy):
        if len(tt) < 3:
            return tt, yy
        dt = np.diff(tt)
        pos = dt[dt > 0]
        step = np.median(pos) if len(pos) else 0.0
        cut = np.nonzero(dt > 5.0 * step)[0] if step > 0 else []
        if len(cut) == 0:
            return tt, yy
        tt = np.insert(tt, cut + 1, np.nan)
        yy = np.insert(yy, cut + 1, np.nan, axis=0)
        return tt, yy

    os.makedirs(args.out, exist_ok=True)
    plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3})
    colours = ("tab:red", "tab:green", "tab:blue")
    written = []
    summary = []

    # ---------------------------------------------------------------- accel.png (paper fig. 4)
    have_rest = still.sum() >= 10
    rest_note = (" Grey bands: records at rest (%d of %d)." % (still.sum(), n)) if have_rest else ""

    def source_note(entry):
        if entry["source"] == "default":
            return ", source=default (nothing calibrated: after = before)"
        return ", source=" + entry["source"]

    def panel(a, title, ylabel, v, prefix, means, legend=True):
        # means: the gyro's mean at rest is its bias; the accelerometer's would mix orientations
        shade_rest(np, a, t, still)
        tt, yy = with_gaps(t, v)
        for i in range(3):
            name = prefix + AXES[i]
            a.plot(tt, yy[:, i], color=colours[i], lw=0.8,
                   label=rest_label(np, name, v[:, i], still) if means else name)
        a.axhline(0.0, color="black", lw=0.6)
        a.set_title(title, fontsize=9)
        a.set_ylabel(ylabel)
        if legend:
            a.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)

    def rms_dev(v, ref, mask):
        return float(np.sqrt(np.mean((v[mask] - ref) ** 2))) if mask.any() else float("nan")

    cal_a = log.cal.get("accel")
    acc_c = None
    if cal_a:
        m_a = np.array(cal_a["matrix"]).reshape(3, 3)
        acc_c = (acc_b - np.array(cal_a["offset"])) @ m_a.T
    rows = 3 if cal_a else 2
    fig, ax = plt.subplots(rows, 1, figsize=(11, 2.6 * rows + 0.8), sharex=True)
    panel(ax[0], "(a) before: raw / %d LSB/g, body frame" % ACCEL_LSB_PER_G,
          "acceleration (m/s$^2$)", acc_b, "a", False)
    if cal_a:
        panel(ax[1], "(b) after: M (a - offset), offset = %s m/s$^2$%s"
              % (", ".join("%.3f" % v for v in cal_a["offset"]), source_note(cal_a)),
              "acceleration (m/s$^2$)", acc_c, "a", False)
    pn = ax[-1]
    shade_rest(np, pn, t, still)
    pn.axhline(G_MPS2, color="black", ls="--", lw=0.9, zorder=1, label="g = 9.80665")
    mask = still if have_rest else np.ones(n, dtype=bool)
    where = "at rest" if have_rest else "all records"
    norm_b = np.linalg.norm(acc_b, axis=1)
    rms_b = rms_dev(norm_b, G_MPS2, mask)
    tt, yy = with_gaps(t, norm_b)
    pn.plot(tt, yy, color="tab:gray", lw=0.8,
            label="|a| before\n(rms |a|-g %s %.3f)" % (where, rms_b))
    line = "accel: |a|-g rms (%s) before=%.4f" % (where, rms_b)
    if cal_a:
        norm_c = np.linalg.norm(acc_c, axis=1)
        rms_c = rms_dev(norm_c, G_MPS2, mask)
        tt, yy = with_gaps(t, norm_c)
        pn.plot(tt, yy, color="tab:purple", lw=1.0, zorder=3,
                label="|a| after\n(rms |a|-g %s %.3f)" % (where, rms_c))
        line += " after=%.4f m/s^2" % rms_c
    else:
        line += " m/s^2 (no = cal accel line in the log)"
    summary.append(line)
    pn.set_ylabel("|a| (m/s$^2$)")
    pn.set_xlabel(t_label)
    pn.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=8)
    pn.set_title("(%s) magnitude against g: at rest a calibrated accelerometer reads g in every "
                 "orientation" % ("c" if cal_a else "b"), fontsize=9)
    if cal_a:
        fig.suptitle("Accelerometer before and after calibration (%d records).%s"
                     % (n, rest_note))
    else:
        fig.suptitle("Accelerometer, before only: no `= cal accel` line in the log (send "
                     "`cal show`) (%d records).%s" % (n, rest_note))
    fig.tight_layout()
    out = os.path.join(args.out, "accel.png")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    written.append(out)

    # ---------------------------------------------------------------- gyro.png (paper fig. 5)
    cal_g = log.cal.get("gyro")
    rows = 2 if cal_g else 1
    # At rest the bias is a fraction of a deg/s, invisible beside a turn: a second column shows
    # the records at rest only, on one scale for before and after (the paper's fig. 5 view).
    if have_rest:
        fig, ax = plt.subplots(rows, 2, figsize=(12, 2.9 * rows + 0.8), squeeze=False,
                               gridspec_kw={"width_ratios": (3.0, 1.3)})
        zoom = ax[:, 1]
        for z in zoom[1:]:
            z.sharey(zoom[0])
    else:
        fig, ax = plt.subplots(rows, 1, figsize=(11, 2.8 * rows + 0.8), squeeze=False)
        zoom = None
    left = ax[:, 0]
    for a in left[1:]:
        a.sharex(left[0])

    def rest_panel(z, v, tag):
        k = np.arange(int(still.sum()))
        for i in range(3):
            z.plot(k, v[still, i], color=colours[i], lw=0.7,
                   label=rest_label(np, "g" + AXES[i], v[:, i], still))
        z.axhline(0.0, color="black", lw=0.6)
        z.set_title("(%s) records at rest only" % tag, fontsize=9)
        z.set_xlabel("record at rest (n)")
        z.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)

    panel(left[0], "(a) before: raw / %.1f LSB/(deg/s), body frame" % GYRO_LSB_PER_DPS,
          "angular rate (deg/s)", gyr_b, "g", True, legend=not have_rest)
    if have_rest:
        rest_panel(zoom[0], gyr_b, "a'")
    line = "gyro: mean (%s) before=%s" % (where, ",".join(
        "%.3f" % v for v in gyr_b[mask].mean(axis=0)))
    if cal_g:
        bias = np.array(cal_g["bias"])
        gyr_c = gyr_b - bias
        panel(left[1], "(b) after: minus the bias %s deg/s%s"
              % (", ".join("%.3f" % v for v in bias), source_note(cal_g)),
              "angular rate (deg/s)", gyr_c, "g", True, legend=not have_rest)
        if have_rest:
            rest_panel(zoom[1], gyr_c, "b'")
        line += " after=%s deg/s" % ",".join("%.3f" % v for v in gyr_c[mask].mean(axis=0))
        fig.suptitle("Gyroscope before and after calibration (%d records): at rest a calibrated "
                     "gyro reads 0.%s" % (n, rest_note))
    else:
        line += " deg/s (no = cal gyro line in the log)"
        fig.suptitle("Gyroscope, before only: no `= cal gyro` line in the log (send `cal show`) "
                     "(%d records).%s" % (n, rest_note))
    summary.append(line)
    left[-1].set_xlabel(t_label)
    fig.tight_layout()
    out = os.path.join(args.out, "gyro.png")
    fig.savefig(out, dpi=110)
    plt.close(fig)
    written.append(out)
    # ---------------------------------------------------------------- mag.png (paper fig. 7)
    fit = run_magfit(magfit, raw[:, 6:9].astype(int))
    planes = ((0, 1), (0, 2), (1, 2))
    names = ("mx", "my", "mz")
    theta = np.linspace(0.0, 2.0 * np.pi, 361)
    circle = np.vstack((np.cos(theta), np.sin(theta)))
    rows = 2 if fit["ok"] else 1
    fig, ax = plt.subplots(rows, 3, figsize=(12, 4.9 * rows + 0.9), squeeze=False,
                           layout="constrained")
    msize = 4 if n < 2000 else 1.5

    def decorate(a, i, j, unit, centre=None):
        a.axhline(0.0, color="black", lw=0.7)
        a.axvline(0.0, color="black", lw=0.7)
        a.set_xlabel("%s (%s)" % (names[i], unit))
        a.set_ylabel("%s (%s)" % (names[j], unit))
        if centre is not None:
            a.plot(centre[i], centre[j], "k+", ms=12, mew=1.5, label="fitted centre")

    def same_scale(r, pts):
        """Equal aspect and one scale in the whole row, each panel centred on its points (and
        holding the origin, so a hard-iron offset shows): the three views compare directly."""
        boxes = []
        for p in pts:
            lo = np.minimum(np.nanmin(p, axis=0), 0.0)
            hi = np.maximum(np.nanmax(p, axis=0), 0.0)
            boxes.append((lo, hi))
        half = max(float(np.max(hi - lo)) for lo, hi in boxes) * 0.54 or 1.0
        for k, (lo, hi) in enumerate(boxes):
            mid = (lo + hi) / 2.0
            ax[r, k].set_xlim(mid[0] - half, mid[0] + half)
            ax[r, k].set_ylim(mid[1] - half, mid[1] + half)
            ax[r, k].set_aspect("equal", adjustable="box")

    def row_legend(r, colour):
        # one legend per row, under its middle panel, so it hides no sample; the sample marker
        # is a proxy so that it reads at legend size
        h, lab = ax[r, 0].get_legend_handles_labels()
        h[0] = Line2D([], [], ls="", marker="o", ms=5, color=colour, alpha=0.6)
        ax[r, 1].legend(h, lab, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
                        fontsize=8)

    if fit["ok"]:
        c = np.array(fit["centre"], dtype=float)
        w = np.array(fit["matrix"], dtype=float)
        field = float(fit["field"])
        # Ellipsoid |W (m - c)| = field: (m - c)^T A (m - c) = 1 with A = W^T W / field^2.
        a_mat = w.T @ w / field ** 2
        p_mat = np.linalg.inv(a_mat)
        cal = (mag_c - c) @ w.T
        top, bottom = [], []
        for k, (i, j) in enumerate(planes):
            idx = [i, j]
            # projection outline (silhouette): the 2x2 block of A^-1; central section: of A
            ev, vec = np.linalg.eigh(p_mat[np.ix_(idx, idx)])
            outline = vec @ (np.sqrt(np.maximum(ev, 0.0))[:, None] * circle)
            ev, vec = np.linalg.eigh(a_mat[np.ix_(idx, idx)])
            section = vec @ ((1.0 / np.sqrt(ev))[:, None] * circle)
            a = ax[0, k]
            a.plot(mag_c[:, i], mag_c[:, j], ".", ms=msize, color="tab:blue", alpha=0.35,
                   label="raw samples")
            a.plot(c[i] + outline[0], c[j] + outline[1], color="tab:red", lw=1.6,
                   label="fit: projection outline")
            a.plot(c[i] + section[0], c[j] + section[1], color="tab:orange", lw=1.0,
                   ls="--", label="fit: central section")
            a.set_title("(a) raw %s-%s, AK8963 chip frame" % (names[i], names[j]))
            decorate(a, i, j, "counts", c)
            top.append(np.vstack((mag_c[:, [i, j]], (c[[i, j]][:, None] + outline).T)))
            a = ax[1, k]
            a.plot(cal[:, i], cal[:, j], ".", ms=msize, color="tab:green", alpha=0.35,
                   label="W (m - centre)")
            a.plot(field * circle[0], field * circle[1], color="tab:red", lw=1.6,
                   label="radius = field")
            a.set_title("(b) calibrated %s-%s" % (names[i], names[j]))
            decorate(a, i, j, "counts")
            bottom.append(np.vstack((cal[:, [i, j]], field * circle.T)))
        same_scale(0, top)
        same_scale(1, bottom)
        fig.suptitle("Magnetometer before and after the ellipsoid fit (%d samples)\ncentre %s "
                     "counts, field %.1f counts (%.1f uT), residual %s %%, coverage %s %%"
                     % (n, ", ".join("%.1f" % v for v in c), field, field * MAG_UT_PER_LSB,
                        fit.get("residual_pct", "?"), fit.get("coverage_pct", "?")))
        caption = ("Top: raw counts with the ellipsoid fitted by %s --no-field-gate (the board's "
                   "src/mag_fit.c). Solid red: outline of the ellipsoid's projection on the "
                   "plane (its silhouette, which the projected samples fill); dashed orange: its "
                   "section through the centre. Bottom: W (m - centre), which lies on the sphere "
                   "of radius = field: its projections fill the circle. 1 count = %.3f uT; "
                   "black lines: the origin." % (magfit, MAG_UT_PER_LSB))
        summary.append("mag: fit centre=%s field=%.2f counts residual=%s%% coverage=%s%%"
                       % (",".join("%.2f" % v for v in c), field, fit.get("residual_pct"),
                          fit.get("coverage_pct")))
    else:
        reason = "%s: %s" % (fit.get("reason", "?"), fit.get("detail", ""))
        print("plot_cal: marg-magfit refused the fit (%s); mag.png shows the raw cloud only"
              % reason, file=sys.stderr)
        for k, (i, j) in enumerate(planes):
            a = ax[0, k]
            a.plot(mag_c[:, i], mag_c[:, j], ".", ms=msize, color="tab:blue", alpha=0.35,
                   label="raw samples")
            a.set_title("raw %s-%s, AK8963 chip frame" % (names[i], names[j]))
            decorate(a, i, j, "counts")
        same_scale(0, [mag_c[:, [i, j]] for i, j in planes])
        fig.suptitle("Magnetometer, raw only (%d samples)\nthe fit was refused: %s"
                     % (n, reason))
        caption = ("marg-magfit (%s --no-field-gate) refused the fit: rotate the board through "
                   "all directions while streaming raw records. 1 count = %.3f uT; black lines: "
                   "the origin." % (magfit, MAG_UT_PER_LSB))
        summary.append("mag: fit refused (%s)" % reason)
    for r, colour in zip(range(rows), ("tab:blue", "tab:green")):
        row_legend(r, colour)
    fig.supxlabel(textwrap.fill(caption, 190), fontsize=8)
    out = os.path.join(args.out, "mag.png")
    fig.savefig(out, dpi=100)
    plt.close(fig)
    written.append(out)

    print("plot_cal: %d raw records%s" % (n, ", %d malformed lines skipped" % len(log.malformed)
                                          if log.malformed else ""))
    for s in summary:
        print("plot_cal: " + s)
    for w_path in written:
        print("plot_cal: wrote " + w_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
