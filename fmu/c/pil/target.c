/*
 * target.c -- the controller on its target, for processor-in-the-loop co-simulation: it answers the master's
 * frames (pil.h) with mpc.c's controller call, as SprayerMPC.fmu does in the master's zero-delay order. The
 * same source runs on the host, on aarch64 Linux (under qemu-aarch64) and bare on a Cortex-M (under
 * qemu-system-arm); only the port differs (port_posix.c, port_cortexm.c).
 */
#include <stdint.h>
#include <string.h>

#include "config.h"
#include "mpc.h"
#include "pil.h"

static MPCWork work; /* static: no heap */
#ifndef MPC_NO_CLOCK
static IPMWork scratch; /* a copy of the step's solver, to time its last QP alone where the target has a clock */
#endif
static double payload[PIL_MAX_DOUBLES];

static uint32_t crc32(uint32_t crc, const unsigned char *p, unsigned long n) {
    unsigned long k;
    int b;
    crc = ~crc;
    for (k = 0; k < n; k++) {
        crc ^= p[k];
        for (b = 0; b < 8; b++) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return ~crc;
}

/* doubles are sent little-endian; every target here is little-endian, so they travel as they lie in memory */
static int send(char type, const double *values, int n) {
    unsigned char head[5], tail[4];
    uint32_t crc;
    head[0] = 'P';
    head[1] = 'L';
    head[2] = (unsigned char)type;
    head[3] = (unsigned char)(n & 0xFF);
    head[4] = (unsigned char)(n >> 8);
    crc = crc32(0, head + 2, 3);
    crc = crc32(crc, (const unsigned char *)values, 8ul * (unsigned long)n);
    tail[0] = (unsigned char)crc;
    tail[1] = (unsigned char)(crc >> 8);
    tail[2] = (unsigned char)(crc >> 16);
    tail[3] = (unsigned char)(crc >> 24);
    return pil_write(head, 5) || pil_write(values, 8ul * (unsigned long)n) || pil_write(tail, 4);
}

static void refuse(double code, const char *why) {
    int n = 1;
    payload[0] = code;
    while (why && *why && n < PIL_MAX_DOUBLES) payload[n++] = (double)(unsigned char)*why++;
    send('E', payload, n);
}

/* the next frame: its type and count, the doubles into payload; 0 on a bad frame */
static int receive(char *type, int *n) {
    unsigned char head[5], tail[4];
    uint32_t crc;
    if (pil_read(head, 5)) return -1;
    if (head[0] != 'P' || head[1] != 'L') return 0;
    *type = (char)head[2];
    *n = head[3] | (head[4] << 8);
    if (*n > PIL_MAX_DOUBLES) return 0;
    if (pil_read(payload, 8ul * (unsigned long)*n) || pil_read(tail, 4)) return -1;
    crc = crc32(crc32(0, head + 2, 3), (const unsigned char *)payload, 8ul * (unsigned long)*n);
    return crc == ((uint32_t)tail[0] | ((uint32_t)tail[1] << 8) | ((uint32_t)tail[2] << 16) | ((uint32_t)tail[3] << 24));
}

int main(void) {
    char type, why[200];
    int n, ready = 0, got;
    pil_start();
    for (;;) {
        got = receive(&type, &n);
        if (got < 0) return 0; /* the master closed the stream */
        if (!got) {
            refuse(1, "a bad frame (its marker, count or CRC)");
            continue;
        }
        if (type == 'I') {
            MPCSettings set;
            if (n != N_VARIABLES) {
                refuse(2, "the settings frame must hold the controller's value array");
            } else if (mpc_settings_from(payload, &set, why, sizeof why)) {
                refuse(2, why);
            } else {
                double ack[2];
                mpc_init(&work, &set);
                ready = 1;
                ack[0] = (double)sizeof work;
                ack[1] = pil_stack_used();
                send('A', ack, 2);
            }
        } else if (type == 'S' && ready && n == 11) {
            mpc_real y[10], u[2];
            double out[10], start, clock0;
            MPCDiagnostics d;
            const mpc_real t = mpc_sample(&work.set, (mpc_real)payload[0]);
            const unsigned long handed = work.ipm_solves, solves = work.qp_solves;
            int k;
            for (k = 0; k < 10; k++) y[k] = (mpc_real)payload[1 + k];
            clock0 = pil_seconds();
            start = pil_instructions();
            mpc_output(&work, t, y, u, &d);
            if (work.set.delay_comp) mpc_plan_next(&work, t, y, u);
            out[5] = start < 0 ? -1.0 : pil_instructions() - start;
            out[8] = clock0 < 0 ? -1.0 : pil_seconds() - clock0;
            out[7] = (double)(work.ipm_solves - handed);
            out[9] = -1.0;
#ifndef MPC_NO_CLOCK
            if (clock0 >= 0 && work.qp_solves > solves) { /* the last QP again, alone: data and solve */
                memcpy(&scratch, &work.ipm, sizeof scratch);
                clock0 = pil_seconds();
                qp_solve(&scratch, work.param);
                out[9] = pil_seconds() - clock0;
            }
#else
            (void)solves;
#endif
            out[0] = u[0];
            out[1] = u[1];
            out[2] = d.status;
            out[3] = d.iterations;
            out[4] = d.slack_max == d.slack_max ? d.slack_max : -1.0;
            out[6] = pil_stack_used();
            send('U', out, 10);
        } else if (type == 'C' && n == 1) {
            double counted = pil_calibrate((unsigned long)payload[0]);
            send('K', &counted, 1);
        } else {
            refuse(3, ready ? "a step frame must hold t and the ten measured outputs" : "a step before the settings");
        }
    }
}
