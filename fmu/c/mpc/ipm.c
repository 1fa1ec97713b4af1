/*
 * ipm.c -- a primal-dual interior-point solver (Mehrotra's predictor-corrector)
 * for the QP whose canonical data mpc_qp.c maps from the parameter vector:
 *
 *     min x'Px/2 + q'x   s.t.   A x + s = b,  s >= 0
 *
 * (Clarabel's form with a nonnegative cone only; cosim/control/codegen.py refuses
 * any other cone). Each iteration solves the KKT system by its normal
 * equations, (P + A' W A) dx = r with W = diag(z / s). The columns whose
 * block of that matrix is diagonal whatever W (no row of A holds two of
 * them, P couples none: the soft bounds' slacks here) are eliminated first;
 * the Schur complement on the rest (the moves) gets a dense Cholesky
 * factorisation. ipm_setup finds that split from A's fixed pattern, so
 * nothing here knows what the rows mean.
 *
 * Started as CVXOPT's coneqp starts (the least-squares point, shifted into
 * the cone); stops when the primal and dual residuals and the gap s'z are
 * below IPM_TOL relative to the data (1e-8, Clarabel's default tolerances).
 * Everything lives in the caller's IPMWork: no allocation, no global state.
 *
 * qp_solve, the controller's call, tries the dual active set first (qpas.c: exact, and several times
 * faster on this QP) and iterates here only where that returns unsolved.
 */
#include <math.h>
#include <string.h>

#include "mpc.h"

#define IPM_MAX_ITER 60
#ifdef MPC_FLOAT /* single precision resolves about 1e-7: the residuals stop near 1e-5 of the data */
#define IPM_TOL 1e-5
#else
#define IPM_TOL 1e-8
#endif
#define IPM_STEP 0.995 /* the fraction of the step to the cone's boundary taken */
#define N MPC_QP_N
#define NR MPC_QP_ROWS

/* Whether the map rows of CSC entries k1 and k2 (A's values as functions of the parameters) are equal (sign 1)
 * or opposite (sign -1) whatever the parameters. */
static int same_map(int k1, int k2, mpc_real sign) {
    int a = mpc_qp_map_ptr[k1], b = mpc_qp_map_ptr[k2];
    if (mpc_qp_map_ptr[k1 + 1] - a != mpc_qp_map_ptr[k2 + 1] - b) return 0;
    for (; a < mpc_qp_map_ptr[k1 + 1]; a++, b++)
        if (mpc_qp_map_col[a] != mpc_qp_map_col[b] || mpc_qp_map_val[a] != sign * mpc_qp_map_val[b]) return 0;
    return 1;
}

/* The groups of rows with equal or opposite R parts, and the D columns whose rows touch one group only. */
static void group_rows(IPMWork *w) {
    static const mpc_real signs[2] = {1.0, -1.0};
    int idx[NR * N]; /* (row, R position) -> CSC place, or -1 */
    int r, r2, j, k, c, g, t;
    for (k = 0; k < NR * N; k++) idx[k] = -1;
    for (j = 0; j < N; j++)
        if (!w->is_d[j])
            for (k = mpc_qp_A_ptr[j]; k < mpc_qp_A_ptr[j + 1]; k++) idx[mpc_qp_A_row[k] * N + w->col_pos[j]] = k;
    w->n_g = 0;
    for (r = 0; r < NR; r++) w->row_g[r] = -1;
    for (r = 0; r < NR; r++) {
        int any = 0;
        if (w->row_g[r] >= 0) continue;
        for (c = 0; c < w->n_r; c++) any |= idx[r * N + c] >= 0;
        if (!any) continue;
        g = w->n_g++;
        w->row_g[r] = g;
        w->row_s[r] = 1.0;
        for (c = 0; c < w->n_r; c++) w->g_idx[g * N + c] = idx[r * N + c];
        for (r2 = r + 1; r2 < NR; r2++) {
            if (w->row_g[r2] >= 0) continue;
            for (t = 0; t < 2; t++) {
                int ok = 1;
                for (c = 0; c < w->n_r && ok; c++) {
                    const int k1 = idx[r * N + c], k2 = idx[r2 * N + c];
                    ok = (k1 < 0) == (k2 < 0) && (k1 < 0 || same_map(k1, k2, signs[t]));
                }
                if (ok) {
                    w->row_g[r2] = g;
                    w->row_s[r2] = signs[t];
                    break;
                }
            }
        }
    }
    for (k = 0; k < w->n_d; k++) w->d_group[k] = -2; /* -2: no row with R entries yet */
    for (r = 0; r < NR; r++) {
        const int dk = w->row_d[r], gr = w->row_g[r];
        if (dk < 0 || gr < 0) continue;
        if (w->d_group[dk] == -2)
            w->d_group[dk] = gr;
        else if (w->d_group[dk] != gr)
            w->d_group[dk] = -1;
    }
}

