/*
 * mpc.c -- one step of the LTV MPC: reference, linearisation, condensing, QP
 * data, solve (qpas.c, ipm.c), saturation and fallback. It is cosim/control/mpc's
 * condensed form (LTVMPC.solve, Condenser.prediction and .values) for eq. 21's
 * lagged velocity model, with its options: the LQR terminal cost (by
 * doubling, where W_x = W_y), the weights on and bound of the duty
 * increments, and the current bound; tests hold the two equal. Its
 * linear-algebra kit (expm, products, solves, the Riccati equation) is linalg.c.
 *
 * Matrices are row-major; the QP's parameter vector is column-major, as
 * cvxpy lays it out.
 */
#define _POSIX_C_SOURCE 199309L
#include "mpc.h"
#include "linalg.h"

#include <math.h>
#include <stdarg.h>
#include <string.h>
#if !defined(MPC_NO_CLOCK) && !defined(_WIN32)
#include <time.h>
#endif

#define P_ MPC_P
#define M_ MPC_M
#define NU MPC_NU
#define PI 3.14159265358979323846

/* models/plant.py's MASS_STEP: the model is re-derived once the tank mass has moved this far [kg] */
#define MASS_STEP 0.05

#ifdef MPC_NO_CLOCK /* a bare-metal target: no wall clock (the solve time is 0; the PIL counts instructions) */
static double now(void) { return 0.0; }
#elif defined(_WIN32) /* Windows' performance counter (clock_gettime would tie the DLL to libwinpthread) */
__declspec(dllimport) int __stdcall QueryPerformanceCounter(long long *count);
__declspec(dllimport) int __stdcall QueryPerformanceFrequency(long long *frequency);
static double now(void) {
    long long count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count / (double)frequency;
}
#else
static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
#endif

/* -- the reference ------------------------------------------------------------------------ */

static void axis(const MPCAxis *a, mpc_real t, mpc_real out[3]) {
    int k;
    out[0] = a->offset + a->rate * t;
    out[1] = a->rate;
    out[2] = 0.0;
    for (k = 0; k < a->n_terms; k++) {
        mpc_real arg = a->freq[k] * t + a->phase[k], c = m_cos(arg), s = m_sin(arg);
        out[0] += a->amp[k] * c;
        out[1] -= a->amp[k] * a->freq[k] * s;
        out[2] -= a->amp[k] * a->freq[k] * a->freq[k] * c;
    }
}

void mpc_reference(const MPCSettings *set, mpc_real t, mpc_real out[5]) {
    mpc_real x[3], y[3], speed2;
    axis(&set->ref_x, t, x);
    axis(&set->ref_y, t, y);
    speed2 = x[1] * x[1] + y[1] * y[1];
    out[0] = x[0];
    out[1] = y[0];
    out[2] = m_atan2(y[1], x[1]);
    out[3] = m_sqrt(speed2);
    out[4] = speed2 > 1e-18 ? (x[1] * y[2] - y[1] * x[2]) / speed2 : 0.0;
}

static mpc_real wrap(mpc_real a) { /* to (-pi, pi], as Python's (a + pi) % (2 pi) - pi */
    mpc_real w = m_fmod(a + PI, 2.0 * PI);
    if (w < 0.0) w += 2.0 * PI;
    w -= PI;
    return w == -PI ? PI : w;
}

/* -- the prediction model -------------------------------------------------------------------- */

/* A (4x4), B (4x2) of eq. 9 at tank mass m_h (models/plant.py's linear_matrices). */
static void linear_matrices(const MPCSettings *p, mpc_real m_h, mpc_real *A, mpc_real *B) {
    const mpc_real rG = p->r_w / p->P_G, D = p->L_L + p->L_R, rG2_D = rG * rG / D, m = p->m_b + m_h;
    const mpc_real a_l = p->K_r + p->K_v * rG2_D * p->L_R, a_r = p->K_r + p->K_v * rG2_D * p->L_L;
    const mpc_real b_l = p->J_m + m * rG2_D * p->L_R, b_r = p->J_m + m * rG2_D * p->L_L;
    const mpc_real c_l = p->K_r * p->L_L + p->K_w * rG2_D, c_r = p->K_r * p->L_R + p->K_w * rG2_D;
    const mpc_real d_l = p->J_m * p->L_L + p->J_B * rG2_D, d_r = p->J_m * p->L_R + p->J_B * rG2_D;
    const mpc_real S = b_l * d_r + b_r * d_l, Kb = p->K_b, La = p->L_a;
    const mpc_real a[16] = {-(p->R_a + p->R_z) / La,
                          -p->R_z / La,
                          -Kb / La,
                          0.0,
                          -p->R_z / La,
                          -(p->R_a + p->R_z) / La,
                          0.0,
                          -Kb / La,
                          Kb * (d_r + b_r * p->L_L) / S,
                          Kb * (d_r - b_r * p->L_R) / S,
                          -(d_r * a_l + b_r * c_l) / S,
                          -(d_r * a_r - b_r * c_r) / S,
                          Kb * (d_l - b_l * p->L_L) / S,
                          Kb * (d_l + b_l * p->L_R) / S,
                          -(d_l * a_l - b_l * c_l) / S,
                          -(d_l * a_r + b_l * c_r) / S};
    memcpy(A, a, sizeof a);
    memset(B, 0, 8 * sizeof *B);
    B[0] = B[3] = p->U_0 / La;
}

