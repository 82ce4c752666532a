/**
 * @file marg_replay.c
 * @brief Host replay of src/fusion.c on a CSV of samples; optional BROAD-style RMS errors.
 *
 * usage: marg-replay [options] FILE.csv   (or - for stdin)
 *   --broad            preset for BROAD CSVs: t=0 acc=1 gyr=4 mag=7 truth=10 move=14,
 *                      gyro rad/s, accel m/s^2, frame enu, header skipped
 *   --time-col N | --rate HZ   time column (s) or fixed sample rate
 *   --gyr-col N --acc-col N --mag-col N   first of three columns (0-based); mag optional
 *   --gyr-unit rad|deg  --acc-unit mps2|g
 *   --truth-col N      truth quaternion w,x,y,z (IMU -> reference frame), scalar first
 *   --move-col N       errors only over rows where this column is 1
 *   --frame ned|enu    reference frame of the truth. The filter always runs in the data's own
 *                      sensor frame (inputs unchanged) and estimates q(sensor -> NED, magnetic
 *                      north); for enu the estimate is mapped with
 *                      q_enu = (0, sqrt 1/2, sqrt 1/2, 0) (x) q_ned before the error.
 *   --correct-every N  the firmware's two rates: a prediction per sample, a correction every N
 *                      samples from the mean accelerometer and gyro of those samples and the
 *                      last field (the board: N = 10 at 1 kHz; default 1 = one rate)
 *   --quat             also print w,x,y,z        --json FILE  errors to FILE, not stderr
 *   --header           skip the first line (automatic when it does not start with a number)
 * Errors (BROAD broad_utils.py): q_err = q_est (x) q_truth^-1, total = 2 acos|w|,
 * heading = 2 atan|z/w|, inclination = 2 acos sqrt(w^2 + z^2); RMS over the rows with a
 * finite truth (and movement = 1).
 */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fusion.h"

#define MAX_COLS 64
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static void die(const char *msg)
{
    fprintf(stderr, "marg-replay: %s\n", msg);
    exit(2);
}

static long arg_long(const char *s)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno != 0 || *end != '\0' || v < 0 || v >= MAX_COLS) {
        die("column index must be 0..63");
    }
    return v;
}

