/**
 * @file unit.c
 * @brief The host test framework's runner.
 */
#include "unit.h"

int unit_failed_checks;
static int current_failed;
static int tests_passed;
static int tests_failed;
static const char *current_name;

void unit_fail(const char *file, int line, const char *what)
{
    unit_failed_checks++;
    current_failed++;
    printf("  %s:%d: check failed: %s\n", file, line, what);
}

void unit_run(const char *name, void (*fn)(void))
{
    current_name = name;
    current_failed = 0;
    fn();
    if (current_failed == 0) {
        tests_passed++;
        printf("PASS %s\n", current_name);
    } else {
        tests_failed++;
        printf("FAIL %s: %d check(s) failed\n", current_name, current_failed);
    }
    fflush(stdout);
}

int unit_summary(void)
{
    return tests_failed == 0 ? 0 : 1;
}

void unit_check_str(const char *file, int line, const char *expr, const char *got,
                    const char *want)
{
    if (strcmp(got, want) != 0) {
        unit_fail(file, line, expr);
        printf("    want \"%s\"\n    got  \"%s\"\n", want, got);
    }
}

char unit_out[65536];
size_t unit_out_len;

void unit_sink(char c)
{
    if (unit_out_len + 1u < sizeof unit_out) {
        unit_out[unit_out_len++] = c;
        unit_out[unit_out_len] = '\0';
    }
}

void unit_out_clear(void)
{
    unit_out_len = 0u;
    unit_out[0] = '\0';
}
