/*
 * core.c -- FMI-version independent machinery: value table access, parameter
 * validation, fixed-step RK4 stepping, snapshots and logging. Nothing in this
 * file knows what the model is.
 */
#include "core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#define SERIAL_MAGIC "SRS1"
#define SERIAL_MAGIC_LEN 4

static const char *status_category(CoreStatus status) {
    switch (status) {
    case CORE_OK:
        return "logEvents";
    case CORE_WARNING:
    case CORE_DISCARD:
        return "logStatusWarning";
    default:
        return "logStatusError";
    }
}

static unsigned int status_bit(CoreStatus status) {
    switch (status) {
    case CORE_OK:
        return LOG_EVENTS;
    case CORE_WARNING:
    case CORE_DISCARD:
        return LOG_STATUS_WARNING;
    default:
        return LOG_STATUS_ERROR;
    }
}

void core_setup(CoreInstance *inst, CoreLogger logger, void *env) {
    inst->logger = logger;
    inst->logger_env = env;
    inst->log_mask = LOG_STATUS_ERROR; /* errors are always reported */
    core_reset(inst);
}

void core_log(CoreInstance *inst, CoreStatus status, const char *fmt, ...) {
    char message[512];
    va_list args;
    size_t k;
    if (!inst->logger || !(inst->log_mask & status_bit(status))) return;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    /* The importer's logger may treat the message as a format string. */
    for (k = 0; message[k]; k++)
        if (message[k] == '%') message[k] = '_';
    inst->logger(inst->logger_env, status, status_category(status), message);
}

CoreStatus core_fail(CoreInstance *inst) {
    inst->snap.mode = MODE_ERROR;
    return CORE_ERROR;
}

static const char *mode_name(Mode mode) {
    switch (mode) {
    case MODE_INSTANTIATED:
        return "instantiated";
    case MODE_INITIALIZATION:
        return "initialization mode";
    case MODE_STEP_COMPLETE:
        return "step complete";
    case MODE_TERMINATED:
        return "terminated";
    default:
        return "error";
    }
}

CoreStatus core_require(CoreInstance *inst, const char *function, unsigned int allowed) {
    if (inst->snap.mode & allowed) return CORE_OK;
    core_log(inst, CORE_ERROR, "%s: not allowed in state '%s'", function, mode_name(inst->snap.mode));
    if (inst->snap.mode == MODE_ERROR) return CORE_ERROR;
    return core_fail(inst);
}

CoreStatus core_set_log_category(CoreInstance *inst, const char *category, int on) {
    unsigned int bit;
    if (strcmp(category, "logEvents") == 0)
        bit = LOG_EVENTS;
    else if (strcmp(category, "logStatusError") == 0)
        bit = LOG_STATUS_ERROR;
    else if (strcmp(category, "logStatusWarning") == 0)
        bit = LOG_STATUS_WARNING;
    else {
        core_log(inst, CORE_ERROR, "setDebugLogging: unknown log category '%s'", category);
        return CORE_ERROR;
    }
    if (on)
        inst->log_mask |= bit;
    else
        inst->log_mask &= ~bit;
    return CORE_OK;
}

void core_reset(CoreInstance *inst) {
    size_t k;
    for (k = 0; k < N_VARIABLES; k++) inst->snap.values[k] = model_variables[k].start;
    model_initial_state(inst->snap.values, inst->snap.states);
    model_outputs(inst->snap.values, inst->snap.states);
    inst->snap.time = 0.0;
    inst->snap.mode = MODE_INSTANTIATED;
}

static int find_variable(unsigned int vr) {
    int k;
    for (k = 0; k < N_VARIABLES; k++)
        if (model_variables[k].vr == vr) return k;
    return -1;
}

CoreStatus core_set_real(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                         const double value[]) {
    size_t k;
    int before_init = inst->snap.mode & (MODE_INSTANTIATED | MODE_INITIALIZATION);
    if (nvr > 0 && (!vr || !value)) {
        core_log(inst, CORE_ERROR, "%s: null value reference or value array", function);
        return core_fail(inst);
    }
    for (k = 0; k < nvr; k++) {
        int idx = find_variable(vr[k]);
        const VariableInfo *var;
        if (idx < 0) {
            core_log(inst, CORE_ERROR, "%s: unknown value reference %u", function, vr[k]);
            return core_fail(inst);
        }
        var = &model_variables[idx];
        if (var->causality == CAUSALITY_OUTPUT) {
            core_log(inst, CORE_ERROR, "%s: variable %s is an output and cannot be set", function, var->name);
            return core_fail(inst);
        }
        if (var->causality == CAUSALITY_PARAMETER && !before_init) {
            core_log(inst, CORE_ERROR, "%s: parameter %s is fixed and can only be set before initialization ends",
                     function, var->name);
            return core_fail(inst);
        }
        if (!isfinite(value[k])) {
            core_log(inst, CORE_ERROR, "%s: %s %s must be finite, got %g", function,
                     var->causality == CAUSALITY_INPUT ? "input" : "parameter", var->name, value[k]);
            return core_fail(inst);
        }
        inst->snap.values[idx] = value[k];
    }
    return CORE_OK;
}

