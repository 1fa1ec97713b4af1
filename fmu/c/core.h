/*
 * core.h -- the interface between a model and the FMI front ends.
 *
 * A model (model.c) only computes: the initial state, the derivatives and the
 * outputs, reading its parameters and inputs from the value array. The core
 * (core.c) owns everything else that is not FMI-version specific: the value
 * array and its table (generated into config.h / variables.c from
 * fmu/variables.py), parameter validation, fixed-step RK4 stepping and its
 * stability limit, state snapshots and their serialization, and logging. The
 * FMI 2.0 and 3.0 entry points (fmi2_cs.c, fmi3_cs.c) are thin layers over it;
 * which calls each state allows is generated into masks.h from fmu/states.py.
 *
 * Every symbol the core and the model export carries the model identifier
 * (SprayerRobot_core_setup, ...), so that several FMUs built from this core
 * can be linked statically into one program.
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
    int has_range; /* inputs: saturated to [min, max], with a warning; parameters: refused outside it */
    double min;
    double max;
} VariableInfo;

/* The exported names, prefixed with the model identifier (defined in config.h, expanded where used). */
#define CORE_PASTE2(a, b) a##_##b
#define CORE_PASTE(a, b) CORE_PASTE2(a, b)
#define CORE_SYMBOL(name) CORE_PASTE(MODEL_IDENTIFIER, name)
#define model_variables CORE_SYMBOL(model_variables)
#define model_state_names CORE_SYMBOL(model_state_names)
#define model_initial_state CORE_SYMBOL(model_initial_state)
#define model_derivatives CORE_SYMBOL(model_derivatives)
#define model_constrain_state CORE_SYMBOL(model_constrain_state)
#define model_outputs CORE_SYMBOL(model_outputs)
#define core_setup CORE_SYMBOL(core_setup)
#define core_log CORE_SYMBOL(core_log)
#define core_require CORE_SYMBOL(core_require)
#define core_reset CORE_SYMBOL(core_reset)
#define core_set_real CORE_SYMBOL(core_set_real)
#define core_get_real CORE_SYMBOL(core_get_real)
#define core_no_variables CORE_SYMBOL(core_no_variables)
#define core_exit_initialization CORE_SYMBOL(core_exit_initialization)
#define core_do_step CORE_SYMBOL(core_do_step)
#define core_rk4_step_limit CORE_SYMBOL(core_rk4_step_limit)
#define core_serialized_size CORE_SYMBOL(core_serialized_size)
#define core_enter_initialization CORE_SYMBOL(core_enter_initialization)
#define core_terminate CORE_SYMBOL(core_terminate)
#define core_reset_logged CORE_SYMBOL(core_reset_logged)
#define core_set_debug_logging CORE_SYMBOL(core_set_debug_logging)
#define core_get_state CORE_SYMBOL(core_get_state)
#define core_set_state CORE_SYMBOL(core_set_state)
#define core_serialize_state CORE_SYMBOL(core_serialize_state)
#define core_deserialize_state CORE_SYMBOL(core_deserialize_state)
#define core_fail CORE_SYMBOL(core_fail)

#include "config.h"


typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_STEP_COMPLETE = 1 << 2,
    MODE_STEP_FAILED = 1 << 3, /* a doStep returned Discard; the state is as before that call */
    MODE_TERMINATED = 1 << 4,
    MODE_ERROR = 1 << 5
} Mode;

#define ALL_MODES \
    (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR)

/* Everything a rollback restores. */
typedef struct {
    double values[N_VARIABLES];
    double states[N_STATES];
    double time;
    Mode mode;
} Snapshot;

typedef enum {
    LOG_EVENTS = 1 << 0,
    LOG_STATUS_WARNING = 1 << 1,
    LOG_STATUS_DISCARD = 1 << 2,
    LOG_STATUS_ERROR = 1 << 3
} LogCategory;
#define LOG_ALL (LOG_EVENTS | LOG_STATUS_WARNING | LOG_STATUS_DISCARD | LOG_STATUS_ERROR)

typedef void (*CoreLogger)(void *env, CoreStatus status, const char *category, const char *message);

typedef struct {
    Snapshot snap;
    CoreLogger logger;
    void *logger_env;
    unsigned int log_mask; /* enabled LogCategory bits: nothing is logged unless the importer switched it on */
    int stop_time_defined;
    double stop_time;
#ifdef MODEL_DISCRETE
    int outputs_stale; /* the inputs, the memory or the time changed since the outputs were computed */
    int ready;         /* model_setup succeeded: the outputs can be computed */
    MODEL_WORKSPACE_TYPE work; /* the model's own workspace: caches derived from the values and the states */
#endif
} CoreInstance;

