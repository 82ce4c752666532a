/**
 * @file mag_fit.h
 * @brief Hard/soft-iron magnetometer calibration computed on the board from running sums
 * (PAPER.txt 2.2.3, eqs. 19-20): an algebraic least-squares ellipsoid fit
 * a x^2 + b y^2 + c z^2 + 2d xy + 2e xz + 2f yz + 2g x + 2h y + 2i z = 1, without a sample buffer.
 *
 * Use: mag_fit_init(); mag_fit_add() for every raw sample while the board is turned through all
 * directions (mag_fit_coverage_pct() shows the progress); then mag_fit_solve_begin() and
 * mag_fit_solve_step() until it stops returning MAG_FIT_BUSY (each step is bounded, so a sampler
 * keeps running between steps); then mag_fit_solve_result(). The result is calibrated =
 * W (m - centre) with W symmetric and det W = 1, so |calibrated| = field strength, in the units of
 * the input, or of the output frame given in the config (body axes, uT). On the host,
 * mag_fit_transform() re-expresses a result in another frame.
 *
 * Everything works in the sensor's own frame and counts: on the board the AK8963 16-bit counts
 * before the ASA adjustment. Accumulation is exact integer arithmetic; the solve is float.
 */
#ifndef MAG_FIT_H
#define MAG_FIT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/** Largest accepted |m - ref| per axis, counts (ref = the first sample). See mag_fit_add(). */
#define MAG_FIT_D_MAX 2047
/** Largest sample count: MAG_FIT_N_MAX * MAG_FIT_D_MAX^4 < 2^63 keeps every int64 sum exact. */
#define MAG_FIT_N_MAX 524287uL
/** Number of monomial sums x^a y^b z^c, 1 <= a+b+c <= 4 (the count n is kept apart). */
#define MAG_FIT_NSUM 34u
/** Direction bins: cube map, 6 faces x 3 x 3, split at +-1/4 (solid angles equal to 2.5 %). */
#define MAG_FIT_BINS 54u

/** Outcome of a solve. Refusals are negative; a refused fit produces no result. */
typedef enum {
    MAG_FIT_OK = 0,
    MAG_FIT_BUSY = 1,               /**< call mag_fit_solve_step() again */
    MAG_FIT_ERR_SAMPLES = -1,       /**< fewer samples than cfg.min_samples */
    MAG_FIT_ERR_COVERAGE = -2,      /**< too few direction bins, or directions too one-sided */
    MAG_FIT_ERR_ILL = -3,           /**< normal equations ill-conditioned (data degenerate) */
    MAG_FIT_ERR_NOT_ELLIPSOID = -4, /**< the fitted quadric is not an ellipsoid */
    MAG_FIT_ERR_RESIDUAL = -5,      /**< residual above cfg.max_residual_pct */
    MAG_FIT_ERR_FIELD = -6,         /**< field strength outside [cfg.min_field, cfg.max_field] */
    MAG_FIT_ERR_STATE = -7          /**< step without begin, or a null argument */
} mag_fit_status_t;

/**
 * Running sums of the samples (caller-allocated; 302 bytes on the AVR). Treat as opaque. All sums
 * are of d = m - ref, exact in int64 (bounds above). The first sample sets ref: if it is a glitch
 * far from the others, they are refused; start again with mag_fit_init().
 */
typedef struct {
    uint32_t n;              /**< accepted samples */
    int16_t ref[3];          /**< origin of the sums: first sample, moved to the centre by solves */
    int16_t min[3];          /**< per-axis extremes of the accepted samples (absolute counts) */
    int16_t max[3];
    uint8_t bins[(MAG_FIT_BINS + 7u) / 8u]; /**< direction bins visited (bitmap) */
    uint8_t solving;         /**< 1: a solve is running, 2: the sums are spent (a solve in
                                  mag_fit_area_t): samples are refused */
    int64_t s[MAG_FIT_NSUM]; /**< sums of d^(a,b,c), order of mag_fit.c's monomial table (last:
                                  the small fields above stay within the AVR's 6-bit load
                                  displacement) */
} mag_fit_t;