/* Re-derive everything that depends only on the tank mass (LTVMPC.set_mass, _precompute_dynamics). */
static void set_mass(MPCWork *w, mpc_real m_h) {
    const MPCSettings *p = &w->set;
    mpc_real A[16], B[8], M[36], E[36];
    const mpc_real rG = p->r_w / p->P_G, D = p->L_L + p->L_R, g = rG / D, Ts = p->Ts;
    int i, j, k, r, c;
    linear_matrices(p, m_h, A, B);
    memset(M, 0, sizeof M);
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) M[i * 6 + j] = A[i * 4 + j] * Ts;
        for (j = 0; j < 2; j++) M[i * 6 + 4 + j] = B[i * 2 + j] * Ts;
    }
    mpc_expm6(M, E);
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) w->Ad[i * 4 + j] = E[i * 6 + j];
        for (j = 0; j < 2; j++) w->Bd[i * 2 + j] = E[i * 6 + 4 + j];
    }
    memset(w->Cd, 0, sizeof w->Cd);
    w->Cd[2] = g * p->L_R;
    w->Cd[3] = g * p->L_L;
    w->Cd[6] = -g;
    w->Cd[7] = g;
    /* the steady state that holds unit (v, omega): wheel speeds, then currents, then duties (steady_state) */
    for (c = 0; c < 2; c++) {
        const mpc_real v = c == 0 ? 1.0 : 0.0, om = c == 0 ? 0.0 : 1.0;
        const mpc_real aa = v * D / rG, bb = om * D / rG, wl = (aa - p->L_L * bb) / D, wr = wl + bb;
        /* i = -A[2:4, 0:2]^-1 A[2:4, 2:4] w */
        const mpc_real r0 = A[10] * wl + A[11] * wr, r1 = A[14] * wl + A[15] * wr;
        const mpc_real det = A[8] * A[13] - A[9] * A[12];
        const mpc_real il = -(A[13] * r0 - A[9] * r1) / det, ir = -(-A[12] * r0 + A[8] * r1) / det;
        const mpc_real x[4] = {il, ir, wl, wr};
        for (r = 0; r < 4; r++) w->x_of_ref[r * 2 + c] = x[r];
        for (r = 0; r < 2; r++) {
            mpc_real v2 = 0.0;
            for (k = 0; k < 4; k++) v2 += A[r * 4 + k] * x[k];
            w->u_of_ref[r * 2 + c] = -v2 / B[r * 2 + r];
        }
    }
    for (r = 0; r < 4; r++)
        for (c = 0; c < 2; c++) {
            mpc_real v = 0.0;
            for (k = 0; k < 4; k++) v += w->Ad[r * 4 + k] * w->x_of_ref[k * 2 + c];
            for (k = 0; k < 2; k++) v += w->Bd[r * 2 + k] * w->u_of_ref[k * 2 + c];
            w->drift[r * 2 + c] = v;
        }
    /* Mx(i) = d x_D(i) / d moves, Vx(i) = C_D Mx(i), stages 0..P */
    memset(w->Mx, 0, sizeof w->Mx);
    for (i = 0; i < P_; i++) {
        const mpc_real *cur = w->Mx + i * 4 * NU;
        mpc_real *next = w->Mx + (i + 1) * 4 * NU;
        const int mv = i < M_ - 1 ? i : M_ - 1;
        for (r = 0; r < 4; r++)
            for (c = 0; c < NU; c++) {
                mpc_real v = 0.0;
                for (k = 0; k < 4; k++) v += w->Ad[r * 4 + k] * cur[k * NU + c];
                next[r * NU + c] = v;
            }
        for (r = 0; r < 4; r++)
            for (k = 0; k < 2; k++) next[r * NU + 2 * mv + k] += w->Bd[r * 2 + k];
    }
    for (i = 0; i <= P_; i++)
        for (r = 0; r < 2; r++)
            for (c = 0; c < NU; c++) {
                mpc_real v = 0.0;
                for (k = 0; k < 4; k++) v += w->Cd[r * 4 + k] * w->Mx[(i * 4 + k) * NU + c];
                w->Vx[(i * 2 + r) * NU + c] = v;
            }
    /* the heading error's sensitivity: As(i) = Ts sum_{k<i} of the omega row of Vuse(k) = Vx(k-1) */
    memset(w->As, 0, sizeof w->As);
    for (i = 1; i <= P_; i++)
        for (c = 0; c < NU; c++)
            w->As[i * NU + c] = w->As[(i - 1) * NU + c] + (i >= 2 ? Ts * w->Vx[((i - 2) * 2 + 1) * NU + c] : 0.0);
    /* the speeds' map of the moves: Vx(i-1) at stage i (lagged), Vx(i) in velocity mode */
    for (i = 1; i <= P_; i++)
        for (r = 0; r < 2; r++)
            memcpy(w->Gv + (2 * (i - 1) + r) * NU, w->Vx + ((p->mode == MPC_VELOCITY ? i : i - 1) * 2 + r) * NU,
                   NU * sizeof(mpc_real));
    w->lin_mass = m_h;
    w->mem.m_lin = m_h;
    w->tail_state = 0; /* the terminal weight depends on the model */
}

/* -- set-up -------------------------------------------------------------------------------- */

static int bad(mpc_real v) { return !isfinite(v); }

