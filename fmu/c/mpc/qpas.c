/*
 * qpas.c -- a dual active-set solver (Goldfarb and Idnani's, 1983) for the QP of ipm.c's canonical data,
 *
 *     min x'Px/2 + q'x   s.t.   A x + s = b,  s >= 0,
 *
 * when P is positive definite (here: the moves' 2 I and the soft bounds' slacks' own weight). It starts from
 * the minimum with every bound row active (a row whose only entries are ipm_setup's D columns: the slacks'
 * s >= 0) -- the minimum of the moves' cost alone, the slacks at 0, whose multipliers are their costs' slopes
 * -- and adds the most violated row, one at a time, dropping a row whose multiplier would turn negative. It
 * keeps J = L^-T Q and R (L L' = P, L^-1 N = Q R for the active rows' normals N) by plane rotations: a few
 * hundred flops a step on the rows' sparse normals (a group's R vector and at most one D entry), no
 * factorisation after the constant one of P's R block at set-up.
 *
 * The answer is exact where it stops (no row violated beyond AS_TOL, every multiplier >= 0); it returns
 * nonzero, and the caller runs the interior-point method (ipm.c), when P is not positive definite, when the
 * rows are infeasible or after AS_MAX_ITER steps. Nothing here knows what the rows mean; everything lives in
 * the caller's IPMWork. Coordinates are D's columns first, then R's (ipm_setup's positions).
 */
#include <math.h>
#include <string.h>

#include "mpc.h"

#define AS_MAX_ITER 50
#ifdef MPC_FLOAT
#define AS_TOL 1e-5f /* a row counts as violated beyond this (relative to 1 + |b|) */
#define AS_EPS 1e-6f /* a new row in the span of the active ones: ||d2||^2 <= AS_EPS ||d||^2 */
#else
#define AS_TOL 1e-10
#define AS_EPS 1e-13
#endif
#define N MPC_QP_N
#define NR MPC_QP_ROWS
#define INF ((mpc_real)HUGE_VAL)

void qpas_setup(IPMWork *w) {
    const int n = w->n_r;
    mpc_real L[N * N];
    int i, j, k;
    w->as_ok = n > 0;
    for (k = 0; k < w->n_d; k++) w->as_ok &= w->P_d[k] > 0.0 && isfinite(w->P_d[k]);
    memcpy(L, w->P_r, (size_t)(n * n) * sizeof *L);
    if (!w->as_ok || mpc_cholesky(L, n)) {
        w->as_ok = 0;
        return;
    }
    /* J0 = L^-T of P's R block, upper triangular: row j of J0 is column j of L^-1, by forward substitution */
    memset(w->as_J0, 0, sizeof w->as_J0);
    for (j = 0; j < n; j++)
        for (i = j; i < n; i++) {
            mpc_real v = i == j ? 1.0 : 0.0;
            for (k = j; k < i; k++) v -= L[i * n + k] * w->as_J0[j * n + k];
            w->as_J0[j * n + i] = v / L[i * n + i];
        }
}

/* The plane rotation (c, s) that takes (a, b) to (h, 0); 0 if b is already 0. */
static int givens(mpc_real a, mpc_real b, mpc_real *c, mpc_real *s, mpc_real *h) {
    if (b == 0.0) return 0;
    *h = m_sqrt(a * a + b * b);
    *c = a / *h;
    *s = b / *h;
    return 1;
}

/* columns j and j + 1 of J (n x n, row-major) by the rotation (c, s), from row lo (the rows above are 0 there) */
static void rotate_columns(mpc_real *J, int n, int lo, int j, mpc_real c, mpc_real s) {
    int i;
    for (i = lo; i < n; i++) {
        const mpc_real a = J[i * n + j], b = J[i * n + j + 1];
        J[i * n + j] = c * a + s * b;
        J[i * n + j + 1] = -s * a + c * b;
    }
}

/* Row r's value a_r' x in the solver's coordinates (its group's dot product is in g_dot). */
static mpc_real row_value(const IPMWork *w, const mpc_real *x, int r) {
    mpc_real v = w->row_g[r] >= 0 ? w->row_s[r] * w->g_dot[w->row_g[r]] : 0.0;
    if (w->row_d[r] >= 0) v += w->a_d[r] * x[w->row_d[r]];
    return v;
}

static mpc_real group_dot(const IPMWork *w, const mpc_real *x, int g) {
    const int nr = w->n_r;
    const mpc_real *a = w->a_g + g * nr, *xr = x + w->n_d;
    mpc_real v = 0.0;
    int i;
    for (i = 0; i < nr; i++) v += a[i] * xr[i];
    return v;
}

