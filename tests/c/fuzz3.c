/*
 * fuzz3.c -- random FMI 3.0 call sequences against an FMU linked statically through its prefixed entry
 * points (-DFUZZ_PREFIX=<model>_: the sources define FMI3_FUNCTION_PREFIX so), for an AddressSanitizer /
 * UndefinedBehaviorSanitizer build (fuzz.h says what a sequence does); besides FMI 2.0's cases, value
 * arrays whose length is not the number of references. Usage: fuzz3 TOKEN SEQUENCES SEED.
 */
#define FMI3_FUNCTION_PREFIX FUZZ_PREFIX
#include "fmi3Functions.h"

#include "fuzz.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env, (void)status, (void)category;
    snprintf(last_message, sizeof last_message, "%s", message);
}

static int known(fmi3Status s) { return s >= fmi3OK && s <= fmi3Fatal; }

static int accepted(fmi3Status s) { return s == fmi3OK || s == fmi3Warning; }

static fmi3Instance make(const char *token) {
    return fmi3InstantiateCoSimulation("f", token, "", fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0, NULL,
                                       logger, NULL);
}

int main(int argc, char **argv) {
    const char *token;
    int seq, n;
    if (argc != 4) return 2;
    token = argv[1];
    n = atoi(argv[2]);
    rng_state ^= (uint64_t)strtoull(argv[3], NULL, 10) * 0x2545F4914F6CDD1Dull;
    for (seq = 0; seq < n; seq++) {
        fmi3Instance c = NULL;
        fmi3FMUState states[4] = {NULL, NULL, NULL, NULL};
        int ns = 0, op, len = 1 + pick(60), k;
        double t = 0.0;
        for (op = 0; op < len; op++) {
            fmi3ValueReference vr[MAX_VARS];
            fmi3Float64 v[MAX_VARS];
            fmi3Status s = fmi3OK;
            int bad = 0, unknown = 0, m, nv;
            n_calls++;
            if (!c) {
                switch (pick(8)) {
                case 0:
                    if (make("{0-wrong}")) FAIL("a wrong instantiation token");
                    break;
                case 1:
                    if (fmi3InstantiateModelExchange("f", token, "", 0, 1, NULL, logger)) FAIL("model exchange");
                    break;
                default:
                    c = make(token);
                    if (!c) FAIL("instantiation refused");
                    t = 0.0;
                }
                continue;
            }
            switch (pick(15)) {
            case 0:
            case 1:
                t = pick(3) ? 0.0 : uniform(-10.0, 10.0);
                s = fmi3EnterInitializationMode(c, pick(2), 1e-6, t, pick(2), pick(2) ? t + 10.0 : t - 1.0);
                break;
            case 2:
                s = fmi3ExitInitializationMode(c);
                break;
            case 3:
            case 4:
            case 5: {
                const int params = pick(3) == 0;
                m = params ? refs(PARAMS, N_PARAMS, vr, &unknown) : refs(IN, N_IN, vr, &unknown);
                nv = pick(6) ? m : m + 1 - 2 * pick(2); /* sometimes a value array of another length */
                if (nv < 0) nv = 0;
                for (k = 0; k < nv; k++) v[k] = value(&bad);
                s = fmi3SetFloat64(c, vr, (size_t)m, v, (size_t)nv);
                if ((bad || unknown || nv != m) && accepted(s)) FAIL("fmi3SetFloat64 accepted a bad call");
                break;
            }
            case 6:
                m = refs(OUT, N_OUT, vr, &unknown);
                nv = pick(6) ? m : m + 1;
                s = fmi3GetFloat64(c, vr, (size_t)m, v, (size_t)nv);
                if ((unknown || nv != m) && accepted(s)) FAIL("fmi3GetFloat64 accepted a bad call");
                break;
            case 7:
            case 8: {
                const double h = step_size(&bad), at = pick(5) ? t : t + uniform(-1.0, 1.0);
                fmi3Boolean event, terminate, early;
                double last = 0.0;
                s = fmi3DoStep(c, at, h, fmi3True, &event, &terminate, &early, &last);
                if (bad && accepted(s)) FAIL("fmi3DoStep accepted a step of %g", h);
                if (s == fmi3OK) t = at + h;
                break;
            }
            case 9:
                if (ns < 4) {
                    s = fmi3GetFMUState(c, &states[ns]);
                    if (s == fmi3OK) ns++;
                }
                break;
            case 10:
                if (ns) s = fmi3SetFMUState(c, states[pick(ns)]);
                break;
            case 11:
                if (ns) {
                    s = fmi3FreeFMUState(c, &states[ns - 1]);
                    if (s == fmi3OK) ns--;
                }
                break;
            case 12:
                if (ns) { /* a serialized state: intact, truncated, or with one byte changed */
                    size_t size = 0;
                    fmi3Byte *buf;
                    fmi3FMUState copy = NULL;
                    const int how = pick(3);
                    if (fmi3SerializedFMUStateSize(c, states[pick(ns)], &size) != fmi3OK || size == 0) break;
                    buf = (fmi3Byte *)malloc(size);
                    s = fmi3SerializeFMUState(c, states[pick(ns)], buf, size);
                    if (s == fmi3OK) {
                        if (how == 1) {
                            s = fmi3DeserializeFMUState(c, buf, (size_t)pick((int)size), &copy);
                            if (accepted(s)) FAIL("a truncated state was accepted");
                        } else {
                            if (how == 2) buf[pick((int)size)] ^= (fmi3Byte)(1 << pick(8));
                            s = fmi3DeserializeFMUState(c, buf, size, &copy);
                            if (how == 0 && s != fmi3OK) FAIL("an intact state was refused");
                            if (s == fmi3OK && pick(2)) s = fmi3SetFMUState(c, copy);
                            if (copy && fmi3FreeFMUState(c, &copy) != fmi3OK) FAIL("a state could not be freed");
                        }
                    }
                    free(buf);
                }
                break;
            case 13:
                s = fmi3Reset(c);
                t = 0.0;
                break;
            default:
                s = fmi3Terminate(c);
            }
            if (!known(s)) FAIL("status %d is not an FMI 3.0 status", (int)s);
            n_refused += !accepted(s);
        }
        if (c) {
            for (k = 0; k < ns; k++)
                if (fmi3FreeFMUState(c, &states[k]) != fmi3OK) FAIL("a state could not be freed");
            fmi3FreeInstance(c);
        }
    }
    printf("%d sequences, %ld calls, %ld refused\n", n, n_calls, n_refused);
    return 0;
}
