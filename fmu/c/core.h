/*
 * core.h -- the interface between a model and the FMI front ends.
 *
 * A model (model.c) only computes: the initial state, the derivatives and the
 * outputs, reading its parameters and inputs from the value array. The core
 * (core.c) owns everything else that is not FMI-version specific: the value
 * array and its table (generated into config.h / variables.c from
 * fmu/variables.py), parameter validation, fixed-step RK4 stepping, state
 * snapshots and logging. The FMI 2.0 entry points (fmi2_cs.c) are a thin
 * layer over it; an FMI 3.0 layer is one more such file.
 */
#ifndef CORE_H
#define CORE_H

#include <stddef.h>

typedef enum { CORE_OK = 0, CORE_WARNING = 1, CORE_DISCARD = 2, CORE_ERROR = 3 } CoreStatus;

typedef enum { CAUSALITY_INPUT, CAUSALITY_OUTPUT, CAUSALITY_PARAMETER } Causality;

typedef enum { RULE_ANY, RULE_POSITIVE, RULE_NONNEGATIVE } Rule;

typedef struct {
    const char *name;
    unsigned int vr;
    Causality causality;
    Rule rule;
    double start;
} VariableInfo;

#include "config.h"

typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_STEP_COMPLETE = 1 << 2,
    MODE_TERMINATED = 1 << 3,
    MODE_ERROR = 1 << 4
} Mode;

/* Everything a rollback restores. */
typedef struct {
    double values[N_VARIABLES];
    double states[N_STATES];
    double time;
    Mode mode;
} Snapshot;

typedef enum { LOG_EVENTS = 1 << 0, LOG_STATUS_ERROR = 1 << 1, LOG_STATUS_WARNING = 1 << 2 } LogCategory;

typedef void (*CoreLogger)(void *env, CoreStatus status, const char *category, const char *message);

typedef struct {
    Snapshot snap;
    CoreLogger logger;
    void *logger_env;
    unsigned int log_mask; /* enabled LogCategory bits */
} CoreInstance;

/* -- the model (model.c) -------------------------------------------------- */
extern const char *const model_state_names[N_STATES];
void model_initial_state(const double *values, double *states);
void model_derivatives(const double *values, const double *states, double *derivatives);
/* Keep a state inside its physical domain after a step (e.g. tank not below 0). */
void model_constrain_state(double *states);
void model_outputs(double *values, const double *states);

/* -- the core (core.c) ----------------------------------------------------- */
void core_setup(CoreInstance *inst, CoreLogger logger, void *env);
void core_log(CoreInstance *inst, CoreStatus status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* Refuse (and log) a call made in a mode not in `allowed`. */
CoreStatus core_require(CoreInstance *inst, const char *function, unsigned int allowed);
CoreStatus core_set_log_category(CoreInstance *inst, const char *category, int on);
void core_reset(CoreInstance *inst);
CoreStatus core_set_real(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                         const double value[]);
CoreStatus core_get_real(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                         double value[]);
CoreStatus core_no_variables(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                             const char *type);
CoreStatus core_exit_initialization(CoreInstance *inst);
CoreStatus core_do_step(CoreInstance *inst, double current_time, double step_size);

size_t core_serialized_size(void);
void core_serialize(const Snapshot *snap, char *buffer);
CoreStatus core_deserialize(CoreInstance *inst, const char *buffer, size_t size, Snapshot *snap);

/* -- what both FMI front ends do the same way -------------------------------- */
typedef void *(*CoreAlloc)(size_t n, size_t size); /* calloc, or FMI 2.0's allocateMemory */
typedef void (*CoreFree)(void *p);                 /* free, or FMI 2.0's freeMemory */
/* The mode transitions: enter initialization at `start_time`, terminate, reset (logged under `function`). */
void core_enter_initialization(CoreInstance *inst, double start_time);
void core_terminate(CoreInstance *inst);
void core_reset_logged(CoreInstance *inst, const char *function);
/* setDebugLogging: no categories means all of them (errors stay on). */
CoreStatus core_set_debug_logging(CoreInstance *inst, int on, size_t n, const char *const categories[]);
/* Copy the instance's snapshot into *state, allocating it with `alloc` if *state is NULL. */
CoreStatus core_get_state(CoreInstance *inst, const char *function, Snapshot **state, CoreAlloc alloc);
CoreStatus core_set_state(CoreInstance *inst, const char *function, const Snapshot *state);
CoreStatus core_serialize_state(CoreInstance *inst, const char *function, const Snapshot *state, char *buffer,
                                size_t size);
CoreStatus core_deserialize_state(CoreInstance *inst, const char *buffer, size_t size, Snapshot **state,
                                  CoreAlloc alloc, CoreFree release);

/* Record an error and move to MODE_ERROR: an instance that has failed refuses to step again. */
CoreStatus core_fail(CoreInstance *inst);

#endif /* CORE_H */
