/*
 * controller.c -- SprayerMPC.fmu's model for the FMI core: the MPC of mpc.c as
 * a sampled model (core.h, MODEL_DISCRETE). Its states are the controller's
 * memory (MPCMemory); its outputs, the duties and diagnostics at the current
 * communication point, are computed from the inputs when they are read (or,
 * never read, at doStep), and a read changes no state.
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

CoreStatus model_setup(CoreInstance *inst) {
    MPCSettings s;
    char why[300];
    if (mpc_settings_from(inst->snap.values, &s, why, sizeof why)) {
        core_log(inst, CORE_ERROR, "exitInitializationMode: %s", why);
        return CORE_ERROR;
    }
    mpc_init(&inst->work, &s);
    return CORE_OK;
}

static void measured(const double *v, mpc_real y[10]) {
    int k;
    for (k = 0; k < 10; k++) y[k] = v[MEASURED[k]];
}

/* The outputs at the current communication point (mpc_output: under delay compensation, once a step has been
 * taken, the plan made at the step before; else the solve from the inputs now), at the controller's sample instant
 * nearest the communication point (mpc_sample), so that every engine's clock gives the same instants. */
void model_update(CoreInstance *inst) {
    double *v = inst->snap.values;
    mpc_real y[10], u[2];
    MPCDiagnostics d;
    memcpy(&inst->work.mem, inst->snap.states, sizeof(MPCMemory)); /* from the committed memory, every time */
    measured(v, y);
    mpc_output(&inst->work, mpc_sample(&inst->work.set, inst->snap.time), y, u, &d);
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
    if (inst->work.set.delay_comp) { /* the next step's plan, from the inputs now and these duties */
        const double *v = inst->snap.values;
        const mpc_real u_now[2] = {(mpc_real)v[IDX_u_L], (mpc_real)v[IDX_u_R]};
        mpc_real y[10];
        measured(v, y);
        mpc_plan_next(&inst->work, mpc_sample(&inst->work.set, t), y, u_now);
    }
    memcpy(inst->snap.states, &inst->work.mem, sizeof(MPCMemory)); /* the memory the outputs at t left */
    return CORE_OK;
}

/* exchange_order = 1: an engine in the Gauss-Seidel order, this controller stepped before the plant, reads the
 * duties after the step; they stay those the step committed (computed at its start) until the inputs change. */
int model_holds_outputs(const CoreInstance *inst) { return inst->snap.values[IDX_exchange_order] == 1.0; }
