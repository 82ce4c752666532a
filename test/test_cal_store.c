/**
 * @file test_cal_store.c
 * @brief The EEPROM record: round trip, slots and sequence, wear, corruption, and a power cut at
 * every single byte of a save (exhaustive). Corrupt records at the application too: every
 * single-bit flip and random bytes give cal=invalid with the defaults in force and the same
 * (finite) angles as a blank EEPROM; a record with a good CRC but a value out of range or not
 * finite, or a singular or mirroring soft iron, is refused on load.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>
#include <stdlib.h>
#include "app.h"
#include "cal_store.h"
#include "crc16.h"
#include "term.h"
#include "unit.h"

typedef struct {
    uint8_t mem[1024];
    long budget;        /* bytes that may still be written; -1 = unlimited */
    long writes;        /* bytes actually changed */
} fake_nvm_t;

static void fn_read(void *ctx, uint16_t addr, void *dst, uint16_t len)
{
    fake_nvm_t *f = ctx;
    memcpy(dst, &f->mem[addr], len);
}

static void fn_write(void *ctx, uint16_t addr, const void *src, uint16_t len)
{
    fake_nvm_t *f = ctx;
    const uint8_t *s = src;
    for (uint16_t i = 0; i < len; i++) {
        if (f->mem[addr + i] == s[i]) {
            continue;  /* like nvm_update: unchanged bytes are not written */
        }
        if (f->budget == 0) {
            return;    /* the power is gone */
        }
        if (f->budget > 0) {
            f->budget--;
        }
        f->mem[addr + i] = s[i];
        f->writes++;
    }
}

static fake_nvm_t fake;
static nvm_if_t nvm = { fn_read, fn_write, &fake };

static void blank(void)
{
    memset(fake.mem, 0xFF, sizeof fake.mem);
    fake.budget = -1;
    fake.writes = 0;
}

static void sample_cal(calib_t *c, float k)
{
    calib_identity(c);
    for (int i = 0; i < 3; i++) {
        c->accel_offset_mps2[i] = 0.1f * k + (float)i * 0.01f;
        c->gyro_bias_dps[i] = -1.5f * k + (float)i;
        c->mag_offset_ut[i] = 20.0f * k - (float)i * 3.0f;
        c->accel_m[i][i] = 1.0f + 0.01f * k;
        c->mag_m[i][i] = 0.9f + 0.02f * (float)i;
    }
    c->accel_m[0][1] = c->accel_m[1][0] = 0.012f;
    c->mag_m[0][2] = c->mag_m[2][0] = -0.07f * k;
    c->mag_field_ut = 48.5f;
    c->decl_deg = 2.5f * k;
    c->flags = CALIB_HAS_GYRO | CALIB_HAS_ACCEL | CALIB_HAS_MAG;
}

static bool same(const calib_t *a, const calib_t *b)
{
    return memcmp(a, b, offsetof(calib_t, flags)) == 0 && a->flags == b->flags;
}

static void test_crc16_ccitt_check_value(void)
{
    CHECK_EQ_INT(crc16_ccitt(0xFFFFu, (const uint8_t *)"123456789", 9u), 0x29B1);
}

static void test_cal_store_blank_eeprom_is_none(void)
{
    calib_t c;
    blank();
    CHECK_EQ_INT(cal_store_load(&nvm, &c), CAL_STORE_BLANK);
    CHECK_EQ_INT(c.flags, 0);
    CHECK(c.accel_m[0][0] == 1.0f && c.mag_m[2][2] == 1.0f);
}

static void test_cal_store_round_trip_and_alternating_slots(void)
{
    calib_t a, b, got;
    blank();
    sample_cal(&a, 1.0f);
    sample_cal(&b, 2.0f);
    CHECK_EQ_INT(cal_store_save(&nvm, &a), STATUS_OK);
    CHECK_EQ_INT(cal_store_load(&nvm, &got), CAL_STORE_LOADED);
    CHECK(same(&got, &a));
    CHECK_EQ_INT(cal_store_save(&nvm, &b), STATUS_OK);
    CHECK_EQ_INT(cal_store_load(&nvm, &got), CAL_STORE_LOADED);
    CHECK(same(&got, &b));
    /* the two records sit in different slots */
    CHECK(fake.mem[0] == 'M' && fake.mem[128] == 'M');
    /* many saves: the sequence number wraps and the newest still wins */
    for (int i = 0; i < 600; i++) {
        sample_cal(&a, (float)(i % 7) * 0.1f + 0.05f);
        CHECK_EQ_INT(cal_store_save(&nvm, &a), STATUS_OK);
        CHECK_EQ_INT(cal_store_load(&nvm, &got), CAL_STORE_LOADED);
        if (!same(&got, &a)) {
            CHECK(same(&got, &a));
            break;
        }
    }
}