/* -- the model (model.c) -------------------------------------------------- */
extern const char *const model_state_names[N_STATES];
void model_initial_state(const double *values, double *states);
void model_derivatives(const double *values, const double *states, double *derivatives);
/* Keep a state inside its physical domain after a step (e.g. tank not below 0). */
void model_constrain_state(double *states);
void model_outputs(double *values, const double *states);

#ifdef MODEL_DISCRETE
/* A sampled model (a controller) instead of derivatives: its outputs are a function of its inputs, its
 * memory (the states) and the time, computed when they are read (so an importer that sets the inputs and
 * then reads the outputs at one communication point gets them without delay); doStep commits the memory
 * that the inputs in force at doStep leave. A read changes nothing: the run is the same however often the
 * importer reads the outputs. */
#define model_setup CORE_SYMBOL(model_setup)
#define model_update CORE_SYMBOL(model_update)
#define model_step CORE_SYMBOL(model_step)
/* exitInitializationMode: check the parameters and set the workspace up (logs why not). */
CoreStatus model_setup(CoreInstance *inst);
/* The outputs at the current time from the inputs and the committed memory (the memory is not changed). */
void model_update(CoreInstance *inst);
/* doStep from t by h, the outputs at t computed from the inputs in force: commit the memory they leave. */
CoreStatus model_step(CoreInstance *inst, double t, double h);
#define model_holds_outputs CORE_SYMBOL(model_holds_outputs)
/* After a step: 1 keeps the outputs the step was made with until an input is set (a Gauss-Seidel engine that
 * steps this model before the ones that read it); 0 computes them at the new time when read. */
int model_holds_outputs(const CoreInstance *inst);
#endif

/* -- the core (core.c) ----------------------------------------------------- */
/* `logging_on`: the importer's loggingOn at instantiation (every category, or none). */
void core_setup(CoreInstance *inst, CoreLogger logger, void *env, int logging_on);
/* Log under the category of `status`, if the importer enabled it; '#' is escaped as the standards ask. */
void core_log(CoreInstance *inst, CoreStatus status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* Refuse (and log) a call made in a mode not in `allowed` (a MASK_ from masks.h). */
CoreStatus core_require(CoreInstance *inst, const char *function, unsigned int allowed);
void core_reset(CoreInstance *inst);
CoreStatus core_set_real(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                         const double value[]);
CoreStatus core_get_real(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                         double value[]);
CoreStatus core_no_variables(CoreInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                             const char *type);
CoreStatus core_exit_initialization(CoreInstance *inst);
/* Integrate on a copy; commit only on success. Non-finite states: Discard, state unchanged. */
CoreStatus core_do_step(CoreInstance *inst, double current_time, double step_size);
/* The largest fixed RK4 step that is stable on the model linearised at its initial state (0 if none). */
double core_rk4_step_limit(const double *values);

/* -- what both FMI front ends do the same way -------------------------------- */
typedef void *(*CoreAlloc)(size_t n, size_t size); /* calloc, or FMI 2.0's allocateMemory */
typedef void (*CoreFree)(void *p);                 /* free, or FMI 2.0's freeMemory */
/* Enter initialization at `start_time`, with an optional stop time that doStep must not pass. */
void core_enter_initialization(CoreInstance *inst, double start_time, int stop_time_defined, double stop_time);
void core_terminate(CoreInstance *inst);
void core_reset_logged(CoreInstance *inst, const char *function);
/* setDebugLogging: no categories means every category. */
CoreStatus core_set_debug_logging(CoreInstance *inst, const char *function, int on, size_t n,
                                  const char *const categories[]);
/* Copy the instance's snapshot into *state, allocating it with `alloc` if *state is NULL. */
CoreStatus core_get_state(CoreInstance *inst, const char *function, Snapshot **state, CoreAlloc alloc);
CoreStatus core_set_state(CoreInstance *inst, const char *function, const Snapshot *state);
size_t core_serialized_size(void);
CoreStatus core_serialize_state(CoreInstance *inst, const char *function, const Snapshot *state, char *buffer,
                                size_t size);
/* Check and restore a serialized state; into *state if it is not NULL, else into a new one from `alloc`. */
CoreStatus core_deserialize_state(CoreInstance *inst, const char *function, const char *buffer, size_t size,
                                  Snapshot **state, CoreAlloc alloc);

/* Record an error and move to MODE_ERROR. */
CoreStatus core_fail(CoreInstance *inst);

#endif /* CORE_H */
