/*
 * serialize.c -- an FMU state as bytes, checked on the way back in.
 *
 * The layout is written field by field (no struct padding), little or big
 * endian as the machine is, and says so:
 *
 *   "SRS2"                 4 bytes, magic
 *   0x01020304             uint32, byte-order mark
 *   2                      uint32, format version
 *   instantiation token    SERIAL_TOKEN_LEN bytes, NUL-padded
 *   N_VARIABLES, N_STATES  uint32 each
 *   values, states, time   doubles
 *   mode                   int32
 *
 * A buffer is accepted only if every one of these matches this build and
 * every restored number is finite (but outputs: derived, they may not be, as
 * extreme parameters can make them before initialization ends) and the mode
 * is one the core knows.
 */
#include "core.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

#define SERIAL_MAGIC "SRS2"
#define SERIAL_BOM 0x01020304u
#define SERIAL_VERSION 2u
#define SERIAL_TOKEN_LEN 40
#define SERIAL_HEADER (4 + 4 + 4 + SERIAL_TOKEN_LEN + 4 + 4)
#define SERIAL_DOUBLES (N_VARIABLES + N_STATES + 1)

size_t core_serialized_size(void) { return SERIAL_HEADER + sizeof(double) * SERIAL_DOUBLES + 4; }

static char *put(char *p, const void *src, size_t n) {
    memcpy(p, src, n);
    return p + n;
}

static const char *get(const char *p, void *dst, size_t n) {
    memcpy(dst, p, n);
    return p + n;
}

CoreStatus core_serialize_state(CoreInstance *inst, const char *function, const Snapshot *state, char *buffer,
                                size_t size) {
    uint32_t bom = SERIAL_BOM, version = SERIAL_VERSION, nv = N_VARIABLES, ns = N_STATES;
    int32_t mode;
    char token[SERIAL_TOKEN_LEN] = {0};
    char *p = buffer;
    if (!state) {
        core_log(inst, CORE_ERROR, "%s: null FMU state", function);
        return core_fail(inst);
    }
    if (!buffer || size < core_serialized_size()) {
        core_log(inst, CORE_ERROR, "%s: buffer of %lu bytes is too small (need %lu)", function, (unsigned long)size,
                 (unsigned long)core_serialized_size());
        return core_fail(inst);
    }
    strncpy(token, INSTANTIATION_TOKEN, SERIAL_TOKEN_LEN);
    mode = (int32_t)state->mode;
    p = put(p, SERIAL_MAGIC, 4);
    p = put(p, &bom, 4);
    p = put(p, &version, 4);
    p = put(p, token, SERIAL_TOKEN_LEN);
    p = put(p, &nv, 4);
    p = put(p, &ns, 4);
    p = put(p, state->values, sizeof state->values);
    p = put(p, state->states, sizeof state->states);
    p = put(p, &state->time, sizeof state->time);
    put(p, &mode, 4);
    return CORE_OK;
}

static int known_mode(int32_t mode) {
    return mode == MODE_INSTANTIATED || mode == MODE_INITIALIZATION || mode == MODE_STEP_COMPLETE ||
           mode == MODE_STEP_FAILED || mode == MODE_TERMINATED || mode == MODE_ERROR;
}

static CoreStatus refuse(CoreInstance *inst, const char *function, const char *why) {
    core_log(inst, CORE_ERROR, "%s: not a serialized " MODEL_NAME " state of this build: %s", function, why);
    return core_fail(inst);
}

static CoreStatus read_state(CoreInstance *inst, const char *function, const char *buffer, size_t size,
                             Snapshot *out) {
    uint32_t bom, version, nv, ns;
    int32_t mode;
    char token[SERIAL_TOKEN_LEN], expected[SERIAL_TOKEN_LEN] = {0};
    const char *p = buffer;
    size_t k;
    if (!buffer) return refuse(inst, function, "the buffer is null");
    if (size != core_serialized_size()) {
        core_log(inst, CORE_ERROR, "%s: a serialized " MODEL_NAME " state has %lu bytes, got %lu", function,
                 (unsigned long)core_serialized_size(), (unsigned long)size);
        return core_fail(inst);
    }
    if (memcmp(p, SERIAL_MAGIC, 4) != 0) return refuse(inst, function, "wrong magic");
    p = get(p + 4, &bom, 4);
    if (bom != SERIAL_BOM) return refuse(inst, function, "written on a machine of another byte order");
    p = get(p, &version, 4);
    if (version != SERIAL_VERSION) return refuse(inst, function, "another format version");
    p = get(p, token, SERIAL_TOKEN_LEN);
    strncpy(expected, INSTANTIATION_TOKEN, SERIAL_TOKEN_LEN);
    if (memcmp(token, expected, SERIAL_TOKEN_LEN) != 0)
        return refuse(inst, function, "written by another build of the model (instantiation token differs)");
    p = get(p, &nv, 4);
    p = get(p, &ns, 4);
    if (nv != N_VARIABLES || ns != N_STATES) return refuse(inst, function, "another variable layout");
    p = get(p, out->values, sizeof out->values);
    p = get(p, out->states, sizeof out->states);
    p = get(p, &out->time, sizeof out->time);
    get(p, &mode, 4);
    if (!known_mode(mode)) return refuse(inst, function, "the saved mode is not one the FMU has");
    for (k = 0; k < N_VARIABLES; k++) /* an output is derived: extreme parameters can make it non-finite */
        if (model_variables[k].causality != CAUSALITY_OUTPUT && !isfinite(out->values[k]))
            return refuse(inst, function, "it holds a non-finite value");
    for (k = 0; k < N_STATES; k++)
        if (!isfinite(out->states[k])) return refuse(inst, function, "it holds a non-finite state");
    if (!isfinite(out->time)) return refuse(inst, function, "it holds a non-finite time");
    out->mode = (Mode)mode;
    return CORE_OK;
}

CoreStatus core_deserialize_state(CoreInstance *inst, const char *function, const char *buffer, size_t size,
                                  Snapshot **state, CoreAlloc alloc) {
    Snapshot snap;
    if (!state) {
        core_log(inst, CORE_ERROR, "%s: null FMUstate pointer", function);
        return core_fail(inst);
    }
    if (read_state(inst, function, buffer, size, &snap) != CORE_OK) return CORE_ERROR;
    if (!*state) { /* a new state; an existing one is overwritten in place (nothing leaks) */
        *state = (Snapshot *)alloc(1, sizeof(Snapshot));
        if (!*state) {
            core_log(inst, CORE_ERROR, "%s: out of memory", function);
            return core_fail(inst);
        }
    }
    **state = snap;
    return CORE_OK;
}