static void test_cal_store_unchanged_save_writes_nothing(void)
{
    calib_t a;
    blank();
    sample_cal(&a, 1.0f);
    CHECK_EQ_INT(cal_store_save(&nvm, &a), STATUS_OK);
    const long w = fake.writes;
    CHECK(w > 100);
    CHECK_EQ_INT(cal_store_save(&nvm, &a), STATUS_OK);
    CHECK_EQ_INT(fake.writes, w);
}

/* Cut the power after every possible number of written bytes of one save. */
static void cut_everywhere(const calib_t *old, bool had_old, const calib_t *next)
{
    uint8_t before[1024];
    calib_t got;
    memcpy(before, fake.mem, sizeof before);
    fake.budget = -1;
    fake.writes = 0;
    CHECK_EQ_INT(cal_store_save(&nvm, next), STATUS_OK);
    const long total = fake.writes;
    CHECK(total > 0);
    for (long cut = 0; cut <= total; cut++) {
        memcpy(fake.mem, before, sizeof before);
        fake.budget = cut;
        CHECK_EQ_INT(cal_store_save(&nvm, next), STATUS_OK);
        fake.budget = -1;
        const cal_store_status_t st = cal_store_load(&nvm, &got);
        bool ok;
        if (cut == total) {
            ok = st == CAL_STORE_LOADED && same(&got, next);
        } else if (had_old) {
            ok = st == CAL_STORE_LOADED && (same(&got, old) || same(&got, next));
        } else {
            ok = (st == CAL_STORE_BLANK) || (st == CAL_STORE_LOADED && same(&got, next));
        }
        if (!ok) {
            printf("  power cut after %ld of %ld bytes: status %d\n", cut, total, (int)st);
            CHECK(ok);
            return;
        }
    }
}

static void test_cal_store_power_cut_at_every_byte_keeps_old_or_new(void)
{
    calib_t a, b, c;
    sample_cal(&a, 1.0f);
    sample_cal(&b, 2.0f);
    sample_cal(&c, 3.0f);
    blank();
    cut_everywhere(NULL, false, &a);  /* first save ever */
    CHECK_EQ_INT(cal_store_save(&nvm, &a), STATUS_OK);
    cut_everywhere(&a, true, &b);     /* into the empty second slot */
    CHECK_EQ_INT(cal_store_save(&nvm, &b), STATUS_OK);
    cut_everywhere(&b, true, &c);     /* over the older record */
    CHECK_EQ_INT(cal_store_save(&nvm, &c), STATUS_OK);
    cut_everywhere(&c, true, &a);     /* and once more the other way */
}

static void test_cal_store_flipped_bytes_are_invalid_or_fall_back(void)
{
    calib_t a, b, got;
    blank();
    sample_cal(&a, 1.0f);
    CHECK_EQ_INT(cal_store_save(&nvm, &a), STATUS_OK);
    /* one record, any single bit flipped: invalid, defaults in force */
    for (int byte = 0; byte < (int)CAL_STORE_RECORD_LEN; byte++) {
        for (int bit = 0; bit < 8; bit++) {
            fake.mem[byte] ^= (uint8_t)(1u << bit);
            const cal_store_status_t st = cal_store_load(&nvm, &got);
            fake.mem[byte] ^= (uint8_t)(1u << bit);
            if (st != CAL_STORE_INVALID && !(byte < 2 && st == CAL_STORE_BLANK)) {
                printf("  flip byte %d bit %d: status %d\n", byte, bit, (int)st);
                CHECK(0);
                return;
            }
            CHECK_EQ_INT(got.flags, 0);
        }
    }
    /* two records: a damaged newest falls back to the older one */
    sample_cal(&b, 2.0f);
    CHECK_EQ_INT(cal_store_save(&nvm, &b), STATUS_OK);
    fake.mem[128 + 50] ^= 0x10u;
    CHECK_EQ_INT(cal_store_load(&nvm, &got), CAL_STORE_LOADED);
    CHECK(same(&got, &a));
}

