/*
 * mpc.h -- the paper's LTV MPC (eq. 27) in C: one controller step with no
 * Python, no heap allocation and no global mutable state.
 *
 * A step does what cosim/control/mpc/controller.py's LTVMPC.solve does in its condensed form
 * (with eq. 21's lagged velocity model; the terminal weight with W_x = W_y):
 * the reference over the horizon (a Harmonic trajectory, which every
 * reference type of the scenarios is), the steady state along it, the
 * prediction matrices (re-derived when the tank mass has moved 0.05 kg, as
 * models/plant.py's mass_moved says), the condensed cost and its Cholesky
 * factor, the QP data, the solve, saturation and the fallback (the previous
 * plan shifted; the robot stopped after safe_stop_after failed solves).
 *
 * The QP itself is not written here. Its canonical data -- q, A and b of
 * min x'Px/2 + q'x s.t. A x + s = b, s >= 0 -- are a fixed linear map of the
 * parameter vector of the cvxpy problem in cosim/control/mpc/problem.py (condensed_problem).
 * cosim/control/codegen.py extracts that map from cvxpy and writes it as
 * constant arrays (mpc_qp.c, mpc_qp.h); qpas.c (a dual active set) solves any QP of that form with a positive
 * definite P, and ipm.c (an interior point) any at all, where the active set cannot answer.
 *
 * Everything an instance changes lives in its MPCWork; the QP map is const.
 */
#ifndef SPRAYER_MPC_H
#define SPRAYER_MPC_H

#include "mpc_qp.h"

/* Why a setting is refused, into why[size]: with snprintf where the target has stdio; else (MPC_NO_STDIO, a bare
 * target whose snprintf of doubles would want a heap) mpc.c's own formatter of %d, %c, %s and %g. */
#ifdef MPC_NO_STDIO
void mpc_why_plain(char *why, int size, const char *format, ...);
#define MPC_WHY(why, size, ...) mpc_why_plain(why, size, __VA_ARGS__)
#else
#include <stdio.h>
#define MPC_WHY(why, size, ...) snprintf(why, size, __VA_ARGS__)
#endif

#define MPC_TERMS 4 /* cosine terms per reference axis */
#define MPC_NU (2 * MPC_M)
#define MPC_TAIL 11                /* the tail's state: the 9 errors and the move before (du_weight) */

typedef enum { MPC_TRACKING = 0, MPC_VELOCITY = 1 } MPCMode;

typedef enum {
    MPC_SOLVED = 0,
    MPC_MAX_ITER = 1,     /* the QP solver did not converge (e.g. infeasible): the fallback was applied */
    MPC_NUMERICAL = 2,    /* a factorisation failed: the fallback was applied */
    MPC_SAFE_STOP = 3,    /* this solve failed the safe_stop_after-th time in a row: stopped, duties 0 */
    MPC_BAD_INPUT = 4,    /* a non-finite measurement: the fallback was applied */
    MPC_SAFE_STOP_HELD = 5 /* stopped at an earlier step: duties 0, no solve */
} MPCStatus;

/* One reference axis: offset + rate t + sum_k amp_k cos(freq_k t + phase_k). */
typedef struct {
    mpc_real offset, rate;
    int n_terms;
    mpc_real amp[MPC_TERMS], freq[MPC_TERMS], phase[MPC_TERMS];
} MPCAxis;

/* What a controller is set up from: the settings of [mpc] that are values, the prediction model's plant
 * parameters and the reference. The bounds and the horizons are the QP's (mpc_qp.h) and are checked. */
typedef struct {
    int P, m, mode, safe_stop_after;
    mpc_real Ts, W[3], L[2], v_max, omega_max, u_max, slack_weight;
    int terminal;                     /* 1: the LQR cost-to-go of the tail as terminal weight; 0: none (eq. 27) */
    mpc_real du_weight[2], du_max;      /* weights on the duty increments; their bound per step (0: none) */
    int du_soft;                      /* the bound with a slack (structural, as du_max) */
    mpc_real i_max;                     /* a soft bound on each motor's |current| [A] (structural); 0: none */
    int delay_comp;                   /* 1: plan a step ahead (controller.c; mpc_predict) */
    /* plant parameters of the prediction model (models/parameters.py's names) */
    mpc_real R_a, L_a, K_b, R_z, U_0, J_m, K_r, P_G, r_w, m_b, m_h0, J_B, L_L, L_R, K_v, K_w;
    MPCAxis ref_x, ref_y;
} MPCSettings;

