/*
 * eeprom_store.c - EEPROM contents, write timing and power cuts (see eeprom_store.h).
 *
 * simavr 1.6 (simavr/sim/avr_eeprom.c) writes the cell when EEPE is written while EEMPE is
 * set, and clears EEPE at once; its handler is the only one on EECR, so it is wrapped here:
 * the wrapper sees EECR before and after, so it knows exactly which writes were byte writes.
 */
#include "eeprom_store.h"

#include <stdio.h>
#include <string.h>
#include <simavr/avr_eeprom.h>
#include <simavr/sim_cycle_timers.h>
#include <simavr/sim_io.h>
#include <simavr/sim_time.h>

#define REG_EECR   0x3Fu
#define EECR_EEPE  0x02u
#define EECR_EEMPE 0x04u
#define EEPROM_WRITE_US 3300u  /* ATmega328P DS: 3.3 ms per byte */

static void ee_complete(eeprom_store_t *e)
{
    e->write_busy = false;
    e->writes_done++;
    if (e->cut_countdown != 0) {
        e->cut_countdown--;
        if (e->cut_countdown == 0) {
            e->cut_now = true;
            if (e->event_flag != NULL) {
                *e->event_flag = 1;
            }
        }
    }
}

static avr_cycle_count_t ee_done_timer(struct avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)when;
    eeprom_store_t *e = param;
    avr->data[REG_EECR] &= (uint8_t)~EECR_EEPE;
    ee_complete(e);
    return 0;
}

static void ee_eecr_write(struct avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    eeprom_store_t *e = param;
    uint8_t before = avr->data[REG_EECR];
    if (e->eecr_orig != NULL) {
        e->eecr_orig(avr, addr, v, e->eecr_param);
    }
    if ((before & EECR_EEMPE) && (v & EECR_EEPE)) {
        if (e->write_busy) {
            ee_complete(e);  /* a firmware that does not wait: count both */
        }
        e->write_busy = true;
        avr_cycle_timer_register_usec(avr, EEPROM_WRITE_US, ee_done_timer, e);
    }
    if (e->write_busy) {
        avr->data[REG_EECR] |= EECR_EEPE;  /* still programming */
    }
}

int eeprom_store_init(eeprom_store_t *e, const char *path)
{
    memset(e, 0, sizeof(*e));  /* the caller sets event_flag afterwards */
    memset(e->bytes, 0xFF, sizeof(e->bytes));
    if (path == NULL || path[0] == '\0') {
        return 0;
    }
    snprintf(e->path, sizeof(e->path), "%s", path);
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        return 0;  /* a new board: blank */
    }
    size_t n = fread(e->bytes, 1, sizeof(e->bytes), f);
    (void)n;
    fclose(f);
    return 0;
}

void eeprom_store_attach(eeprom_store_t *e, struct avr_t *avr)
{
    e->avr = avr;
    e->write_busy = false;
    avr_eeprom_desc_t d = { .ee = e->bytes, .offset = 0, .size = EEPROM_SIZE };
    avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &d);  /* returns -1 even on success (SIMAVR.md) */
    avr_io_addr_t a = AVR_DATA_TO_IO(REG_EECR);
    e->eecr_orig = avr->io[a].w.c;
    e->eecr_param = avr->io[a].w.param;
    avr->io[a].w.c = ee_eecr_write;
    avr->io[a].w.param = e;
}

void eeprom_store_capture(eeprom_store_t *e)
{
    if (e->avr == NULL) {
        return;
    }
    avr_eeprom_desc_t d = { .ee = e->bytes, .offset = 0, .size = EEPROM_SIZE };
    avr_ioctl(e->avr, AVR_IOCTL_EEPROM_GET, &d);
}

void eeprom_store_mcu_reset(eeprom_store_t *e)
{
    if (e->write_busy) {
        ee_complete(e);
    }
}

int eeprom_store_save(const eeprom_store_t *e)
{
    if (e->path[0] == '\0') {
        return 0;
    }
    char tmp[1100];
    snprintf(tmp, sizeof(tmp), "%s.tmp", e->path);
    FILE *f = fopen(tmp, "wb");
    if (f == NULL) {
        return -1;
    }
    size_t n = fwrite(e->bytes, 1, sizeof(e->bytes), f);
    if (fclose(f) != 0 || n != sizeof(e->bytes) || rename(tmp, e->path) != 0) {
        remove(tmp);
        return -1;
    }
    return 0;
}

void eeprom_store_arm_cut(eeprom_store_t *e, uint32_t n)
{
    e->cut_countdown = n;
    e->cut_now = false;
}
