/**
 * @file marg_magfit.c
 * @brief marg-magfit: run the board's magnetometer ellipsoid fit (src/mag_fit.c) on a CSV file.
 *
 *   marg-magfit [--cols 0,1,2] [--skip N] [--rows A:B] [--min-field X] [--max-field Y]
 *               [--no-field-gate] [--coverage PCT] [--spread PCT] [--max-residual PCT]
 *               [--min-samples N] file.csv
 *
 * Pass 1 reads the selected rows and picks, per axis, counts = round((v - mid) / unit) with mid
 * the axis midpoint and unit = the largest axis range / 2000, so the radius is about 1000 counts
 * and every |m - ref| is within the fit's bound. Pass 2 feeds those int16 counts to mag_fit
 * exactly as the board does. The result is printed as one JSON object in the input units.
 * Exit status: 0 fit accepted, 1 fit refused, 2 usage, I/O or parse error (message on stderr).
 */
#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mag_fit.h"

#define MAX_COL 1000u
#define COUNTS_RANGE 2000.0

typedef struct {
    unsigned cols[3];
    unsigned long skip;
    unsigned long row_first;
    unsigned long row_last; /* exclusive; 0 = to the end */
    bool has_row_last;
    const char *path;
    mag_fit_config_t cfg;
} options_t;

typedef struct {
    FILE *fp;
    char *buf;
    size_t cap;
    unsigned long line; /* 1-based number of the line in buf */
} reader_t;

static void usage(FILE *out)
{
    fputs("usage: marg-magfit [--cols 0,1,2] [--skip N] [--rows A:B] [--min-field X]\n"
          "                   [--max-field Y] [--no-field-gate] [--coverage PCT] [--spread PCT]\n"
          "                   [--max-residual PCT] [--min-samples N] file.csv\n"
          "  --cols      0-based columns of the x, y, z field (default 0,1,2)\n"
          "  --skip      lines to skip before the data (header, preamble; default 0)\n"
          "  --rows      data rows A (inclusive) to B (exclusive), 0-based; A: or :B\n"
          "  --min-field, --max-field  accepted field strength, input units (default 15..100)\n"
          "  --no-field-gate           accept any field strength (for units other than uT)\n"
          "  --coverage  minimum share of direction bins, percent (default 60)\n"
          "  --spread    minimum direction spread, percent (default 40)\n"
          "  --max-residual  maximum residual, percent (default 10)\n"
          "  --min-samples   minimum number of samples (default 500)\n"
          "Prints one JSON object; exit 0 accepted, 1 refused, 2 usage or input error.\n", out);
}

static bool parse_ulong(const char *s, unsigned long max, unsigned long *out)
{
    if (s == NULL || *s < '0' || *s > '9') {
        return false;
    }
    char *end;
    errno = 0;
    const unsigned long v = strtoul(s, &end, 10);
    if (errno != 0 || *end != '\0' || v > max) {
        return false;
    }
    *out = v;
    return true;
}

static bool parse_double(const char *s, double *out)
{
    if (s == NULL || *s == '\0') {
        return false;
    }
    char *end;
    errno = 0;
    const double v = strtod(s, &end);
    if (errno != 0 || *end != '\0' || !isfinite(v)) {
        return false;
    }
    *out = v;
    return true;
}

static bool parse_cols(const char *s, unsigned cols[3])
{
    if (s == NULL) {
        return false;
    }
    const char *p = s;
    for (int i = 0; i < 3; i++) {
        if (*p < '0' || *p > '9') {
            return false;
        }
        char *end;
        const unsigned long v = strtoul(p, &end, 10);
        if (v > MAX_COL || end - p > 4) {
            return false;
        }
        cols[i] = (unsigned)v;
        p = end;
        if (i < 2) {
            if (*p != ',') {
                return false;
            }
            p++;
        }
    }
    return *p == '\0';
}

static bool parse_rows(const char *s, options_t *o)
{
    if (s == NULL) {
        return false;
    }
    const char *colon = strchr(s, ':');
    if (colon == NULL || strchr(colon + 1, ':') != NULL) {
        return false;
    }
    char a[32];
    const size_t la = (size_t)(colon - s);
    if (la >= sizeof a) {
        return false;
    }
    memcpy(a, s, la);
    a[la] = '\0';
    o->row_first = 0u;
    if (la > 0u && !parse_ulong(a, 4000000000uL, &o->row_first)) {
        return false;
    }
    o->has_row_last = colon[1] != '\0';
    if (o->has_row_last &&
        (!parse_ulong(colon + 1, 4000000000uL, &o->row_last) || o->row_last <= o->row_first)) {
        return false;
    }
    return true;
}