/* d = J' n_r for row r's normal in the >= form (-a_r), from its few nonzero entries */
static void normal_times(const IPMWork *w, int r, mpc_real *d, int n) {
    const mpc_real *J = w->as_J;
    int i, j;
    for (j = 0; j < n; j++) d[j] = 0.0;
    if (w->row_d[r] >= 0) {
        const mpc_real f = -w->a_d[r], *row = J + w->row_d[r] * n;
        for (j = 0; j < n; j++) d[j] += f * row[j];
    }
    if (w->row_g[r] >= 0) { /* J's R rows are 0 in the bound columns while every slack is on its bound (as_lo) */
        const mpc_real *a = w->a_g + w->row_g[r] * w->n_r, sg = -w->row_s[r];
        for (i = 0; i < w->n_r; i++) {
            const mpc_real f = sg * a[i], *row = J + (w->n_d + i) * n;
            if (f != 0.0)
                for (j = w->as_lo; j < n; j++) d[j] += f * row[j];
        }
    }
}

/* Drop the active row at position kk: R loses that column and is brought back to triangular form. */
static void drop(IPMWork *w, int kk, int n) {
    mpc_real *R = w->as_R, c, s, h;
    int j, l;
    if (w->row_g[w->as_act[kk]] < 0) w->as_lo = 0; /* a bound leaves: its D row enters the other columns */
    w->as_pos[w->as_act[kk]] = -1;
    for (j = kk; j < w->as_nact - 1; j++) {
        w->as_act[j] = w->as_act[j + 1];
        w->as_pos[w->as_act[j]] = j;
        for (l = 0; l <= j + 1; l++) R[l * n + j] = R[l * n + j + 1];
    }
    w->as_nact--;
    for (j = kk; j < w->as_nact; j++) { /* the subdiagonal entry R[j + 1][j] */
        if (!givens(R[j * n + j], R[(j + 1) * n + j], &c, &s, &h)) continue;
        for (l = j; l < w->as_nact; l++) {
            const mpc_real a = R[j * n + l], b = R[(j + 1) * n + l];
            R[j * n + l] = c * a + s * b;
            R[(j + 1) * n + l] = -s * a + c * b;
        }
        R[(j + 1) * n + j] = 0.0;
        rotate_columns(w->as_J, n, w->as_lo, j, c, s);
    }
}

/* Add row p, with d = J' n_p (overwritten): rotations zero d below the active count, R gains a column. */
static void add(IPMWork *w, int p, mpc_real *d, int n) {
    const int q = w->as_nact;
    mpc_real c, s, h;
    int j;
    for (j = n - 1; j > q; j--) {
        if (!givens(d[j - 1], d[j], &c, &s, &h)) continue;
        d[j - 1] = h;
        d[j] = 0.0;
        rotate_columns(w->as_J, n, w->as_lo, j - 1, c, s);
    }
    for (j = 0; j <= q; j++) w->as_R[j * n + q] = d[j];
    w->as_act[q] = p;
    w->as_pos[p] = q;
    w->as_nact = q + 1;
}

/* The start: P's minimum with each D column on its bound row where that bound's multiplier is >= 0. */
static void start(IPMWork *w, int n) {
    const int nd = w->n_d, nr = w->n_r;
    mpc_real *J = w->as_J, *x = w->as_x, qr[N];
    int bound[N], i, j, k, r, col = 0;
    for (k = 0; k < nd; k++) bound[k] = -1;
    for (r = 0; r < NR; r++) {
        const int dk = w->row_d[r];
        w->as_pos[r] = -1;
        w->as_u[r] = 0.0;
        if (w->row_g[r] < 0 && dk >= 0 && bound[dk] < 0 && w->a_d[r] != 0.0) {
            const mpc_real xd = w->b[r] / w->a_d[r], lam = -(w->P_d[dk] * xd + w->q[w->d_cols[dk]]) / w->a_d[r];
            if (lam >= 0.0) {
                bound[dk] = r;
                x[dk] = xd;
                w->as_u[r] = lam;
            }
        }
    }
    memset(J, 0, (size_t)(n * n) * sizeof *J);
    w->as_nact = 0;
    for (k = 0; k < nd; k++) /* the bound columns first (active), then the free D columns */
        if (bound[k] >= 0) {
            const mpc_real f = 1.0 / m_sqrt(w->P_d[k]);
            r = bound[k];
            J[k * n + col] = f;
            for (j = 0; j < col; j++) w->as_R[j * n + col] = 0.0; /* R's column: the bound's normal alone */
            w->as_R[col * n + col] = -w->a_d[r] * f;
            w->as_act[col] = r;
            w->as_pos[r] = col++;
        }
    w->as_nact = col;
    /* with every D column on its bound, the other columns of J are 0 in the D rows until a bound leaves: the
     * rotations and the primal step skip those rows (as_lo) */
    w->as_lo = col == nd ? nd : 0;
    for (k = 0; k < nd; k++)
        if (bound[k] < 0) {
            J[k * n + col++] = 1.0 / m_sqrt(w->P_d[k]);
            x[k] = -w->q[w->d_cols[k]] / w->P_d[k];
        }
    for (i = 0; i < nr; i++)
        for (j = i; j < nr; j++) J[(nd + i) * n + nd + j] = w->as_J0[i * nr + j];
    /* x_R = -P_RR^-1 q_R = -J0 J0' q_R */
    for (j = 0; j < nr; j++) {
        mpc_real v = 0.0;
        for (i = 0; i <= j; i++) v += w->as_J0[i * nr + j] * w->q[w->r_cols[i]];
        qr[j] = v;
    }
    for (i = 0; i < nr; i++) {
        mpc_real v = 0.0;
        for (j = i; j < nr; j++) v += w->as_J0[i * nr + j] * qr[j];
        x[nd + i] = -v;
    }
}