CoreStatus core_get_real(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                         double value[]) {
    size_t k;
    if (nvr > 0 && (!vr || !value)) {
        core_log(inst, CORE_ERROR, "%s: null value reference or value array", function);
        return core_fail(inst);
    }
    /* Outputs follow parameters changed before initialization (e.g. the start pose). */
    if (inst->snap.mode & (MODE_INSTANTIATED | MODE_INITIALIZATION)) {
        model_initial_state(inst->snap.values, inst->snap.states);
        model_outputs(inst->snap.values, inst->snap.states);
    }
    for (k = 0; k < nvr; k++) {
        int idx = find_variable(vr[k]);
        if (idx < 0) {
            core_log(inst, CORE_ERROR, "%s: unknown value reference %u", function, vr[k]);
            return core_fail(inst);
        }
        value[k] = inst->snap.values[idx];
    }
    return CORE_OK;
}

CoreStatus core_no_variables(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                             const char *type) {
    if (nvr == 0) return CORE_OK;
    core_log(inst, CORE_ERROR, "%s: unknown value reference %u (the model has no %s variables)", function,
             vr ? vr[0] : 0u, type);
    return core_fail(inst);
}

static CoreStatus check_parameters(CoreInstance *inst) {
    int k;
    for (k = 0; k < N_VARIABLES; k++) {
        const VariableInfo *var = &model_variables[k];
        double value = inst->snap.values[k];
        if (var->causality != CAUSALITY_PARAMETER) continue;
        if (!isfinite(value)) {
            core_log(inst, CORE_ERROR, "exitInitializationMode: parameter %s must be finite, got %g", var->name,
                     value);
            return core_fail(inst);
        }
        if (var->rule == RULE_POSITIVE && !(value > 0)) {
            core_log(inst, CORE_ERROR, "exitInitializationMode: parameter %s must be positive, got %g", var->name,
                     value);
            return core_fail(inst);
        }
        if (var->rule == RULE_NONNEGATIVE && !(value >= 0)) {
            core_log(inst, CORE_ERROR, "exitInitializationMode: parameter %s must be non-negative, got %g",
                     var->name, value);
            return core_fail(inst);
        }
    }
    return CORE_OK;
}

CoreStatus core_exit_initialization(CoreInstance *inst) {
    if (check_parameters(inst) != CORE_OK) return CORE_ERROR;
    model_initial_state(inst->snap.values, inst->snap.states);
    model_outputs(inst->snap.values, inst->snap.states);
    inst->snap.mode = MODE_STEP_COMPLETE;
    core_log(inst, CORE_OK, "exitInitializationMode: initialized at t = %g", inst->snap.time);
    return CORE_OK;
}

static void rk4(const double *values, double *x, double h) {
    double k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], tmp[N_STATES];
    int i;
    model_derivatives(values, x, k1);
    for (i = 0; i < N_STATES; i++) tmp[i] = x[i] + 0.5 * h * k1[i];
    model_derivatives(values, tmp, k2);
    for (i = 0; i < N_STATES; i++) tmp[i] = x[i] + 0.5 * h * k2[i];
    model_derivatives(values, tmp, k3);
    for (i = 0; i < N_STATES; i++) tmp[i] = x[i] + h * k3[i];
    model_derivatives(values, tmp, k4);
    for (i = 0; i < N_STATES; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    model_constrain_state(x);
}

CoreStatus core_do_step(CoreInstance *inst, double current_time, double step_size) {
    Snapshot *s = &inst->snap;
    double h_int = s->values[IDX_H_INT];
    double tol = 1e-9 * (1.0 + fabs(s->time));
    double n_real;
    long n_full, k;
    double rest;
    int i;

    if (!(step_size > 0) || !isfinite(step_size)) {
        core_log(inst, CORE_ERROR, "doStep: communicationStepSize must be positive and finite, got %g", step_size);
        return core_fail(inst);
    }
    if (!isfinite(current_time) || fabs(current_time - s->time) > tol) {
        core_log(inst, CORE_ERROR, "doStep: currentCommunicationPoint %.17g is not where the last step ended (%.17g)",
                 current_time, s->time);
        return core_fail(inst);
    }
    /* Whole h_int steps, then one shorter step for what remains. */
    n_real = step_size / h_int;
    n_full = (long)floor(n_real + 1e-9);
    rest = step_size - (double)n_full * h_int;
    if (rest < 1e-12 * step_size) rest = 0.0;
    for (k = 0; k <= n_full; k++) {
        double h = (k < n_full) ? h_int : rest;
        if (h <= 0.0) continue;
        rk4(s->values, s->states, h);
        for (i = 0; i < N_STATES; i++) {
            if (!isfinite(s->states[i])) {
                core_log(inst, CORE_ERROR, "doStep: state %s became non-finite at t = %.17g", model_state_names[i],
                         current_time + (double)k * h_int);
                return core_fail(inst);
            }
        }
    }
    s->time = current_time + step_size;
    model_outputs(s->values, s->states);
    return CORE_OK;
}