const char *mpc_check(const MPCSettings *s, char *why, int size) {
    const mpc_real plant_pos[] = {s->R_a, s->L_a, s->K_b, s->U_0, s->J_m, s->P_G, s->r_w, s->m_b, s->J_B, s->L_L, s->L_R};
    const char *pos_names[] = {"R_a", "L_a", "K_b", "U_0", "J_m", "P_G", "r_w", "m_b", "J_B", "L_L", "L_R"};
    const mpc_real plant_nonneg[] = {s->R_z, s->K_r, s->K_v, s->K_w, s->m_h0};
    const char *nonneg_names[] = {"R_z", "K_r", "K_v", "K_w", "m_h0"};
    const MPCAxis *axes[2] = {&s->ref_x, &s->ref_y};
    int i, k;
    if (s->P < s->m) {
        MPC_WHY(why, size, "P must be >= m (prediction horizon %d < control horizon %d)", s->P, s->m);
        return why;
    }
    if (s->P != MPC_P || s->m != MPC_M) {
        MPC_WHY(why, size,
                 "this controller was generated for P = %d, m = %d, not P = %d, m = %d; "
                 "generate it for them with cosim build-fmu --controller --scenario",
                 MPC_P, MPC_M, s->P, s->m);
        return why;
    }
    if (!(s->Ts > 0) || bad(s->Ts)) {
        MPC_WHY(why, size, "Ts must be positive and finite, got %g", s->Ts);
        return why;
    }
    for (i = 0; i < 3; i++)
        if (bad(s->W[i]) || s->W[i] < 0) {
            MPC_WHY(why, size, "the output weight W[%d] must be finite and >= 0, got %g", i, s->W[i]);
            return why;
        }
    for (i = 0; i < 2; i++)
        if (bad(s->L[i]) || !(s->L[i] > 0)) {
            MPC_WHY(why, size, "the move weight L[%d] must be finite and > 0, got %g", i, s->L[i]);
            return why;
        }
    if (s->v_max != MPC_QP_V_MAX || s->omega_max != MPC_QP_OMEGA_MAX || s->u_max != MPC_QP_U_MAX ||
        s->slack_weight != MPC_QP_SLACK_WEIGHT) {
        MPC_WHY(why, size,
                 "this controller's QP has v_max = %g, omega_max = %g, u_max = %g, slack_weight = %g built in; "
                 "generate it for others with cosim build-fmu --controller --scenario",
                 MPC_QP_V_MAX, MPC_QP_OMEGA_MAX, MPC_QP_U_MAX, MPC_QP_SLACK_WEIGHT);
        return why;
    }
    if (s->terminal != 0 && s->terminal != 1) {
        MPC_WHY(why, size, "terminal must be 0 (none) or 1 (the LQR cost-to-go), got %d", s->terminal);
        return why;
    }
    if (s->terminal && s->mode == MPC_TRACKING && s->W[0] != s->W[1]) {
        MPC_WHY(why, size, "the terminal weight needs W_x = W_y here (got %g, %g); or set terminal = 0", s->W[0],
                 s->W[1]);
        return why;
    }
    for (i = 0; i < 2; i++)
        if (bad(s->du_weight[i]) || s->du_weight[i] < 0) {
            MPC_WHY(why, size, "the increment weight du_weight[%d] must be finite and >= 0, got %g", i,
                     s->du_weight[i]);
            return why;
        }
    if (s->i_max != MPC_QP_I_MAX) {
        MPC_WHY(why, size,
                 "this controller's QP has i_max = %g built in; generate it for others with "
                 "cosim build-fmu --controller --scenario",
                 MPC_QP_I_MAX);
        return why;
    }
    if (s->du_max != MPC_QP_DU_MAX || s->du_soft != MPC_QP_DU_SOFT) {
        MPC_WHY(why, size,
                 "this controller's QP has du_max = %g (soft: %d) built in; generate it for others with "
                 "cosim build-fmu --controller --scenario",
                 MPC_QP_DU_MAX, MPC_QP_DU_SOFT);
        return why;
    }
    if (s->mode != MPC_TRACKING && s->mode != MPC_VELOCITY) {
        MPC_WHY(why, size, "mode must be 0 (tracking) or 1 (velocity), got %d", s->mode);
        return why;
    }
    if (s->delay_comp != 0 && s->delay_comp != 1) {
        MPC_WHY(why, size, "delay compensation must be 0 (off) or 1 (on), got %d", s->delay_comp);
        return why;
    }
    if (s->safe_stop_after < 0) {
        MPC_WHY(why, size, "safe_stop_after must be >= 0 (0: never), got %d", s->safe_stop_after);
        return why;
    }
    for (i = 0; i < 11; i++)
        if (bad(plant_pos[i]) || !(plant_pos[i] > 0)) {
            MPC_WHY(why, size, "plant parameter %s must be positive and finite, got %g", pos_names[i], plant_pos[i]);
            return why;
        }
    for (i = 0; i < 5; i++)
        if (bad(plant_nonneg[i]) || plant_nonneg[i] < 0) {
            MPC_WHY(why, size, "plant parameter %s must be finite and >= 0, got %g", nonneg_names[i],
                     plant_nonneg[i]);
            return why;
        }
    for (i = 0; i < 2; i++) {
        const MPCAxis *a = axes[i];
        if (a->n_terms < 0 || a->n_terms > MPC_TERMS) {
            MPC_WHY(why, size, "reference axis %c has %d terms; at most %d", "xy"[i], a->n_terms, MPC_TERMS);
            return why;
        }
        if (bad(a->offset) || bad(a->rate)) {
            MPC_WHY(why, size, "reference axis %c: offset and rate must be finite", "xy"[i]);
            return why;
        }
        for (k = 0; k < a->n_terms; k++)
            if (bad(a->amp[k]) || bad(a->freq[k]) || bad(a->phase[k])) {
                MPC_WHY(why, size, "reference axis %c: term %d must be finite", "xy"[i], k + 1);
                return why;
            }
    }
    return NULL;
}

unsigned long mpc_work_size(void) { return (unsigned long)sizeof(MPCWork); }

static int hold(int i) { return i < M_ - 1 ? i : M_ - 1; } /* the move stage i applies */

void mpc_init(MPCWork *w, const MPCSettings *set) {
    int i, j, c, r;
    memset(w, 0, sizeof *w);
    w->set = *set;
    w->mem.m_lin = -1.0;
    w->lin_mass = -1.0;
    /* the moves' weights (each move counted for the stages that hold it) ... */
    for (j = 0; j < M_; j++)
        for (c = 0; c < 2; c++)
            w->H_const[(2 * j + c) * NU + 2 * j + c] = (j < M_ - 1 ? 1.0 : (mpc_real)(P_ - M_ + 1)) * set->L[c];
    /* ... and the increments': delta(i) = u(i) - u(i-1) = Dflat u + delta0, weighted by du_weight */
    for (i = 0; i < P_; i++)
        for (c = 0; c < 2; c++) {
            mpc_real *row = w->Dflat + (2 * i + c) * NU;
            row[2 * hold(i) + c] += 1.0;
            if (i > 0) row[2 * hold(i - 1) + c] -= 1.0;
            for (j = 0; j < NU; j++)
                for (r = 0; r < NU; r++) w->H_const[j * NU + r] += set->du_weight[c] * row[j] * row[r];
        }
    ipm_setup(&w->ipm);
}

/* -- one step ------------------------------------------------------------------------------- */