int mpc_cholesky(mpc_real *K, int n) {
    int i, j, k;
    for (j = 0; j < n; j++) {
        mpc_real d = K[j * n + j];
        for (k = 0; k < j; k++) d -= K[j * n + k] * K[j * n + k];
        if (!(d > 0.0) || !isfinite(d)) return 1;
        d = m_sqrt(d);
        K[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            mpc_real v = K[i * n + j];
            for (k = 0; k < j; k++) v -= K[i * n + k] * K[j * n + k];
            K[i * n + j] = v / d;
        }
    }
    return 0;
}

void ipm_setup(IPMWork *w) {
    int j, k, e, r;
    /* D, greedily from the last column: no off-diagonal P entry, no row shared with a column already in D */
    for (r = 0; r < NR; r++) w->row_d[r] = -1;
    for (j = N - 1; j >= 0; j--) {
        int ok = 1;
        for (k = 0; k < N && ok; k++)
            for (e = mpc_qp_P_ptr[k]; e < mpc_qp_P_ptr[k + 1] && ok; e++)
                if ((k == j) != (mpc_qp_P_row[e] == j)) ok = 0; /* an entry (i, j) or (j, k) off the diagonal */
        for (k = mpc_qp_A_ptr[j]; k < mpc_qp_A_ptr[j + 1] && ok; k++) ok = w->row_d[mpc_qp_A_row[k]] < 0;
        w->is_d[j] = ok;
        if (ok)
            for (k = mpc_qp_A_ptr[j]; k < mpc_qp_A_ptr[j + 1]; k++) w->row_d[mpc_qp_A_row[k]] = j;
    }
    w->n_r = w->n_d = 0;
    for (j = 0; j < N; j++) {
        if (w->is_d[j]) {
            w->col_pos[j] = w->n_d;
            w->d_cols[w->n_d++] = j;
        } else {
            w->col_pos[j] = w->n_r;
            w->r_cols[w->n_r++] = j;
        }
    }
    for (r = 0; r < NR; r++)
        if (w->row_d[r] >= 0) w->row_d[r] = w->col_pos[w->row_d[r]];
    group_rows(w);
    /* P's blocks (constant) */
    memset(w->P_d, 0, sizeof w->P_d);
    memset(w->P_r, 0, sizeof w->P_r);
    for (j = 0; j < N; j++)
        for (k = mpc_qp_P_ptr[j]; k < mpc_qp_P_ptr[j + 1]; k++) {
            const int i = mpc_qp_P_row[k];
            if (w->is_d[j]) {
                w->P_d[w->col_pos[j]] += mpc_qp_P_val[k];
            } else {
                w->P_r[w->col_pos[i] * w->n_r + w->col_pos[j]] += mpc_qp_P_val[k];
                if (i != j) w->P_r[w->col_pos[j] * w->n_r + w->col_pos[i]] += mpc_qp_P_val[k];
            }
        }
    for (r = 0; r < MPC_QP_A_NNZ + MPC_QP_B_NNZ; r++)
        for (k = mpc_qp_map_ptr[r]; k < mpc_qp_map_ptr[r + 1]; k++) w->map_row[k] = r;
    qpas_setup(w);
}