/** Acceptance gates of a solve. mag_fit_config_default() gives the defaults. */
typedef struct {
    uint32_t min_samples;   /**< refuse below this many samples */
    uint8_t min_coverage_pct; /**< refuse below this share of direction bins, 0..100 */
    uint8_t min_spread_pct; /**< refuse below this direction spread (see mag_fit_result_t) */
    bool field_gate;        /**< check min_field <= field * field_scale <= max_field */
    float max_residual_pct; /**< refuse above this residual (see mag_fit_result_t) */
    float field_scale;      /**< output units per result unit, for the field gate: without a
                                 frame but output y = T m, cbrt(|det T|); 1 with a frame */
    float min_field;        /**< output units */
    float max_field;        /**< output units */
    const float (*frame)[3]; /**< NULL: the result in the sensor frame and counts. Else the 3 x 3
                                  T of the output frame y = T m (units per count times the
                                  sensor-to-body signed permutation): the solve gives centre,
                                  w and field in it directly, as mag_fit_transform() would
                                  (spread, coverage and residual do not depend on the frame).
                                  The field is then in output units already: leave field_scale
                                  at 1. Read by mag_fit_solve_begin() only (copied). */
} mag_fit_config_t;

/** A fit: calibrated = w (m - centre), |calibrated| ~= field. */
typedef struct {
    float centre[3];      /**< hard iron, input units */
    float w[3][3];        /**< soft iron, symmetric, det 1 (a pure shape) */
    float field;          /**< geometric-mean radius of the ellipsoid (field strength), input
                               units */
    float residual_pct;   /**< 100 * RMS over the samples of (rho^2 - 1) / 2, rho = |w (m - c)| /
                               field: to first order the RMS relative radial error */
    uint8_t coverage_pct; /**< share of the direction bins visited */
    uint8_t spread_pct;   /**< 100 * 3 * smallest eigenvalue of the covariance of the calibrated
                               unit vectors: 100 for a uniform sphere, 25 for a hemisphere */
    uint32_t n;           /**< samples used */
} mag_fit_result_t;

/** Floats of a solver's work arrays (mom, s and u below): they end where its result begins. */
#define MAG_FIT_WORK 68u

/** Work area of a solve (caller-allocated; 388 bytes on the AVR; needed only while solving).
 * Treat as opaque. It may lie apart from the accumulator (then the sums stay valid: more samples
 * and another solve may follow), or over the accumulator's sums as in mag_fit_area_t. The work
 * arrays come first: the first 272 bytes (MAG_FIT_WORK floats) are written only after the solve
 * has read the sums (mag_fit.c's tables order the reads and writes), so they may share the sums'
 * memory; everything after them is written from the begin on. */
typedef struct {
    /* The work arrays: while the sums are converted (one float per sum, sum / (n s^deg)) each
       float lands at its place in mag_fit.c's table POS, within mom, s and u.l, where the
       Cholesky factor is not yet written and no unread sum lies; mom[0..8] keep the moments of
       x y z xx xy xz yy yz zz until the covariance, mom[9] the constant's (1) from the
       conversion's end. */
    float mom[12];
    float s;           /**< scale of the normalised coordinates, counts */
    union {
        float l[55];   /**< packed lower triangle of the Cholesky factor of the 10 x 10 moment
                            matrix of (x^2 .. z, 1); l[45..53] end as the solution
                            a b c d e f g h i (normalised coordinates), l[54] as the mean
                            squared algebraic residual */
        struct {
            /* over l[0..44] (the solution and the residual stay). mag_fit.c's float stack
               machine names these by their offset from s (bank a, 40 floats: a[0][0] must lie
               within) and l[45..54] and res by theirs from l[45] (bank b): keep the order */
            float gamma;   /**< 1 + c'^T A c' */
            float d;       /**< det A, then det A' */
            float dy;      /**< det Y; scratch of the scale and the gates */
            float dz;      /**< det T (frame change), then det Z */
            float lam;     /**< smallest eigenvalue, Newton iterate */
            float t;       /**< scratch of the programs */
            float h[3][3]; /**< adjugate, covariance */
            float g[3][3]; /**< adjugate, then the covariance product */
            float z[3][3]; /**< Denman-Beavers Z (the square root Y is res.w, which holds the
                                frame T from the begin to the frame change), then M - lam I */
            float a[3][3]; /**< A */
        } e;
    } u;
    /* written from the begin on: never over the sums */
    mag_fit_result_t res;
    mag_fit_config_t cfg;  /**< read by the begin and the gates only */
    mag_fit_t *fit;
    union {
        struct {
            int16_t k[3];   /**< shift of the sums, counts */
            uint16_t range; /**< largest range, counts: the scale of the normalisation */
            uint8_t ax;     /**< axis being shifted */
            uint8_t j;      /**< Pascal pass 0..3 */
            uint8_t m;      /**< slot */
        } sh;
        struct {
            float inv[5];   /**< 1 / (n s^deg), deg 0..4: sums to normalised moments */
            float s;        /**< s, until the conversion's end puts it in place */
        } nm;
    } h;
    mag_fit_status_t status;
    uint8_t phase;
    uint8_t idx;
} mag_fit_solver_t;

