/*
 * core.c -- FMI-version independent machinery: value table access, parameter
 * validation, fixed-step RK4 stepping, snapshots and logging. Nothing in this
 * file knows what the model is; the RK4 stability limit comes from the
 * model's own derivatives (stability.c).
 */
#include "core.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* A doStep may take at most this many RK4 substeps (n = ceil(step / h_int)). */
#define MAX_SUBSTEPS 1000000.0

/* -- logging ---------------------------------------------------------------- */

static const char *status_category(CoreStatus status) {
    switch (status) {
    case CORE_OK:
        return "logEvents";
    case CORE_WARNING:
        return "logStatusWarning";
    case CORE_DISCARD:
        return "logStatusDiscard";
    default:
        return "logStatusError";
    }
}

static unsigned int status_bit(CoreStatus status) {
    switch (status) {
    case CORE_OK:
        return LOG_EVENTS;
    case CORE_WARNING:
        return LOG_STATUS_WARNING;
    case CORE_DISCARD:
        return LOG_STATUS_DISCARD;
    default:
        return LOG_STATUS_ERROR;
    }
}

static unsigned int category_bit(const char *name) {
    if (strcmp(name, "logEvents") == 0) return LOG_EVENTS;
    if (strcmp(name, "logStatusWarning") == 0) return LOG_STATUS_WARNING;
    if (strcmp(name, "logStatusDiscard") == 0) return LOG_STATUS_DISCARD;
    if (strcmp(name, "logStatusError") == 0) return LOG_STATUS_ERROR;
    return 0;
}

void core_setup(CoreInstance *inst, CoreLogger logger, void *env, int logging_on) {
    inst->logger = logger;
    inst->logger_env = env;
    inst->log_mask = logging_on ? LOG_ALL : 0u;
    core_reset(inst);
}

void core_log(CoreInstance *inst, CoreStatus status, const char *fmt, ...) {
    char raw[512], message[1024];
    va_list args;
    size_t i, j = 0;
    if (!inst->logger || !(inst->log_mask & status_bit(status))) return;
    va_start(args, fmt);
    vsnprintf(raw, sizeof raw, fmt, args);
    va_end(args);
    /* '#' starts a variable reference (#r12#) in both standards; a literal '#' is written '##'. */
    for (i = 0; raw[i] && j + 2 < sizeof message; i++) {
        if (raw[i] == '#') message[j++] = '#';
        message[j++] = raw[i];
    }
    message[j] = '\0';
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
    case MODE_STEP_FAILED:
        return "step failed";
    case MODE_TERMINATED:
        return "terminated";
    default:
        return "error";
    }
}

CoreStatus core_require(CoreInstance *inst, const char *function, unsigned int allowed) {
    if (inst->snap.mode & allowed) return CORE_OK;
    core_log(inst, CORE_ERROR, "%s: not allowed in state '%s'", function, mode_name(inst->snap.mode));
    return core_fail(inst);
}

CoreStatus core_set_debug_logging(CoreInstance *inst, const char *function, int on, size_t n,
                                  const char *const categories[]) {
    unsigned int bits = 0;
    size_t k;
    if (n == 0) {
        bits = LOG_ALL;
    } else if (!categories) {
        core_log(inst, CORE_ERROR, "%s: %lu categories announced but the array is null", function, (unsigned long)n);
        return core_fail(inst);
    } else {
        for (k = 0; k < n; k++) {
            unsigned int bit = categories[k] ? category_bit(categories[k]) : 0u;
            if (!bit) {
                core_log(inst, CORE_ERROR,
                         "%s: unknown log category '%s' (known: logEvents, logStatusWarning, logStatusDiscard, "
                         "logStatusError)",
                         function, categories[k] ? categories[k] : "(null)");
                return core_fail(inst);
            }
            bits |= bit;
        }
    }
    if (on)
        inst->log_mask |= bits;
    else
        inst->log_mask &= ~bits;
    return CORE_OK;
}

/* -- values ----------------------------------------------------------------------- */