/* What an instance remembers between steps; a flat array, so that an FMU can snapshot it. */
typedef struct {
    mpc_real last_u[2];
    mpc_real has_plan, failures, stopped, m_lin; /* m_lin < 0: not linearised yet */
    /* delay compensation: the duties planned for the next step, and their solve's diagnostics */
    mpc_real next_u[2], has_next, next_status, next_iterations, next_slack;
    mpc_real plan[2 * MPC_P];                    /* the last planned duties, stage-major (u_L, u_R) */
} MPCMemory;

typedef struct {
    int status, iterations;
    mpc_real slack_max, solve_time;
} MPCDiagnostics;

/* The solver's workspace (ipm.c). The columns of A are split into D, whose block of P + A'WA is diagonal
 * whatever W (no row of A holds two of them, P couples none: here the soft bounds' slacks), and the rest R
 * (here the moves). Rows whose R parts are equal or opposite in every parameter value (a bound's two sides)
 * form a group with one dense R vector a_g; each row is then s a_g (s = +-1) plus at most one D entry. */
typedef struct {
    mpc_real x[MPC_QP_N], s[MPC_QP_ROWS], z[MPC_QP_ROWS];
    mpc_real dx[MPC_QP_N], ds[MPC_QP_ROWS], dz[MPC_QP_ROWS], dx2[MPC_QP_N], ds2[MPC_QP_ROWS], dz2[MPC_QP_ROWS];
    mpc_real rd[MPC_QP_N], rp[MPC_QP_ROWS], rc[MPC_QP_ROWS], w[MPC_QP_ROWS], t[MPC_QP_ROWS], r[MPC_QP_N];
    int n_r, n_d, n_g, is_d[MPC_QP_N], col_pos[MPC_QP_N], r_cols[MPC_QP_N], d_cols[MPC_QP_N];
    int row_d[MPC_QP_ROWS];     /* a row's D column (its position in D), or -1 */
    int row_g[MPC_QP_ROWS];     /* a row's group, or -1 (no R entries) */
    mpc_real row_s[MPC_QP_ROWS];  /* the row's sign in its group */
    int g_idx[MPC_QP_ROWS * MPC_QP_N]; /* a group's R entries: their places in A's CSC values, or -1 */
    int d_group[MPC_QP_N];      /* the one group a D column's rows touch, or -1 (then K_rd holds its coupling) */
    mpc_real A_val[MPC_QP_A_NNZ]; /* A on its fixed pattern (CSC) */
    int map_row[MPC_QP_MAP_NNZ];   /* each map entry's row: the value it adds to */
    mpc_real a_g[MPC_QP_ROWS * MPC_QP_N], a_d[MPC_QP_ROWS], g_w[MPC_QP_ROWS], c_d[MPC_QP_N], g_dot[MPC_QP_ROWS];
    mpc_real K[MPC_QP_N * MPC_QP_N], K_rd[MPC_QP_N * MPC_QP_N], d[MPC_QP_N], y_r[MPC_QP_N];
    mpc_real P_d[MPC_QP_N], P_r[MPC_QP_N * MPC_QP_N]; /* P's blocks: diagonal on D, dense on R */
    mpc_real q[MPC_QP_N], b[MPC_QP_ROWS];
    int iterations;
    int method; /* the solve's method: 0 the active set (qpas.c), 1 the interior point */
    /* the active-set solver (qpas.c), in the coordinates D then R */
    int as_ok, as_pos[MPC_QP_ROWS], as_act[MPC_QP_N], as_nact, as_lo;
    mpc_real as_J0[MPC_QP_N * MPC_QP_N], as_J[MPC_QP_N * MPC_QP_N], as_R[MPC_QP_N * MPC_QP_N];
    mpc_real as_x[MPC_QP_N], as_u[MPC_QP_ROWS], as_gnorm[MPC_QP_ROWS];
} IPMWork;