/**
 * An accumulator and its solver in one piece of memory (the firmware's calibration work area):
 * the solver's work arrays overlay the sums, which the solve reads once (a solve of
 * mag_fit_solve_begin(&a->solve.sv, &a->fit, cfg)). Afterwards the sums are spent: the
 * accumulator refuses samples until mag_fit_init() (count, extremes and coverage still read
 * back as they were). sizeof: 418 bytes on the AVR instead of 302 + 388 apart.
 */
typedef union {
    mag_fit_t fit;
    struct {
        uint8_t fit_head[offsetof(mag_fit_t, s)]; /**< n .. solving of fit: kept */
        mag_fit_solver_t sv;
    } solve;
} mag_fit_area_t;

/** The default config's min_samples. */
#define MAG_FIT_MIN_SAMPLES 500u

/** @brief Default gates: 500 samples, 60 % bins, 40 % spread, residual 10 %, field 15..100 uT
 * with field_scale 1 (set field_scale to the units per count, or clear field_gate). */
void mag_fit_config_default(mag_fit_config_t *cfg);

/** @brief Empty the accumulator. */
void mag_fit_init(mag_fit_t *fit);

/**
 * @brief Add one raw sample (counts, sensor frame). Cost: 6 16x16->32 multiplies, one
 * table-driven loop of 34 32x32->64 multiply-accumulates (no general 64x64 multiply) and the
 * direction bin: about 11,300 AVR cycles (0.71 ms; simavr, avr-gcc 5.4 -Os), so feed it at the
 * magnetometer rate or below.
 * @return false if the sample was ignored: |m - ref| > MAG_FIT_D_MAX on an axis, n at
 * MAG_FIT_N_MAX, or a solve running.
 */
bool mag_fit_add(mag_fit_t *fit, const int16_t m[3]);

/** @brief Number of accepted samples. */
uint32_t mag_fit_count(const mag_fit_t *fit);

/**
 * @brief Share of the direction bins visited, 0..100. Directions are taken from the min/max
 * midpoint as it stood when each sample arrived, so early samples mark bins with a poor centre
 * estimate (the figure is optimistic early on; the spread gate of the solve is not).
 */
uint8_t mag_fit_coverage_pct(const mag_fit_t *fit);

/**
 * @brief Per-axis min/max reference calibration (what common Arduino libraries do):
 * calibrated = (m - offset) * scale, offset = (max + min) / 2,
 * scale = mean half-range / half-range. Counts, like the fit.
 * @return false (outputs zero) if an axis has no range.
 */
bool mag_fit_minmax(const mag_fit_t *fit, float offset[3], float scale[3]);

/**
 * @brief Start a solve. Samples are refused until it ends. The sums are re-referenced in place to
 * the min/max midpoint, exactly, so with a solver apart from @p fit the accumulator stays valid
 * for more samples and another solve after a refusal; a solver over the sums (mag_fit_area_t,
 * the only supported overlap) spends them once it has read them. The results are the same bits
 * either way. The solver keeps a pointer to @p fit and a copy of @p cfg (NULL: the defaults of
 * mag_fit_config_default()). There is no abort: to
 * abandon a solve, stop stepping and mag_fit_init() the accumulator.
 */
