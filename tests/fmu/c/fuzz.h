/*
 * fuzz.h -- what the fuzz driver (fuzz.c, FMI 2.0 and 3.0) needs: a seeded generator, hostile values, the
 * interface of the FMU under test and the counts. The build names the FMU's interface:
 *
 *   -DFUZZ_INPUTS=1,2,...   value references of its inputs
 *   -DFUZZ_OUTPUTS=10,...   value references of its outputs
 *   -DFUZZ_PARAMS=100,...   value references of some parameters
 *   -DFUZZ_TS=0.1           the step it takes (a controller refuses any other)
 *
 * A driver runs N random call sequences (from instantiation to freeInstance): calls in any order and
 * state, with NaN, infinities, huge, zero and negative values and step sizes, wrong communication points,
 * unknown value references, and serialized states that are truncated or have a byte changed. Under
 * AddressSanitizer and UndefinedBehaviorSanitizer (built with -fno-sanitize-recover) any memory error,
 * leak or undefined behaviour ends the process; the driver itself checks that every status is one the
 * standard has and that what must be refused is (non-finite values, unknown references, bad steps,
 * truncated states).
 */
#ifndef FUZZ_H
#define FUZZ_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const unsigned int IN[] = {FUZZ_INPUTS}, OUT[] = {FUZZ_OUTPUTS}, PARAMS[] = {FUZZ_PARAMS};
#define N_IN ((int)(sizeof IN / sizeof IN[0]))
#define N_OUT ((int)(sizeof OUT / sizeof OUT[0]))
#define N_PARAMS ((int)(sizeof PARAMS / sizeof PARAMS[0]))
#define MAX_VARS 64

static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static long n_calls, n_refused;
static char last_message[1024]; /* what the FMU logged last, for a failure's report */

static uint64_t next(void) { /* xorshift64* */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}

static int pick(int n) { return (int)(next() % (uint64_t)n); }

static double uniform(double lo, double hi) { return lo + (hi - lo) * (double)(next() >> 11) / 9007199254740992.0; }

/* A value: mostly plausible, sometimes hostile. Sets *bad when it is not finite. */
static double value(int *bad) {
    switch (pick(12)) {
    case 0:
        *bad = 1;
        return NAN;
    case 1:
        *bad = 1;
        return pick(2) ? INFINITY : -INFINITY;
    case 2:
        return pick(2) ? 1e300 : -1e300;
    case 3:
        return 0.0;
    default:
        return uniform(-5.0, 5.0);
    }
}

/* A step size: mostly FUZZ_TS, sometimes another, zero, negative, non-finite or huge. Sets *bad when it is
 * one that must be refused whatever the FMU (not positive or not finite). */
static double step_size(int *bad) {
    switch (pick(10)) {
    case 0:
        *bad = 1;
        return 0.0;
    case 1:
        *bad = 1;
        return -FUZZ_TS;
    case 2:
        *bad = 1;
        return NAN;
    case 3:
        *bad = 1;
        return INFINITY;
    case 4:
        return 1e300;
    case 5:
        return uniform(1e-6, 0.3);
    default:
        return FUZZ_TS;
    }
}

/* Value references for a set or get: a random subset of `vrs` (in random order), sometimes with an unknown one. */
static int refs(const unsigned int *vrs, int n, unsigned int *out, int *unknown) {
    int k, m = 1 + pick(n);
    for (k = 0; k < m; k++) out[k] = vrs[pick(n)];
    if (pick(8) == 0) {
        out[pick(m)] = 4000000u + (unsigned int)pick(1000);
        *unknown = 1;
    }
    return m;
}

#define FAIL(...)                                                \
    do {                                                         \
        fprintf(stderr, "sequence %d, call %ld: ", seq, n_calls); \
        fprintf(stderr, __VA_ARGS__);                            \
        fprintf(stderr, " (last log: %s)\n", last_message);     \
        return 1;                                                \
    } while (0)

#endif /* FUZZ_H */
