/*
 * pil.h -- the processor-in-the-loop byte stream between the master (cosim/sim/pil.py) and the controller on its
 * target (target.c), and what a target's port provides.
 *
 * A frame: 'P' 'L', its type (one byte), the count n of doubles it carries (two bytes, little-endian), the n
 * doubles (IEEE 754 binary64, little-endian), and the CRC-32 (zlib's) of the type, the count and the doubles
 * (four bytes, little-endian).
 *
 *   master -> target   'I' the controller's parameter values (the FMU's value array)     target -> 'A' or 'E'
 *                      'S' a step: t, then the ten measured outputs (mpc.h's y)          target -> 'U' or 'E'
 *                      'C' a calibration: n, the target runs a loop of 2 n instructions   target -> 'K'
 *   target -> master   'A' ready: the size of its workspace [bytes], of its stack used so far [bytes]
 *                      'U' the duties: u_L, u_R, status, iterations, slack_max (-1: none), the step's cost in
 *                          instructions (-1: this target cannot count them), the stack's high-water mark [bytes],
 *                          the QP solves of the step the active set handed to the interior point, the step's
 *                          time by the target's clock [s] (-1: no clock), and its last QP's solve alone, timed
 *                          again on a copy of the solver (-1: no clock, or no QP solved)
 *                      'K' the instructions its counter saw over that loop (-1: not counted)
 *                      'E' a refusal: a code (1 a bad frame, 2 bad settings, 3 a step before 'I'); the
 *                          settings' refusal as its characters, one per double
 */
#ifndef SPRAYER_PIL_H
#define SPRAYER_PIL_H

#define PIL_MAX_DOUBLES 256

/* the port: the byte stream (blocking; 0 on success), the instruction counter, the stack's high-water mark */
int pil_read(void *buffer, unsigned long n);
int pil_write(const void *buffer, unsigned long n);
void pil_start(void);                   /* once, before the first frame */
double pil_instructions(void);          /* instructions executed so far, or -1 where not counted */
double pil_stack_used(void);            /* the stack's high-water mark [bytes], or -1 where not measured */
double pil_calibrate(unsigned long n);  /* the counted instructions of a loop of exactly 2 n, or -1 */
double pil_seconds(void);               /* the target's monotonic clock [s], or -1 where it has none */

#endif /* SPRAYER_PIL_H */
