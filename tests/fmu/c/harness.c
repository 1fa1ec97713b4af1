/*
 * harness.c -- create, step, serialize, restore and free SprayerRobot N times,
 * for valgrind / AddressSanitizer. Usage: harness path/to/SprayerRobot.so GUID N
 * (or SprayerMPC.so, built with its interface: harness.h)
 * Exits non-zero on any FMI status other than OK.
 */
#include "harness.h"
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env, (void)name, (void)status, (void)category, (void)message;
}

#define CHECK(call) CHECK_STATUS(call, fmi2OK)

int main(int argc, char **argv) {
    void *lib;
    int k, n;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    const fmi2ValueReference in[] = {HARNESS_INPUTS}, out[] = {HARNESS_OUTPUTS};
    const fmi2Real u[] = {HARNESS_VALUES};
    fmi2Real y[COUNT(out)], y2[COUNT(out)];
    if (argc != 4) return 2;
    n = atoi(argv[3]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
    {
        LOAD(fmi2Instantiate)
        LOAD(fmi2FreeInstance)
        LOAD(fmi2SetupExperiment)
        LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode)
        LOAD(fmi2SetReal)
        LOAD(fmi2GetReal)
        LOAD(fmi2DoStep)
        LOAD(fmi2GetFMUstate)
        LOAD(fmi2SetFMUstate)
        LOAD(fmi2FreeFMUstate)
        LOAD(fmi2SerializedFMUstateSize)
        LOAD(fmi2SerializeFMUstate)
        LOAD(fmi2DeSerializeFMUstate)
        LOAD(fmi2Reset)
        LOAD(fmi2Terminate)
        for (k = 0; k < n; k++) {
            fmi2FMUstate s1 = NULL, s2 = NULL;
            size_t size = 0;
            char *buf;
            int i;
            fmi2Component c = fmi2Instantiate("h", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
            if (!c) {
                fprintf(stderr, "instantiate failed\n");
                return 1;
            }
            CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
            CHECK(fmi2EnterInitializationMode(c))
            CHECK(fmi2ExitInitializationMode(c))
            CHECK(fmi2SetReal(c, in, COUNT(in), u))
            CHECK(fmi2DoStep(c, 0.0, 0.1, fmi2True))
            CHECK(fmi2GetFMUstate(c, &s1))
            CHECK(fmi2SerializedFMUstateSize(c, s1, &size))
            buf = (char *)malloc(size);
            CHECK(fmi2SerializeFMUstate(c, s1, buf, size))
            CHECK(fmi2DoStep(c, 0.1, 0.1, fmi2True))
            CHECK(fmi2GetReal(c, out, COUNT(out), y))
            CHECK(fmi2DeSerializeFMUstate(c, buf, size, &s2))
            CHECK(fmi2SetFMUstate(c, s2))
            CHECK(fmi2DoStep(c, 0.1, 0.1, fmi2True))
            CHECK(fmi2GetReal(c, out, COUNT(out), y2))
            for (i = 0; i < (int)COUNT(out); i++)
                if (y[i] != y2[i]) {
                    fprintf(stderr, "iteration %d: restored run differs in output %d\n", k, i);
                    return 1;
                }
            free(buf);
            CHECK(fmi2FreeFMUstate(c, &s1))
            CHECK(fmi2FreeFMUstate(c, &s2))
            CHECK(fmi2Reset(c))
            CHECK(fmi2Terminate(c) == fmi2Error ? fmi2OK : fmi2Error) /* terminate before init is refused */
            fmi2FreeInstance(c);
        }
    }
    dlclose(lib);
    printf("%d iterations OK\n", n);
    return 0;
}
