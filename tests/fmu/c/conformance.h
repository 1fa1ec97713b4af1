/* conformance.h -- what the FMI 2.0 and 3.0 conformance harnesses share: the last logged message, and EXPECT. */
#ifndef CONFORMANCE_H
#define CONFORMANCE_H

#include <stdio.h>
#include <string.h>

static int n_logged;
static int last_status;
static char last_category[64], last_message[1024];
static const char *case_name = "";

/* Every logger callback of a harness ends here. */
static void record(int status, const char *category, const char *message) {
    n_logged++;
    last_status = status;
    snprintf(last_category, sizeof last_category, "%s", category);
    snprintf(last_message, sizeof last_message, "%s", message);
}

/* Exit 1, naming the case, what was expected and the last message the FMU logged, unless `cond`. */
#define EXPECT(cond, what)                                                               \
    if (!(cond)) {                                                                       \
        fprintf(stderr, "FAIL %s: %s (last log: %s)\n", case_name, what, last_message); \
        return 1;                                                                        \
    }

#endif /* CONFORMANCE_H */
