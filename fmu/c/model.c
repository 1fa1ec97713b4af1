/*
 * model.c -- the spraying robot's physics (docs/design.md section 2). Only
 * computes: start values, derivatives, outputs. States:
 *   [i_L, i_R, omega_L, omega_R, x, y, alpha, m_h]
 * The same equations as models/plant.py (the Python oracle).
 */
#include "core.h"

#include <math.h>

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

#define GRAVITY 9.81   /* m/s^2 (models/parameters.py GRAVITY) */
#define V_COULOMB 0.01 /* m/s: Coulomb rolling resistance fades to 0 below it (models/parameters.py V_COULOMB) */

void model_initial_state(const double *p, double *s) {
    s[0] = 0.0; /* the robot starts at rest, motors unpowered */
    s[1] = 0.0;
    s[2] = 0.0;
    s[3] = 0.0;
    s[4] = p[IDX_x0];
    s[5] = p[IDX_y0];
    s[6] = p[IDX_alpha0];
    s[7] = p[IDX_m_h0];
}

void model_derivatives(const double *p, const double *s, double *ds) {
    const double i_L = s[0], i_R = s[1], w_L = s[2], w_R = s[3], alpha = s[6], m_h = s[7];
    const double u_L = clamp(p[IDX_u_L], -1.0, 1.0), u_R = clamp(p[IDX_u_R], -1.0, 1.0);
    const double spray = clamp(p[IDX_spray], 0.0, 1.0);
    const double L_L = p[IDX_L_L], L_R = p[IDX_L_R], D = L_L + L_R;
    const double r_G = p[IDX_r_w] / p[IDX_P_G];
    const double rG2_D = r_G * r_G / D;
    const double m = p[IDX_m_b] + (m_h > 0.0 ? m_h : 0.0);
    const double K_b = p[IDX_K_b], K_r = p[IDX_K_r], J_m = p[IDX_J_m];
    /* eqs. 25-26: recomputed at every evaluation because the tank drains */
    const double a_l = K_r + p[IDX_K_v] * rG2_D * L_R, a_r = K_r + p[IDX_K_v] * rG2_D * L_L;
    const double b_l = J_m + m * rG2_D * L_R, b_r = J_m + m * rG2_D * L_L;
    const double c_l = K_r * L_L + p[IDX_K_w] * rG2_D, c_r = K_r * L_R + p[IDX_K_w] * rG2_D;
    const double d_l = J_m * L_L + p[IDX_J_B] * rG2_D, d_r = J_m * L_R + p[IDX_J_B] * rG2_D;
    const double S = b_l * d_r + b_r * d_l;
    const double i_sum = i_L + i_R;
    const double v = r_G * (L_R * w_L + L_L * w_R) / D;
    const double omega = r_G * (w_R - w_L) / D;
    /* the ground along the heading (models/plant.py ground_force): the slope's pull and Coulomb rolling resistance */
    const double gx = p[IDX_grade_x], gy = p[IDX_grade_y], slope = gx * cos(alpha) + gy * sin(alpha);
    const double normal = m * GRAVITY / sqrt(1.0 + gx * gx + gy * gy);
    const double F = p[IDX_F_d] - m * GRAVITY * slope / sqrt(1.0 + slope * slope) -
                     p[IDX_C_rr] * normal * tanh(v / V_COULOMB);
    /* the two balance equations of the chassis with the motor shafts */
    const double r1 = K_b * i_sum - a_l * w_L - a_r * w_R + r_G * F;
    const double r2 = K_b * (L_L * i_L - L_R * i_R) - c_l * w_L + c_r * w_R - r_G * p[IDX_T_d];

    ds[0] = (p[IDX_U_0] * u_L - p[IDX_R_a] * i_L - p[IDX_R_z] * i_sum - K_b * w_L) / p[IDX_L_a];
    ds[1] = (p[IDX_U_0] * u_R - p[IDX_R_a] * i_R - p[IDX_R_z] * i_sum - K_b * w_R) / p[IDX_L_a];
    ds[2] = (d_r * r1 + b_r * r2) / S;
    ds[3] = (d_l * r1 - b_l * r2) / S;
    ds[4] = v * cos(alpha);
    ds[5] = v * sin(alpha);
    ds[6] = omega;
    ds[7] = m_h > 0.0 ? -p[IDX_rho] * p[IDX_A_pipe] * p[IDX_v_flow] * spray : 0.0; /* eq. 23 */
}

void model_constrain_state(double *s) {
    if (s[7] < 0.0) s[7] = 0.0; /* the tank never goes below empty */
}

void model_outputs(double *p, const double *s) {
    const double L_L = p[IDX_L_L], L_R = p[IDX_L_R], D = L_L + L_R;
    const double r_G = p[IDX_r_w] / p[IDX_P_G];
    p[IDX_i_L] = s[0];
    p[IDX_i_R] = s[1];
    p[IDX_omega_L] = s[2];
    p[IDX_omega_R] = s[3];
    p[IDX_x] = s[4];
    p[IDX_y] = s[5];
    p[IDX_alpha] = s[6];
    p[IDX_m_h] = s[7];
    p[IDX_v] = r_G * (L_R * s[2] + L_L * s[3]) / D; /* eq. 7 */
    p[IDX_omega] = r_G * (s[3] - s[2]) / D;          /* eq. 8 */
}
