/**
 * @file fault.c
 * @brief The @fault events: one reason per device, reported once, ended by its detector.
 */
#include "fault.h"

#include "cmd_parse.h"
#include "pgm.h"
#include "term.h"

/* In the order of fault_dev_t and fault_reason_t (from FAULT_SDA_LOW on). */
const char FAULT_DEVICE_NAMES[] PROGMEM = "i2c\0imu\0mag\0oled";
static const char REASONS[] PROGMEM =
    "sda-low\0no-answer\0stopped\0stuck\0saturated\0overflow";

static void head(fault_dev_t dev, const char *word_P)
{
    term_puts_P(PSTR("@fault "));
    term_puts_P(word_P);
    term_puts_P(cmd_list_word_P(FAULT_DEVICE_NAMES, (uint8_t)dev));
}

void fault_raise(fault_t *f, fault_dev_t dev, fault_reason_t reason)
{
    if (f->reason[dev] != FAULT_NONE) {
        return;
    }
    f->reason[dev] = (uint8_t)reason;
    head(dev, PSTR(""));
    term_putc(' ');
    term_puts_P(cmd_list_word_P(REASONS, (uint8_t)(reason - FAULT_SDA_LOW)));
    term_eol();
}

void fault_end(fault_t *f, fault_dev_t dev, fault_reason_t reason)
{
    const uint8_t now = f->reason[dev];
    if (now == FAULT_NONE || (reason != FAULT_NONE && now != (uint8_t)reason)) {
        return;
    }
    f->reason[dev] = FAULT_NONE;
    head(dev, PSTR("clear "));
    term_eol();
}

const char *fault_first_P(const fault_t *f)
{
    for (uint8_t d = 0u; d < FAULT_DEVICES; d++) {
        if (f->reason[d] != FAULT_NONE) {
            return cmd_list_word_P(FAULT_DEVICE_NAMES, d);
        }
    }
    return 0;
}