int qpas_solve(IPMWork *w) {
    const int n = w->n_d + w->n_r;
    mpc_real *x = w->as_x, *J = w->as_J, *u = w->as_u, d[N], z[N], rv[N];
    int i, j, k, r, it = 0;
    w->iterations = 0;
    if (!w->as_ok) return -1;
    for (k = 0; k < w->n_g; k++) {
        const mpc_real *a = w->a_g + k * w->n_r;
        mpc_real v = 0.0;
        for (i = 0; i < w->n_r; i++) v += a[i] * a[i];
        w->as_gnorm[k] = v > 0.0 ? m_sqrt(v) : 1.0;
    }
    for (r = 0; r < NR; r++)
        if (w->row_g[r] < 0 && w->row_d[r] < 0 && w->b[r] < 0.0) return 1; /* 0 <= b < 0: infeasible */
    start(w, n);
    for (;;) {
        /* the most violated row, by its excess over its R vector's length */
        mpc_real worst = 0.0;
        int p = -1;
        for (k = 0; k < w->n_g; k++) w->g_dot[k] = group_dot(w, x, k);
        for (r = 0; r < NR; r++) {
            mpc_real e;
            if (w->as_pos[r] >= 0 || (w->row_g[r] < 0 && w->row_d[r] < 0)) continue;
            e = row_value(w, x, r) - w->b[r];
            if (e > AS_TOL * (1.0 + m_fabs(w->b[r]))) {
                const mpc_real scale = w->row_g[r] >= 0 ? w->as_gnorm[w->row_g[r]] : m_fabs(w->a_d[r]);
                if (e / scale > worst) {
                    worst = e / scale;
                    p = r;
                }
            }
        }
        if (p < 0) break;
        for (;;) { /* steps towards satisfying row p */
            mpc_real t1 = INF, t2 = INF, t, zn = 0.0, dn = 0.0, sp;
            const int q = w->as_nact;
            int k1 = -1;
            if (++it > AS_MAX_ITER) {
                w->iterations = AS_MAX_ITER;
                return 1;
            }
            normal_times(w, p, d, n);
            for (i = 0; i < w->as_lo; i++) z[i] = 0.0;
            for (i = w->as_lo; i < n; i++) {
                mpc_real v = 0.0;
                for (j = q; j < n; j++) v += J[i * n + j] * d[j];
                z[i] = v;
            }
            for (j = 0; j < q; j++) dn += d[j] * d[j];
            for (j = q; j < n; j++) zn += d[j] * d[j];
            dn += zn;
            for (k = q - 1; k >= 0; k--) { /* R rv = d[0..q); R's bound block is diagonal while as_lo */
                mpc_real v = d[k];
                for (j = k < w->as_lo ? w->as_lo : k + 1; j < q; j++) v -= w->as_R[k * n + j] * rv[j];
                rv[k] = v / w->as_R[k * n + k];
            }
            for (k = 0; k < q; k++) /* the dual step's limit: an active row's multiplier reaching 0 */
                if (rv[k] > 0.0 && u[w->as_act[k]] / rv[k] < t1) {
                    t1 = u[w->as_act[k]] / rv[k];
                    k1 = k;
                }
            sp = w->b[p] - row_value(w, x, p); /* n_p' x - b_p in the >= form: < 0 */
            if (zn > AS_EPS * dn) t2 = -sp / zn;
            t = t2 < t1 ? t2 : t1;
            if (!(t < INF)) { /* a row the active rows forbid: infeasible */
                w->iterations = it;
                return 1;
            }
            if (t2 < INF)
                for (i = 0; i < n; i++) x[i] += t * z[i];
            for (k = 0; k < q; k++) u[w->as_act[k]] -= t * rv[k];
            u[p] += t;
            if (t == t2) { /* the full step: row p holds and joins */
                add(w, p, d, n);
                break;
            }
            r = w->as_act[k1]; /* the partial step: row r's multiplier reached 0, it leaves */
            drop(w, k1, n);
            u[r] = 0.0;
            if (w->row_g[p] >= 0) w->g_dot[w->row_g[p]] = group_dot(w, x, w->row_g[p]); /* x moved: p's value */
        }
    }
    w->iterations = it;
    for (k = 0; k < w->n_d; k++) w->x[w->d_cols[k]] = x[k];
    for (i = 0; i < w->n_r; i++) w->x[w->r_cols[i]] = x[w->n_d + i];
    return 0;
}