int main(int argc, char **argv)
{
    long tcol = -1, gcol = -1, acol = -1, mcol = -1, qcol = -1, vcol = -1;
    double rate = 0.0, gscale = 1.0, ascale = 1.0;
    bool enu = false, quat = false, skip_header = false;
    const char *json = NULL, *path = NULL;
    long every = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        bool takes = true;
        if (strcmp(a, "--broad") == 0) {
            tcol = 0; acol = 1; gcol = 4; mcol = 7; qcol = 10; vcol = 14;
            gscale = 180.0 / M_PI; enu = true; skip_header = true; takes = false;
        } else if (strcmp(a, "--quat") == 0) {
            quat = true; takes = false;
        } else if (strcmp(a, "--header") == 0) {
            skip_header = true; takes = false;
        } else if (v == NULL && a[0] == '-' && a[1] == '-') {
            die("option needs a value");
        } else if (strcmp(a, "--time-col") == 0) {
            tcol = arg_long(v);
        } else if (strcmp(a, "--rate") == 0) {
            rate = strtod(v, NULL);
            if (!(rate > 0.0 && rate < 1e6)) {
                die("--rate must be positive");
            }
        } else if (strcmp(a, "--gyr-col") == 0) {
            gcol = arg_long(v);
        } else if (strcmp(a, "--acc-col") == 0) {
            acol = arg_long(v);
        } else if (strcmp(a, "--mag-col") == 0) {
            mcol = arg_long(v);
        } else if (strcmp(a, "--truth-col") == 0) {
            qcol = arg_long(v);
        } else if (strcmp(a, "--move-col") == 0) {
            vcol = arg_long(v);
        } else if (strcmp(a, "--gyr-unit") == 0) {
            gscale = (strcmp(v, "rad") == 0) ? 180.0 / M_PI
                     : (strcmp(v, "deg") == 0) ? 1.0 : (die("--gyr-unit rad|deg"), 1.0);
        } else if (strcmp(a, "--acc-unit") == 0) {
            ascale = (strcmp(v, "g") == 0) ? 9.80665
                     : (strcmp(v, "mps2") == 0) ? 1.0 : (die("--acc-unit mps2|g"), 1.0);
        } else if (strcmp(a, "--frame") == 0) {
            enu = (strcmp(v, "enu") == 0);
            if (!enu && strcmp(v, "ned") != 0) {
                die("--frame ned|enu");
            }
        } else if (strcmp(a, "--correct-every") == 0) {
            every = arg_long(v);
            if (every < 1) {
                die("--correct-every must be 1..63");
            }
        } else if (strcmp(a, "--json") == 0) {
            json = v;
        } else if (path == NULL && (a[0] != '-' || a[1] == '\0')) {
            path = a; takes = false;
        } else {
            die("unknown option (see the comment at the top of tools/marg_replay.c)");
        }
        if (takes) {
            i++;
        }
    }
    if (path == NULL || gcol < 0 || acol < 0 || (tcol < 0 && !(rate > 0.0))) {
        die("need FILE, --gyr-col, --acc-col and --time-col or --rate (or --broad)");
    }
    FILE *fp = (strcmp(path, "-") == 0) ? stdin : fopen(path, "r");
    if (fp == NULL) {
        fprintf(stderr, "marg-replay: cannot open %s: %s\n", path, strerror(errno));
        return 2;
    }
    fusion_t f;
    fusion_init(&f);
    char line[4096];
    long lineno = 0, nerr = 0;
    double t_prev = NAN, s_tot = 0.0, s_head = 0.0, s_inc = 0.0;
    const double r = sqrt(0.5);
    double win[6] = { 0.0, 0.0, 0.0, 0.0, 0.0, 0.0 }, win_dt = 0.0;
    long win_n = 0;
    while (fgets(line, sizeof line, fp) != NULL) {
        lineno++;
        if (strchr(line, '\n') == NULL && !feof(fp)) {
            fprintf(stderr, "marg-replay: line %ld: longer than %zu characters\n", lineno,
                    sizeof line - 1);
            return 2;
        }
        const char *p0 = line;
        while (*p0 == ' ') {
            p0++;
        }
        if (lineno == 1 && (skip_header || !(isdigit((unsigned char)*p0) || *p0 == '-'
                                              || *p0 == '+' || *p0 == '.'))) {
            continue;
        }
        if (*p0 == '\n' || *p0 == '\r' || *p0 == '\0') {
            continue;
        }
        double c[MAX_COLS];
        int n = 0;
        char *p = line;
        while (n < MAX_COLS) {
            char *end;
            c[n] = strtod(p, &end);
            if (end == p) {
                fprintf(stderr, "marg-replay: line %ld: column %d is not a number\n", lineno, n);
                return 2;
            }
            n++;
            while (*end == ' ' || *end == '\t') {
                end++;
            }
            if (*end != ',') {
                break;
            }
            p = end + 1;
        }
        long need = gcol + 3;
        long cols[] = { acol + 3, mcol + 3, qcol + 4, vcol + 1, tcol + 1 };
        for (unsigned k = 0; k < sizeof cols / sizeof cols[0]; k++) {
            need = cols[k] > need ? cols[k] : need;
        }
        if (n < need) {
            fprintf(stderr, "marg-replay: line %ld: %d columns, need %ld\n", lineno, n, need);
            return 2;
        }
        double t = (tcol >= 0) ? c[tcol] : (double)(lineno - 1) / rate;
        double dt = (t_prev == t_prev) ? t - t_prev : ((rate > 0.0) ? 1.0 / rate : 0.01);
        t_prev = t;
        float g[3], a[3], m[3];
        for (int k = 0; k < 3; k++) {
            g[k] = (float)(c[gcol + k] * gscale);
            a[k] = (float)(c[acol + k] * ascale);
            m[k] = (mcol >= 0) ? (float)c[mcol + k] : 0.0f;
        }
        if (every == 1) {
            fusion_update(&f, g, a, (mcol >= 0) ? m : NULL, (float)dt);
        } else {
            /* as src/app.c: window sums, a correction at the window's end, predictions always */
            for (int k = 0; k < 3; k++) {
                win[k] += (double)a[k];
                win[3 + k] += (double)g[k];
            }
            win_dt += dt;
            if (++win_n == every) {
                float ma[3], mg[3];
                for (int k = 0; k < 3; k++) {
                    ma[k] = (float)(win[k] / (double)every);
                    mg[k] = (float)(win[3 + k] / (double)every);
                }
                fusion_correct(&f, mg, ma, (mcol >= 0) ? m : NULL, (float)win_dt, (float)dt);
                memset(win, 0, sizeof win);
                win_n = 0;
                win_dt = 0.0;
            }
            float h[3];
            for (int k = 0; k < 3; k++) {
                h[k] = (float)((double)g[k] * (M_PI / 360.0) * dt);
            }
            fusion_predict(&f, h);
        }
        float roll, pitch, yaw;
        fusion_euler(&f, &roll, &pitch, &yaw);
        printf("%.4f,%.3f,%.3f,%.3f", t, (double)roll, (double)pitch, (double)yaw);
        double q[4] = { f.q[0], f.q[1], f.q[2], f.q[3] };
        const double qn = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        for (int k = 0; k < 4; k++) {
            q[k] = (qn > 0.0) ? q[k] / qn : q[k];  /* between corrections |q| drifts slightly */
        }
        if (enu) {   /* (0, r, r, 0) (x) q */
            double w = -r * q[1] - r * q[2], x = r * q[0] + r * q[3], y = r * q[0] - r * q[3],
                   z = r * q[2] - r * q[1];
            q[0] = w; q[1] = x; q[2] = y; q[3] = z;
        }
        if (quat) {
            printf(",%.6f,%.6f,%.6f,%.6f", q[0], q[1], q[2], q[3]);
        }
        printf("\n");
        if (qcol >= 0 && c[qcol] == c[qcol] && (vcol < 0 || c[vcol] > 0.5)) {
            double tw = c[qcol], tx = -c[qcol + 1], ty = -c[qcol + 2], tz = -c[qcol + 3];
            double ew = q[0] * tw - q[1] * tx - q[2] * ty - q[3] * tz;
            double ez = q[0] * tz + q[1] * ty - q[2] * tx + q[3] * tw;
            double aw = fabs(ew) > 1.0 ? 1.0 : fabs(ew);
            double wz = sqrt(ew * ew + ez * ez);
            double tot = 2.0 * acos(aw);
            double head = 2.0 * atan(fabs(ez / ew));
            double inc = 2.0 * acos(wz > 1.0 ? 1.0 : wz);
            s_tot += tot * tot;
            s_head += head * head;
            s_inc += inc * inc;
            nerr++;
        }
    }
    if (fp != stdin) {
        fclose(fp);
    }
    if (qcol >= 0) {
        FILE *out = (json != NULL) ? fopen(json, "w") : stderr;
        if (out == NULL) {
            die("cannot write the --json file");
        }
        double k = 180.0 / M_PI;
        double d = nerr > 0 ? (double)nerr : 1.0;
        fprintf(out, "{\"samples\": %ld, \"total_rmse_deg\": %.6f, \"heading_rmse_deg\": %.6f, "
                "\"inclination_rmse_deg\": %.6f}\n", nerr, sqrt(s_tot / d) * k,
                sqrt(s_head / d) * k, sqrt(s_inc / d) * k);
        if (out != stderr) {
            fclose(out);
        }
    }
    return 0;
}
