/*
 * The search of tools/link_order.py, in C for speed: an order of n sections with the fewest
 * calls and jumps whose displacement is out of the relative forms' reach.
 *
 * stdin:  n iterations seed base
 *         size[0] .. size[n-1]                 (section n is the fixed code, size 0, at 0)
 *         m
 *         m lines: source target displacement  (out of reach when pos[target] - pos[source]
 *                                               + displacement is outside -4096..4094)
 * stdout: the order found (n section numbers), then the count out of reach before and after.
 *
 * Simulated annealing from the given order (0 .. n-1): a move swaps two sections, takes one out
 * and puts it in at another place, or (aimed) puts one end of an edge out of reach a few places
 * from its other end; it is kept by the Metropolis rule at a temperature falling
 * geometrically from 2 to 0.05; the best order seen is the answer. The random numbers come
 * from a fixed-seed xorshift generator, so the same input gives the same order.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define REACH_BACK (-4096L)
#define REACH_FWD 4094L

static uint64_t rng_state;

static uint32_t rng_next(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (uint32_t)(rng_state >> 32);
}

static double rng_unit(void)
{
    return (double)rng_next() / 4294967296.0;
}

typedef struct {
    int n, m;
    long base;
    long *size, *pos;
    int *src, *dst;
    long *disp;
    int *bad;      /* the edges out of reach in the last order costed */
} problem_t;

/* The count of edges out of reach in @p order; their numbers into p->bad. */
static long cost(const problem_t *p, const int *order)
{
    long a = p->base;
    for (int i = 0; i < p->n; i++) {
        p->pos[order[i]] = a;
        a += p->size[order[i]];
    }
    long bad = 0;
    for (int e = 0; e < p->m; e++) {
        const long d = p->pos[p->dst[e]] - p->pos[p->src[e]] + p->disp[e];
        if (d < REACH_BACK || d > REACH_FWD) {
            p->bad[bad++] = e;
        }
    }
    return bad;
}

static void *alloc(size_t count, size_t each)
{
    void *q = calloc(count + 1u, each);
    if (q == NULL) {
        fprintf(stderr, "link_order_search: out of memory\n");
        exit(1);
    }
    return q;
}

int main(void)
{
    problem_t p;
    long iterations;
    unsigned long seed;
    if (scanf("%d %ld %lu %ld", &p.n, &iterations, &seed, &p.base) != 4 || p.n < 1 ||
        iterations < 0) {
        fprintf(stderr, "link_order_search: bad header\n");
        return 1;
    }
    p.size = alloc((size_t)p.n + 1u, sizeof(long));
    p.pos = alloc((size_t)p.n + 1u, sizeof(long));
    for (int i = 0; i < p.n; i++) {
        if (scanf("%ld", &p.size[i]) != 1 || p.size[i] < 0) {
            fprintf(stderr, "link_order_search: bad size\n");
            return 1;
        }
    }
    if (scanf("%d", &p.m) != 1 || p.m < 0) {
        fprintf(stderr, "link_order_search: bad edge count\n");
        return 1;
    }
    p.src = alloc((size_t)p.m, sizeof(int));
    p.dst = alloc((size_t)p.m, sizeof(int));
    p.disp = alloc((size_t)p.m, sizeof(long));
    p.bad = alloc((size_t)p.m, sizeof(int));
    for (int e = 0; e < p.m; e++) {
        if (scanf("%d %d %ld", &p.src[e], &p.dst[e], &p.disp[e]) != 3 || p.src[e] < 0 ||
            p.src[e] > p.n || p.dst[e] < 0 || p.dst[e] > p.n) {
            fprintf(stderr, "link_order_search: bad edge %d\n", e);
            return 1;
        }
    }
    int *order = alloc((size_t)p.n, sizeof(int));
    int *cand = alloc((size_t)p.n, sizeof(int));
    int *best_order = alloc((size_t)p.n, sizeof(int));
    int *bad_now = alloc((size_t)p.m, sizeof(int));   /* the out-of-reach edges of order */
    int *at = alloc((size_t)p.n, sizeof(int));        /* where each section is in order */
    for (int i = 0; i < p.n; i++) {
        order[i] = i;
    }
    memcpy(best_order, order, (size_t)p.n * sizeof(int));
    rng_state = 0x9E3779B97F4A7C15ull ^ seed;
    const long first = cost(&p, order);
    memcpy(bad_now, p.bad, (size_t)first * sizeof(int));
    long cur = first, best = first;
    const double t0 = 2.0, t1 = 0.05;
    for (long it = 0; it < iterations && p.n > 1; it++) {
        const double temp = t0 * pow(t1 / t0, (double)it / (double)iterations);
        memcpy(cand, order, (size_t)p.n * sizeof(int));
        int i = (int)(rng_next() % (uint32_t)p.n);
        int j = (int)(rng_next() % (uint32_t)p.n);
        const uint32_t kind = rng_next() % 3u;
        if (kind == 2u && cur > 0) {
            /* aimed: one end of an edge out of reach goes next to the other end (a few
             * places either side) */
            const int e = bad_now[rng_next() % (uint32_t)cur];
            int g = p.src[e], h = p.dst[e];
            if (g == p.n || (h != p.n && (rng_next() & 1u))) {
                const int t = g;
                g = h;
                h = t;
            }
            if (h != p.n) {
                for (int k = 0; k < p.n; k++) {
                    at[order[k]] = k;
                }
                i = at[g];
                j = at[h] + (int)(rng_next() % 9u) - 4;
                j = (j < 0) ? 0 : ((j >= p.n) ? p.n - 1 : j);
            }
        }
        if (kind == 0u) {
            const int t = cand[i];
            cand[i] = cand[j];
            cand[j] = t;
        } else {
            const int g = cand[i];   /* take out at i, put in at j */
            if (i < j) {
                memmove(&cand[i], &cand[i + 1], (size_t)(j - i) * sizeof(int));
            } else {
                memmove(&cand[j + 1], &cand[j], (size_t)(i - j) * sizeof(int));
            }
            cand[j] = g;
        }
        const long c = cost(&p, cand);
        if (c <= cur || rng_unit() < exp((double)(cur - c) / temp)) {
            int *t = order;
            order = cand;
            cand = t;
            cur = c;
            memcpy(bad_now, p.bad, (size_t)c * sizeof(int));
            if (c < best) {
                best = c;
                memcpy(best_order, order, (size_t)p.n * sizeof(int));
            }
        }
    }
    for (int i = 0; i < p.n; i++) {
        printf("%d\n", best_order[i]);
    }
    printf("%ld %ld\n", first, best);
    return 0;
}