/* L L' = H (NU x NU) and Rinv = (L')^-1, upper triangular: R = L' is LAPACK's dpotrf factor. */
static int cholesky_inverse(mpc_real *H, mpc_real *Rinv) {
    mpc_real L[NU * NU], Li[NU * NU];
    int i, j, k;
    memcpy(L, H, sizeof L);
    if (mpc_cholesky(L, NU)) return 1;
    memset(Li, 0, sizeof Li);
    for (j = 0; j < NU; j++) { /* column j of L^-1 by forward substitution */
        Li[j * NU + j] = 1.0 / L[j * NU + j];
        for (i = j + 1; i < NU; i++) {
            mpc_real v = 0.0;
            for (k = j; k < i; k++) v -= L[i * NU + k] * Li[k * NU + j];
            Li[i * NU + j] = v / L[i * NU + i];
        }
    }
    for (i = 0; i < NU; i++)
        for (j = 0; j < NU; j++) Rinv[i * NU + j] = Li[j * NU + i];
    return 0;
}

/* v within [lo, hi]. */
static mpc_real clamp(mpc_real v, mpc_real lo, mpc_real hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* Saturation to [-1, 1]; a NaN (a model that extreme parameters broke) gives 0: the motors brake. */
static mpc_real clip1(mpc_real v) { return v > 1.0 ? 1.0 : (v < -1.0 ? -1.0 : (v == v ? v : 0.0)); }

/* The QP failed: the previous plan shifted by a stage (its last move repeated), else the clipped steady state;
 * either way the move from the duty applied last within du_max, where it is set (LTVMPC._fallback). */
static void fallback(MPCWork *w, mpc_real u[2]) {
    MPCMemory *m = &w->mem;
    int r;
    if (m->has_plan != 0.0) {
        memmove(m->plan, m->plan + 2, (2 * P_ - 2) * sizeof(mpc_real));
        u[0] = clip1(m->plan[0]);
        u[1] = clip1(m->plan[1]);
    } else {
        u[0] = clip1(w->u_ref[0]);
        u[1] = clip1(w->u_ref[1]);
    }
    if (MPC_QP_DU_MAX > 0.0)
        for (r = 0; r < 2; r++) u[r] = m->last_u[r] + clamp(u[r] - m->last_u[r], -MPC_QP_DU_MAX, MPC_QP_DU_MAX);
}

/* -- the terminal weight: the LQR cost-to-go of the tail (LTVMPC.terminal_weight, W_x = W_y) ------------ */

/* The tail's weight in the reference's frame at (v_r, omega_r): W0 = P - Q on the error states. 0 if none. */
static int tail_weight(MPCWork *w, mpc_real v_r, mpc_real om_r) {
    const MPCSettings *s = &w->set;
    const int tracking = s->mode == MPC_TRACKING, n = tracking ? 9 : 4;
    const int du = s->du_weight[0] != 0.0 || s->du_weight[1] != 0.0, nt = n + 2 * du;
    mpc_real A[MPC_TAIL * MPC_TAIL], B[MPC_TAIL * 2], Q[MPC_TAIL * MPC_TAIL], S[MPC_TAIL * 2], R[2];
    const mpc_real Ts = s->Ts, c = m_cos(om_r * Ts), sn = m_sin(om_r * Ts);
    int i, j, k;
    memset(A, 0, sizeof A);
    memset(B, 0, sizeof B);
    memset(Q, 0, sizeof Q);
    memset(S, 0, sizeof S);
    for (i = 0; i < 4; i++) {
        for (j = 0; j < 4; j++) A[i * nt + j] = w->Ad[i * 4 + j];
        for (j = 0; j < 2; j++) B[i * 2 + j] = w->Bd[i * 2 + j];
    }
    if (tracking) { /* eq. 21 at heading 0 (the frame's), the frame turning by omega_r Ts a step */
        mpc_real rows[2][MPC_TAIL];
        for (i = 0; i < 2; i++)
            for (j = 0; j < 4; j++) A[(4 + i) * nt + j] = w->Cd[i * 4 + j];
        A[6 * nt + 4] = Ts;
        A[8 * nt + 5] = Ts;
        A[6 * nt + 6] = A[7 * nt + 7] = A[8 * nt + 8] = 1.0;
        A[7 * nt + 8] = v_r * Ts;
        for (j = 0; j < nt; j++) {
            rows[0][j] = c * A[6 * nt + j] + sn * A[7 * nt + j];
            rows[1][j] = -sn * A[6 * nt + j] + c * A[7 * nt + j];
        }
        for (j = 0; j < nt; j++) {
            A[6 * nt + j] = rows[0][j];
            A[7 * nt + j] = rows[1][j];
        }
        for (i = 0; i < 3; i++) Q[(6 + i) * nt + 6 + i] = s->W[i]; /* W_x = W_y: the same in any frame */
    } else {                                                         /* the outputs (v, omega) = C_D x_D */
        for (i = 0; i < 4; i++)
            for (j = 0; j < 4; j++)
                for (k = 0; k < 2; k++) Q[i * nt + j] += w->Cd[k * 4 + i] * s->W[k] * w->Cd[k * 4 + j];
    }
    for (k = 0; k < 2; k++) {
        R[k] = s->L[k] + s->du_weight[k];
        if (du) { /* the previous move as a state: u_p+ = u; the cost adds (u - u_p)' du (u - u_p) */
            B[(n + k) * 2 + k] = 1.0;
            S[(n + k) * 2 + k] = -s->du_weight[k];
            Q[(n + k) * nt + n + k] = s->du_weight[k];
        }
    }
    if (mpc_dare(nt, A, B, Q, R, S, w->W0)) return 0;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) w->W0[i * nt + j] -= Q[i * nt + j]; /* the stage-P cost is in the sum already */
    return 1;
}