/* y = A x */
static void a_times(IPMWork *w, const mpc_real *x, mpc_real *y) {
    const int nr = w->n_r;
    mpc_real xr[N];
    int i, g, r;
    for (i = 0; i < nr; i++) xr[i] = x[w->r_cols[i]];
    for (g = 0; g < w->n_g; g++) {
        const mpc_real *a = w->a_g + g * nr;
        mpc_real v = 0.0;
        for (i = 0; i < nr; i++) v += a[i] * xr[i];
        w->g_dot[g] = v;
    }
    for (r = 0; r < NR; r++) {
        mpc_real v = w->row_g[r] >= 0 ? w->row_s[r] * w->g_dot[w->row_g[r]] : 0.0;
        if (w->row_d[r] >= 0) v += w->a_d[r] * x[w->d_cols[w->row_d[r]]];
        y[r] = v;
    }
}

/* y = A' z */
static void at_times(IPMWork *w, const mpc_real *z, mpc_real *y) {
    const int nr = w->n_r;
    mpc_real yr[N];
    int i, g, r;
    for (g = 0; g < w->n_g; g++) w->g_dot[g] = 0.0;
    for (i = 0; i < w->n_d; i++) y[w->d_cols[i]] = 0.0;
    for (r = 0; r < NR; r++) {
        if (w->row_g[r] >= 0) w->g_dot[w->row_g[r]] += w->row_s[r] * z[r];
        if (w->row_d[r] >= 0) y[w->d_cols[w->row_d[r]]] += w->a_d[r] * z[r];
    }
    memset(yr, 0, nr * sizeof *yr);
    for (g = 0; g < w->n_g; g++) {
        const mpc_real *a = w->a_g + g * nr, f = w->g_dot[g];
        for (i = 0; i < nr; i++) yr[i] += a[i] * f;
    }
    for (i = 0; i < nr; i++) y[w->r_cols[i]] = yr[i];
}

/* y = P x */
static void p_times(const IPMWork *w, const mpc_real *x, mpc_real *y) {
    const int nr = w->n_r;
    int i, k;
    for (i = 0; i < w->n_d; i++) y[w->d_cols[i]] = w->P_d[i] * x[w->d_cols[i]];
    for (i = 0; i < nr; i++) {
        mpc_real v = 0.0;
        for (k = 0; k < nr; k++) v += w->P_r[i * nr + k] * x[w->r_cols[k]];
        y[w->r_cols[i]] = v;
    }
}

/* P + A' diag(wt) A in blocks: d (its diagonal D block), the D-R coupling (c_d times a group's vector, or a
 * row of K_rd) and the Schur complement K_RR - K_RD diag(d)^-1 K_DR, factored as L L' (lower triangle of K).
 * A D column that touches one group only enters that group's weight: K_RR = P_RR + sum_g g_w a_g a_g'.
 * Returns 0 on success. */
