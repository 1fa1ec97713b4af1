/*
 * mpc_harness.c -- time the C MPC's step alone (fmu/c/mpc), no FMI, no Python.
 *
 *   mpc_harness MEASUREMENTS REPEATS
 *
 * MEASUREMENTS: one line per control step, the 10 values mpc_step reads (i_L i_R omega_L omega_R x y alpha v
 * omega m_h), as benchmarks/mpc_c.py records them from a closed loop of circle-feasible. The controller is
 * set up as SprayerMPC.fmu's defaults (circle-feasible's). Each repeat starts a fresh controller and steps
 * it through every line; prints the median and 95th percentile of the step time and the mean iterations.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mpc.h"

#define MAX_STEPS 10000

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int by_value(const void *a, const void *b) {
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static MPCWork work; /* the harness's one controller (the library itself has no global state) */
static double y[MAX_STEPS][10];

int main(int argc, char **argv) {
    MPCSettings s;
    char why[300];
    double *t;
    long its = 0;
    int n = 0, reps, r, k;
    FILE *f;
    if (argc != 3) {
        fprintf(stderr, "usage: mpc_harness MEASUREMENTS REPEATS\n");
        return 2;
    }
    memset(&s, 0, sizeof s);
    s.P = 10, s.m = 5, s.mode = MPC_TRACKING, s.safe_stop_after = 5, s.Ts = 0.1;
    s.W[0] = s.W[1] = s.W[2] = 10.0, s.L[0] = s.L[1] = 0.1;
    s.v_max = 1.2, s.omega_max = 1.2, s.u_max = 1.0, s.slack_weight = 1e4;
    s.R_a = 4.0, s.L_a = 0.024, s.K_b = 0.1, s.R_z = 0.4, s.U_0 = 24.0, s.J_m = 0.0025, s.K_r = 5e-5;
    s.P_G = 25.0, s.r_w = 0.17, s.m_b = 30.0, s.m_h0 = 10.0, s.J_B = 3.0, s.L_L = 0.25, s.L_R = 0.25;
    s.K_v = 20.0, s.K_w = 1.5;
    s.ref_x.n_terms = 1, s.ref_x.amp[0] = 1.0, s.ref_x.freq[0] = 1.0;
    s.ref_y.n_terms = 1, s.ref_y.amp[0] = 1.0, s.ref_y.freq[0] = 1.0, s.ref_y.phase[0] = -1.5707963267948966;
    if (mpc_check(&s, why, sizeof why)) {
        fprintf(stderr, "%s\n", why);
        return 2;
    }
    f = fopen(argv[1], "r");
    if (!f) {
        perror(argv[1]);
        return 2;
    }
    while (n < MAX_STEPS && fscanf(f, "%lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", &y[n][0], &y[n][1], &y[n][2],
                                   &y[n][3], &y[n][4], &y[n][5], &y[n][6], &y[n][7], &y[n][8], &y[n][9]) == 10)
        n++;
    fclose(f);
    reps = atoi(argv[2]);
    if (n == 0 || reps < 1) return 2;
    t = malloc(sizeof *t * (size_t)n * (size_t)reps);
    if (!t) return 2;
    for (r = 0; r < reps; r++) {
        mpc_init(&work, &s);
        for (k = 0; k < n; k++) {
            double u[2], t0 = now();
            MPCDiagnostics d;
            mpc_step(&work, k * s.Ts, y[k], u, &d);
            t[r * n + k] = now() - t0;
            its += d.iterations;
            if (d.status != MPC_SOLVED) {
                fprintf(stderr, "step %d: status %d\n", k, d.status);
                return 1;
            }
        }
    }
    qsort(t, (size_t)n * (size_t)reps, sizeof *t, by_value);
    printf("{\"steps\": %d, \"median_us\": %.2f, \"p95_us\": %.2f, \"iterations\": %.2f}\n", n * reps,
           1e6 * t[n * reps / 2], 1e6 * t[(int)(0.95 * n * reps)], (double)its / (n * reps));
    free(t);
    return 0;
}
