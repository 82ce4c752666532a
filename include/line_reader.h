/**
 * @file line_reader.h
 * @brief Assembles serial bytes into command lines (PROTOCOL.md "Link"): a line ends at \r, \n
 * or \r\n; at most 63 characters; a longer line is discarded whole and reported once.
 */
#ifndef LINE_READER_H
#define LINE_READER_H

#include <stdbool.h>
#include <stdint.h>

#define LINE_READER_MAX 63u

typedef struct {
    /* the bytes before the buffer: within the 0..63 displacement of an ldd/std from the
     * struct's address (line_reader.c) */
    uint8_t len;
    bool too_long;   /**< the current line passed the limit: swallow until its end */
    bool after_cr;   /**< the previous byte was \r: a \n now ends nothing */
    bool untyped;    /**< the current line holds a byte no keyboard types (a control byte
                          other than TAB, CR and LF, or one above 0x7E), kept or not */
    char buf[LINE_READER_MAX + 1u];
} line_reader_t;

typedef enum {
    LINE_NONE = 0,   /**< nothing complete yet */
    LINE_READY,      /**< buf holds a NUL-terminated line (may be blank) */
    LINE_TOO_LONG    /**< a line over the limit just ended; nothing of it is kept */
} line_event_t;

void line_reader_init(line_reader_t *lr);

/** @brief Feed one received byte. */
line_event_t line_reader_feed(line_reader_t *lr, uint8_t byte);

#endif /* LINE_READER_H */
