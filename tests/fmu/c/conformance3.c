/*
 * conformance3.c -- FMI 3.0 cases the standard asks for, linked statically against the FMU's sources
 * through their prefixed entry points (the sources define FMI3_FUNCTION_PREFIX=SprayerRobot_), for
 * valgrind and for an AddressSanitizer / UndefinedBehaviorSanitizer build. Prints one line per case;
 * exits 1 on the first case that fails.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FMI3_FUNCTION_PREFIX SprayerRobot_
#include "fmi3Functions.h"

#include "conformance.h"

static void log_cb(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    record(status, category, message);
}

static const fmi3ValueReference VR_IN[] = {1, 2, 3, 4, 5}, VR_X = 10, VR_X0 = 140, VR_HINT = 150;

static fmi3Instance make(const char *token, fmi3Boolean logging) {
    return fmi3InstantiateCoSimulation("c", token, "", fmi3False, logging, fmi3False, fmi3False, NULL, 0, NULL, log_cb,
                                       NULL);
}

static fmi3Instance start(const char *token, fmi3Boolean logging, fmi3Boolean stop_defined, double stop) {
    fmi3Instance c = make(token, logging);
    if (!c) return NULL;
    if (fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, stop_defined, stop) != fmi3OK) return NULL;
    if (fmi3ExitInitializationMode(c) != fmi3OK) return NULL;
    return c;
}

static fmi3Status step(fmi3Instance c, double t, double h, double *last) {
    fmi3Boolean event, terminate, early;
    return fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, last);
}

int main(int argc, char **argv) {
    const char *token;
    fmi3Instance c;
    fmi3FMUState s1 = NULL, s2 = NULL;
    fmi3Float64 u[5] = {0.8, 0.6, 0.0, 0.0, 1.0}, x[2], y[2], last;
    size_t size;
    fmi3Byte *buf;
    int k;
    if (argc != 2) return 2;
    token = argv[1];

    case_name = "wrong-token";
    EXPECT(!make("{00000000-0000-0000-0000-000000000000}", fmi3True), "a wrong token is refused");
    EXPECT(strstr(last_message, "instantiation token does not match"), "and logged");
    printf("ok %s\n", case_name);

    case_name = "values-readable-in-instantiated";
    c = make(token, fmi3True);
    EXPECT(fmi3SetFloat64(c, &VR_X0, 1, (const fmi3Float64[]){2.5}, 1) == fmi3OK, "set x0");
    EXPECT(fmi3GetFloat64(c, &VR_X, 1, x, 1) == fmi3OK && x[0] == 2.5, "read x (its start value) in Instantiated");
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK, "not in error after");
    fmi3FreeInstance(c);
    printf("ok %s\n", case_name);

    case_name = "recover-after-error";
    c = start(token, fmi3True, fmi3False, 0.0);
    EXPECT(c, "instantiate");
    EXPECT(fmi3SetFloat64(c, VR_IN, 5, u, 5) == fmi3OK, "inputs");
    EXPECT(step(c, 0.0, 0.1, &last) == fmi3OK, "step");
    EXPECT(fmi3GetFMUState(c, &s1) == fmi3OK, "get state");
    EXPECT(fmi3SetFloat64(c, VR_IN, 5, u, 4) == fmi3Error, "nValues != nvr refused");
    EXPECT(strstr(last_message, "4 values for 5 scalar variables"), "and said why");
    EXPECT(step(c, 0.1, 0.1, &last) == fmi3Error, "no step in error");
    EXPECT(fmi3SetFMUState(c, s1) == fmi3OK, "set state after an error (FMI 3.0 section 2.3.1)");
    EXPECT(step(c, 0.1, 0.1, &last) == fmi3OK, "steps again after the rollback");
    printf("ok %s\n", case_name);

    case_name = "deserialize-into-an-existing-state";
    EXPECT(fmi3SerializedFMUStateSize(c, s1, &size) == fmi3OK, "size");
    buf = (fmi3Byte *)malloc(size);
    EXPECT(fmi3SerializeFMUState(c, s1, buf, size) == fmi3OK, "serialize");
    EXPECT(fmi3GetFMUState(c, &s2) == fmi3OK, "a second state");
    for (k = 0; k < 3; k++) EXPECT(fmi3DeserializeFMUState(c, buf, size, &s2) == fmi3OK, "overwrites s2 in place");
    {
        fmi3Byte *bad = (fmi3Byte *)malloc(size);
        int32_t zero = 0;
        memcpy(bad, buf, size);
        memcpy(bad + size - 4, &zero, 4);
        EXPECT(fmi3DeserializeFMUState(c, bad, size, &s2) == fmi3Error, "mode 0 refused");
        EXPECT(fmi3SetFMUState(c, s1) == fmi3OK, "recover");
        EXPECT(fmi3DeserializeFMUState(c, bad, 7, &s2) == fmi3Error, "short buffer refused");
        EXPECT(fmi3SetFMUState(c, s1) == fmi3OK, "recover");
        free(bad);
    }
    printf("ok %s\n", case_name);

    case_name = "discard-leaves-the-state-as-before";
    EXPECT(fmi3GetFloat64(c, &VR_X, 1, x, 1) == fmi3OK, "x before");
    u[2] = 1e308;
    EXPECT(fmi3SetFloat64(c, VR_IN, 5, u, 5) == fmi3OK, "a huge force");
    n_logged = 0;
    EXPECT(step(c, 0.1, 0.5, &last) == fmi3Discard, "discarded");
    EXPECT(last == 0.1, "lastSuccessfulTime is where the step began");
    EXPECT(n_logged == 1 && last_status == fmi3Discard && strcmp(last_category, "logStatusDiscard") == 0,
           "logged once as a discard");
    EXPECT(fmi3GetFloat64(c, &VR_X, 1, y, 1) == fmi3OK && x[0] == y[0], "state as before the call");
    EXPECT(fmi3Terminate(c) == fmi3OK, "terminate after a discard");
    EXPECT(fmi3SetFMUState(c, s1) == fmi3OK, "and roll back from Terminated");
    u[2] = 0.0;
    printf("ok %s\n", case_name);

    case_name = "null-arrays";
    EXPECT(fmi3GetFloat64(c, NULL, 2, x, 2) == fmi3Error, "null vr refused");
    EXPECT(fmi3SetFMUState(c, s1) == fmi3OK, "recover");
    EXPECT(fmi3SetFloat64(c, VR_IN, 2, NULL, 2) == fmi3Error, "null values refused");
    EXPECT(fmi3SetFMUState(c, s1) == fmi3OK, "recover");
    EXPECT(fmi3SetDebugLogging(c, fmi3True, 3, NULL) == fmi3Error, "null categories refused");
    EXPECT(fmi3SetFMUState(c, s1) == fmi3OK, "recover");
    {
        const fmi3String bad[] = {"#oops#"};
        EXPECT(fmi3SetDebugLogging(c, fmi3True, 1, bad) == fmi3Error, "unknown category refused");
        EXPECT(strstr(last_message, "'##oops##'"), "'#' written as '##'");
    }
    printf("ok %s\n", case_name);
    fmi3FreeFMUState(c, &s1);
    fmi3FreeFMUState(c, &s2);
    fmi3FreeInstance(c);
    free(buf);

    case_name = "logging-categories";
    n_logged = 0;
    c = start(token, fmi3False, fmi3False, 0.0);
    EXPECT(c, "instantiate");
    EXPECT(fmi3GetFloat64(c, (const fmi3ValueReference[]){9999}, 1, x, 1) == fmi3Error, "unknown vr");
    EXPECT(n_logged == 0, "nothing logged with loggingOn = false");
    fmi3FreeInstance(c);
    c = start(token, fmi3False, fmi3False, 0.0);
    {
        const fmi3String only_warnings[] = {"logStatusWarning"};
        EXPECT(fmi3SetDebugLogging(c, fmi3True, 1, only_warnings) == fmi3OK, "warnings only");
    }
    n_logged = 0;
    EXPECT(fmi3SetFloat64(c, VR_IN, 1, (const fmi3Float64[]){1.5}, 1) == fmi3Warning, "u_L = 1.5 saturated");
    EXPECT(n_logged == 1 && strstr(last_message, "outside [-1, 1]"), "and the warning logged");
    EXPECT(fmi3GetFloat64(c, (const fmi3ValueReference[]){9999}, 1, x, 1) == fmi3Error, "unknown vr");
    EXPECT(n_logged == 1, "but not the error: its category is off");
    fmi3FreeInstance(c);
    printf("ok %s\n", case_name);

    case_name = "stop-time";
    c = start(token, fmi3True, fmi3True, 1.0);
    EXPECT(c, "instantiate");
    EXPECT(step(c, 0.0, 0.5, &last) == fmi3OK, "inside the stop time");
    EXPECT(step(c, 0.5, 4.5, &last) == fmi3Error, "past the stop time refused");
    fmi3FreeInstance(c);
    printf("ok %s\n", case_name);

    case_name = "unstable-h_int-and-substep-cap";
    c = make(token, fmi3True);
    fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
    EXPECT(fmi3SetFloat64(c, &VR_HINT, 1, (const fmi3Float64[]){0.015}, 1) == fmi3OK, "h_int = 15 ms");
    EXPECT(fmi3ExitInitializationMode(c) == fmi3Error, "refused: unstable");
    EXPECT(strstr(last_message, "stability limit 0.01397 s"), "naming the limit");
    fmi3FreeInstance(c);
    c = make(token, fmi3True);
    fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
    fmi3SetFloat64(c, &VR_HINT, 1, (const fmi3Float64[]){1e-9}, 1);
    EXPECT(fmi3ExitInitializationMode(c) == fmi3OK, "h_int = 1 ns is stable");
    EXPECT(step(c, 0.0, 0.1, &last) == fmi3Error, "but 1e8 substeps are refused");
    fmi3FreeInstance(c);
    printf("ok %s\n", case_name);
    return 0;
}
