/**
 * @file cmd_parse.h
 * @brief Splitting a command line into lowercase words and strict number parsing.
 */
#ifndef CMD_PARSE_H
#define CMD_PARSE_H

#include <stdbool.h>
#include <stdint.h>

#define CMD_MAX_WORDS 8u

/**
 * @brief Split @p line in place at spaces into at most CMD_MAX_WORDS words, lowercased.
 * @return the number of words, or CMD_MAX_WORDS + 1 when there are more (caller refuses).
 */
uint8_t cmd_split(char *line, char *words[CMD_MAX_WORDS]);

/** @brief Whole-word decimal integer in [lo, hi]; nothing else accepted. */
bool cmd_parse_i32(const char *s, int32_t lo, int32_t hi, int32_t *out);

/**
 * @brief Whole-word decimal number ("-12", "3.25", "+.5"); no exponent, inf, nan, hex or junk.
 * @return false if it is not such a number or lies outside [lo, hi].
 */
bool cmd_parse_float(const char *s, float lo, float hi, float *out);

/** @brief True when the two NUL-terminated strings are equal; @p flash_word is in flash. */
bool cmd_word_is(const char *word, const char *flash_word);

#endif /* CMD_PARSE_H */
