/* harness.h -- what the FMI 2.0 and 3.0 valgrind harnesses share: loading symbols and checking calls. */
#ifndef HARNESS_H
#define HARNESS_H

#ifdef _WIN32 /* the loader's calls under their POSIX names (the harness runs under wine too) */
#include <windows.h>
#define RTLD_NOW 0
#define RTLD_LOCAL 0
static void *dlopen(const char *path, int flags) {
    (void)flags;
    return (void *)LoadLibraryA(path);
}
static void *dlsym(void *lib, const char *name) { return (void *)GetProcAddress((HMODULE)lib, name); }
static int dlclose(void *lib) { return !FreeLibrary((HMODULE)lib); }
static const char *dlerror(void) { return "LoadLibraryA failed"; }
#else
#include <dlfcn.h>
#endif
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

/* The FMU's interface the harness drives: the plant's, unless the build defines another
 * (-DHARNESS_INPUTS=... -DHARNESS_VALUES=... -DHARNESS_OUTPUTS=..., value references and input values). */
#ifndef HARNESS_INPUTS
#define HARNESS_INPUTS 1, 2, 3, 4, 5
#define HARNESS_VALUES 0.7, 0.4, 1.0, 0.1, 1.0
#define HARNESS_OUTPUTS 10, 11, 12, 13, 14, 19
#endif
#define COUNT(a) (sizeof(a) / sizeof((a)[0]))

#endif /* HARNESS_H */
