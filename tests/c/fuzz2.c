/*
 * fuzz2.c -- random FMI 2.0 call sequences against an FMU linked statically through its prefixed entry
 * points (-DFMI2_FUNCTION_PREFIX=<model>_), for an AddressSanitizer / UndefinedBehaviorSanitizer build
 * (fuzz.h says what a sequence does). Usage: fuzz2 TOKEN SEQUENCES SEED. Prints the counts; exits 1 on
 * the first broken expectation (a sanitizer report ends the process on its own).
 */
#include "fmi2Functions.h"

#include "fuzz.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env, (void)name, (void)status, (void)category;
    snprintf(last_message, sizeof last_message, "%s", message);
}

static const fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};

static int known(fmi2Status s) { return s >= fmi2OK && s <= fmi2Pending; }

static int accepted(fmi2Status s) { return s == fmi2OK || s == fmi2Warning; }

int main(int argc, char **argv) {
    const char *token;
    int seq, n;
    if (argc != 4) return 2;
    token = argv[1];
    n = atoi(argv[2]);
    rng_state ^= (uint64_t)strtoull(argv[3], NULL, 10) * 0x2545F4914F6CDD1Dull;
    for (seq = 0; seq < n; seq++) {
        fmi2Component c = NULL;
        fmi2FMUstate states[4] = {NULL, NULL, NULL, NULL};
        int ns = 0, op, len = 1 + pick(60), k;
        double t = 0.0;
        for (op = 0; op < len; op++) {
            fmi2ValueReference vr[MAX_VARS];
            fmi2Real v[MAX_VARS];
            fmi2Status s = fmi2OK;
            int bad = 0, unknown = 0, m;
            n_calls++;
            if (!c) {
                switch (pick(8)) {
                case 0:
                    if (fmi2Instantiate("f", fmi2CoSimulation, "{0-wrong}", "", &cb, 0, 1)) FAIL("a wrong GUID");
                    break;
                case 1:
                    if (fmi2Instantiate("f", fmi2ModelExchange, token, "", &cb, 0, 1)) FAIL("model exchange");
                    break;
                default:
                    c = fmi2Instantiate("f", fmi2CoSimulation, token, "", &cb, 0, 1);
                    if (!c) FAIL("instantiation refused");
                    t = 0.0;
                }
                continue;
            }
            switch (pick(15)) {
            case 0:
                t = pick(3) ? 0.0 : uniform(-10.0, 10.0);
                s = fmi2SetupExperiment(c, pick(2), 1e-6, t, pick(2), pick(2) ? t + 10.0 : t - 1.0);
                break;
            case 1:
                s = fmi2EnterInitializationMode(c);
                break;
            case 2:
                s = fmi2ExitInitializationMode(c);
                break;
            case 3:
            case 4:
                m = refs(IN, N_IN, vr, &unknown);
                for (k = 0; k < m; k++) v[k] = value(&bad);
                s = fmi2SetReal(c, vr, (size_t)m, v);
                if ((bad || unknown) && accepted(s)) FAIL("fmi2SetReal accepted a non-finite value or unknown reference");
                break;
            case 5:
                m = refs(PARAMS, N_PARAMS, vr, &unknown);
                for (k = 0; k < m; k++) v[k] = value(&bad);
                s = fmi2SetReal(c, vr, (size_t)m, v);
                if ((bad || unknown) && accepted(s)) FAIL("fmi2SetReal accepted a non-finite parameter");
                break;
            case 6:
                m = refs(OUT, N_OUT, vr, &unknown);
                s = fmi2GetReal(c, vr, (size_t)m, v);
                if (unknown && accepted(s)) FAIL("fmi2GetReal accepted an unknown reference");
                break;
            case 7:
            case 8: {
                const double h = step_size(&bad), at = pick(5) ? t : t + uniform(-1.0, 1.0);
                s = fmi2DoStep(c, at, h, fmi2True);
                if (bad && accepted(s)) FAIL("fmi2DoStep accepted a step of %g", h);
                if (s == fmi2OK) t = at + h;
                break;
            }
            case 9:
                if (ns < 4) {
                    s = fmi2GetFMUstate(c, &states[ns]);
                    if (s == fmi2OK) ns++;
                }
                break;
            case 10:
                if (ns) s = fmi2SetFMUstate(c, states[pick(ns)]);
                break;
            case 11:
                if (ns) {
                    s = fmi2FreeFMUstate(c, &states[ns - 1]);
                    if (s == fmi2OK) ns--;
                }
                break;
            case 12:
                if (ns) { /* a serialized state: intact, truncated, or with one byte changed */
                    size_t size = 0;
                    char *buf;
                    fmi2FMUstate copy = NULL;
                    const int how = pick(3);
                    if (fmi2SerializedFMUstateSize(c, states[pick(ns)], &size) != fmi2OK || size == 0) break;
                    buf = (char *)malloc(size);
                    s = fmi2SerializeFMUstate(c, states[pick(ns)], buf, size);
                    if (s == fmi2OK) {
                        if (how == 1) {
                            s = fmi2DeSerializeFMUstate(c, buf, (size_t)pick((int)size), &copy);
                            if (accepted(s)) FAIL("a truncated state was accepted");
                        } else {
                            if (how == 2) buf[pick((int)size)] ^= (char)(1 << pick(8));
                            s = fmi2DeSerializeFMUstate(c, buf, size, &copy);
                            if (how == 0 && s != fmi2OK) FAIL("an intact state was refused");
                            if (s == fmi2OK && pick(2)) s = fmi2SetFMUstate(c, copy);
                            if (copy && fmi2FreeFMUstate(c, &copy) != fmi2OK) FAIL("a state could not be freed");
                        }
                    }
                    free(buf);
                }
                break;
            case 13:
                s = fmi2Reset(c);
                t = 0.0;
                break;
            default:
                s = fmi2Terminate(c);
            }
            if (!known(s)) FAIL("status %d is not an FMI 2.0 status", (int)s);
            n_refused += !accepted(s);
        }
        if (c) {
            for (k = 0; k < ns; k++)
                if (fmi2FreeFMUstate(c, &states[k]) != fmi2OK) FAIL("a state could not be freed");
            fmi2FreeInstance(c);
        }
    }
    printf("%d sequences, %ld calls, %ld refused\n", n, n_calls, n_refused);
    return 0;
}
