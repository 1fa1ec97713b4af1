/* harness.h -- what the FMI 2.0 and 3.0 valgrind harnesses share: loading symbols and checking calls. */
#ifndef HARNESS_H
#define HARNESS_H

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

/* Bind `name` from `lib` with its standard type `nameTYPE`; exit 2 if the FMU lacks it. */
#define LOAD(name)                                      \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name); \
    if (!name) {                                        \
        fprintf(stderr, "missing symbol %s\n", #name);  \
        return 2;                                       \
    }

/* Exit 1, naming the call and the iteration `k`, unless `call` returns `ok`. */
#define CHECK_STATUS(call, ok)                                  \
    if ((call) != (ok)) {                                       \
        fprintf(stderr, "iteration %d: %s failed\n", k, #call); \
        return 1;                                               \
    }

#endif /* HARNESS_H */