static int factor(IPMWork *w, const mpc_real *wt) {
    const int nr = w->n_r, nd = w->n_d;
    mpc_real *K = w->K, *Krd = w->K_rd;
    int i, j, k, r, g;
    memcpy(K, w->P_r, nr * nr * sizeof *K);
    memcpy(w->d, w->P_d, nd * sizeof *w->d);
    for (g = 0; g < w->n_g; g++) w->g_w[g] = 0.0;
    for (k = 0; k < nd; k++) {
        w->c_d[k] = 0.0;
        if (w->d_group[k] == -1) memset(Krd + k * nr, 0, nr * sizeof *Krd);
    }
    for (r = 0; r < NR; r++) {
        const int dk = w->row_d[r], gr = w->row_g[r];
        if (gr >= 0) w->g_w[gr] += wt[r];
        if (dk < 0) continue;
        w->d[dk] += wt[r] * w->a_d[r] * w->a_d[r];
        if (gr < 0) continue;
        if (w->d_group[dk] == gr) {
            w->c_d[dk] += w->row_s[r] * wt[r] * w->a_d[r];
        } else { /* a D column coupled to several groups: its row of K_RD, dense */
            const mpc_real f = w->row_s[r] * wt[r] * w->a_d[r], *a = w->a_g + gr * nr;
            for (i = 0; i < nr; i++) Krd[k * nr + i] += f * a[i];
        }
    }
    for (k = 0; k < nd; k++) {
        if (!(w->d[k] > 0.0) || !isfinite(w->d[k])) return 1;
        if (w->d_group[k] >= 0) w->g_w[w->d_group[k]] -= w->c_d[k] * w->c_d[k] / w->d[k];
    }
    for (g = 0; g < w->n_g; g++) {
        const mpc_real *a = w->a_g + g * nr, f = w->g_w[g];
        for (i = 0; i < nr; i++) {
            const mpc_real fa = f * a[i];
            mpc_real *row = K + i * nr;
            for (j = 0; j <= i; j++) row[j] += fa * a[j];
        }
    }
    for (k = 0; k < nd; k++) {
        const mpc_real *v = Krd + k * nr, inv = 1.0 / w->d[k];
        if (w->d_group[k] != -1) continue;
        for (i = 0; i < nr; i++) {
            const mpc_real vi = v[i] * inv;
            mpc_real *row = K + i * nr;
            for (j = 0; j <= i; j++) row[j] -= vi * v[j];
        }
    }
    return mpc_cholesky(K, nr);
}

/* A D column's coupling to R: c_d a_g, or its row of K_rd. */
static const mpc_real *coupling(const IPMWork *w, int k, mpc_real *scale) {
    if (w->d_group[k] >= 0) {
        *scale = w->c_d[k];
        return w->a_g + w->d_group[k] * w->n_r;
    }
    *scale = w->d_group[k] == -1 ? 1.0 : 0.0;
    return w->K_rd + k * w->n_r;
}

/* x = (P + A'WA)^-1 x by the blocks of factor() */
static void kkt_solve(IPMWork *w, mpc_real *x) {
    const int nr = w->n_r, nd = w->n_d;
    const mpc_real *K = w->K;
    mpc_real *y = w->y_r;
    int i, k;
    for (i = 0; i < nr; i++) y[i] = x[w->r_cols[i]];
    for (k = 0; k < nd; k++) { /* r_R - K_RD diag(d)^-1 r_D */
        mpc_real c;
        const mpc_real *v = coupling(w, k, &c), f = c * x[w->d_cols[k]] / w->d[k];
        if (f != 0.0)
            for (i = 0; i < nr; i++) y[i] -= v[i] * f;
    }
    for (i = 0; i < nr; i++) {
        mpc_real v = y[i];
        for (k = 0; k < i; k++) v -= K[i * nr + k] * y[k];
        y[i] = v / K[i * nr + i];
    }
    for (i = nr - 1; i >= 0; i--) {
        mpc_real v = y[i];
        for (k = i + 1; k < nr; k++) v -= K[k * nr + i] * y[k];
        y[i] = v / K[i * nr + i];
    }
    for (i = 0; i < nr; i++) x[w->r_cols[i]] = y[i];
    for (k = 0; k < nd; k++) { /* x_D = (r_D - K_DR x_R) / d */
        mpc_real c, acc = 0.0;
        const mpc_real *v = coupling(w, k, &c);
        if (c != 0.0)
            for (i = 0; i < nr; i++) acc += v[i] * y[i];
        x[w->d_cols[k]] = (x[w->d_cols[k]] - c * acc) / w->d[k];
    }
}

