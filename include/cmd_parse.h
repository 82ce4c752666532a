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

/** @brief Whole-word decimal integer in [lo, hi], a range within 0..255 (rate's): an optional
 *  sign and 1 to 9 digits, nothing else accepted (16-bit arithmetic: the value stops growing
 *  once it is past hi). */
bool cmd_parse_u8(const char *s, uint8_t lo, uint8_t hi, uint8_t *out);

/**
 * @brief Whole-word decimal number ("-12", "3.25", "+.5"); no exponent, inf, nan, hex or junk.
 * @param limit the largest magnitude accepted (positive, finite)
 * @return false if it is not such a number or lies outside [-limit, limit].
 */
bool cmd_parse_float(const char *s, float limit, float *out);

/**
 * @brief The index of @p word in a flash list of words (each NUL-terminated, the list ended by
 * an empty word); the number of words in the list when it is none of them.
 */
uint8_t cmd_word_index(const char *list_P, const char *word);

/** @brief The word @p n (from 0) of a flash list of NUL-terminated words; also the lists of
 *  names the firmware prints. */
const char *cmd_list_word_P(const char *list_P, uint8_t n);

#endif /* CMD_PARSE_H */
