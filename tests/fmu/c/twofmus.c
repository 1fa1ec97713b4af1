/*
 * twofmus.c -- two FMUs built from this core linked statically into one program (FMI 2.0 section 2.1.1):
 * SprayerRobot and a copy whose model identifier is SprayerRobotB, each through its own prefixed entry
 * points. Both are stepped side by side; exits 1 unless both run and their results are identical.
 */
#include <stdio.h>
#include <stdlib.h>

#include "fmi2FunctionTypes.h"

#define DECLARE(prefix)                                                  \
    fmi2InstantiateTYPE prefix##fmi2Instantiate;                         \
    fmi2SetupExperimentTYPE prefix##fmi2SetupExperiment;                 \
    fmi2EnterInitializationModeTYPE prefix##fmi2EnterInitializationMode; \
    fmi2ExitInitializationModeTYPE prefix##fmi2ExitInitializationMode;   \
    fmi2SetRealTYPE prefix##fmi2SetReal;                                 \
    fmi2GetRealTYPE prefix##fmi2GetReal;                                 \
    fmi2DoStepTYPE prefix##fmi2DoStep;                                   \
    fmi2FreeInstanceTYPE prefix##fmi2FreeInstance;

DECLARE(SprayerRobot_)
DECLARE(SprayerRobotB_)

static void log_cb(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c, fmi2String m, ...) {
    (void)e, (void)n, (void)s, (void)c, (void)m;
}

#define RUN(prefix, out)                                                                                      \
    {                                                                                                         \
        fmi2Component c = prefix##fmi2Instantiate("c", fmi2CoSimulation, token, "", &cb, fmi2False, fmi2False); \
        int k;                                                                                                \
        if (!c) return 1;                                                                                     \
        prefix##fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);                                  \
        prefix##fmi2EnterInitializationMode(c);                                                               \
        if (prefix##fmi2ExitInitializationMode(c) != fmi2OK) return 1;                                        \
        prefix##fmi2SetReal(c, in, 5, u);                                                                     \
        for (k = 0; k < 20; k++)                                                                              \
            if (prefix##fmi2DoStep(c, 0.1 * k, 0.1, fmi2True) != fmi2OK) return 1;                            \
        prefix##fmi2GetReal(c, &vr_x, 1, &out);                                                               \
        prefix##fmi2FreeInstance(c);                                                                          \
    }

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {log_cb, calloc, free, NULL, NULL};
    const fmi2ValueReference in[] = {1, 2, 3, 4, 5}, vr_x = 10;
    const fmi2Real u[] = {0.9, 0.5, 0.0, 0.0, 0.0};
    fmi2Real a = 0, b = 1;
    const char *token = argc > 1 ? argv[1] : "";
    RUN(SprayerRobot_, a)
    RUN(SprayerRobotB_, b)
    printf("x: %.17g %.17g\n", a, b);
    return a == b && a > 0 ? 0 : 1;
}