/* The terminal weight in the world frame at the horizon's end, into Wt (nt x nt); 0 when there is none. */
static int terminal_weight(MPCWork *w, mpc_real *Wt) {
    const MPCSettings *s = &w->set;
    const int tracking = s->mode == MPC_TRACKING, n = tracking ? 9 : 4;
    const int du = s->du_weight[0] != 0.0 || s->du_weight[1] != 0.0, nt = n + 2 * du;
    const mpc_real v_r = w->r[2 * P_], om_r = w->r[2 * P_ + 1], a = w->alpha_r[P_];
    /* cached per (v_r, omega_r) rounded to 1e-6, and computed at those rounded values, so that a restored state
     * recomputes the same duties (LTVMPC computes at the first values seen: within 1e-15 of this) */
    const mpc_real key[2] = {m_round(v_r * 1e6) / 1e6, m_round(om_r * 1e6) / 1e6};
    int i, j;
    if (w->tail_state == 0 || key[0] != w->tail_key[0] || key[1] != w->tail_key[1]) {
        w->tail_state = tail_weight(w, key[0], key[1]) ? 1 : -1; /* at the key: the same whatever came first */
        w->tail_key[0] = key[0];
        w->tail_key[1] = key[1];
    }
    if (w->tail_state < 0) return 0;
    memcpy(Wt, w->W0, nt * nt * sizeof *Wt);
    if (tracking) { /* T' W0 T, T rotating the position errors into the frame at the heading a */
        const mpc_real ca = m_cos(a), sa = m_sin(a);
        for (i = 0; i < nt; i++) { /* columns 6, 7: W0 T */
            const mpc_real x = Wt[i * nt + 6], y = Wt[i * nt + 7];
            Wt[i * nt + 6] = x * ca - y * sa;
            Wt[i * nt + 7] = x * sa + y * ca;
        }
        for (j = 0; j < nt; j++) { /* rows 6, 7: T' (W0 T) */
            const mpc_real x = Wt[6 * nt + j], y = Wt[7 * nt + j];
            Wt[6 * nt + j] = ca * x - sa * y;
            Wt[7 * nt + j] = sa * x + ca * y;
        }
    }
    return 1;
}

static void condense(MPCWork *w, const mpc_real z0[9]) {
    const MPCSettings *s = &w->set;
    const int tracking = s->mode == MPC_TRACKING, ny = tracking ? 3 : 2;
    const mpc_real Ts = s->Ts;
    mpc_real xa[4], xn[4], va[2 * (P_ + 1)], aa[P_ + 1], acc[2 * NU], hacc[2];
    int i, k, r, c;
    memcpy(xa, z0, sizeof xa);
    va[0] = z0[4];
    va[1] = z0[5];
    aa[0] = z0[8];
    for (i = 1; i <= P_; i++) { /* x_D(i) - x_ref(i) at u = 0: xa(i) = A_D xa(i-1) + d_D(i-1) */
        const mpc_real *r0 = w->r + 2 * (i - 1), *r1 = w->r + 2 * i;
        mpc_real cv[2];
        for (r = 0; r < 2; r++) {
            cv[r] = 0.0;
            for (k = 0; k < 4; k++) cv[r] += w->Cd[r * 4 + k] * xa[k];
        }
        for (r = 0; r < 4; r++) {
            mpc_real v = w->drift[r * 2] * r0[0] + w->drift[r * 2 + 1] * r0[1];
            v -= w->x_of_ref[r * 2] * r1[0] + w->x_of_ref[r * 2 + 1] * r1[1];
            for (k = 0; k < 4; k++) v += w->Ad[r * 4 + k] * xa[k];
            xn[r] = v;
        }
        if (tracking) { /* lagged (eq. 21): vel(i) = C_D x_D(i-1) + d_V(i-1) */
            va[2 * i] = cv[0] + r0[0] - r1[0];
            va[2 * i + 1] = cv[1] + r0[1] - r1[1];
            aa[i] = aa[i - 1] + Ts * va[2 * (i - 1) + 1];
        }
        memcpy(xa, xn, sizeof xa);
        for (r = 0; r < 2; r++) /* the currents at no move: the steady state's plus the error's */
            w->hi[2 * (i - 1) + r] = w->x_of_ref[r * 2] * r1[0] + w->x_of_ref[r * 2 + 1] * r1[1] + xa[r];
        if (!tracking) { /* velocity mode: the outputs are C_D xa(i) */
            for (r = 0; r < 2; r++) {
                mpc_real v = 0.0;
                for (k = 0; k < 4; k++) v += w->Cd[r * 4 + k] * xa[k];
                w->hv[2 * (i - 1) + r] = v;
                w->hy[2 * (i - 1) + r] = v;
            }
        }
    }
    if (tracking) {
        memset(acc, 0, sizeof acc);
        hacc[0] = z0[6];
        hacc[1] = z0[7];
        for (i = 1; i <= P_; i++) {
            const int kk = i - 1;
            const mpc_real ca = m_cos(w->alpha_r[kk]), sa = m_sin(w->alpha_r[kk]), vTs = w->r[2 * kk] * Ts;
            const mpc_real bk[2] = {ca * Ts, sa * Ts}, ak[2] = {-vTs * sa, vTs * ca};
            const mpc_real *vuse = kk >= 1 ? w->Vx + (2 * (kk - 1)) * NU : NULL; /* Vuse(k) = Vx(k-1), v row */
            const mpc_real *as = w->As + kk * NU;
            for (r = 0; r < 2; r++) {
                for (c = 0; c < NU; c++) acc[r * NU + c] += (vuse ? bk[r] * vuse[c] : 0.0) + ak[r] * as[c];
                hacc[r] += bk[r] * va[2 * kk] + ak[r] * aa[kk];
                memcpy(w->Gy + (3 * kk + r) * NU, acc + r * NU, NU * sizeof(mpc_real));
                w->hy[3 * kk + r] = hacc[r];
            }
            memcpy(w->Gy + (3 * kk + 2) * NU, w->As + i * NU, NU * sizeof(mpc_real));
            w->hy[3 * kk + 2] = aa[i];
            w->hv[2 * kk] = va[2 * i];
            w->hv[2 * kk + 1] = va[2 * i + 1];
        }
    } else {
        for (i = 1; i <= P_; i++)
            for (r = 0; r < 2; r++) memcpy(w->Gy + (2 * (i - 1) + r) * NU, w->Vx + (2 * i + r) * NU, NU * sizeof(mpc_real));
    }
    /* the cost: H = Gy' diag(W) Gy + the moves' weights, g = Gy' diag(W) hy */
    memset(w->H, 0, sizeof w->H);
    memset(w->g, 0, sizeof w->g);
    for (i = 0; i < ny * P_; i++) {
        const mpc_real wt = s->W[i % ny], *row = w->Gy + i * NU;
        if (wt == 0.0) continue;
        for (r = 0; r < NU; r++) {
            const mpc_real a = wt * row[r];
            w->g[r] += a * w->hy[i];
            for (c = 0; c <= r; c++) w->H[r * NU + c] += a * row[c];
        }
    }
    for (r = 0; r < NU; r++) {
        for (c = 0; c < r; c++) w->H[c * NU + r] = w->H[r * NU + c];
        for (c = 0; c < NU; c++) w->H[r * NU + c] += w->H_const[r * NU + c];
    }
    /* the increments' linear term: Dflat' diag(du_weight) delta0 */
    for (i = 0; i < 2 * P_; i++) {
        const mpc_real f = s->du_weight[i % 2] * w->delta0[i], *row = w->Dflat + i * NU;
        if (f != 0.0)
            for (c = 0; c < NU; c++) w->g[c] += row[c] * f;
    }
    if (s->terminal) { /* z(P)' W z(P), z(P) = GzP u + hzP: the state at stage P (and the move before) */
        mpc_real GzP[MPC_TAIL * NU], hzP[MPC_TAIL], Wt[MPC_TAIL * MPC_TAIL], WG[MPC_TAIL * NU], Wh[MPC_TAIL];
        const int n = tracking ? 9 : 4, du = s->du_weight[0] != 0.0 || s->du_weight[1] != 0.0, nt = n + 2 * du;
        if (terminal_weight(w, Wt)) {
            memset(GzP, 0, sizeof GzP);
            memcpy(GzP, w->Mx + P_ * 4 * NU, 4 * NU * sizeof(mpc_real));
            memcpy(hzP, xa, sizeof xa);
            if (tracking) {
                memcpy(GzP + 4 * NU, w->Vx + (P_ - 1) * 2 * NU, 2 * NU * sizeof(mpc_real));
                memcpy(GzP + 6 * NU, w->Gy + 3 * (P_ - 1) * NU, 3 * NU * sizeof(mpc_real));
                hzP[4] = va[2 * P_];
                hzP[5] = va[2 * P_ + 1];
                for (r = 0; r < 3; r++) hzP[6 + r] = w->hy[3 * (P_ - 1) + r];
            }
            if (du) /* the tail's state carries the last move, u~(P-1) */
                for (r = 0; r < 2; r++) {
                    GzP[(n + r) * NU + 2 * (M_ - 1) + r] = 1.0;
                    hzP[n + r] = 0.0;
                }
            for (i = 0; i < nt; i++) {
                Wh[i] = 0.0;
                for (c = 0; c < NU; c++) WG[i * NU + c] = 0.0;
                for (k = 0; k < nt; k++) {
                    const mpc_real v = Wt[i * nt + k];
                    Wh[i] += v * hzP[k];
                    for (c = 0; c < NU; c++) WG[i * NU + c] += v * GzP[k * NU + c];
                }
            }
            for (r = 0; r < NU; r++) {
                for (i = 0; i < nt; i++) w->g[r] += GzP[i * NU + r] * Wh[i];
                for (c = 0; c < NU; c++)
                    for (i = 0; i < nt; i++) w->H[r * NU + c] += GzP[i * NU + r] * WG[i * NU + c];
            }
        }
    }
}