void core_reset(CoreInstance *inst) {
    size_t k;
    for (k = 0; k < N_VARIABLES; k++) inst->snap.values[k] = model_variables[k].start;
    model_initial_state(inst->snap.values, inst->snap.states);
    model_outputs(inst->snap.values, inst->snap.states);
    inst->snap.time = 0.0;
    inst->snap.mode = MODE_INSTANTIATED;
    inst->stop_time_defined = 0;
    inst->stop_time = 0.0;
#ifdef MODEL_DISCRETE
    inst->outputs_stale = 1;
    inst->ready = 0;
#endif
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
    CoreStatus status = CORE_OK;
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
        if (var->has_range && var->causality == CAUSALITY_INPUT) {
            double tol_lo = 1e-9 * (1.0 + fabs(var->min)), tol_hi = 1e-9 * (1.0 + fabs(var->max));
            if (value[k] < var->min - tol_lo || value[k] > var->max + tol_hi) {
                core_log(inst, CORE_WARNING, "%s: input %s = %g is outside [%g, %g]; the FMU saturates it to %g",
                         function, var->name, value[k], var->min, var->max,
                         value[k] < var->min ? var->min : var->max);
                status = CORE_WARNING;
            }
        }
        inst->snap.values[idx] = value[k];
#ifdef MODEL_DISCRETE
        inst->outputs_stale = 1;
#endif
    }
    return status;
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
#ifdef MODEL_DISCRETE
    if (inst->ready && inst->outputs_stale) {
        model_update(inst);
        inst->outputs_stale = 0;
    }
#endif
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

/* -- initialization and stepping ------------------------------------------------------- */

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
        if (var->has_range && (value < var->min || value > var->max)) {
            core_log(inst, CORE_ERROR, "exitInitializationMode: parameter %s must be in [%g, %g], got %g", var->name,
                     var->min, var->max, value);
            return core_fail(inst);
        }
    }
    return CORE_OK;
}

#ifdef MODEL_DISCRETE
CoreStatus core_exit_initialization(CoreInstance *inst) {
    if (check_parameters(inst) != CORE_OK) return CORE_ERROR;
    model_initial_state(inst->snap.values, inst->snap.states);
    if (model_setup(inst) != CORE_OK) return core_fail(inst);
    inst->ready = 1;
    inst->outputs_stale = 1;
    inst->snap.mode = MODE_STEP_COMPLETE;
    core_log(inst, CORE_OK, "exitInitializationMode: initialized at t = %g", inst->snap.time);
    return CORE_OK;
}
#else
CoreStatus core_exit_initialization(CoreInstance *inst) {
    double h_int, limit;
    if (check_parameters(inst) != CORE_OK) return CORE_ERROR;
    model_initial_state(inst->snap.values, inst->snap.states);
    model_outputs(inst->snap.values, inst->snap.states);
    h_int = inst->snap.values[IDX_H_INT];
    limit = core_rk4_step_limit(inst->snap.values);
    if (h_int > limit) {
        core_log(inst, CORE_ERROR,
                 "exitInitializationMode: h_int = %g s is above RK4's stability limit %.4g s for these parameters "
                 "(the run would diverge); use h_int <= %.4g s",
                 h_int, limit, limit);
        return core_fail(inst);
    }
    inst->snap.mode = MODE_STEP_COMPLETE;
    core_log(inst, CORE_OK, "exitInitializationMode: initialized at t = %g (h_int %g s, RK4 stable up to %.4g s)",
             inst->snap.time, h_int, limit);
    return CORE_OK;
}
#endif

#ifndef MODEL_DISCRETE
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
#endif

/* What every doStep checks, whatever the model: the step, the communication point and the stop time. */
static CoreStatus check_step(CoreInstance *inst, double current_time, double step_size) {
    const Snapshot *s = &inst->snap;
    const double tol = 1e-9 * (1.0 + fabs(s->time));
    if (!(step_size > 0) || !isfinite(step_size)) {
        core_log(inst, CORE_ERROR, "doStep: communicationStepSize must be positive and finite, got %g", step_size);
        return core_fail(inst);
    }
    if (!isfinite(current_time) || fabs(current_time - s->time) > tol) {
        core_log(inst, CORE_ERROR, "doStep: currentCommunicationPoint %.17g is not where the last step ended (%.17g)",
                 current_time, s->time);
        return core_fail(inst);
    }
    if (inst->stop_time_defined &&
        current_time + step_size > inst->stop_time + 1e-9 * (1.0 + fabs(inst->stop_time))) {
        core_log(inst, CORE_ERROR, "doStep: the step to t = %.17g would pass the stop time %.17g set at initialization",
                 current_time + step_size, inst->stop_time);
        return core_fail(inst);
    }
    return CORE_OK;
}

