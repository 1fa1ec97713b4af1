/*
 * signals.c -- SprayerSignals.fmu's model for the FMI core (core.h, MODEL_DISCRETE): outputs that are functions
 * of time alone (signals.h), evaluated at each communication point; no inputs, no direct feedthrough.
 */
#include <string.h>

#include "core.h"

double signal_value(int k, double t) {
    const SignalTable *s = &signal_tables[k];
    int lo = 0, hi = s->n - 1;
    if (s->n == 0) return 0.0;
    if (t < s->time[0]) return s->value[0];
    while (lo < hi) { /* the last breakpoint with time <= t */
        const int mid = (lo + hi + 1) / 2;
        if (s->time[mid] <= t) lo = mid;
        else hi = mid - 1;
    }
    return s->value[lo] + s->slope[lo] * (t - s->time[lo]);
}

void model_initial_state(const double *values, double *states) {
    (void)values;
    states[0] = 0.0;
}

void model_outputs(double *values, const double *states) {
    (void)states;
    values[IDX_F_d] = signal_value(0, 0.0);
    values[IDX_T_d] = signal_value(1, 0.0);
    values[IDX_spray] = signal_value(2, 0.0);
}

CoreStatus model_setup(CoreInstance *inst) {
    memset(&inst->work, 0, sizeof inst->work);
    return CORE_OK;
}

void model_update(CoreInstance *inst) {
    double *v = inst->snap.values;
    const double t = inst->snap.time;
    v[IDX_F_d] = signal_value(0, t);
    v[IDX_T_d] = signal_value(1, t);
    v[IDX_spray] = signal_value(2, t);
}

CoreStatus model_step(CoreInstance *inst, double t, double h) {
    (void)t;
    (void)h;
    inst->snap.states[0] += 1.0;
    return CORE_OK;
}

int model_holds_outputs(const CoreInstance *inst) { /* functions of time: a read after a step is at its end */
    (void)inst;
    return 0;
}
