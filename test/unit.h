/**
 * @file unit.h
 * @brief Minimal host test framework: each test prints "PASS <name>" or "FAIL <name>: why";
 * tools/run_tests.sh counts those lines over every test program.
 */
#ifndef UNIT_H
#define UNIT_H

#include <math.h>
#include <stdio.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

extern int unit_failed_checks;

/** Run one test function; it reports through the CHECK macros. */
void unit_run(const char *name, void (*fn)(void));

/** @return the process exit status: 0 if every test passed. */
int unit_summary(void);

void unit_fail(const char *file, int line, const char *what);

#define CHECK(cond) do { if (!(cond)) { unit_fail(__FILE__, __LINE__, #cond); } } while (0)
#define CHECK_EQ_INT(a, b) do { long long a_ = (long long)(a), b_ = (long long)(b); \
    if (a_ != b_) { char m_[160]; snprintf(m_, sizeof m_, "%s == %s (%lld vs %lld)", #a, #b, \
    a_, b_); unit_fail(__FILE__, __LINE__, m_); } } while (0)
#define CHECK_NEAR(a, b, tol) do { double a_ = (double)(a), b_ = (double)(b); \
    if (!(fabs(a_ - b_) <= (double)(tol))) { char m_[200]; snprintf(m_, sizeof m_, \
    "%s ~ %s (%.6g vs %.6g, tol %.3g)", #a, #b, a_, b_, (double)(tol)); \
    unit_fail(__FILE__, __LINE__, m_); } } while (0)
#define CHECK_STR(a, b) unit_check_str(__FILE__, __LINE__, #a, (a), (b))

/** Compare two strings; print both on a mismatch. */
void unit_check_str(const char *file, int line, const char *expr, const char *got,
                    const char *want);

#define RUN(fn) unit_run(#fn, fn)

/* A capture of printed text for tests of code that prints through term.h: term_init(unit_sink),
 * then look at unit_out; unit_out_clear() empties it. */
extern char unit_out[65536];
extern size_t unit_out_len;
void unit_sink(char c);
void unit_out_clear(void);

#endif /* UNIT_H */
