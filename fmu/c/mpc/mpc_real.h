/*
 * mpc_real.h -- the MPC's floating-point type: double, or float in the single-precision build (-DMPC_FLOAT, for
 * FPUs without double such as the Cortex-M4F's; compile it with -fsingle-precision-constant so that no constant
 * drags an expression back to double). The MPC's C files call the math functions of that type through the m_ names below.
 */
#ifndef MPC_REAL_H
#define MPC_REAL_H

#include <math.h>

/* the math functions of that type (<tgmath.h> would do it, but newlib's needs complex functions it lacks) */
#ifdef MPC_FLOAT
typedef float mpc_real;
#define m_atan2 atan2f
#define m_cos cosf
#define m_sin sinf
#define m_fabs fabsf
#define m_floor floorf
#define m_fmax fmaxf
#define m_fmod fmodf
#define m_ldexp ldexpf
#define m_round roundf
#define m_sqrt sqrtf
#else
typedef double mpc_real;
#define m_atan2 atan2
#define m_cos cos
#define m_sin sin
#define m_fabs fabs
#define m_floor floor
#define m_fmax fmax
#define m_fmod fmod
#define m_ldexp ldexp
#define m_round round
#define m_sqrt sqrt
#endif

#endif /* MPC_REAL_H */
