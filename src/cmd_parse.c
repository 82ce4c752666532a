/**
 * @file cmd_parse.c
 * @brief Tokeniser and number parsers: the only code that reads what a user typed, so it
 * accepts exactly the documented forms and nothing else.
 */
#include "cmd_parse.h"
#include "pgm.h"
#include "status.h"

uint8_t cmd_split(char *line, char *words[CMD_MAX_WORDS])
{
    uint8_t n = 0u;
    char *p = line;
    for (;;) {
        while (*p == ' ') {
            p++;
        }
        if (*p == '\0') {
            break;
        }
        if (n == CMD_MAX_WORDS) {
            return CMD_MAX_WORDS + 1u;
        }
        words[n++] = p;
        while (*p != '\0' && *p != ' ') {
            if (*p >= 'A' && *p <= 'Z') {
                *p = (char)(*p - 'A' + 'a');
            }
            p++;
        }
        if (*p == ' ') {
            *p++ = '\0';
        }
    }
    return n;
}

bool cmd_parse_u8(const char *s, uint8_t lo, uint8_t hi, uint8_t *out)
{
    const bool neg = (*s == '-');
    /* exact while it is at most hi; past hi it grows no more (the word is refused either way),
     * so 16 bits hold it: at most 255 * 10 + 9 */
    uint16_t v = 0u;
    uint8_t digits = 0u;
    if (neg || *s == '+') {
        s++;
    }
    for (; *s != '\0'; s++) {
        const uint8_t d = (uint8_t)(*s - '0');   /* not a digit: above 9 */
        if (d > 9u || digits >= 9u) {
            return false;
        }
        if (v <= hi) {
            v = (uint16_t)(v * 10u + d);
        }
        digits++;
    }
    /* a sign on anything but zero: below 0, below lo */
    if (digits == 0u || (neg && v != 0u) || v < lo || v > hi) {
        return false;
    }
    *out = (uint8_t)v;
    return true;
}

bool cmd_parse_float(const char *s, float limit, float *out)
{
    /* sign, digits, optional point and digits: at most 9 significant digits are kept, so the
     * mantissa fits an int32 and the value is one multiplication by a power of ten */
    const bool neg = (*s == '-');
    if (neg || *s == '+') {
        s++;
    }
    int32_t mant = 0;
    int8_t exp10 = 0;
    uint8_t digits = 0u;
    bool point = false;
    for (; *s != '\0'; s++) {
        if (*s == '.' && !point) {
            point = true;
            continue;
        }
        const uint8_t d = (uint8_t)(*s - '0');
        if (d > 9u) {
            return false;  /* exponents, hex, inf, nan, junk: not an argument of ours */
        }
        digits++;
        if (mant < 100000000) {
            mant = mant * 10 + (int32_t)d;
            exp10 = (int8_t)(exp10 - (point ? 1 : 0));
        } else if (!point) {
            if (exp10 >= 30) {
                return false;
            }
            exp10++;
        }
    }
    if (digits == 0u) {
        return false;
    }
    /* one loop for both directions: the same multiplications, in the same order */
    float v = (float)mant;
    const float step = (exp10 > 0) ? 10.0f : 0.1f;
    for (uint8_t n = (uint8_t)((exp10 > 0) ? exp10 : -exp10); n != 0u; n--) {
        v *= step;
    }
    /* |v| <= limit, on the bits: v is not negative yet and never NaN (an overflow is infinity,
     * above every finite limit), and non-negative floats order as their bits do */
    union {
        float f;
        uint32_t u;
    } b, lim;
    b.f = v;
    lim.f = limit;
    if (b.u > lim.u) {
        return false;
    }
    *out = neg ? -v : v;
    return true;
}

uint8_t cmd_word_index(const char *list_P, const char *word)
{
    uint8_t i = 0u;
    while (PGM_READ_U8(list_P) != 0u) {
        /* compare up to the first difference; both at their end: this is the word */
        const char *w = word;
        char c;
        while ((c = (char)PGM_READ_U8(list_P++)) == *w && c != '\0') {
            w++;
        }
        if (c == *w) {
            return i;
        }
        /* else on to the next word of the list */
        while (c != '\0') {
            c = (char)PGM_READ_U8(list_P++);
        }
        i++;
    }
    return i;
}

const char *cmd_list_word_P(const char *list_P, uint8_t n)
{
    while (n > 0u) {
        while (PGM_READ_U8(list_P) != 0u) {
            list_P++;
        }
        list_P++;
        n--;
    }
    return list_P;
}