static void test_cal_store_random_eeprom_is_invalid_never_nan(void)
{
    calib_t got;
    srand(5);
    for (int t = 0; t < 2000; t++) {
        for (int i = 0; i < 1024; i++) {
            fake.mem[i] = (uint8_t)rand();
        }
        if (t % 2 == 0) {
            fake.mem[0] = 'M';  /* make it look like a record */
            fake.mem[1] = 'G';
            fake.mem[2] = CAL_STORE_VERSION;
        }
        const cal_store_status_t st = cal_store_load(&nvm, &got);
        CHECK(st == CAL_STORE_INVALID);
        CHECK(calib_is_plausible(&got));
        if (st != CAL_STORE_INVALID) {
            break;
        }
    }
}

static void test_cal_store_refuses_out_of_range_values(void)
{
    calib_t a, got;
    uint8_t rec[CAL_STORE_RECORD_LEN];
    uint8_t seq;
    sample_cal(&a, 1.0f);
    a.mag_m[1][1] = 3.0f;  /* no real soft iron is like that */
    blank();
    CHECK_EQ_INT(cal_store_save(&nvm, &a), STATUS_ARG);
    CHECK_EQ_INT(fake.writes, 0);
    /* a well-formed record (good CRC) with an out-of-range value is refused on load */
    cal_store_encode(&a, 1u, rec);
    CHECK(!cal_store_decode(rec, &got, &seq));
    sample_cal(&a, 1.0f);
    a.gyro_bias_dps[2] = NAN;
    cal_store_encode(&a, 1u, rec);
    CHECK(!cal_store_decode(rec, &got, &seq));
    sample_cal(&a, 1.0f);
    a.decl_deg = 200.0f;
    cal_store_encode(&a, 1u, rec);
    CHECK(!cal_store_decode(rec, &got, &seq));
    sample_cal(&a, 1.0f);
    cal_store_encode(&a, 1u, rec);
    CHECK(cal_store_decode(rec, &got, &seq) && seq == 1u && same(&got, &a));
}

/* calib_is_plausible() against the float comparisons it replaces (limits in tenths, each
 * value v accepted when lo / 10 <= v <= hi / 10 as floats): at every limit, one float either
 * side of it, +-0, the infinities, NaNs and random bit patterns, in every slot of a record. */
static bool plausible_reference(const calib_t *c)
{
    static const struct { int n; int lo, hi; } r[] = {
        { 3, -50, 50 }, { 1, 5, 20 }, { 3, -5, 5 }, { 1, 5, 20 }, { 3, -5, 5 }, { 1, 5, 20 },
        { 3, -500, 500 }, { 3, -10000, 10000 },
        { 1, 5, 20 }, { 3, -5, 5 }, { 1, 5, 20 }, { 3, -5, 5 }, { 1, 5, 20 },
        { 1, 0, 2000 }, { 1, -1800, 1800 },
    };
    const float *v = c->accel_offset_mps2;
    for (size_t k = 0; k < sizeof r / sizeof r[0]; k++) {
        const float lo = (float)r[k].lo * 0.1f;
        const float hi = (float)r[k].hi * 0.1f;
        for (int i = 0; i < r[k].n; i++, v++) {
            if (!(*v >= lo && *v <= hi)) {
                return false;
            }
        }
    }
    /* and a soft iron of positive determinant (far from 0 for the probes here: one entry of
     * the identity changed) */
    double m[3][3];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            m[i][j] = (double)c->mag_m[i][j];
        }
    }
    const double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                       m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                       m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    return (c->flags & 0xF8u) == 0u && det > 0.0;
}

