/**
 * @file line_reader.c
 * @brief Line assembly with a hard length limit.
 */
#include "line_reader.h"
#include "status.h"

void line_reader_init(line_reader_t *lr)
{
    lr->len = 0u;
    lr->too_long = false;
    lr->after_cr = false;
    lr->untyped = false;
    lr->buf[0] = '\0';
}

line_event_t line_reader_feed(line_reader_t *lr, uint8_t byte)
{
    OPAQUE(lr);
    const bool was_cr = lr->after_cr;
    lr->after_cr = (byte == '\r');
    if (byte == '\r' || byte == '\n') {
        if (byte == '\n' && was_cr) {
            return LINE_NONE;  /* the \n of a \r\n pair */
        }
        /* a line over the limit has kept nothing: len is 0 while too_long is set */
        const bool too_long = lr->too_long;
        lr->buf[lr->len] = '\0';
        lr->len = 0u;
        lr->too_long = false;
        lr->untyped = false;
        return too_long ? LINE_TOO_LONG : LINE_READY;
    }
    /* Tabs count as spaces; other control bytes and non-ASCII become '?', so a line holding
     * them can never match a command (and a NUL can never cut a line short). They also mark
     * the line as not typed, also past the limit (app_tick() ends such a line on silence). */
    if (byte == '\t') {
        byte = ' ';
    } else if (byte < 0x20u || byte > 0x7Eu) {
        byte = '?';
        lr->untyped = true;
    }
    if (lr->too_long) {
        return LINE_NONE;
    }
    const uint8_t len = lr->len;
    if (len >= LINE_READER_MAX) {
        lr->too_long = true;
        lr->len = 0u;
        return LINE_NONE;
    }
    lr->buf[len] = (char)byte;
    lr->len = (uint8_t)(len + 1u);
    return LINE_NONE;
}