/* The model at the measured tank mass: re-derived once it has moved MASS_STEP (or for a restored memory). */
static void follow_mass(MPCWork *w, mpc_real m_measured) {
    const mpc_real m_h = m_measured > 0.0 ? m_measured : 0.0, m_lin = w->mem.m_lin;
    if (m_lin < 0.0 || m_fabs(m_h - m_lin) >= MASS_STEP) set_mass(w, m_h);
    else if (w->lin_mass != m_lin) set_mass(w, m_lin);
}

void mpc_predict(MPCWork *w, const mpc_real y[10], const mpc_real u[2], mpc_real y_next[10]) {
    const mpc_real Ts = w->set.Ts, *Cd = w->Cd;
    mpc_real x1[4], v0, w0, v1, w1, heading, step;
    int r, c;
    for (r = 0; r < 10; r++) y_next[r] = y[r];
    for (r = 0; r < 10; r++)
        if (!isfinite(y[r])) return; /* mpc_step refuses it */
    follow_mass(w, y[9]);
    for (r = 0; r < 4; r++) {
        mpc_real v = 0.0;
        for (c = 0; c < 4; c++) v += w->Ad[r * 4 + c] * y[c];
        for (c = 0; c < 2; c++) v += w->Bd[r * 2 + c] * u[c];
        x1[r] = v;
    }
    v0 = w0 = v1 = w1 = 0.0;
    for (c = 0; c < 4; c++) {
        v0 += Cd[c] * y[c];
        w0 += Cd[4 + c] * y[c];
        v1 += Cd[c] * x1[c];
        w1 += Cd[4 + c] * x1[c];
    }
    for (r = 0; r < 4; r++) y_next[r] = x1[r];
    y_next[6] = y[6] + 0.5 * Ts * (w0 + w1);
    heading = 0.5 * (y[6] + y_next[6]);
    step = 0.5 * Ts * (v0 + v1);
    y_next[4] = y[4] + step * m_cos(heading);
    y_next[5] = y[5] + step * m_sin(heading);
    y_next[7] = v1;
    y_next[8] = w1;
}

