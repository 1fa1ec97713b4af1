/*
 * harness3.c -- the FMI 3.0 twin of harness.c: create, step, serialize, restore and free SprayerRobot N
 * times, for valgrind. Usage: harness3 path/to/SprayerRobot.so TOKEN N
 * Exits non-zero on any FMI status other than OK.
 */
#include "harness.h"
#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env, (void)status, (void)category, (void)message;
}

#define CHECK(call) CHECK_STATUS(call, fmi3OK)

int main(int argc, char **argv) {
    void *lib;
    int k, n;
    const fmi3ValueReference in[] = {HARNESS_INPUTS}, out[] = {0, HARNESS_OUTPUTS};
    const fmi3Float64 u[] = {HARNESS_VALUES};
    fmi3Float64 y[COUNT(out)], y2[COUNT(out)], last = 0.0;
    fmi3Boolean event, stop, early;
    if (argc != 4) return 2;
    n = atoi(argv[3]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    {
        LOAD(fmi3InstantiateCoSimulation)
        LOAD(fmi3InstantiateModelExchange)
        LOAD(fmi3FreeInstance)
        LOAD(fmi3EnterInitializationMode)
        LOAD(fmi3ExitInitializationMode)
        LOAD(fmi3SetFloat64)
        LOAD(fmi3GetFloat64)
        LOAD(fmi3DoStep)
        LOAD(fmi3GetFMUState)
        LOAD(fmi3SetFMUState)
        LOAD(fmi3FreeFMUState)
        LOAD(fmi3SerializedFMUStateSize)
        LOAD(fmi3SerializeFMUState)
        LOAD(fmi3DeserializeFMUState)
        LOAD(fmi3Reset)
        LOAD(fmi3Terminate)
        LOAD(fmi3SetDebugLogging)
        for (k = 0; k < n; k++) {
            fmi3FMUState s1 = NULL, s2 = NULL;
            size_t size = 0;
            fmi3Byte *buf;
            int i;
            fmi3Instance c = fmi3InstantiateCoSimulation("h", argv[2], "", fmi3False, fmi3False, fmi3False, fmi3False,
                                                         NULL, 0, NULL, logger, NULL);
            if (!c) {
                fprintf(stderr, "instantiate failed\n");
                return 1;
            }
            if (fmi3InstantiateModelExchange("m", argv[2], "", fmi3False, fmi3False, NULL, logger) != NULL) {
                fprintf(stderr, "model exchange should be refused\n");
                return 1;
            }
            CHECK(fmi3SetDebugLogging(c, fmi3True, 0, NULL))
            CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0))
            CHECK(fmi3ExitInitializationMode(c))
            CHECK(fmi3SetFloat64(c, in, COUNT(in), u, COUNT(in)))
            CHECK(fmi3DoStep(c, 0.0, 0.1, fmi3True, &event, &stop, &early, &last))
            CHECK(fmi3GetFMUState(c, &s1))
            CHECK(fmi3SerializedFMUStateSize(c, s1, &size))
            buf = (fmi3Byte *)malloc(size);
            CHECK(fmi3SerializeFMUState(c, s1, buf, size))
            CHECK(fmi3DoStep(c, 0.1, 0.1, fmi3True, &event, &stop, &early, &last))
            CHECK(fmi3GetFloat64(c, out, COUNT(out), y, COUNT(out)))
            CHECK(fmi3DeserializeFMUState(c, buf, size, &s2))
            CHECK(fmi3SetFMUState(c, s2))
            CHECK(fmi3DoStep(c, 0.1, 0.1, fmi3True, &event, &stop, &early, &last))
            CHECK(fmi3GetFloat64(c, out, COUNT(out), y2, COUNT(out)))
            for (i = 0; i < (int)COUNT(out); i++)
                if (y[i] != y2[i]) {
                    fprintf(stderr, "iteration %d: restored run differs in output %d\n", k, i);
                    return 1;
                }
            if (y[0] < 0.2 - 1e-12 || y[0] > 0.2 + 1e-12) { /* value reference 0 is the time */
                fprintf(stderr, "iteration %d: time is %g, not 0.2\n", k, y[0]);
                return 1;
            }
            free(buf);
            CHECK(fmi3FreeFMUState(c, &s1))
            CHECK(fmi3FreeFMUState(c, &s2))
            CHECK(fmi3Reset(c))
            CHECK(fmi3Terminate(c) == fmi3Error ? fmi3OK : fmi3Error) /* terminate before init is refused */
            fmi3FreeInstance(c);
        }
    }
    dlclose(lib);
    printf("%d iterations OK\n", n);
    return 0;
}