static int parse_args(int argc, char **argv, options_t *o)
{
    memset(o, 0, sizeof *o);
    o->cols[0] = 0u;
    o->cols[1] = 1u;
    o->cols[2] = 2u;
    mag_fit_config_default(&o->cfg);
    bool min_set = false;
    bool max_set = false;
    bool no_gate = false;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        unsigned long u;
        double d;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(stdout);
            exit(0);
        } else if (strcmp(a, "--cols") == 0) {
            if (!parse_cols(v, o->cols)) {
                fprintf(stderr, "marg-magfit: --cols needs three column numbers, e.g. 0,1,2\n");
                return -1;
            }
            i++;
        } else if (strcmp(a, "--skip") == 0) {
            if (!parse_ulong(v, 1000000000uL, &o->skip)) {
                fprintf(stderr, "marg-magfit: --skip needs a line count\n");
                return -1;
            }
            i++;
        } else if (strcmp(a, "--rows") == 0) {
            if (!parse_rows(v, o)) {
                fprintf(stderr, "marg-magfit: --rows needs A:B with A < B (or A: or :B)\n");
                return -1;
            }
            i++;
        } else if (strcmp(a, "--min-field") == 0 || strcmp(a, "--max-field") == 0) {
            if (!parse_double(v, &d) || d < 0.0 || d > 1e30) {
                fprintf(stderr, "marg-magfit: %s needs a non-negative number\n", a);
                return -1;
            }
            if (a[2] == 'm' && a[3] == 'i') {
                o->cfg.min_field = (float)d;
                min_set = true;
            } else {
                o->cfg.max_field = (float)d;
                max_set = true;
            }
            i++;
        } else if (strcmp(a, "--no-field-gate") == 0) {
            no_gate = true;
        } else if (strcmp(a, "--coverage") == 0 || strcmp(a, "--spread") == 0) {
            if (!parse_ulong(v, 100u, &u)) {
                fprintf(stderr, "marg-magfit: %s needs a percentage 0..100\n", a);
                return -1;
            }
            if (a[2] == 'c') {
                o->cfg.min_coverage_pct = (uint8_t)u;
            } else {
                o->cfg.min_spread_pct = (uint8_t)u;
            }
            i++;
        } else if (strcmp(a, "--max-residual") == 0) {
            if (!parse_double(v, &d) || !(d > 0.0) || d > 1000.0) {
                fprintf(stderr, "marg-magfit: --max-residual needs a percentage > 0\n");
                return -1;
            }
            o->cfg.max_residual_pct = (float)d;
            i++;
        } else if (strcmp(a, "--min-samples") == 0) {
            if (!parse_ulong(v, MAG_FIT_N_MAX, &u)) {
                fprintf(stderr, "marg-magfit: --min-samples needs a count up to %lu\n",
                        (unsigned long)MAG_FIT_N_MAX);
                return -1;
            }
            o->cfg.min_samples = (uint32_t)u;
            i++;
        } else if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr, "marg-magfit: unknown option %s\n", a);
            return -1;
        } else if (o->path != NULL) {
            fprintf(stderr, "marg-magfit: only one input file\n");
            return -1;
        } else {
            o->path = a;
        }
    }
    if (o->path == NULL) {
        fprintf(stderr, "marg-magfit: no input file\n");
        return -1;
    }
    if (no_gate && (min_set || max_set)) {
        fprintf(stderr, "marg-magfit: --no-field-gate excludes --min-field/--max-field\n");
        return -1;
    }
    o->cfg.field_gate = !no_gate;
    if (o->cfg.field_gate && !(o->cfg.min_field < o->cfg.max_field)) {
        fprintf(stderr, "marg-magfit: --min-field must be below --max-field\n");
        return -1;
    }
    return 0;
}

/* Read one line of any length into r->buf; false at end of file. */
static bool read_line(reader_t *r)
{
    size_t len = 0u;
    int c;
    bool any = false;
    while ((c = fgetc(r->fp)) != EOF) {
        any = true;
        if (c == '\n') {
            break;
        }
        if (len + 1u >= r->cap) {
            const size_t cap = r->cap ? 2u * r->cap : 256u;
            char *b = realloc(r->buf, cap);
            if (b == NULL) {
                fprintf(stderr, "marg-magfit: out of memory\n");
                exit(2);
            }
            r->buf = b;
            r->cap = cap;
        }
        r->buf[len++] = (char)c;
    }
    if (!any) {
        return false;
    }
    if (r->cap == 0u) {
        r->buf = malloc(1u);
        if (r->buf == NULL) {
            exit(2);
        }
        r->cap = 1u;
    }
    if (len > 0u && r->buf[len - 1u] == '\r') {
        len--;
    }
    r->buf[len] = '\0';
    r->line++;
    return true;
}