void mpc_step(MPCWork *w, mpc_real t, const mpc_real y[10], mpc_real u[2], MPCDiagnostics *diag) {
    const MPCSettings *s = &w->set;
    MPCMemory *mem = &w->mem;
    const mpc_real t0 = now();
    mpc_real z0[9], ref[5], xr0[4];
    mpc_real *param = w->param;
    int i, j, k, r, ok, status, finite = 1;
    diag->iterations = 0;
    diag->slack_max = NAN;
    if (mem->stopped != 0.0) {
        u[0] = u[1] = 0.0;
        mem->last_u[0] = mem->last_u[1] = 0.0;
        diag->status = MPC_SAFE_STOP_HELD;
        diag->solve_time = now() - t0;
        return;
    }
    for (i = 0; i < 10; i++) finite &= isfinite(y[i]) != 0;
    if (finite) follow_mass(w, y[9]);
    /* the reference at t + i Ts, i = 0..P, and the steady state along it */
    for (i = 0; i <= P_; i++) {
        mpc_reference(s, t + i * s->Ts, ref);
        w->pos_r[2 * i] = ref[0];
        w->pos_r[2 * i + 1] = ref[1];
        w->alpha_r[i] = ref[2];
        w->r[2 * i] = ref[3];
        w->r[2 * i + 1] = ref[4];
    }
    for (i = 0; i < P_; i++)
        for (r = 0; r < 2; r++) w->u_ref[2 * i + r] = w->u_of_ref[r * 2] * w->r[2 * i] + w->u_of_ref[r * 2 + 1] * w->r[2 * i + 1];
    for (r = 0; r < 4; r++) xr0[r] = w->x_of_ref[r * 2] * w->r[0] + w->x_of_ref[r * 2 + 1] * w->r[1];
    if (!finite) { /* after the reference: the fallback may need the steady state */
        status = MPC_BAD_INPUT;
        goto failed;
    }
    for (r = 0; r < 4; r++) z0[r] = y[r] - xr0[r];
    z0[4] = y[7] - w->r[0];
    z0[5] = y[8] - w->r[1];
    z0[6] = y[4] - w->pos_r[0];
    z0[7] = y[5] - w->pos_r[1];
    z0[8] = wrap(y[6] - w->alpha_r[0]);
    for (i = 0; i < 2 * P_; i++) /* the increments of u_ref, the first from the duty applied last */
        w->delta0[i] = w->u_ref[i] - (i < 2 ? mem->last_u[i] : w->u_ref[i - 2]);
    condense(w, z0);
    if (cholesky_inverse(w->H, w->Rinv)) {
        status = MPC_NUMERICAL;
        goto failed;
    }
    /* the parameter vector, column-major, at cvxpy's offsets */
    for (i = 0; i < NU; i++) { /* q_w = Rinv' (2 g) */
        mpc_real v = 0.0;
        for (k = 0; k <= i; k++) v += w->Rinv[k * NU + i] * 2.0 * w->g[k];
        param[MPC_QP_OFF_Q_W + i] = v;
    }
    for (j = 0; j < NU; j++)
        for (i = 0; i < NU; i++) param[MPC_QP_OFF_R_INV + i + j * NU] = w->Rinv[i * NU + j];
    for (i = 0; i < 2 * P_; i++)
        for (j = 0; j < NU; j++) {
            mpc_real v = 0.0;
            for (k = 0; k <= j; k++) v += w->Gv[i * NU + k] * w->Rinv[k * NU + j];
            param[MPC_QP_OFF_G_W + i + j * 2 * P_] = v;
        }
    for (i = 0; i < 2 * P_; i++) param[MPC_QP_OFF_H_V + i] = w->hv[i] + w->r[2 + i];
    for (j = 0; j < M_; j++)
        for (r = 0; r < 2; r++) {
            mpc_real hi = w->u_ref[2 * j + r], lo = hi;
            if (j == M_ - 1) /* the held last move: the tightest of its stages' bounds */
                for (k = j; k < P_; k++) {
                    if (w->u_ref[2 * k + r] > hi) hi = w->u_ref[2 * k + r];
                    if (w->u_ref[2 * k + r] < lo) lo = w->u_ref[2 * k + r];
                }
            param[MPC_QP_OFF_U_HI + 2 * j + r] = MPC_QP_U_MAX - hi;
            param[MPC_QP_OFF_U_LO + 2 * j + r] = -MPC_QP_U_MAX - lo;
        }
#ifdef MPC_QP_OFF_D_W /* a bound on the increments: D_w = Dflat Rinv, and delta0 */
    for (i = 0; i < 2 * P_; i++) {
        for (j = 0; j < NU; j++) {
            mpc_real v = 0.0;
            for (k = 0; k <= j; k++) v += w->Dflat[i * NU + k] * w->Rinv[k * NU + j];
            param[MPC_QP_OFF_D_W + i + j * 2 * P_] = v;
        }
        /* a held move's increment is the steady duty's own change: held within the bound (held_increments) */
        param[MPC_QP_OFF_DELTA0 + i] = i < 2 * M_ ? w->delta0[i] : clamp(w->delta0[i], -MPC_QP_DU_MAX, MPC_QP_DU_MAX);
    }
#endif
#ifdef MPC_QP_OFF_G_I /* a bound on the currents: G_i = (the currents' rows of Mx, stages 1..P) Rinv, and h_i */
    for (i = 0; i < P_; i++)
        for (r = 0; r < 2; r++) {
            const mpc_real *row = w->Mx + ((i + 1) * 4 + r) * NU;
            for (j = 0; j < NU; j++) {
                mpc_real v = 0.0;
                for (k = 0; k <= j; k++) v += row[k] * w->Rinv[k * NU + j];
                param[MPC_QP_OFF_G_I + 2 * i + r + j * 2 * P_] = v;
            }
            param[MPC_QP_OFF_H_I + 2 * i + r] = w->hi[2 * i + r];
        }
#endif
    param[MPC_QP_CONST_COL] = 1.0;
    ok = qp_solve(&w->ipm, param);
    w->qp_solves++;
    w->ipm_solves += (unsigned long)w->ipm.method;
    diag->iterations = w->ipm.iterations;
    if (ok != 0) {
        status = ok == 1 ? MPC_MAX_ITER : MPC_NUMERICAL;
        goto failed;
    }
    {
        const mpc_real *wv = w->ipm.x + MPC_QP_COL_W, *sl = w->ipm.x + MPC_QP_COL_S;
        mpc_real mv[NU], smax = sl[0];
        for (i = 0; i < NU; i++) { /* the moves u~ = Rinv w */
            mpc_real v = 0.0;
            for (k = i; k < NU; k++) v += w->Rinv[i * NU + k] * wv[k];
            mv[i] = v;
        }
        for (i = 1; i < 2 * P_; i++)
            if (sl[i] > smax) smax = sl[i];
        for (i = 0; i < P_; i++) {
            const int j2 = i < M_ - 1 ? i : M_ - 1;
            for (r = 0; r < 2; r++) mem->plan[2 * i + r] = mv[2 * j2 + r] + w->u_ref[2 * i + r];
        }
        mem->has_plan = 1.0;
        mem->failures = 0.0;
        u[0] = clip1(mem->plan[0]);
        u[1] = clip1(mem->plan[1]);
        mem->last_u[0] = u[0];
        mem->last_u[1] = u[1];
        diag->status = MPC_SOLVED;
        diag->slack_max = smax;
        diag->solve_time = now() - t0;
        return;
    }
failed:
    mem->failures += 1.0;
    if (s->safe_stop_after > 0 && mem->failures >= s->safe_stop_after) {
        mem->stopped = 1.0;
        u[0] = u[1] = 0.0;
        status = MPC_SAFE_STOP;
    } else {
        fallback(w, u);
    }
    mem->last_u[0] = u[0];
    mem->last_u[1] = u[1];
    diag->status = status;
    diag->solve_time = now() - t0;
}