/* The Newton direction for the complementarity residual rc (the factor of W = z/s is in w->K). */
static void direction(IPMWork *w, const mpc_real *rc, mpc_real *dx, mpc_real *ds, mpc_real *dz) {
    int i;
    for (i = 0; i < NR; i++) w->t[i] = w->w[i] * w->rp[i] - rc[i] / w->s[i];
    at_times(w, w->t, dx);
    for (i = 0; i < N; i++) dx[i] = -w->rd[i] - dx[i];
    kkt_solve(w, dx);
    a_times(w, dx, dz);
    for (i = 0; i < NR; i++) {
        dz[i] = w->w[i] * (dz[i] + w->rp[i]) - rc[i] / w->s[i];
        ds[i] = -(rc[i] + w->s[i] * dz[i]) / w->z[i];
    }
}

/* The largest step in (0, cap] that keeps s + a ds and z + a dz nonnegative. */
static mpc_real max_step(const IPMWork *w, const mpc_real *ds, const mpc_real *dz, mpc_real cap) {
    mpc_real a = cap;
    int i;
    for (i = 0; i < NR; i++) {
        if (ds[i] < 0.0 && -w->s[i] / ds[i] < a) a = -w->s[i] / ds[i];
        if (dz[i] < 0.0 && -w->z[i] / dz[i] < a) a = -w->z[i] / dz[i];
    }
    return a;
}

static mpc_real norm_inf(const mpc_real *v, int n) {
    mpc_real m = 0.0;
    int i;
    for (i = 0; i < n; i++)
        if (m_fabs(v[i]) > m) m = m_fabs(v[i]);
    return m;
}

/* Shift v into the cone, as CVXOPT does: v + (1 + max(-v)) if any entry is not positive. */
static void into_cone(mpc_real *v) {
    mpc_real shift = -v[0];
    int i;
    for (i = 1; i < NR; i++)
        if (-v[i] > shift) shift = -v[i];
    if (shift >= 0.0)
        for (i = 0; i < NR; i++) v[i] += 1.0 + shift;
}

/* the canonical data: q, A and b as mpc_qp.c's linear maps of the parameter vector, A by its groups */
static void load(IPMWork *w, const mpc_real *param) {
    const int nr = w->n_r;
    int i, j, k;
    for (i = 0; i < N; i++) {
        mpc_real v = 0.0;
        for (k = mpc_qp_q_ptr[i]; k < mpc_qp_q_ptr[i + 1]; k++) v += mpc_qp_q_val[k] * param[mpc_qp_q_col[k]];
        w->q[i] = v;
    }
    /* entry by entry (most values are one parameter's), each into its row of the map (map_row): A's values
     * (the map gives -A), then b's */
    memset(w->A_val, 0, sizeof w->A_val);
    memset(w->b, 0, sizeof w->b);
    for (k = 0; k < mpc_qp_map_ptr[MPC_QP_A_NNZ + MPC_QP_B_NNZ]; k++) {
        const int r = w->map_row[k];
        const mpc_real v = mpc_qp_map_val[k] * param[mpc_qp_map_col[k]];
        if (r < MPC_QP_A_NNZ)
            w->A_val[r] -= v;
        else
            w->b[mpc_qp_b_row[r - MPC_QP_A_NNZ]] += v;
    }
    for (j = 0; j < N; j++)
        if (w->is_d[j])
            for (k = mpc_qp_A_ptr[j]; k < mpc_qp_A_ptr[j + 1]; k++) w->a_d[mpc_qp_A_row[k]] = w->A_val[k];
    for (j = 0; j < w->n_g; j++)
        for (i = 0; i < nr; i++) {
            const int at = w->g_idx[j * N + i];
            w->a_g[j * nr + i] = at >= 0 ? w->A_val[at] : 0.0;
        }
}

