/*
 * conformance2.c -- FMI 2.0 cases the standard asks for, linked statically against the FMU's sources
 * through their prefixed entry points (-DFMI2_FUNCTION_PREFIX=SprayerRobot_), for valgrind and for an
 * AddressSanitizer / UndefinedBehaviorSanitizer build. Prints one line per case; exits 1 on the first
 * case that fails.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#include "conformance.h"

static void log_cb(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env, (void)name;
    record(status, category, message);
}

static fmi2CallbackFunctions cb = {log_cb, calloc, free, NULL, NULL};
static const fmi2ValueReference VR_IN[] = {1, 2, 3, 4, 5}, VR_X = 10, VR_V = 13, VR_HINT = 150, VR_M_B = 109;

static fmi2Component start(const char *token, fmi2Boolean logging, fmi2Boolean stop_defined, double stop) {
    fmi2Component c = fmi2Instantiate("c", fmi2CoSimulation, token, "", &cb, fmi2False, logging);
    if (!c) return NULL;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, stop_defined, stop) != fmi2OK) return NULL;
    if (fmi2EnterInitializationMode(c) != fmi2OK) return NULL;
    if (fmi2ExitInitializationMode(c) != fmi2OK) return NULL;
    return c;
}

int main(int argc, char **argv) {
    const char *token;
    fmi2Component c, d;
    fmi2FMUstate s1 = NULL, s2 = NULL;
    fmi2Real u[5] = {0.8, 0.6, 0.0, 0.0, 1.0}, x[2], y[2];
    size_t size;
    char *buf;
    int k;
    if (argc != 2) return 2;
    token = argv[1];

    case_name = "wrong-token-and-model-exchange";
    EXPECT(!fmi2Instantiate("c", fmi2CoSimulation, "{00000000-0000-0000-0000-000000000000}", "", &cb, 0, 1),
           "a wrong GUID is refused");
    EXPECT(strstr(last_message, "GUID does not match"), "and logged");
    EXPECT(!fmi2Instantiate("c", fmi2ModelExchange, token, "", &cb, 0, 1), "model exchange is refused");
    printf("ok %s\n", case_name);

    case_name = "recover-after-error";
    c = start(token, fmi2True, fmi2False, 0.0);
    EXPECT(c, "instantiate");
    EXPECT(fmi2SetReal(c, VR_IN, 5, u) == fmi2OK, "inputs");
    EXPECT(fmi2DoStep(c, 0.0, 0.1, fmi2True) == fmi2OK, "step");
    EXPECT(fmi2GetFMUstate(c, &s1) == fmi2OK, "get state");
    u[2] = NAN;
    EXPECT(fmi2SetReal(c, VR_IN, 5, u) == fmi2Error, "NaN input refused");
    u[2] = 0.0;
    EXPECT(fmi2DoStep(c, 0.1, 0.1, fmi2True) == fmi2Error, "no step in error");
    EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "set state in error (FMI 2.0 section 2.1.3)");
    EXPECT(fmi2DoStep(c, 0.1, 0.1, fmi2True) == fmi2OK, "steps again after the rollback");
    printf("ok %s\n", case_name);

    case_name = "deserialize-into-an-existing-state";
    EXPECT(fmi2SerializedFMUstateSize(c, s1, &size) == fmi2OK, "size");
    buf = (char *)malloc(size);
    EXPECT(fmi2SerializeFMUstate(c, s1, buf, size) == fmi2OK, "serialize");
    EXPECT(fmi2GetFMUstate(c, &s2) == fmi2OK, "a second state");
    for (k = 0; k < 3; k++) EXPECT(fmi2DeSerializeFMUstate(c, buf, size, &s2) == fmi2OK, "overwrites s2 in place");
    EXPECT(fmi2SetFMUstate(c, s2) == fmi2OK && fmi2GetReal(c, &VR_X, 1, x) == fmi2OK, "restored");
    EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK && fmi2GetReal(c, &VR_X, 1, y) == fmi2OK && x[0] == y[0], "same state");
    printf("ok %s\n", case_name);

    case_name = "corrupt-serialized-states";
    {
        char *bad = (char *)malloc(size);
        int32_t zero = 0;
        memcpy(bad, buf, size);
        EXPECT(fmi2DeSerializeFMUstate(c, bad, size - 1, &s2) == fmi2Error, "short buffer refused");
        EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "recover");
        memcpy(bad + size - 4, &zero, 4);
        EXPECT(fmi2DeSerializeFMUstate(c, bad, size, &s2) == fmi2Error, "mode 0 refused");
        EXPECT(strstr(last_message, "saved mode"), "and said why");
        EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "recover");
        memcpy(bad, buf, size);
        bad[20] ^= 1; /* inside the instantiation token */
        EXPECT(fmi2DeSerializeFMUstate(c, bad, size, &s2) == fmi2Error, "another build's state refused");
        EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "recover");
        memcpy(bad, buf, size);
        bad[4] ^= 0x7;  /* the byte-order mark */
        EXPECT(fmi2DeSerializeFMUstate(c, bad, size, &s2) == fmi2Error, "another byte order refused");
        EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "recover");
        EXPECT(fmi2DeSerializeFMUstate(c, NULL, size, &s2) == fmi2Error, "null buffer refused");
        EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "recover");
        free(bad);
    }
    printf("ok %s\n", case_name);

    case_name = "discard-leaves-the-state-as-before";
    EXPECT(fmi2GetReal(c, &VR_X, 1, x) == fmi2OK, "x before");
    u[2] = 1e308;
    EXPECT(fmi2SetReal(c, VR_IN, 5, u) == fmi2OK, "a huge force");
    n_logged = 0;
    EXPECT(fmi2DoStep(c, 0.1, 0.5, fmi2True) == fmi2Discard, "discarded");
    EXPECT(n_logged == 1 && last_status == fmi2Discard && strcmp(last_category, "logStatusDiscard") == 0,
           "logged once as a discard");
    EXPECT(fmi2GetReal(c, &VR_X, 1, y) == fmi2OK && x[0] == y[0], "state as before the call");
    {
        fmi2Real t = -1;
        EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &t) == fmi2OK && t == 0.1, "last successful time");
    }
    EXPECT(fmi2DoStep(c, 0.1, 0.5, fmi2True) == fmi2Error, "no second step after a discard");
    u[2] = 0.0;
    EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "rollback after the discard");
    printf("ok %s\n", case_name);

    case_name = "null-arrays";
    EXPECT(fmi2GetReal(c, NULL, 2, x) == fmi2Error, "null vr refused");
    EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "recover");
    EXPECT(fmi2SetReal(c, VR_IN, 2, NULL) == fmi2Error, "null values refused");
    EXPECT(fmi2SetFMUstate(c, s1) == fmi2OK, "recover");
    EXPECT(fmi2SetDebugLogging(c, fmi2True, 2, NULL) == fmi2Error, "null categories refused");
    EXPECT(fmi2SerializedFMUstateSize(c, s1, NULL) == fmi2Error, "null size refused");
    printf("ok %s\n", case_name);
    fmi2FreeFMUstate(c, &s1);
    fmi2FreeFMUstate(c, &s2);
    fmi2FreeInstance(c);
    free(buf);

    case_name = "logging-off-means-no-callback";
    n_logged = 0;
    c = start(token, fmi2False, fmi2False, 0.0);
    EXPECT(c, "instantiate");
    EXPECT(fmi2GetReal(c, (const fmi2ValueReference[]){9999}, 1, x) == fmi2Error, "unknown vr");
    EXPECT(n_logged == 0, "nothing logged with loggingOn = false");
    fmi2FreeInstance(c);
    c = start(token, fmi2True, fmi2False, 0.0);
    EXPECT(fmi2SetDebugLogging(c, fmi2False, 0, NULL) == fmi2OK, "all categories off");
    n_logged = 0;
    EXPECT(fmi2GetReal(c, (const fmi2ValueReference[]){9999}, 1, x) == fmi2Error, "unknown vr");
    EXPECT(n_logged == 0, "nothing logged after setDebugLogging(false, 0)");
    fmi2FreeInstance(c);
    printf("ok %s\n", case_name);

    case_name = "stop-time";
    c = start(token, fmi2True, fmi2True, 1.0);
    EXPECT(c, "instantiate");
    EXPECT(fmi2DoStep(c, 0.0, 0.5, fmi2True) == fmi2OK, "inside the stop time");
    EXPECT(fmi2DoStep(c, 0.5, 4.5, fmi2True) == fmi2Error, "past the stop time refused");
    EXPECT(strstr(last_message, "would pass the stop time 1"), "and said why");
    fmi2FreeInstance(c);
    printf("ok %s\n", case_name);

    case_name = "substep-cap-and-tiny-h_int";
    c = fmi2Instantiate("c", fmi2CoSimulation, token, "", &cb, fmi2False, fmi2True);
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(c);
    EXPECT(fmi2SetReal(c, &VR_HINT, 1, (const fmi2Real[]){1e-300}) == fmi2OK, "h_int = 1e-300");
    EXPECT(fmi2ExitInitializationMode(c) == fmi2OK, "stable, positive");
    EXPECT(fmi2DoStep(c, 0.0, 0.1, fmi2True) == fmi2Error, "1e299 substeps refused");
    EXPECT(strstr(last_message, "more than the 1000000 allowed"), "and said why");
    fmi2FreeInstance(c);
    printf("ok %s\n", case_name);

    case_name = "two-instances-do-not-interfere";
    c = start(token, fmi2True, fmi2False, 0.0);
    d = fmi2Instantiate("d", fmi2CoSimulation, token, "", &cb, fmi2False, fmi2True);
    fmi2SetupExperiment(d, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    fmi2EnterInitializationMode(d);
    EXPECT(fmi2SetReal(d, &VR_M_B, 1, (const fmi2Real[]){60.0}) == fmi2OK, "another mass");
    fmi2ExitInitializationMode(d);
    fmi2SetReal(c, VR_IN, 5, u);
    fmi2SetReal(d, VR_IN, 5, u);
    for (k = 0; k < 10; k++) {
        EXPECT(fmi2DoStep(c, 0.1 * k, 0.1, fmi2True) == fmi2OK, "c steps");
        EXPECT(fmi2DoStep(d, 0.1 * k, 0.1, fmi2True) == fmi2OK, "d steps");
    }
    fmi2GetReal(c, &VR_V, 1, x);
    fmi2GetReal(d, &VR_V, 1, y);
    EXPECT(x[0] > y[0] && y[0] > 0, "the lighter robot is faster");
    fmi2FreeInstance(c);
    fmi2FreeInstance(d);
    printf("ok %s\n", case_name);
    return 0;
}