static bool is_blank(const char *s)
{
    for (; *s != '\0'; s++) {
        if (*s != ' ' && *s != '\t') {
            return false;
        }
    }
    return true;
}

/* Field number col of a comma-separated line as a finite number (spaces around allowed). */
static bool field_value(const char *line, unsigned col, double *out)
{
    const char *p = line;
    for (unsigned i = 0u; i < col; i++) {
        p = strchr(p, ',');
        if (p == NULL) {
            return false;
        }
        p++;
    }
    while (*p == ' ' || *p == '\t') {
        p++;
    }
    char *end;
    errno = 0;
    const double v = strtod(p, &end);
    if (end == p || errno == ERANGE || !isfinite(v)) {
        return false;
    }
    while (*end == ' ' || *end == '\t') {
        end++;
    }
    if (*end != ',' && *end != '\0') {
        return false;
    }
    *out = v;
    return true;
}

typedef void (*row_fn)(const double v[3], void *ctx);

/* Walk the data rows of the file; @return 0, or 2 after printing an error. */
static int for_each_row(const options_t *o, row_fn fn, void *ctx)
{
    reader_t r = { NULL, NULL, 0u, 0u };
    r.fp = fopen(o->path, "r");
    if (r.fp == NULL) {
        fprintf(stderr, "marg-magfit: cannot open %s: %s\n", o->path, strerror(errno));
        return 2;
    }
    unsigned long row = 0u;
    int rc = 0;
    while (read_line(&r)) {
        if (r.line <= o->skip || is_blank(r.buf)) {
            continue;
        }
        double v[3];
        for (int k = 0; k < 3; k++) {
            if (!field_value(r.buf, o->cols[k], &v[k])) {
                fprintf(stderr, "marg-magfit: %s:%lu: column %u is missing or not a number\n",
                        o->path, r.line, o->cols[k]);
                rc = 2;
                break;
            }
        }
        if (rc != 0) {
            break;
        }
        if (row >= o->row_first && (!o->has_row_last || row < o->row_last)) {
            fn(v, ctx);
        }
        row++;
    }
    if (rc == 0 && ferror(r.fp)) {
        fprintf(stderr, "marg-magfit: read error on %s\n", o->path);
        rc = 2;
    }
    fclose(r.fp);
    free(r.buf);
    return rc;
}

typedef struct {
    unsigned long n;
    double lo[3];
    double hi[3];
} range_t;

static void range_row(const double v[3], void *ctx)
{
    range_t *r = ctx;
    for (int k = 0; k < 3; k++) {
        if (r->n == 0u || v[k] < r->lo[k]) {
            r->lo[k] = v[k];
        }
        if (r->n == 0u || v[k] > r->hi[k]) {
            r->hi[k] = v[k];
        }
    }
    r->n++;
}

typedef struct {
    mag_fit_t fit;
    double mid[3];
    double unit;
    unsigned long dropped;
} feed_t;

static void feed_row(const double v[3], void *ctx)
{
    feed_t *f = ctx;
    int16_t m[3];
    for (int k = 0; k < 3; k++) {
        double c = round((v[k] - f->mid[k]) / f->unit);
        c = (c > 32767.0) ? 32767.0 : ((c < -32767.0) ? -32767.0 : c);
        m[k] = (int16_t)c;
    }
    if (!mag_fit_add(&f->fit, m)) {
        f->dropped++;
    }
}

static const char *reason_of(mag_fit_status_t st)
{
    switch (st) {
    case MAG_FIT_ERR_SAMPLES:
        return "samples";
    case MAG_FIT_ERR_COVERAGE:
        return "coverage";
    case MAG_FIT_ERR_ILL:
    case MAG_FIT_ERR_NOT_ELLIPSOID:
        return "fit";
    case MAG_FIT_ERR_RESIDUAL:
        return "residual";
    case MAG_FIT_ERR_FIELD:
        return "field";
    default:
        return "internal";
    }
}