typedef struct {
    MPCSettings set;
    MPCMemory mem;
    /* the prediction model at mass m_lin */
    mpc_real lin_mass;
    mpc_real Ad[16], Bd[8], Cd[8], x_of_ref[8], u_of_ref[4], drift[8];
    mpc_real Mx[(MPC_P + 1) * 4 * MPC_NU], Vx[(MPC_P + 1) * 2 * MPC_NU], As[(MPC_P + 1) * MPC_NU];
    mpc_real H_const[MPC_NU * MPC_NU];   /* the moves' and the increments' weights: constant */
    mpc_real Dflat[2 * MPC_P * MPC_NU]; /* the duty increments' map of the moves, stage by stage */
    /* the terminal weight, in the reference's frame, for the last (v_r, omega_r) it was computed at */
    mpc_real tail_key[2], W0[MPC_TAIL * MPC_TAIL];
    int tail_state; /* 0: not computed; 1: W0 holds it; -1: none exists there (no stabilising solution) */
    /* one step's data */
    mpc_real r[2 * (MPC_P + 1)], alpha_r[MPC_P + 1], pos_r[2 * (MPC_P + 1)], u_ref[2 * MPC_P], delta0[2 * MPC_P];
    mpc_real Gy[3 * MPC_P * MPC_NU], hy[3 * MPC_P], Gv[2 * MPC_P * MPC_NU], hv[2 * MPC_P];
    mpc_real hi[2 * MPC_P]; /* the predicted currents at stages 1..P with no move (for i_max) */
    mpc_real H[MPC_NU * MPC_NU], g[MPC_NU], Rinv[MPC_NU * MPC_NU];
    mpc_real param[MPC_QP_NPARAM + 1];
    IPMWork ipm;
    /* counts of this instance's QP solves, and of those the active set handed to the interior point */
    unsigned long qp_solves, ipm_solves;
} MPCWork;

/* Check the settings against the QP this library was generated for; NULL if they are usable, else why not. */
const char *mpc_check(const MPCSettings *set, char *why, int size);
/* The settings from SprayerMPC's parameter values (the FMU's value array, as the generated config.h indexes it):
 * NULL if usable, else why not (settings.c). */
const char *mpc_settings_from(const double *values, MPCSettings *set, char *why, int size);
/* Set an instance up (after mpc_check); resets its memory. */
void mpc_init(MPCWork *w, const MPCSettings *set);
/* One controller call at time t with the measurement y = (i_L, i_R, omega_L, omega_R, x, y, alpha, v, omega, m_h):
 * writes the duties to apply, u[2], and the diagnostics; updates w->mem. */
void mpc_step(MPCWork *w, mpc_real t, const mpc_real y[10], mpc_real u[2], MPCDiagnostics *diag);
/* The controller's sample instant nearest t: k Ts for the nearest whole k. */
mpc_real mpc_sample(const MPCSettings *set, mpc_real t);
/* The duties at sample instant t from y: under delay compensation, once a plan for t exists (mpc_plan_next), that
 * plan, whatever y; else mpc_step's solve. */
void mpc_output(MPCWork *w, mpc_real t, const mpc_real y[10], mpc_real u[2], MPCDiagnostics *diag);
/* Delay compensation: with the duties u_now applied from t, plan those of t + Ts from y predicted a sample on. */
void mpc_plan_next(MPCWork *w, mpc_real t, const mpc_real y[10], const mpc_real u_now[2]);
/* The measurement one sample on with the duties u held, through the prediction model at the measured tank mass
 * (models/error_model.py's predict_step): delay compensation's prediction. */
void mpc_predict(MPCWork *w, const mpc_real y[10], const mpc_real u[2], mpc_real y_next[10]);
/* The reference at t: x, y, alpha, v, omega (models/trajectories.py's reference()). */
void mpc_reference(const MPCSettings *set, mpc_real t, mpc_real out[5]);

/* sizeof(MPCWork), for callers that allocate it themselves (ctypes) */
unsigned long mpc_work_size(void);

/* ipm.c: K = L L' in place (the lower triangle of an n x n row-major K, read and overwritten); 0 on success. */
int mpc_cholesky(mpc_real *K, int n);
/* ipm.c: solve the QP whose canonical data are mpc_qp.c's map of `param` by the interior-point method alone.
 * Returns 0 when solved, 1 at the iteration cap, 2 on a numerical failure. */
int ipm_solve(IPMWork *w, const mpc_real *param);
/* ipm.c: the same QP by the active set (qpas.c), and by the interior-point method where that returns unsolved
 * (or alone, built with -DMPC_IPM_ONLY);
 * w->method says which answered. */
int qp_solve(IPMWork *w, const mpc_real *param);
void ipm_setup(IPMWork *w);
/* qpas.c: the active set's set-up (from ipm_setup) and solve on loaded data; 0 when solved, 1 unsolved (the
 * cap, or infeasible), -1 when the QP's P is not positive definite. */
void qpas_setup(IPMWork *w);
int qpas_solve(IPMWork *w);

#endif /* SPRAYER_MPC_H */