#ifdef MODEL_DISCRETE
CoreStatus core_do_step(CoreInstance *inst, double current_time, double step_size) {
    if (check_step(inst, current_time, step_size) != CORE_OK) return CORE_ERROR;
    /* The step commits the memory that the inputs in force now leave (FMI: getting a variable changes no
     * state). Outputs read since the inputs were last set are those already; else they are computed here. So
     * however often, and whether at all, an importer reads the outputs, the run is the same. */
    if (inst->outputs_stale) model_update(inst);
    inst->outputs_stale = 0;
    if (model_step(inst, current_time, step_size) != CORE_OK) return core_fail(inst);
    inst->snap.time = current_time + step_size;
    inst->outputs_stale = !model_holds_outputs(inst);
    return CORE_OK;
}
#else
CoreStatus core_do_step(CoreInstance *inst, double current_time, double step_size) {
    Snapshot *s = &inst->snap;
    double h_int = s->values[IDX_H_INT];
    double x[N_STATES], n_real, h;
    long n, k;
    int i;

    if (check_step(inst, current_time, step_size) != CORE_OK) return CORE_ERROR;
    /* n equal substeps, none longer than h_int: n = ceil(step / h_int), within a stated cap. */
    n_real = ceil(step_size / h_int * (1.0 - 1e-12));
    if (n_real < 1.0) n_real = 1.0;
    if (!(n_real <= MAX_SUBSTEPS)) {
        core_log(inst, CORE_ERROR,
                 "doStep: a step of %g s needs %.3g RK4 substeps of h_int = %g s, more than the %.0f allowed; "
                 "use a larger h_int or shorter steps",
                 step_size, n_real, h_int, MAX_SUBSTEPS);
        return core_fail(inst);
    }
    n = (long)n_real;
    h = step_size / (double)n;
    memcpy(x, s->states, sizeof x); /* integrate on a copy: a refused step leaves the FMU as it was */
    for (k = 0; k < n; k++) {
        rk4(s->values, x, h);
        for (i = 0; i < N_STATES; i++) {
            if (!isfinite(x[i])) {
                core_log(inst, CORE_DISCARD,
                         "doStep: state %s became non-finite at t = %.17g; the FMU state is as before this step "
                         "(t = %.17g): roll back, reset or terminate",
                         model_state_names[i], current_time + (double)(k + 1) * h, s->time);
                s->mode = MODE_STEP_FAILED;
                return CORE_DISCARD;
            }
        }
    }
    {
        /* the outputs of the new state, on a copy: a non-finite one (from finite but extreme parameters or
         * inputs) discards the step as a non-finite state does */
        double values[N_VARIABLES];
        memcpy(values, s->values, sizeof values);
        model_outputs(values, x);
        for (i = 0; i < N_VARIABLES; i++) {
            if (model_variables[i].causality == CAUSALITY_OUTPUT && !isfinite(values[i])) {
                core_log(inst, CORE_DISCARD,
                         "doStep: output %s became non-finite at t = %.17g; the FMU state is as before this step "
                         "(t = %.17g): roll back, reset or terminate",
                         model_variables[i].name, current_time + step_size, s->time);
                s->mode = MODE_STEP_FAILED;
                return CORE_DISCARD;
            }
        }
        memcpy(s->states, x, sizeof x);
        memcpy(s->values, values, sizeof values);
    }
    s->time = current_time + step_size;
    return CORE_OK;
}
#endif

/* -- mode changes both front ends share --------------------------------------------------- */

void core_enter_initialization(CoreInstance *inst, double start_time, int stop_time_defined, double stop_time) {
    inst->snap.time = start_time;
    inst->stop_time_defined = stop_time_defined;
    inst->stop_time = stop_time;
    inst->snap.mode = MODE_INITIALIZATION;
}

void core_terminate(CoreInstance *inst) { inst->snap.mode = MODE_TERMINATED; }

void core_reset_logged(CoreInstance *inst, const char *function) {
    core_reset(inst);
    core_log(inst, CORE_OK, "%s: back to the instantiated state", function);
}

/* -- FMU state ------------------------------------------------------------------------------- */

CoreStatus core_get_state(CoreInstance *inst, const char *function, Snapshot **state, CoreAlloc alloc) {
    if (!state) {
        core_log(inst, CORE_ERROR, "%s: null FMUstate pointer", function);
        return core_fail(inst);
    }
    if (!*state) {
        *state = (Snapshot *)alloc(1, sizeof(Snapshot));
        if (!*state) {
            core_log(inst, CORE_ERROR, "%s: out of memory", function);
            return core_fail(inst);
        }
    }
    **state = inst->snap;
    return CORE_OK;
}

CoreStatus core_set_state(CoreInstance *inst, const char *function, const Snapshot *state) {
    if (!state) {
        core_log(inst, CORE_ERROR, "%s: null FMU state", function);
        return core_fail(inst);
    }
    inst->snap = *state;
#ifdef MODEL_DISCRETE
    /* the workspace follows the restored parameters (a state may come from an instance set otherwise) */
    inst->outputs_stale = 1;
    inst->ready = 0;
    if (!(inst->snap.mode & (MODE_INSTANTIATED | MODE_INITIALIZATION))) {
        if (model_setup(inst) != CORE_OK) {
            core_log(inst, CORE_ERROR, "%s: the state's parameters are not usable", function);
            return core_fail(inst);
        }
        inst->ready = 1;
    }
#endif
    return CORE_OK;
}