size_t core_serialized_size(void) { return SERIAL_MAGIC_LEN + sizeof(size_t) + sizeof(Snapshot); }

void core_serialize(const Snapshot *snap, char *buffer) {
    size_t size = sizeof(Snapshot);
    memcpy(buffer, SERIAL_MAGIC, SERIAL_MAGIC_LEN);
    memcpy(buffer + SERIAL_MAGIC_LEN, &size, sizeof size);
    memcpy(buffer + SERIAL_MAGIC_LEN + sizeof size, snap, sizeof(Snapshot));
}

CoreStatus core_deserialize(CoreInstance *inst, const char *buffer, size_t size, Snapshot *snap) {
    size_t stored;
    if (!buffer || size != core_serialized_size() || memcmp(buffer, SERIAL_MAGIC, SERIAL_MAGIC_LEN) != 0) {
        core_log(inst, CORE_ERROR, "deSerializeFMUstate: buffer of %lu bytes is not a serialized " MODEL_NAME " state",
                 (unsigned long)size);
        return CORE_ERROR;
    }
    memcpy(&stored, buffer + SERIAL_MAGIC_LEN, sizeof stored);
    if (stored != sizeof(Snapshot)) {
        core_log(inst, CORE_ERROR, "deSerializeFMUstate: state size %lu does not match this build (%lu)",
                 (unsigned long)stored, (unsigned long)sizeof(Snapshot));
        return CORE_ERROR;
    }
    memcpy(snap, buffer + SERIAL_MAGIC_LEN + sizeof stored, sizeof(Snapshot));
    return CORE_OK;
}

/* -- what both FMI front ends do the same way -------------------------------- */

void core_enter_initialization(CoreInstance *inst, double start_time) {
    inst->snap.time = start_time;
    inst->snap.mode = MODE_INITIALIZATION;
}

void core_terminate(CoreInstance *inst) { inst->snap.mode = MODE_TERMINATED; }

void core_reset_logged(CoreInstance *inst, const char *function) {
    core_reset(inst);
    core_log(inst, CORE_OK, "%s: back to the instantiated state", function);
}

CoreStatus core_set_debug_logging(CoreInstance *inst, int on, size_t n, const char *const categories[]) {
    size_t k;
    static const char *const all[] = {"logEvents", "logStatusWarning", "logStatusError"};
    if (n == 0) {
        for (k = 0; k < sizeof all / sizeof all[0]; k++) core_set_log_category(inst, all[k], on);
        inst->log_mask |= LOG_STATUS_ERROR;
        return CORE_OK;
    }
    for (k = 0; k < n; k++)
        if (core_set_log_category(inst, categories[k], on) != CORE_OK) return CORE_ERROR;
    return CORE_OK;
}

CoreStatus core_get_state(CoreInstance *inst, const char *function, Snapshot **state, CoreAlloc alloc) {
    if (!state) return CORE_ERROR;
    if (!*state) {
        *state = (Snapshot *)alloc(1, sizeof(Snapshot));
        if (!*state) {
            core_log(inst, CORE_ERROR, "%s: out of memory", function);
            return CORE_ERROR;
        }
    }
    **state = inst->snap;
    return CORE_OK;
}

CoreStatus core_set_state(CoreInstance *inst, const char *function, const Snapshot *state) {
    if (!state) {
        core_log(inst, CORE_ERROR, "%s: null FMU state", function);
        return CORE_ERROR;
    }
    inst->snap = *state;
    return CORE_OK;
}

CoreStatus core_serialize_state(CoreInstance *inst, const char *function, const Snapshot *state, char *buffer,
                                size_t size) {
    if (!state || !buffer || size < core_serialized_size()) {
        core_log(inst, CORE_ERROR, "%s: buffer of %lu bytes is too small (need %lu)", function, (unsigned long)size,
                 (unsigned long)core_serialized_size());
        return CORE_ERROR;
    }
    core_serialize(state, buffer);
    return CORE_OK;
}

CoreStatus core_deserialize_state(CoreInstance *inst, const char *buffer, size_t size, Snapshot **state,
                                  CoreAlloc alloc, CoreFree release) {
    Snapshot *snap;
    if (!state) return CORE_ERROR;
    snap = (Snapshot *)alloc(1, sizeof(Snapshot));
    if (!snap) return CORE_ERROR;
    if (core_deserialize(inst, buffer, size, snap) != CORE_OK) {
        release(snap);
        return CORE_ERROR;
    }
    *state = snap;
    return CORE_OK;
}
