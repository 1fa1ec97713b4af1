/*
 * port_cortexm.c -- the PIL target's port on a bare Cortex-M (qemu-system-arm's mps2 boards): the reset handler
 * and vector table, the stream on the semihosting console (qemu puts it on its standard input and output), the
 * instruction counter from SysTick under qemu's -icount (one instruction per nanosecond of virtual time, the
 * board's 25 MHz clock: 40 instructions a tick) and the stack's high-water mark from a painted stack.
 */
#include <stdint.h>

#include "pil.h"

extern int main(void);
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _sstack, _estack;

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define CPACR (*(volatile uint32_t *)0xE000ED88u)
#define PAINT 0xA5A5A5A5u
#define INSTRUCTIONS_PER_TICK 40.0 /* -icount shift=0: 1 ns per instruction; SysTick at the board's 25 MHz */

static volatile uint32_t wraps; /* SysTick reloads since the start */
static int in_handle = -1, out_handle = -1;

static int semihost(int op, void *args) {
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = args;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static void stop(int code) {
    uint32_t args[2] = {0x20026u, (uint32_t)code}; /* ADP_Stopped_ApplicationExit */
    semihost(0x20, args);                        /* SYS_EXIT_EXTENDED */
    semihost(0x18, (void *)0x20026u);            /* SYS_EXIT, where the extended call is not known */
    for (;;) {
    }
}

void systick_handler(void) { wraps++; }

void fault_handler(void) {
    static const char said[] = "PIL target: a fault (hard, memory, bus or usage)\n";
    semihost(0x04, (void *)said); /* SYS_WRITE0: to qemu's console */
    stop(3);
}

void reset_handler(void) {
    uint32_t *src = &_sidata, *dst = &_sdata;
    while (dst < &_edata) *dst++ = *src++;
    for (dst = &_sbss; dst < &_ebss; dst++) *dst = 0;
    { /* paint the stack below the current frame, to measure its high-water mark */
        uint32_t sp;
        __asm__ volatile("mov %0, sp" : "=r"(sp));
        for (dst = &_sstack; (uint32_t)dst < sp - 256u; dst++) *dst = PAINT;
    }
    CPACR |= 0xFu << 20; /* the FPU: full access for CP10 and CP11 */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    stop(main());
}

#define HANDLER(f) ((uintptr_t)(f))
__attribute__((section(".vectors"), used)) static const uintptr_t vectors[16] = {
    (uintptr_t)&_estack,    HANDLER(reset_handler), HANDLER(fault_handler), HANDLER(fault_handler),
    HANDLER(fault_handler), HANDLER(fault_handler), HANDLER(fault_handler), 0,
    0,                      0,                      0,                      HANDLER(fault_handler),
    HANDLER(fault_handler), 0,                      HANDLER(fault_handler), HANDLER(systick_handler),
};

static int open_console(int mode) {
    static const char tt[] = ":tt";
    uint32_t args[3] = {(uint32_t)tt, (uint32_t)mode, 3u};
    return semihost(0x01, args); /* SYS_OPEN */
}

void pil_start(void) {
    in_handle = open_console(0);  /* "r" */
    out_handle = open_console(4); /* "w" */
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 7u; /* the processor clock, its interrupt, enabled */
    while (SYST_CVR == 0u) { /* until the counter has loaded */
    }
    wraps = 0u;
}

int pil_read(void *buffer, unsigned long n) {
    unsigned char *p = buffer;
    while (n > 0) {
        uint32_t args[3] = {(uint32_t)in_handle, (uint32_t)p, (uint32_t)n};
        const int left = semihost(0x06, args); /* SYS_READ: the count not read */
        const unsigned long got = n - (unsigned long)left;
        if (left < 0 || got == 0) return 1;
        p += got;
        n -= got;
    }
    return 0;
}

int pil_write(const void *buffer, unsigned long n) {
    uint32_t args[3] = {(uint32_t)out_handle, (uint32_t)buffer, (uint32_t)n};
    return semihost(0x05, args) != 0; /* SYS_WRITE: the count not written */
}

double pil_instructions(void) {
    uint32_t before, value, after;
    do { /* a consistent pair: no reload between reading the wraps and the counter */
        before = wraps;
        value = SYST_CVR;
        after = wraps;
    } while (before != after);
    return ((double)before * 16777216.0 + (double)(0xFFFFFFu - value)) * INSTRUCTIONS_PER_TICK;
}

double pil_stack_used(void) {
    const uint32_t *p = &_sstack;
    while (p < &_estack && *p == PAINT) p++;
    return (double)((const char *)&_estack - (const char *)p);
}

double pil_calibrate(unsigned long n) {
    uint32_t left = (uint32_t)n;
    const double start = pil_instructions();
    if (left == 0) return 0.0;
    __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(left)); /* two instructions a turn */
    return pil_instructions() - start;
}

double pil_seconds(void) { return -1.0; } /* no clock: the instructions are the cost */