/* -- one controller call, with or without delay compensation -------------------------------------------------- */

mpc_real mpc_sample(const MPCSettings *set, mpc_real t) { return m_floor(t / set->Ts + 0.5) * set->Ts; }

void mpc_output(MPCWork *w, mpc_real t, const mpc_real y[10], mpc_real u[2], MPCDiagnostics *diag) {
    MPCMemory *mem = &w->mem;
    if (!w->set.delay_comp || mem->has_next == 0.0) {
        mpc_step(w, t, y, u, diag);
        return;
    }
    u[0] = mem->last_u[0] = mem->next_u[0];
    u[1] = mem->last_u[1] = mem->next_u[1];
    diag->status = (int)mem->next_status;
    diag->iterations = (int)mem->next_iterations;
    diag->slack_max = mem->next_slack < 0.0 ? NAN : mem->next_slack;
    diag->solve_time = 0.0; /* the solve ran in the step before */
}

void mpc_plan_next(MPCWork *w, mpc_real t, const mpc_real y[10], const mpc_real u_now[2]) {
    MPCMemory *mem = &w->mem;
    MPCDiagnostics d;
    mpc_real y_next[10], u[2];
    mpc_predict(w, y, u_now, y_next);
    mpc_step(w, t + w->set.Ts, y_next, u, &d);
    mem->next_u[0] = u[0];
    mem->next_u[1] = u[1];
    mem->has_next = 1.0;
    mem->next_status = d.status;
    mem->next_iterations = d.iterations;
    mem->next_slack = isnan(d.slack_max) ? -1.0 : d.slack_max;
}

#ifdef MPC_NO_STDIO
/* A bare target's snprintf of a double wants a heap (newlib), so the refusals format their own values: %d, %c,
 * %s and %g (six significant digits, the exponent form below 1e-4 and from 1e6 on, trailing zeros dropped, as
 * C's %g). Where why[] is full, the sentence is cut. */
typedef struct {
    char *out;
    int size, n;
} WhyText;

static void why_put(WhyText *w, char c) {
    if (w->n < w->size - 1) w->out[w->n++] = c;
}

static void why_digits(WhyText *w, unsigned long v, int min_digits) {
    char digits[24];
    int k = 0;
    do {
        digits[k++] = (char)('0' + v % 10);
        v /= 10;
    } while (v || k < min_digits);
    while (k) why_put(w, digits[--k]);
}

static unsigned long why_six(double x, int e) { /* x's six digits from 10^e, rounded (ties to even, as printf) */
    int p = e - 5;
    if (p < -300) return (unsigned long)rint(x * pow(10.0, 300) / pow(10.0, p + 300)); /* 10^p itself underflows */
    return (unsigned long)rint(x / pow(10.0, p));
}

static void why_g(WhyText *w, double x) {
    unsigned long m;
    int e, point, last, k;
    char digits[6];
    if (isnan(x)) {
        for (k = 0; k < 3; k++) why_put(w, "nan"[k]);
        return;
    }
    if (signbit(x)) why_put(w, '-');
    x = fabs(x);
    if (isinf(x)) {
        for (k = 0; k < 3; k++) why_put(w, "inf"[k]);
        return;
    }
    if (x == 0) {
        why_put(w, '0');
        return;
    }
    e = (int)floor(log10(x));
    m = why_six(x, e);
    if (m >= 1000000UL) m = why_six(x, ++e);
    if (m < 100000UL) m = why_six(x, --e); /* log10 just under a power */
    for (k = 5; k >= 0; k--, m /= 10) digits[k] = (char)('0' + m % 10);
    for (last = 5; last > 0 && digits[last] == '0'; last--) {
    }
    if (e < -4 || e >= 6) { /* d.ddddde+XX */
        why_put(w, digits[0]);
        if (last > 0) why_put(w, '.');
        for (k = 1; k <= last; k++) why_put(w, digits[k]);
        why_put(w, 'e');
        why_put(w, e < 0 ? '-' : '+');
        why_digits(w, (unsigned long)(e < 0 ? -e : e), 2);
        return;
    }
    point = e + 1; /* digits before the point; <= 0: leading zeros after "0." */
    if (point <= 0) {
        why_put(w, '0');
        why_put(w, '.');
        for (k = point; k < 0; k++) why_put(w, '0');
        for (k = 0; k <= last; k++) why_put(w, digits[k]);
        return;
    }
    for (k = 0; k < point; k++) why_put(w, digits[k]);
    if (last >= point) why_put(w, '.');
    for (k = point; k <= last; k++) why_put(w, digits[k]);
}

void mpc_why_plain(char *why, int size, const char *format, ...) {
    WhyText w;
    va_list args;
    const char *s;
    int d;
    if (size <= 0) return;
    w.out = why, w.size = size, w.n = 0;
    va_start(args, format);
    for (; *format; format++) {
        if (*format != '%' || !format[1]) {
            why_put(&w, *format);
            continue;
        }
        switch (*++format) {
        case 'd':
            d = va_arg(args, int);
            if (d < 0) why_put(&w, '-');
            why_digits(&w, d < 0 ? 0UL - (unsigned long)d : (unsigned long)d, 1);
            break;
        case 'c':
            why_put(&w, (char)va_arg(args, int));
            break;
        case 's':
            for (s = va_arg(args, const char *); *s; s++) why_put(&w, *s);
            break;
        case 'g':
            why_g(&w, va_arg(args, double));
            break;
        default:
            why_put(&w, *format);
        }
    }
    va_end(args);
    why[w.n] = '\0';
}
#endif
