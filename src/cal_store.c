/**
 * @file cal_store.c
 * @brief Two-slot calibration record.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include "cal_store.h"
#include "crc16.h"

#define MAGIC0 0x4Du  /* 'M' */
#define MAGIC1 0x47u  /* 'G' */
#define OFF_VERSION 2u
#define OFF_SEQ 3u
#define OFF_VALUES 4u
#define N_VALUES 29u
#define OFF_FLAGS (OFF_VALUES + 4u * N_VALUES)   /* 120 */
#define OFF_CRC (OFF_FLAGS + 1u)                  /* 121 */

typedef cal_store_buf_t record_buf_t;

/* The record holds calib_t's 29 floats in declaration order, which is their order in memory:
 * the struct starts with them and has no padding between members of one type. Checked here at
 * compile time, on the host and on the AVR alike. */
typedef char calib_floats_first[(offsetof(calib_t, flags) == 4u * N_VALUES &&
                                  OFF_FLAGS == OFF_VALUES + offsetof(calib_t, flags) &&
                                  offsetof(calib_t, accel_offset_mps2) == 0u) ? 1 : -1];

void cal_store_encode(const calib_t *c, uint8_t seq, uint8_t rec[CAL_STORE_RECORD_LEN])
{
    rec[0] = MAGIC0;
    rec[1] = MAGIC1;
    rec[OFF_VERSION] = CAL_STORE_VERSION;
    rec[OFF_SEQ] = seq;
    /* IEEE-754 single, little-endian: the byte order of both the AVR and x86 hosts; flags
     * follows the floats in both (checked above) */
    memcpy(&rec[OFF_VALUES], c, 4u * N_VALUES + 1u);
    const uint16_t crc = crc16_ccitt(0xFFFFu, rec, OFF_CRC);
    rec[OFF_CRC] = (uint8_t)(crc & 0xFFu);
    rec[OFF_CRC + 1u] = (uint8_t)(crc >> 8);
}

/* The record's values as a calib_t, in place: they start at byte 4 and have calib_t's layout
 * up to and including flags (checked above); @p rec must be 4-byte aligned. */
static const calib_t *record_view(const uint8_t *rec)
{
    return (const calib_t *)(const void *)&rec[OFF_VALUES];
}

/* Magic, version, CRC and plausibility of a record, without copying it. */
static bool record_ok(const uint8_t *rec)
{
    if (rec[0] != MAGIC0 || rec[1] != MAGIC1 || rec[OFF_VERSION] != CAL_STORE_VERSION) {
        return false;
    }
    const uint16_t crc = crc16_ccitt(0xFFFFu, rec, OFF_CRC);
    if (crc != (uint16_t)(rec[OFF_CRC] | ((uint16_t)rec[OFF_CRC + 1u] << 8))) {
        return false;
    }
    return calib_is_plausible(record_view(rec));
}

static void record_copy(const uint8_t *rec, calib_t *out)
{
    memcpy(out, &rec[OFF_VALUES], 4u * N_VALUES + 1u); /* the floats, then flags */
}

bool cal_store_decode(const uint8_t rec[CAL_STORE_RECORD_LEN], calib_t *out, uint8_t *seq)
{
    /* a copy into an aligned buffer: the caller's may not be */
    record_buf_t buf;
    memcpy(buf.b, rec, CAL_STORE_RECORD_LEN);
    if (!record_ok(buf.b)) {
        return false;
    }
    record_copy(buf.b, out);
    *seq = buf.b[OFF_SEQ];
    return true;
}

/* Sequence numbers wrap: b is newer than a when it is ahead by 1..127. */
static bool seq_newer(uint8_t b, uint8_t a)
{
    const uint8_t d = (uint8_t)(b - a);
    return d != 0u && d < 128u;
}

/* What the two slots hold. Nothing is cached: the stack of a 2 KB part has no room for two
 * records, so a record is re-read when it is needed. */
typedef struct {
    bool blank[2];
    uint8_t seq[2];
    int8_t newest;  /* -1: none valid */
    bool same;      /* the newest record's values and flags are those of scan()'s @p c */
} scan_t;

/* Read both slots through @p buf (one record's room). With @p load, the newest valid record is
 * copied to @p c; without, s->same tells whether it holds @p c's values (then it is exactly
 * the record cal_store_encode() makes of @p c and its sequence number: magic, version and
 * CRC are checked, and the CRC follows from the rest). */
static NOINLINE void scan(const nvm_if_t *nvm, scan_t *s, record_buf_t *buf, calib_t *c,
                          bool load)
{
    s->newest = -1;
    for (uint8_t i = 0u; i < 2u; i++) {
        nvm->read(nvm->ctx, (uint16_t)(i * CAL_STORE_SLOT_SIZE), buf->b, CAL_STORE_RECORD_LEN);
        s->blank[i] = (buf->b[0] == 0xFFu);  /* erased, or a save that never finished */
        s->seq[i] = buf->b[OFF_SEQ];
        if (record_ok(buf->b) && (s->newest < 0 || seq_newer(s->seq[i], s->seq[s->newest]))) {
            s->newest = (int8_t)i;
            if (load) {
                record_copy(buf->b, c);
            } else {
                s->same = memcmp(&buf->b[OFF_VALUES], c, 4u * N_VALUES + 1u) == 0;
            }
        }
    }
}

cal_store_status_t cal_store_load(const nvm_if_t *nvm, calib_t *out)
{
    scan_t s;
    record_buf_t buf;
    scan(nvm, &s, &buf, out, true);
    if (s.newest >= 0) {
        return CAL_STORE_LOADED;
    }
    calib_identity(out);
    return (s.blank[0] && s.blank[1]) ? CAL_STORE_BLANK : CAL_STORE_INVALID;
}

status_t cal_store_save(const nvm_if_t *nvm, const calib_t *c)
{
    record_buf_t buf;
    return cal_store_save_with(nvm, c, &buf);
}

status_t cal_store_save_with(const nvm_if_t *nvm, const calib_t *c, cal_store_buf_t *scratch)
{
    if (!calib_is_plausible(c)) {
        return STATUS_ARG;
    }
    scan_t s;
    uint8_t *rec = scratch->b;
    scan(nvm, &s, scratch, (calib_t *)(uintptr_t)c, false);   /* (only read without load) */
    uint8_t seq = 0u;
    uint8_t target = 0u;
    if (s.newest >= 0) {
        if (s.same) {
            return STATUS_OK;  /* unchanged: no write at all */
        }
        seq = (uint8_t)(s.seq[s.newest] + 1u);
        target = (uint8_t)(1u - (uint8_t)s.newest);
    }
    cal_store_encode(c, seq, rec);
    const uint16_t base = (uint16_t)(target * CAL_STORE_SLOT_SIZE);
    static const uint8_t erased = 0xFFu;
    nvm->write(nvm->ctx, base, &erased, 1u);
    nvm->write(nvm->ctx, (uint16_t)(base + 1u), &rec[1], (uint16_t)(CAL_STORE_RECORD_LEN - 1u));
    nvm->write(nvm->ctx, base, rec, 1u);
    return STATUS_OK;
}