int main(int argc, char **argv)
{
    options_t o;
    if (parse_args(argc, argv, &o) != 0) {
        fprintf(stderr, "run marg-magfit --help for the options\n");
        return 2;
    }
    range_t range;
    memset(&range, 0, sizeof range);
    int rc = for_each_row(&o, range_row, &range);
    if (rc != 0) {
        return rc;
    }
    static feed_t feed;
    mag_fit_init(&feed.fit);
    double span = 0.0;
    for (int k = 0; k < 3; k++) {
        feed.mid[k] = 0.5 * range.lo[k] + 0.5 * range.hi[k];
        span = fmax(span, range.hi[k] - range.lo[k]);
    }
    feed.unit = (span > 0.0 && isfinite(span)) ? span / COUNTS_RANGE : 1.0;
    if (range.n > 0u) {
        rc = for_each_row(&o, feed_row, &feed);
        if (rc != 0) {
            return rc;
        }
    }
    const double unit = feed.unit;
    o.cfg.field_scale = (float)unit;

    static mag_fit_solver_t sv;
    mag_fit_solve_begin(&sv, &feed.fit, &o.cfg);
    mag_fit_status_t st;
    do {
        st = mag_fit_solve_step(&sv);
    } while (st == MAG_FIT_BUSY);
    const mag_fit_result_t *fig = mag_fit_solve_figures(&sv);

    if (st != MAG_FIT_OK) {
        char detail[160];
        switch (st) {
        case MAG_FIT_ERR_SAMPLES:
            snprintf(detail, sizeof detail, "%lu samples, need %lu", (unsigned long)fig->n,
                     (unsigned long)o.cfg.min_samples);
            break;
        case MAG_FIT_ERR_COVERAGE:
            if (fig->coverage_pct < o.cfg.min_coverage_pct) {
                snprintf(detail, sizeof detail, "direction bins %u %% < %u %%",
                         fig->coverage_pct, o.cfg.min_coverage_pct);
            } else {
                snprintf(detail, sizeof detail,
                         "direction spread %u %% < %u %%: directions not covered evenly",
                         fig->spread_pct, o.cfg.min_spread_pct);
            }
            break;
        case MAG_FIT_ERR_ILL:
            snprintf(detail, sizeof detail, "ill-conditioned: the samples are degenerate");
            break;
        case MAG_FIT_ERR_NOT_ELLIPSOID:
            snprintf(detail, sizeof detail, "the fitted quadric is not an ellipsoid");
            break;
        case MAG_FIT_ERR_RESIDUAL:
            snprintf(detail, sizeof detail, "residual %.3g %% > %.3g %%",
                     (double)fig->residual_pct, (double)o.cfg.max_residual_pct);
            break;
        case MAG_FIT_ERR_FIELD:
            snprintf(detail, sizeof detail, "field %.6g outside %.6g..%.6g",
                     (double)fig->field * unit, (double)o.cfg.min_field,
                     (double)o.cfg.max_field);
            break;
        default:
            snprintf(detail, sizeof detail, "status %d", (int)st);
            break;
        }
        printf("{\"ok\":false,\"reason\":\"%s\",\"detail\":\"%s\",\"n\":%lu,"
               "\"dropped\":%lu,\"coverage_pct\":%u}\n", reason_of(st), detail,
               (unsigned long)fig->n, feed.dropped, fig->coverage_pct);
        return 1;
    }

    const mag_fit_result_t *r = mag_fit_solve_result(&sv);
    float off[3];
    float sc[3];
    const bool mm = mag_fit_minmax(&feed.fit, off, sc);
    printf("{\"ok\":true,\"n\":%lu,\"dropped\":%lu,\"scale\":%.9g,", (unsigned long)r->n,
           feed.dropped, unit);
    printf("\"centre\":[%.9g,%.9g,%.9g],", feed.mid[0] + unit * (double)r->centre[0],
           feed.mid[1] + unit * (double)r->centre[1], feed.mid[2] + unit * (double)r->centre[2]);
    printf("\"matrix\":[");
    for (int i = 0; i < 3; i++) {
        printf("[%.7g,%.7g,%.7g]%s", (double)r->w[i][0], (double)r->w[i][1],
               (double)r->w[i][2], (i < 2) ? "," : "");
    }
    printf("],\"field\":%.9g,\"residual_pct\":%.4g,\"coverage_pct\":%u,\"spread_pct\":%u,",
           unit * (double)r->field, (double)r->residual_pct, r->coverage_pct, r->spread_pct);
    if (mm) {
        printf("\"minmax\":{\"offset\":[%.9g,%.9g,%.9g],\"scale\":[%.7g,%.7g,%.7g]}}\n",
               feed.mid[0] + unit * (double)off[0], feed.mid[1] + unit * (double)off[1],
               feed.mid[2] + unit * (double)off[2], (double)sc[0], (double)sc[1],
               (double)sc[2]);
    } else {
        printf("\"minmax\":null}\n");
    }
    return 0;
}
