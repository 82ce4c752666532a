/**
 * @file eeprom_store.h
 * @brief The board's 1 KB EEPROM across power cycles and runs, write timing, power cuts.
 *
 * - Contents start blank (0xFF) or from a file; the ELF's .eeprom section is ignored, as
 *   `make flash` ignores it (the HEX is made with -R .eeprom).
 * - Byte writes take 3.3 ms (ATmega328P DS table "EEPROM programming time"): EEPE stays set
 *   that long, as on silicon (simavr 1.6 clears it at once).
 * - A power cut can be armed to happen when the n-th byte write from now has completed.
 */
#ifndef EEPROM_STORE_H
#define EEPROM_STORE_H

#include <stdbool.h>
#include <stdint.h>
#include <simavr/sim_avr.h>

#define EEPROM_SIZE 1024u

typedef struct {
    uint8_t bytes[EEPROM_SIZE];
    char path[1024];             /**< "" = not kept in a file */
    uint64_t writes_done;        /**< completed byte writes since the first power-on */
    uint32_t cut_countdown;      /**< 0 = no cut armed */
    bool cut_now;                /**< the armed write has completed: power-cycle at once */
    bool write_busy;
    avr_io_write_t eecr_orig;    /* simavr's EECR write handler, wrapped */
    void *eecr_param;
    struct avr_t *avr;
    int *event_flag;             /**< set to 1 when a cut is due (the run loop stops) */
} eeprom_store_t;

/** @brief Blank, or loaded from @p path if that file exists (a short file is padded). */
int eeprom_store_init(eeprom_store_t *e, const char *path);

/** @brief Put the contents into a new avr_t and hook its EECR writes. */
void eeprom_store_attach(eeprom_store_t *e, struct avr_t *avr);

/** @brief Copy the avr's EEPROM back into the store (before a power cycle or exit). */
void eeprom_store_capture(eeprom_store_t *e);

/** @brief After an MCU reset: a write in progress completes (the cell was already written). */
void eeprom_store_mcu_reset(eeprom_store_t *e);

/** @brief Save to the file, if any. @return 0 or -1. */
int eeprom_store_save(const eeprom_store_t *e);

/** @brief Arm a power cut after @p n more completed byte writes (0 disarms). */
void eeprom_store_arm_cut(eeprom_store_t *e, uint32_t n);

#endif /* EEPROM_STORE_H */
