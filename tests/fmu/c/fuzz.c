/*
 * fuzz.c -- random FMI 2.0 or 3.0 call sequences (-DFUZZ_FMI=2 or 3) against an FMU linked statically through
 * its prefixed entry points (FMI 2.0: -DFMI2_FUNCTION_PREFIX=<model>_; FMI 3.0: -DFUZZ_PREFIX=<model>_, since
 * the sources define FMI3_FUNCTION_PREFIX so), for an AddressSanitizer / UndefinedBehaviorSanitizer build
 * (fuzz.h says what a sequence does). One sequence loop for both versions; the adapter below maps each call
 * to the version's function. FMI 3.0 adds value arrays whose length is not the number of references.
 * Usage: fuzz TOKEN SEQUENCES SEED. Prints the counts; exits 1 on the first broken expectation (a sanitizer
 * report ends the process on its own).
 */
#include "fuzz.h"

/* -- the adapter: one name per call, for the version built ------------------------------------------------ */
#if FUZZ_FMI == 3
#define FMI3_FUNCTION_PREFIX FUZZ_PREFIX
#include "fmi3Functions.h"

typedef fmi3Instance Instance;
typedef fmi3FMUState State;
typedef fmi3Status Status;
typedef fmi3ValueReference Ref;
typedef fmi3Byte Byte;
#define VERSION "FMI 3.0"
#define S_OK fmi3OK

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env, (void)status, (void)category;
    snprintf(last_message, sizeof last_message, "%s", message);
}
static int known(Status s) { return s >= fmi3OK && s <= fmi3Fatal; }
static int accepted(Status s) { return s == fmi3OK || s == fmi3Warning; }
static Instance make(const char *token) {
    return fmi3InstantiateCoSimulation("f", token, "", fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL,
                                       logger, NULL);
}
static Instance make_model_exchange(const char *token) {
    return fmi3InstantiateModelExchange("f", token, "", 0, 1, NULL, logger);
}
/* FMI 3.0 sets the experiment up on entering initialization: both of the sequence's set-up calls enter it */
static Status set_up(Instance c, int which, double *t) {
    (void)which;
    *t = pick(3) ? 0.0 : uniform(-10.0, 10.0);
    return fmi3EnterInitializationMode(c, pick(2), 1e-6, *t, pick(2), pick(2) ? *t + 10.0 : *t - 1.0);
}
static Status exit_init(Instance c) { return fmi3ExitInitializationMode(c); }
static int other_length(int m) { /* sometimes a value array of another length */
    const int nv = pick(6) ? m : m + 1 - 2 * pick(2);
    return nv < 0 ? 0 : nv;
}
static Status set_real(Instance c, const Ref *vr, int m, const double *v, int nv) {
    return fmi3SetFloat64(c, vr, (size_t)m, v, (size_t)nv);
}
static Status get_real(Instance c, const Ref *vr, int m, double *v, int nv) {
    return fmi3GetFloat64(c, vr, (size_t)m, v, (size_t)nv);
}
static Status do_step(Instance c, double at, double h) {
    fmi3Boolean event, terminate, early;
    double last = 0.0;
    return fmi3DoStep(c, at, h, fmi3True, &event, &terminate, &early, &last);
}
static Status get_state(Instance c, State *s) { return fmi3GetFMUState(c, s); }
static Status set_state(Instance c, State s) { return fmi3SetFMUState(c, s); }
static Status free_state(Instance c, State *s) { return fmi3FreeFMUState(c, s); }
static Status state_size(Instance c, State s, size_t *n) { return fmi3SerializedFMUStateSize(c, s, n); }
static Status serialize(Instance c, State s, Byte *b, size_t n) { return fmi3SerializeFMUState(c, s, b, n); }
static Status deserialize(Instance c, const Byte *b, size_t n, State *s) {
    return fmi3DeserializeFMUState(c, b, n, s);
}
static Status reset(Instance c) { return fmi3Reset(c); }
static Status terminate(Instance c) { return fmi3Terminate(c); }
static void free_instance(Instance c) { fmi3FreeInstance(c); }
#else
#include "fmi2Functions.h"

typedef fmi2Component Instance;
typedef fmi2FMUstate State;
typedef fmi2Status Status;
typedef fmi2ValueReference Ref;
typedef fmi2Byte Byte;
#define VERSION "FMI 2.0"
#define S_OK fmi2OK

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env, (void)name, (void)status, (void)category;
    snprintf(last_message, sizeof last_message, "%s", message);
}
static const fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
static int known(Status s) { return s >= fmi2OK && s <= fmi2Pending; }
static int accepted(Status s) { return s == fmi2OK || s == fmi2Warning; }
static Instance make(const char *token) { return fmi2Instantiate("f", fmi2CoSimulation, token, "", &cb, 0, 1); }
static Instance make_model_exchange(const char *token) {
    return fmi2Instantiate("f", fmi2ModelExchange, token, "", &cb, 0, 1);
}
/* FMI 2.0: the experiment's set-up, then entering initialization, two calls a sequence may make in any order */
static Status set_up(Instance c, int which, double *t) {
    if (which) return fmi2EnterInitializationMode(c);
    *t = pick(3) ? 0.0 : uniform(-10.0, 10.0);
    return fmi2SetupExperiment(c, pick(2), 1e-6, *t, pick(2), pick(2) ? *t + 10.0 : *t - 1.0);
}
static Status exit_init(Instance c) { return fmi2ExitInitializationMode(c); }
static int other_length(int m) { return m; } /* FMI 2.0's arrays have the references' length */
static Status set_real(Instance c, const Ref *vr, int m, const double *v, int nv) {
    (void)nv;
    return fmi2SetReal(c, vr, (size_t)m, v);
}
static Status get_real(Instance c, const Ref *vr, int m, double *v, int nv) {
    (void)nv;
    return fmi2GetReal(c, vr, (size_t)m, v);
}
static Status do_step(Instance c, double at, double h) { return fmi2DoStep(c, at, h, fmi2True); }
static Status get_state(Instance c, State *s) { return fmi2GetFMUstate(c, s); }
static Status set_state(Instance c, State s) { return fmi2SetFMUstate(c, s); }
static Status free_state(Instance c, State *s) { return fmi2FreeFMUstate(c, s); }
static Status state_size(Instance c, State s, size_t *n) { return fmi2SerializedFMUstateSize(c, s, n); }
static Status serialize(Instance c, State s, Byte *b, size_t n) { return fmi2SerializeFMUstate(c, s, b, n); }
static Status deserialize(Instance c, const Byte *b, size_t n, State *s) {
    return fmi2DeSerializeFMUstate(c, b, n, s);
}
static Status reset(Instance c) { return fmi2Reset(c); }
static Status terminate(Instance c) { return fmi2Terminate(c); }
static void free_instance(Instance c) { fmi2FreeInstance(c); }
#endif

