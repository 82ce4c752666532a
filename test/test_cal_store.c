/**
 * @file test_cal_store.c
 * @brief The EEPROM record: round trip, slots and sequence, wear, corruption, and a power cut at
 * every single byte of a save (exhaustive).
 */
#include <math.h>
#include <stddef.h>
#include <string.h>
#include <stdlib.h>
#include "cal_store.h"
#include "crc16.h"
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
    return (c->flags & 0xF8u) == 0u;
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
    return unit_summary();
}
