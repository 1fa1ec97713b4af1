/*
 * controller.c -- SprayerMPC.fmu's model for the FMI core: the MPC of mpc.c as
 * a sampled model (core.h, MODEL_DISCRETE). Its states are the controller's
 * memory (MPCMemory); its outputs, the duties and diagnostics at the current
 * communication point, are computed from the inputs when they are read.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core.h"

/* the memory is saved as the FMU's states, value for value */
typedef char memory_is_the_states[(sizeof(MPCMemory) == N_STATES * sizeof(double)) ? 1 : -1];

static const int MEASURED[10] = {IDX_i_L, IDX_i_R, IDX_omega_L, IDX_omega_R, IDX_x,
                                 IDX_y,   IDX_alpha, IDX_v,     IDX_omega,   IDX_m_h};

void model_initial_state(const double *values, double *states) {
    MPCMemory mem;
    (void)values;
    memset(&mem, 0, sizeof mem);
    mem.m_lin = -1.0;
    memcpy(states, &mem, sizeof mem);
}

void model_outputs(double *values, const double *states) {
    (void)values; /* computed when read (model_update), not from the states alone */
    (void)states;
}

static void axis(const double *v, int offset, int rate, int terms, const int *amp, MPCAxis *a) {
    int k;
    a->offset = v[offset];
    a->rate = v[rate];
    a->n_terms = (int)v[terms];
    for (k = 0; k < MPC_TERMS; k++) {
        a->amp[k] = v[amp[3 * k]];
        a->freq[k] = v[amp[3 * k + 1]];
        a->phase[k] = v[amp[3 * k + 2]];
    }
}

static int integer(CoreInstance *inst, const char *name, double value) {
    if (value == floor(value) && fabs(value) < 1e9) return 1;
    core_log(inst, CORE_ERROR, "exitInitializationMode: parameter %s must be an integer, got %g", name, value);
    return 0;
}

CoreStatus model_setup(CoreInstance *inst) {
    const double *v = inst->snap.values;
    static const int xs[12] = {IDX_ref_x_amp1, IDX_ref_x_freq1, IDX_ref_x_phase1, IDX_ref_x_amp2, IDX_ref_x_freq2,
                               IDX_ref_x_phase2, IDX_ref_x_amp3, IDX_ref_x_freq3, IDX_ref_x_phase3, IDX_ref_x_amp4,
                               IDX_ref_x_freq4, IDX_ref_x_phase4};
    static const int ys[12] = {IDX_ref_y_amp1, IDX_ref_y_freq1, IDX_ref_y_phase1, IDX_ref_y_amp2, IDX_ref_y_freq2,
                               IDX_ref_y_phase2, IDX_ref_y_amp3, IDX_ref_y_freq3, IDX_ref_y_phase3, IDX_ref_y_amp4,
                               IDX_ref_y_freq4, IDX_ref_y_phase4};
    MPCSettings s;
    char why[300];
    if (!integer(inst, "mpc_P", v[IDX_mpc_P]) || !integer(inst, "mpc_m", v[IDX_mpc_m]) ||
        !integer(inst, "mode", v[IDX_mode]) || !integer(inst, "mpc_safe_stop_after", v[IDX_mpc_safe_stop_after]) ||
        !integer(inst, "ref_x_terms", v[IDX_ref_x_terms]) || !integer(inst, "ref_y_terms", v[IDX_ref_y_terms]) ||
        !integer(inst, "mpc_terminal", v[IDX_mpc_terminal]) || !integer(inst, "mpc_du_soft", v[IDX_mpc_du_soft]) ||
        !integer(inst, "mpc_delay_compensation", v[IDX_mpc_delay_compensation]))
        return CORE_ERROR;
    memset(&s, 0, sizeof s);
    s.P = (int)v[IDX_mpc_P];
    s.m = (int)v[IDX_mpc_m];
    s.mode = (int)v[IDX_mode];
    s.safe_stop_after = (int)v[IDX_mpc_safe_stop_after];
    s.Ts = v[IDX_mpc_Ts];
    s.W[0] = v[IDX_mpc_W_x];
    s.W[1] = v[IDX_mpc_W_y];
    s.W[2] = v[IDX_mpc_W_alpha];
    s.L[0] = v[IDX_mpc_L_u_L];
    s.L[1] = v[IDX_mpc_L_u_R];
    s.v_max = v[IDX_mpc_v_max];
    s.omega_max = v[IDX_mpc_omega_max];
    s.u_max = v[IDX_mpc_u_max];
    s.slack_weight = v[IDX_mpc_slack_weight];
    s.terminal = (int)v[IDX_mpc_terminal];
    s.du_weight[0] = v[IDX_mpc_du_weight_L];
    s.du_weight[1] = v[IDX_mpc_du_weight_R];
    s.du_max = v[IDX_mpc_du_max];
    s.du_soft = (int)v[IDX_mpc_du_soft];
    s.i_max = v[IDX_mpc_i_max];
    s.delay_comp = (int)v[IDX_mpc_delay_compensation];
    s.R_a = v[IDX_R_a];
    s.L_a = v[IDX_L_a];
    s.K_b = v[IDX_K_b];
    s.R_z = v[IDX_R_z];
    s.U_0 = v[IDX_U_0];
    s.J_m = v[IDX_J_m];
    s.K_r = v[IDX_K_r];
    s.P_G = v[IDX_P_G];
    s.r_w = v[IDX_r_w];
    s.m_b = v[IDX_m_b];
    s.m_h0 = v[IDX_m_h0];
    s.J_B = v[IDX_J_B];
    s.L_L = v[IDX_L_L];
    s.L_R = v[IDX_L_R];
    s.K_v = v[IDX_K_v];
    s.K_w = v[IDX_K_w];
    axis(v, IDX_ref_x_offset, IDX_ref_x_rate, IDX_ref_x_terms, xs, &s.ref_x);
    axis(v, IDX_ref_y_offset, IDX_ref_y_rate, IDX_ref_y_terms, ys, &s.ref_y);
    if (mpc_check(&s, why, sizeof why)) {
        core_log(inst, CORE_ERROR, "exitInitializationMode: %s", why);
        return CORE_ERROR;
    }
    mpc_init(&inst->work, &s);
    return CORE_OK;
}