void mag_fit_solve_begin(mag_fit_solver_t *sv, mag_fit_t *fit, const mag_fit_config_t *cfg);

/**
 * @brief Run one bounded step of the solve: at most 15,500 AVR cycles (0.97 ms) measured in
 * simavr; a whole solve is about 70 steps and 700,000 cycles (44 ms), the frame change included
 * (most of its float arithmetic runs on fvm.h's stack machine: less flash, more cycles).
 * @return MAG_FIT_BUSY while more steps are needed, then the final status (repeated if called
 * again).
 */
mag_fit_status_t mag_fit_solve_step(mag_fit_solver_t *sv);

/** @brief The result, or NULL unless the solve ended with MAG_FIT_OK. */
const mag_fit_result_t *mag_fit_solve_result(const mag_fit_solver_t *sv);

/**
 * @brief The figures computed so far, also after a refusal, for messages: coverage_pct and n
 * always; spread_pct, residual_pct and field once the fit got that far (a COVERAGE refusal with
 * coverage_pct above the gate came from the spread). Not a calibration unless the status is OK.
 */
const mag_fit_result_t *mag_fit_solve_figures(const mag_fit_solver_t *sv);

/* 3 x 3 helpers of the solve, shared with the accelerometer calibration (cal_proc.c) and the
 * calibration model (calib.c): one copy of each in the firmware. Only + - * are used, so host
 * and AVR give the same bits. */

/**
 * @brief Strided dot product: sum over k < n of a[k sa] b[k sb], accumulated from 0.0f in
 * order of k (so a row times a vector gives exactly m0 v0 + m1 v1 + m2 v2).
 */
float mag_fit_dot(const float *a, const float *b, uint8_t n, uint8_t sa, uint8_t sb);

/** @brief v[k] *= c for k < n (a matrix or vector scaled in place). */
void mag_fit_scale(float *v, uint8_t n, float c);

/** @brief v = I, 3 x 3 (shared with calib.c). */
void mag_fit_identity(float v[3][3]);

/**
 * @brief Adjugate of a 3 x 3 matrix: @p out = adj(m), so m^-1 = adj / det (a symmetric m gives a
 * bitwise symmetric adjugate). @p out must not alias @p m.
 * @return det m (row 0 of m times column 0 of the adjugate)
 */
float mag_fit_adj3(const float m[3][3], float out[3][3]);

#ifndef __AVR__
/* Host and tests only (the AVR build leaves them out: mag_fit_solve() needs a whole
 * mag_fit_solver_t on the stack; the firmware passes its frame to the solve instead of
 * calling mag_fit_transform()). */

/** @brief Begin, step until done, copy the result. */
mag_fit_status_t mag_fit_solve(mag_fit_t *fit, const mag_fit_config_t *cfg,
                               mag_fit_result_t *out);

/** @brief Apply a fit: out = w (m - centre). */
void mag_fit_apply(const mag_fit_result_t *r, const float m[3], float out[3]);

/**
 * @brief Re-express a fit in the frame y = T x (e.g. T = diagonal units per count times the
 * sensor-to-body signed permutation): centre_y = T centre, A_y = T^-T A_x T^-1 with
 * A = (W / field)^2, then W_y = field_y A_y^(1/2), symmetric again, field_y = field |det T|^(1/3).
 * |W_y (T m - centre_y)| / field_y equals |W (m - centre)| / field for every m. The square root
 * is the polar factor of W T^-1 (6 Newton polar steps), not split into steps: about 101,000 AVR
 * cycles (6.3 ms). @p out must not overlap @p in.
 * @return false (out untouched) if T is singular or not finite, or the input is not a valid fit
 * (field not positive, det W not positive).
 */
bool mag_fit_transform(const mag_fit_result_t *in, const float t[3][3], mag_fit_result_t *out);
#endif

#endif /* MAG_FIT_H */