/* -- the sequences ------------------------------------------------------------------------------------------ */
int main(int argc, char **argv) {
    const char *token;
    int seq, n;
    if (argc != 4) return 2;
    token = argv[1];
    n = atoi(argv[2]);
    rng_state ^= (uint64_t)strtoull(argv[3], NULL, 10) * 0x2545F4914F6CDD1Dull;
    for (seq = 0; seq < n; seq++) {
        Instance c = NULL;
        State states[4] = {NULL, NULL, NULL, NULL};
        int ns = 0, op, len = 1 + pick(60), k;
        double t = 0.0;
        for (op = 0; op < len; op++) {
            Ref vr[MAX_VARS];
            double v[MAX_VARS];
            Status s = S_OK;
            int bad = 0, unknown = 0, m, nv, which;
            n_calls++;
            if (!c) {
                switch (pick(8)) {
                case 0:
                    if (make("{0-wrong}")) FAIL("a wrong instantiation token");
                    break;
                case 1:
                    if (make_model_exchange(token)) FAIL("model exchange");
                    break;
                default:
                    c = make(token);
                    if (!c) FAIL("instantiation refused");
                    t = 0.0;
                }
                continue;
            }
            switch (which = pick(15)) {
            case 0:
            case 1:
                s = set_up(c, which, &t);
                break;
            case 2:
                s = exit_init(c);
                break;
            case 3:
            case 4:
            case 5: {
                const int params = pick(3) == 0;
                m = params ? refs(PARAMS, N_PARAMS, vr, &unknown) : refs(IN, N_IN, vr, &unknown);
                nv = other_length(m);
                for (k = 0; k < nv; k++) v[k] = value(&bad);
                s = set_real(c, vr, m, v, nv);
                if ((bad || unknown || nv != m) && accepted(s)) FAIL("a set of values accepted a bad call");
                break;
            }
            case 6:
                m = refs(OUT, N_OUT, vr, &unknown);
                nv = other_length(m);
                if (nv < m) nv = m + 1; /* (a shorter array would be written past its end: only a longer one) */
                s = get_real(c, vr, m, v, nv);
                if ((unknown || nv != m) && accepted(s)) FAIL("a get of values accepted a bad call");
                break;
            case 7:
            case 8: {
                const double h = step_size(&bad), at = pick(5) ? t : t + uniform(-1.0, 1.0);
                s = do_step(c, at, h);
                if (bad && accepted(s)) FAIL("doStep accepted a step of %g", h);
                if (s == S_OK) t = at + h;
                break;
            }
            case 9:
                if (ns < 4) {
                    s = get_state(c, &states[ns]);
                    if (s == S_OK) ns++;
                }
                break;
            case 10:
                if (ns) s = set_state(c, states[pick(ns)]);
                break;
            case 11:
                if (ns) {
                    s = free_state(c, &states[ns - 1]);
                    if (s == S_OK) ns--;
                }
                break;
            case 12:
                if (ns) { /* a serialized state: intact, truncated, or with one byte changed */
                    size_t size = 0;
                    Byte *buf;
                    State copy = NULL;
                    const int how = pick(3);
                    if (state_size(c, states[pick(ns)], &size) != S_OK || size == 0) break;
                    buf = (Byte *)malloc(size);
                    s = serialize(c, states[pick(ns)], buf, size);
                    if (s == S_OK) {
                        if (how == 1) {
                            s = deserialize(c, buf, (size_t)pick((int)size), &copy);
                            if (accepted(s)) FAIL("a truncated state was accepted");
                        } else {
                            if (how == 2) buf[pick((int)size)] ^= (Byte)(1 << pick(8));
                            s = deserialize(c, buf, size, &copy);
                            if (how == 0 && s != S_OK) FAIL("an intact state was refused");
                            if (s == S_OK && pick(2)) s = set_state(c, copy);
                            if (copy && free_state(c, &copy) != S_OK) FAIL("a state could not be freed");
                        }
                    }
                    free(buf);
                }
                break;
            case 13:
                s = reset(c);
                t = 0.0;
                break;
            default:
                s = terminate(c);
            }
            if (!known(s)) FAIL("status %d is not an " VERSION " status", (int)s);
            n_refused += !accepted(s);
        }
        if (c) {
            for (k = 0; k < ns; k++)
                if (free_state(c, &states[k]) != S_OK) FAIL("a state could not be freed");
            free_instance(c);
        }
    }
    printf("%d sequences, %ld calls, %ld refused\n", n, n_calls, n_refused);
    return 0;
}