static float from_bits(uint32_t b)
{
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

static void test_calib_plausible_matches_float_comparisons(void)
{
    static const float limits[] = { 0.5f, 2.0f, 5.0f, 50.0f, 180.0f, 200.0f, 1000.0f, 0.0f };
    float probes[8 * 2 * 3 + 8];
    size_t np = 0;
    for (size_t i = 0; i < sizeof limits / sizeof limits[0]; i++) {
        for (int sg = 0; sg < 2; sg++) {
            const float x = sg ? -limits[i] : limits[i];
            probes[np++] = x;
            probes[np++] = nextafterf(x, INFINITY);
            probes[np++] = nextafterf(x, -INFINITY);
        }
    }
    probes[np++] = INFINITY;
    probes[np++] = -INFINITY;
    probes[np++] = NAN;
    probes[np++] = -NAN;
    probes[np++] = from_bits(0x7F800001u);
    probes[np++] = from_bits(0xFFFFFFFFu);
    probes[np++] = 1.0f;
    probes[np++] = -1.0f;
    calib_t c;
    long disagree = 0;
    for (int slot = 0; slot < 29; slot++) {
        for (size_t k = 0; k < np; k++) {
            calib_identity(&c);
            c.mag_field_ut = 40.0f;
            ((float *)(void *)&c)[slot] = probes[k];
            disagree += calib_is_plausible(&c) != plausible_reference(&c);
        }
    }
    srand(11);
    for (int t = 0; t < 200000; t++) {
        calib_identity(&c);
        c.mag_field_ut = 40.0f;
        uint32_t b = ((uint32_t)rand() << 16) ^ (uint32_t)rand();
        if (t % 4 == 0) {
            b &= 0xC0FFFFFFu;  /* exponents near 1 */
            b |= 0x3C000000u;
        }
        ((float *)(void *)&c)[t % 29] = from_bits(b);
        c.flags = (uint8_t)(t % 3 == 0 ? rand() : 7);
        disagree += calib_is_plausible(&c) != plausible_reference(&c);
    }
    CHECK_EQ_INT(disagree, 0);
}

/* ---------------------------------------------------------- the application over the store */

static mpu9250_t dev;
static app_t app;

/* app_init() over the fake EEPROM as it is: the @boot line into boot[] */
static void app_boot(char *boot, size_t n)
{
    memset(&dev, 0, sizeof dev);
    dev.imu = IMU_MPU9250;
    dev.has_mag = true;
    dev.asa[0] = dev.asa[1] = dev.asa[2] = 128u;
    dev.cfg = MPU9250_CONFIG_DEFAULT;
    term_init(unit_sink);
    unit_out_clear();
    fake.budget = -1;
    app_init(&app, &dev, &nvm);
    app_report_boot(&app, "power");
    snprintf(boot, n, "%s", unit_out);
    unit_out_clear();
}

/* The records the board prints for a still, tilted pose: angles and sensors, one each. */
static void app_records(char *rec, size_t n)
{
    /* chip frame counts (+-4 g, +-1000 dps, ASA 128): about 20 deg of roll, 10 of pitch, the
     * field 30 deg off north */
    const mpu9250_raw_t r = { true, { 1423, -2744, 7561 }, 0, { 3, -2, 1 }, { -167, 289, 300 },
                              true, false };
    uint32_t t = 0u;
    unit_out_clear();
    for (int s = 0; s < 250; s++) {   /* records at 0, 100 and 200 ms: the fused angles too */
        app_on_sample(&app, &r, t);
        if (s % 10 == 9) {
            app_tick(&app, t);
        }
        t++;
    }
    app_run_line(&app, (char[]){ "stream sensors" });
    for (int s = 0; s < 40; s++) {
        app_on_sample(&app, &r, t);
        if (s % 10 == 9) {
            app_tick(&app, t + 1000u);
        }
        t++;
    }
    snprintf(rec, n, "%s", unit_out);
    unit_out_clear();
}

/* Every number in the records is finite (term_fixed() prints "nan", and an infinity as its
 * clamp 10000000.00) */
static bool records_finite(const char *rec)
{
    if (strstr(rec, "nan") != NULL || strstr(rec, "roll:") == NULL ||
        strstr(rec, "acc_roll:") == NULL) {
        return false;
    }
    for (const char *p = strchr(rec, ':'); p != NULL; p = strchr(p + 1, ':')) {
        const double v = strtod(p + 1, NULL);
        if (!isfinite(v) || fabs(v) >= 1.0e6) {
            return false;
        }
    }
    return true;
}

/* What a blank EEPROM gives: the defaults' @boot line and records */
static char boot_blank[256];
static char rec_blank[2048];

static void reference_blank(void)
{
    memcpy(boot_blank, "", 1);
    blank();
    app_boot(boot_blank, sizeof boot_blank);
    app_records(rec_blank, sizeof rec_blank);
}

/* The application over what the fake EEPROM holds now: cal=invalid, the identity calibration
 * (declination 0) in force, the same records as a blank EEPROM gives (so finite). */
static bool app_sees_invalid(void)
{
    char boot[256];
    char rec[2048];
    calib_t id;
    calib_identity(&id);
    app_boot(boot, sizeof boot);
    const bool invalid = strstr(boot, " cal=invalid ") != NULL && app.cal == CAL_INVALID;
    const bool defaults = memcmp(&app.calib, &id, offsetof(calib_t, flags)) == 0 &&
                          app.calib.flags == 0u;
    app_records(rec, sizeof rec);
    const bool same = strcmp(rec, rec_blank) == 0 && records_finite(rec);
    if (!(invalid && defaults && same)) {
        printf("    boot: %s    records: %s", boot, rec);
    }
    return invalid && defaults && same;
}

static void test_cal_store_app_every_bit_flip_is_invalid_with_defaults_and_finite_angles(void)
{
    calib_t a;
    reference_blank();
    CHECK(strstr(boot_blank, " cal=none ") != NULL);
    CHECK(records_finite(rec_blank));
    blank();
    sample_cal(&a, 1.0f);
    CHECK_EQ_INT(cal_store_save(&nvm, &a), STATUS_OK);
    {
        /* the record itself is in force: other records than the defaults' */
        char boot[256];
        char rec[2048];
        app_boot(boot, sizeof boot);
        app_records(rec, sizeof rec);
        CHECK(strstr(boot, " cal=loaded ") != NULL);
        CHECK(records_finite(rec) && strcmp(rec, rec_blank) != 0);
    }
    long bad = 0;
    for (int byte = 0; byte < (int)CAL_STORE_RECORD_LEN; byte++) {
        for (int bit = 0; bit < 8; bit++) {
            fake.mem[byte] ^= (uint8_t)(1u << bit);
            if (!app_sees_invalid()) {
                if (bad++ < 3) {
                    printf("  flip byte %d bit %d\n", byte, bit);
                }
            }
            fake.mem[byte] ^= (uint8_t)(1u << bit);
        }
    }
    CHECK_EQ_INT(bad, 0);
}

static uint32_t lcg_state;

static uint32_t lcg(void)
{
    lcg_state = lcg_state * 1664525u + 1013904223u;
    return lcg_state >> 8;
}

static void test_cal_store_app_random_bytes_are_invalid_with_defaults(void)
{
    reference_blank();
    lcg_state = 77u;
    long bad = 0;
    for (int t = 0; t < 600; t++) {
        for (int i = 0; i < 1024; i++) {
            fake.mem[i] = (uint8_t)lcg();
        }
        if (t % 3 != 0) {
            /* a slot that looks like a record: magic and version, in one slot or both */
            for (int slot = 0; slot < ((t % 3 == 2) ? 2 : 1); slot++) {
                uint8_t *r = &fake.mem[slot * CAL_STORE_SLOT_SIZE];
                r[0] = 'M';
                r[1] = 'G';
                r[2] = CAL_STORE_VERSION;
                if (t % 2 == 0) {
                    /* and even a good CRC: random values are refused all the same */
                    const uint16_t crc = crc16_ccitt(0xFFFFu, r, CAL_STORE_RECORD_LEN - 2u);
                    r[CAL_STORE_RECORD_LEN - 2u] = (uint8_t)(crc & 0xFFu);
                    r[CAL_STORE_RECORD_LEN - 1u] = (uint8_t)(crc >> 8);
                }
            }
        }
        if (!app_sees_invalid()) {
            if (bad++ < 3) {
                printf("  random EEPROM %d\n", t);
            }
        }
    }
    CHECK_EQ_INT(bad, 0);
}

/* A record of @p c with a good CRC in slot 0, the other slot blank or holding @p older. */
static void store_raw(const calib_t *c, const calib_t *older)
{
    uint8_t rec[CAL_STORE_RECORD_LEN];
    blank();
    cal_store_encode(c, 5u, rec);
    memcpy(&fake.mem[0], rec, sizeof rec);
    if (older != NULL) {
        cal_store_encode(older, 4u, rec);
        memcpy(&fake.mem[CAL_STORE_SLOT_SIZE], rec, sizeof rec);
    }
}

/* @p c (whose CRC is good) is refused on load: invalid alone, the older record when there is
 * one; at the application cal=invalid with the defaults; and a save of it is refused. */
static bool refused(const calib_t *c, const calib_t *older)
{
    calib_t got;
    uint8_t rec[CAL_STORE_RECORD_LEN];
    uint8_t seq;
    cal_store_encode(c, 5u, rec);
    bool ok = !cal_store_decode(rec, &got, &seq);
    store_raw(c, NULL);
    ok = ok && cal_store_load(&nvm, &got) == CAL_STORE_INVALID && app_sees_invalid();
    store_raw(c, older);
    ok = ok && cal_store_load(&nvm, &got) == CAL_STORE_LOADED && same(&got, older);
    blank();
    ok = ok && cal_store_save(&nvm, c) == STATUS_ARG && fake.writes == 0;
    return ok;
}

static void test_cal_store_good_crc_out_of_range_or_not_finite_is_refused(void)
{
    /* each float's range, in record order (calib.h): what lies outside is refused */
    static const struct { int n; float lo, hi; } r[] = {
        { 3, -5.0f, 5.0f }, { 1, 0.5f, 2.0f }, { 3, -0.5f, 0.5f }, { 1, 0.5f, 2.0f },
        { 3, -0.5f, 0.5f }, { 1, 0.5f, 2.0f }, { 3, -50.0f, 50.0f }, { 3, -1000.0f, 1000.0f },
        { 1, 0.5f, 2.0f }, { 3, -0.5f, 0.5f }, { 1, 0.5f, 2.0f }, { 3, -0.5f, 0.5f },
        { 1, 0.5f, 2.0f }, { 1, 0.0f, 200.0f }, { 1, -180.0f, 180.0f },
    };
    calib_t good;
    calib_t older;
    sample_cal(&good, 1.0f);
    sample_cal(&older, 2.0f);
    reference_blank();
    int slot = 0;
    long bad = 0;
    long cases = 0;
    for (size_t k = 0; k < sizeof r / sizeof r[0]; k++) {
        for (int i = 0; i < r[k].n; i++, slot++) {
            /* NaNs, infinities, just outside each limit, absurd values (a scale of 0, -1,
             * 100; offsets beyond any sensor's range) */
            const float probes[] = { NAN, -NAN, INFINITY, -INFINITY,
                                     nextafterf(r[k].lo, -INFINITY),
                                     nextafterf(r[k].hi, INFINITY), -1.0e30f, 1.0e30f,
                                     FLT_MAX, -FLT_MAX, r[k].lo - 1.0f, r[k].hi * 2.0f + 1.0f };
            for (size_t p = 0; p < sizeof probes / sizeof probes[0]; p++) {
                calib_t c = good;
                ((float *)(void *)&c)[slot] = probes[p];
                cases++;
                if (!refused(&c, &older)) {
                    if (bad++ < 4) {
                        printf("  float %d = %g was not refused\n", slot, (double)probes[p]);
                    }
                }
            }
            /* the limits themselves are accepted (the ranges are closed) */
            for (int side = 0; side < 2; side++) {
                calib_t c = good;
                ((float *)(void *)&c)[slot] = side ? r[k].hi : r[k].lo;
                store_raw(&c, NULL);
                calib_t got;
                if (cal_store_load(&nvm, &got) != CAL_STORE_LOADED) {
                    if (bad++ < 4) {
                        printf("  float %d at its limit was refused\n", slot);
                    }
                }
            }
        }
    }
    CHECK_EQ_INT(slot, 29);
    /* flags other than the three sensors' */
    for (int f = 3; f < 8; f++) {
        calib_t c = good;
        c.flags = (uint8_t)(c.flags | (1u << f));
        cases++;
        bad += !refused(&c, &older);
    }
    printf("# %ld out-of-range records refused\n", cases);
    CHECK_EQ_INT(bad, 0);
}

static void test_cal_store_singular_or_mirroring_soft_iron_is_refused(void)
{
    /* each entry in its range (diagonal 0.5..2, off-diagonal +-0.5), but det <= 0: singular
     * (all 0.5; two equal rows), mirroring (det -0.5, -0.25); and the zero and negative
     * definite matrices, refused by their diagonals already */
    static const float bad_m[][3][3] = {
        { { 0.5f, 0.5f, 0.5f }, { 0.5f, 0.5f, 0.5f }, { 0.5f, 0.5f, 0.5f } },
        { { 0.5f, 0.5f, 0.0f }, { 0.5f, 0.5f, 0.0f }, { 0.0f, 0.0f, 1.0f } },
        { { 0.5f, 0.5f, 0.5f }, { 0.5f, 0.5f, -0.5f }, { 0.5f, -0.5f, 0.5f } },
        { { 0.5f, 0.5f, 0.0f }, { 0.5f, 0.5f, 0.5f }, { 0.0f, 0.5f, 0.5f } },
        { { 0.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 0.0f }, { 0.0f, 0.0f, 0.0f } },
        { { -1.0f, 0.0f, 0.0f }, { 0.0f, -1.0f, 0.0f }, { 0.0f, 0.0f, -1.0f } },
    };
    /* positive definite (or at least det > 0) soft irons near those limits are accepted */
    static const float good_m[][3][3] = {
        { { 0.6f, 0.3f, 0.2f }, { 0.3f, 0.6f, 0.1f }, { 0.2f, 0.1f, 0.6f } },
        { { 0.5f, 0.49f, 0.0f }, { 0.49f, 0.5f, 0.0f }, { 0.0f, 0.0f, 1.0f } },
        { { 0.5f, 0.5f, 0.0f }, { -0.5f, 0.5f, 0.0f }, { 0.0f, 0.0f, 1.0f } },
        { { 2.0f, 0.5f, -0.5f }, { 0.5f, 2.0f, 0.5f }, { -0.5f, 0.5f, 2.0f } },
    };
    calib_t older;
    sample_cal(&older, 2.0f);
    reference_blank();
    for (size_t i = 0; i < sizeof bad_m / sizeof bad_m[0]; i++) {
        calib_t c;
        sample_cal(&c, 1.0f);
        memcpy(c.mag_m, bad_m[i], sizeof c.mag_m);
        if (!refused(&c, &older)) {
            printf("  singular or mirroring soft iron %u accepted\n", (unsigned)i);
            CHECK(0);
        }
    }
    for (size_t i = 0; i < sizeof good_m / sizeof good_m[0]; i++) {
        calib_t c;
        calib_t got;
        sample_cal(&c, 1.0f);
        memcpy(c.mag_m, good_m[i], sizeof c.mag_m);
        CHECK(calib_is_plausible(&c));
        store_raw(&c, NULL);
        CHECK_EQ_INT(cal_store_load(&nvm, &got), CAL_STORE_LOADED);
    }
    /* typed in row by row, the row that makes the matrix singular is refused, and the
     * calibration in force stays */
    blank();
    char boot[256];
    app_boot(boot, sizeof boot);
    app_run_line(&app, (char[]){ "cal mag set row1 0.5 0.5 0" });
    CHECK(strstr(unit_out, "= cal mag row1 0.5000,0.5000,0.0000") != NULL);
    unit_out_clear();
    app_run_line(&app, (char[]){ "cal mag set row2 0.5 0.5 0" });
    CHECK_STR(unit_out, "! bad-argument implausible value: not stored\r\n");
    CHECK(app.calib.mag_m[1][0] == 0.0f && app.calib.mag_m[1][1] == 1.0f);
}

int main(void)
{
    RUN(test_crc16_ccitt_check_value);
    RUN(test_cal_store_blank_eeprom_is_none);
    RUN(test_cal_store_round_trip_and_alternating_slots);
    RUN(test_cal_store_unchanged_save_writes_nothing);
    RUN(test_cal_store_power_cut_at_every_byte_keeps_old_or_new);
    RUN(test_cal_store_flipped_bytes_are_invalid_or_fall_back);
    RUN(test_cal_store_random_eeprom_is_invalid_never_nan);
    RUN(test_cal_store_refuses_out_of_range_values);
    RUN(test_calib_plausible_matches_float_comparisons);
    RUN(test_cal_store_app_every_bit_flip_is_invalid_with_defaults_and_finite_angles);
    RUN(test_cal_store_app_random_bytes_are_invalid_with_defaults);
    RUN(test_cal_store_good_crc_out_of_range_or_not_finite_is_refused);
    RUN(test_cal_store_singular_or_mirroring_soft_iron_is_refused);
    return unit_summary();
}
