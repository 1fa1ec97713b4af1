/*
 * stability.c -- the largest fixed RK4 step that is stable on the model.
 *
 * The model's Jacobian J at its initial state is taken by central
 * differences of model_derivatives (exact for the linear electro-mechanical
 * part). RK4 maps a linear system by M(h) = I + hJ + (hJ)^2/2 + (hJ)^3/6 +
 * (hJ)^4/24 and is stable when the spectral radius rho(M(h)) <= 1. rho is
 * estimated as ||M^N||^(1/N) with N = 2^30 by repeated, normalised squaring:
 * no eigenvalue solver, any eigenstructure (pose states give eigenvalues 0,
 * so rho >= 1 always, and Jordan blocks add only N^(k/N) - 1 < 1e-7). The
 * limit is then found by bisection. For this plant it is set by the
 * electrical pole near -(R_a + 2 R_z) / L_a = -200 1/s: 2.785 / 199.4 = 14 ms.
 */
#include "core.h"

#include <math.h>
#include <string.h>

#define N N_STATES
#define SQUARINGS 30
#define RHO_MARGIN 1e-7

static void matmul(const double *a, const double *b, double *c) {
    int i, j, k;
    for (i = 0; i < N; i++)
        for (j = 0; j < N; j++) {
            double s = 0.0;
            for (k = 0; k < N; k++) s += a[i * N + k] * b[k * N + j];
            c[i * N + j] = s;
        }
}

static void jacobian(const double *values, double *J) {
    double x[N], xp[N], xm[N], fp[N], fm[N];
    int i, j;
    model_initial_state(values, x);
    for (j = 0; j < N; j++) {
        double d = 1e-6 * (1.0 + fabs(x[j]));
        memcpy(xp, x, sizeof x);
        memcpy(xm, x, sizeof x);
        xp[j] += d;
        xm[j] -= d;
        model_derivatives(values, xp, fp);
        model_derivatives(values, xm, fm);
        for (i = 0; i < N; i++) J[i * N + j] = (fp[i] - fm[i]) / (2.0 * d);
    }
}

/* log of the spectral radius of M(h), estimated as log(||M^(2^SQUARINGS)||) / 2^SQUARINGS */
static double log_rho(const double *J, double h) {
    double M[N * N], T[N * N], A[N * N];
    double L = 0.0;
    int i, k;
    /* Horner: M = I + hJ (I + hJ/2 (I + hJ/3 (I + hJ/4))) */
    for (i = 0; i < N * N; i++) M[i] = (i % (N + 1) == 0) ? 1.0 : 0.0;
    for (k = 4; k >= 1; k--) {
        for (i = 0; i < N * N; i++) A[i] = h / k * J[i];
        matmul(A, M, T);
        for (i = 0; i < N * N; i++) M[i] = T[i] + ((i % (N + 1) == 0) ? 1.0 : 0.0);
    }
    for (k = 0; k < SQUARINGS; k++) {
        double s = 0.0;
        matmul(M, M, T);
        for (i = 0; i < N * N; i++) s = fabs(T[i]) > s ? fabs(T[i]) : s;
        if (s == 0.0 || !isfinite(s)) return s == 0.0 ? -HUGE_VAL : HUGE_VAL;
        for (i = 0; i < N * N; i++) M[i] = T[i] / s;
        L = 2.0 * L + log(s);
    }
    return L / ldexp(1.0, SQUARINGS);
}

static int stable(const double *J, double h) { return log_rho(J, h) <= RHO_MARGIN; }

double core_rk4_step_limit(const double *values) {
    double J[N * N], lo, hi;
    int k;
    jacobian(values, J);
    hi = 1e-3;
    while (stable(J, hi)) {
        if (hi > 1e6) return HUGE_VAL; /* no stiff dynamics at all */
        hi *= 2.0;
    }
    lo = hi / 2.0;
    while (!stable(J, lo)) {
        if (lo < 1e-300) return 0.0;
        lo /= 2.0;
    }
    for (k = 0; k < 60 && hi - lo > 1e-12 * hi; k++) {
        double mid = 0.5 * (lo + hi);
        if (stable(J, mid))
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}
