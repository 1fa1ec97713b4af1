/*
 * port_posix.c -- the PIL target's port on a POSIX system (the host, aarch64 Linux under qemu-aarch64): the
 * stream on standard input and output; no instruction counter, no stack measurement; the monotonic clock (under
 * qemu-aarch64 it times the emulation, not a board).
 */
#define _POSIX_C_SOURCE 200112L
#include <time.h>
#include <unistd.h>

#include "pil.h"

int pil_read(void *buffer, unsigned long n) {
    char *p = buffer;
    while (n > 0) {
        const ssize_t got = read(0, p, n);
        if (got <= 0) return 1;
        p += got;
        n -= (unsigned long)got;
    }
    return 0;
}

int pil_write(const void *buffer, unsigned long n) {
    const char *p = buffer;
    while (n > 0) {
        const ssize_t put = write(1, p, n);
        if (put <= 0) return 1;
        p += put;
        n -= (unsigned long)put;
    }
    return 0;
}

void pil_start(void) {}
double pil_instructions(void) { return -1.0; }
double pil_stack_used(void) { return -1.0; }
double pil_calibrate(unsigned long n) {
    (void)n;
    return -1.0;
}
double pil_seconds(void) {
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts)) return -1.0;
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