static void measured(const double *v, double y[10]) {
    int k;
    for (k = 0; k < 10; k++) y[k] = v[MEASURED[k]];
}

/* The controller's sample instant at time t: k Ts for the nearest whole k, so that the reference is evaluated at
 * the same instants whatever the engine's clock (libcosim's integer nanoseconds, another's sum of steps). */
static double sample_time(const CoreInstance *inst, double t) {
    const double Ts = inst->work.set.Ts;
    return floor(t / Ts + 0.5) * Ts;
}

/* The outputs at the current communication point. Under delay compensation, once a step has been taken, they are
 * the plan made at the step before (no input reaches them: the same in every exchange order); else the solve
 * from the inputs now. */
void model_update(CoreInstance *inst) {
    double *v = inst->snap.values, y[10], u[2];
    MPCMemory *mem = &inst->work.mem;
    MPCDiagnostics d;
    memcpy(mem, inst->snap.states, sizeof(MPCMemory)); /* from the committed memory, every time */
    if (inst->work.set.delay_comp && mem->has_next != 0.0) {
        u[0] = mem->last_u[0] = mem->next_u[0];
        u[1] = mem->last_u[1] = mem->next_u[1];
        d.status = (int)mem->next_status;
        d.iterations = (int)mem->next_iterations;
        d.slack_max = mem->next_slack < 0.0 ? NAN : mem->next_slack;
        d.solve_time = 0.0; /* the solve ran in the step before */
    } else {
        measured(v, y);
        mpc_step(&inst->work, sample_time(inst, inst->snap.time), y, u, &d);
    }
    v[IDX_u_L] = u[0];
    v[IDX_u_R] = u[1];
    v[IDX_status] = d.status;
    v[IDX_iterations] = d.iterations;
    v[IDX_slack_max] = isnan(d.slack_max) ? -1.0 : d.slack_max;
    v[IDX_solve_time] = d.solve_time;
}

CoreStatus model_step(CoreInstance *inst, double t, double h) {
    const double Ts = inst->work.set.Ts;
    if (fabs(h - Ts) > 1e-9 * Ts) {
        core_log(inst, CORE_ERROR,
                 "doStep: this controller samples every mpc_Ts = %g s; the communication step must be that, got %g",
                 Ts, h);
        return CORE_ERROR;
    }
    if (inst->work.set.delay_comp) { /* the next step's plan, from the state predicted at t + Ts */
        double *v = inst->snap.values, y[10], y_next[10], u[2];
        MPCMemory *mem = &inst->work.mem;
        MPCDiagnostics d;
        const double u_now[2] = {v[IDX_u_L], v[IDX_u_R]};
        measured(v, y);
        mpc_predict(&inst->work, y, u_now, y_next);
        mpc_step(&inst->work, sample_time(inst, t + Ts), y_next, u, &d);
        mem->next_u[0] = u[0];
        mem->next_u[1] = u[1];
        mem->has_next = 1.0;
        mem->next_status = d.status;
        mem->next_iterations = d.iterations;
        mem->next_slack = isnan(d.slack_max) ? -1.0 : d.slack_max;
    }
    memcpy(inst->snap.states, &inst->work.mem, sizeof(MPCMemory)); /* the memory the outputs at t left */
    return CORE_OK;
}
