/**
 * @file cal_store.h
 * @brief The calibration record in EEPROM: magic, version, sequence number, values, CRC-16, in
 * two slots. A save goes to the slot that does not hold the newest record and is made so that a
 * power cut at any byte leaves either the old or the new record valid, never garbage:
 *   1. the first magic byte of the target slot is erased (0xFF: the slot reads as blank from
 *      then on, as an erased EEPROM does),
 *   2. the rest (second magic byte, version, sequence, values, CRC) is written,
 *   3. the first magic byte is written last: only a complete slot can carry it.
 */
#ifndef CAL_STORE_H
#define CAL_STORE_H

#include <stdbool.h>
#include <stdint.h>
#include "calib.h"
#include "status.h"

#define CAL_STORE_SLOT_SIZE 128u   /**< slots at 0 and 128 */
#define CAL_STORE_RECORD_LEN 123u  /**< bytes used in a slot */
#define CAL_STORE_VERSION 1u

/** Non-volatile memory as the store sees it (EEPROM on the board, an array in tests). */
typedef struct {
    void (*read)(void *ctx, uint16_t addr, void *dst, uint16_t len);
    /** Write; implementations skip bytes that already hold the value (wear). */
    void (*write)(void *ctx, uint16_t addr, const void *src, uint16_t len);
    void *ctx;
} nvm_if_t;

typedef enum {
    CAL_STORE_BLANK = 0,   /**< nothing ever stored (erased EEPROM reads 0xFF) */
    CAL_STORE_LOADED,      /**< a valid record was found */
    CAL_STORE_INVALID      /**< something is stored but no slot passes its checks */
} cal_store_status_t;

/**
 * @brief Load the newest valid record into @p out; otherwise @p out = identity.
 * A record is valid when magic, version and CRC match and calib_is_plausible() holds.
 */
cal_store_status_t cal_store_load(const nvm_if_t *nvm, calib_t *out);

/** Room for one record, aligned so that its values can be read in place. */
typedef union {
    uint8_t b[CAL_STORE_RECORD_LEN + 1u];
    float align;
} cal_store_buf_t;

/**
 * @brief Store @p c as the newest record (nothing is written if it equals the newest one).
 * @return STATUS_OK, or STATUS_ARG when @p c is not plausible (nothing written).
 */
status_t cal_store_save(const nvm_if_t *nvm, const calib_t *c) WARN_UNUSED;

/**
 * @brief cal_store_save() working in the caller's @p scratch instead of the stack (the
 * firmware lends it memory that is idle at that moment: its stack has no 124 bytes to spare
 * on the deepest path).
 */
status_t cal_store_save_with(const nvm_if_t *nvm, const calib_t *c, cal_store_buf_t *scratch)
    WARN_UNUSED;

/** @brief Encode a record (pure; for tests and tools). */
void cal_store_encode(const calib_t *c, uint8_t seq, uint8_t rec[CAL_STORE_RECORD_LEN]);

/** @brief Decode and check a record (pure). @return true if valid. */
bool cal_store_decode(const uint8_t rec[CAL_STORE_RECORD_LEN], calib_t *out, uint8_t *seq);

#endif /* CAL_STORE_H */