static int ipm_iterate(IPMWork *w) {
    int i, it;
    mpc_real bnorm, qnorm;
    bnorm = norm_inf(w->b, NR);
    qnorm = norm_inf(w->q, N);
    w->iterations = 0;

    /* start: the least-squares point x of (P + A'A) x = A'b - q, s = b - A x, z = -s, both shifted into the cone */
    for (i = 0; i < NR; i++) w->w[i] = 1.0;
    if (factor(w, w->w)) return 2;
    at_times(w, w->b, w->x);
    for (i = 0; i < N; i++) w->x[i] -= w->q[i];
    kkt_solve(w, w->x);
    a_times(w, w->x, w->s);
    for (i = 0; i < NR; i++) {
        w->s[i] = w->b[i] - w->s[i];
        w->z[i] = -w->s[i];
    }
    into_cone(w->s);
    into_cone(w->z);

    for (it = 0; it < IPM_MAX_ITER; it++) {
        mpc_real gap = 0.0, mu, mu_aff = 0.0, sigma, alpha, pcost = 0.0;
        a_times(w, w->x, w->rp);
        for (i = 0; i < NR; i++) w->rp[i] += w->s[i] - w->b[i];
        p_times(w, w->x, w->rd);
        for (i = 0; i < N; i++) pcost += w->x[i] * (0.5 * w->rd[i] + w->q[i]);
        at_times(w, w->z, w->r);
        for (i = 0; i < N; i++) w->rd[i] += w->q[i] + w->r[i];
        for (i = 0; i < NR; i++) gap += w->s[i] * w->z[i];
        w->iterations = it;
        if (!isfinite(gap) || !isfinite(pcost)) return 2;
        if (norm_inf(w->rp, NR) <= IPM_TOL * (1.0 + bnorm) && norm_inf(w->rd, N) <= IPM_TOL * (1.0 + qnorm) &&
            (gap <= IPM_TOL || gap <= IPM_TOL * m_fabs(pcost)))
            return 0;
        mu = gap / NR;
        for (i = 0; i < NR; i++) w->w[i] = w->z[i] / w->s[i];
        if (factor(w, w->w)) return 2;
        /* predictor: the affine-scaling direction */
        for (i = 0; i < NR; i++) w->rc[i] = w->s[i] * w->z[i];
        direction(w, w->rc, w->dx, w->ds, w->dz);
        alpha = max_step(w, w->ds, w->dz, 1.0);
        for (i = 0; i < NR; i++) mu_aff += (w->s[i] + alpha * w->ds[i]) * (w->z[i] + alpha * w->dz[i]);
        mu_aff /= NR;
        sigma = mu_aff / mu;
        sigma = sigma * sigma * sigma;
        /* corrector: centred, with the second-order term of the predictor */
        for (i = 0; i < NR; i++) w->rc[i] = w->s[i] * w->z[i] + w->ds[i] * w->dz[i] - sigma * mu;
        direction(w, w->rc, w->dx2, w->ds2, w->dz2);
        alpha = IPM_STEP * max_step(w, w->ds2, w->dz2, 2.0);
        if (alpha > 1.0) alpha = 1.0;
        for (i = 0; i < N; i++) w->x[i] += alpha * w->dx2[i];
        for (i = 0; i < NR; i++) {
            w->s[i] += alpha * w->ds2[i];
            w->z[i] += alpha * w->dz2[i];
        }
    }
    w->iterations = IPM_MAX_ITER;
    return 1;
}

int ipm_solve(IPMWork *w, const mpc_real *param) {
    load(w, param);
    w->method = 1;
    return ipm_iterate(w);
}

int qp_solve(IPMWork *w, const mpc_real *param) {
    load(w, param);
#ifndef MPC_IPM_ONLY /* -DMPC_IPM_ONLY: the interior point alone (benchmarks/c_step.py compares the two) */
    w->method = 0;
    if (qpas_solve(w) == 0) return 0;
#endif
    w->method = 1;
    return ipm_iterate(w);
}
