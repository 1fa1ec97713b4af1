/*
 * model.c -- the spraying robot's physics (docs/design.md section 2). Only
 * computes: start values, derivatives, outputs. States:
 *   [i_L, i_R, omega_L, omega_R, x, y, alpha, m_h, SoC, v_c, omega_c]
 * The same equations as models/plant.py (the Python oracle). The last three are beyond the paper: the
 * battery's charge, and the chassis' own speeds, which part from the wheels' only when they slip (mu > 0).
 */
#include "core.h"

#include <math.h>

static double clamp(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

#define GRAVITY 9.81   /* m/s^2 (models/parameters.py GRAVITY) */
#define V_COULOMB 0.01 /* m/s: Coulomb rolling resistance fades to 0 below it (models/parameters.py V_COULOMB) */
#define V_SLIP 0.1     /* m/s: slip is measured against it below it (models/parameters.py V_SLIP) */

/* the battery's open-circuit voltage (models/plant.py open_circuit_voltage): U_0 full, 0 V at empty (cut off) */
static double open_circuit_voltage(const double *p, double soc) {
    double d;
    if (soc <= 0.0) return 0.0;
    d = 1.0 - (soc < 1.0 ? soc : 1.0);
    return p[IDX_U_0] * (1.0 - p[IDX_ocv_drop] * 0.5 * (d + pow(d, 8)));
}

/* a wheel's longitudinal slip (models/plant.py slip) */
static double slip(double rim, double ground) {
    double d = fabs(rim) > fabs(ground) ? fabs(rim) : fabs(ground);
    return (rim - ground) / (d > V_SLIP ? d : V_SLIP);
}

/* the traction on a wheel carrying `load` [N] at slip s (models/plant.py traction: Janosi-Hanamoto) */
static double traction(const double *p, double load, double s) {
    return copysign(p[IDX_mu] * load * (1.0 - exp(-fabs(s) / p[IDX_s_0])), s);
}

void model_initial_state(const double *p, double *s) {
    s[0] = 0.0; /* the robot starts at rest, motors unpowered */
    s[1] = 0.0;
    s[2] = 0.0;
    s[3] = 0.0;
    s[4] = p[IDX_x0];
    s[5] = p[IDX_y0];
    s[6] = p[IDX_alpha0];
    s[7] = p[IDX_m_h0];
    s[8] = p[IDX_SoC0];
    s[9] = 0.0;
    s[10] = 0.0;
}

void model_derivatives(const double *p, const double *s, double *ds) {
    const double i_L = s[0], i_R = s[1], w_L = s[2], w_R = s[3], alpha = s[6], m_h = s[7], soc = s[8];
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
    const double i_sum = i_L + i_R, i_bat = u_L * i_L + u_R * i_R;
    const double U = open_circuit_voltage(p, soc) - p[IDX_R_bat] * i_bat; /* the battery's terminals */
    const int slipping = p[IDX_mu] > 0.0;
    const double v = slipping ? s[9] : r_G * (L_R * w_L + L_L * w_R) / D;
    const double omega = slipping ? s[10] : r_G * (w_R - w_L) / D;
    /* the ground along the heading (models/plant.py ground_force): the slope's pull and Coulomb rolling resistance */
    const double gx = p[IDX_grade_x], gy = p[IDX_grade_y], slope = gx * cos(alpha) + gy * sin(alpha);
    const double normal = m * GRAVITY / sqrt(1.0 + gx * gx + gy * gy);
    const double F = p[IDX_F_d] - m * GRAVITY * slope / sqrt(1.0 + slope * slope) -
                     p[IDX_C_rr] * normal * tanh(v / V_COULOMB);

    ds[0] = (U * u_L - p[IDX_R_a] * i_L - p[IDX_R_z] * i_sum - K_b * w_L) / p[IDX_L_a];
    ds[1] = (U * u_R - p[IDX_R_a] * i_R - p[IDX_R_z] * i_sum - K_b * w_R) / p[IDX_L_a];
    if (slipping) { /* the wheels and the chassis apart, joined by the traction forces */
        const double F_L = traction(p, normal * L_R / D, slip(r_G * w_L, v - L_L * omega));
        const double F_R = traction(p, normal * L_L / D, slip(r_G * w_R, v + L_R * omega));
        ds[2] = (K_b * i_L - K_r * w_L - r_G * F_L) / J_m;
        ds[3] = (K_b * i_R - K_r * w_R - r_G * F_R) / J_m;
        ds[9] = (F_L + F_R - p[IDX_K_v] * v + F) / m;
        ds[10] = (L_R * F_R - L_L * F_L - p[IDX_K_w] * omega + p[IDX_T_d]) / p[IDX_J_B];
    } else { /* rolling: the two balance equations of the chassis with the motor shafts (eqs. 25-26) */
        const double r1 = K_b * i_sum - a_l * w_L - a_r * w_R + r_G * F;
        const double r2 = K_b * (L_L * i_L - L_R * i_R) - c_l * w_L + c_r * w_R - r_G * p[IDX_T_d];
        ds[2] = (d_r * r1 + b_r * r2) / S;
        ds[3] = (d_l * r1 - b_l * r2) / S;
        ds[9] = r_G * (L_R * ds[2] + L_L * ds[3]) / D;
        ds[10] = r_G * (ds[3] - ds[2]) / D;
    }
    { /* the motion on the grade in the map's horizontal x, y, alpha (models/plant.py surface_to_plane): the
       * horizontal speed v / sqrt(1 + s^2), the heading's rate omega (1 + s^2) / sqrt(1 + g^2); 1 when flat */
        const double h = v * (1.0 / sqrt(1.0 + slope * slope));
        const double turn = (1.0 + slope * slope) / sqrt(1.0 + gx * gx + gy * gy);
        ds[4] = h * cos(alpha);
        ds[5] = h * sin(alpha);
        ds[6] = omega * turn;
    }
    ds[7] = m_h > 0.0 ? -p[IDX_rho] * p[IDX_A_pipe] * p[IDX_v_flow] * spray : 0.0; /* eq. 23 */
    ds[8] = p[IDX_Q_bat] > 0.0 && soc > 0.0 ? -i_bat / (3600.0 * p[IDX_Q_bat]) : 0.0;
}

void model_constrain_state(double *s) {
    if (s[7] < 0.0) s[7] = 0.0; /* the tank never goes below empty */
    if (s[8] < 0.0) s[8] = 0.0; /* nor the battery, and it charges no fuller than full */
    if (s[8] > 1.0) s[8] = 1.0;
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
    if (p[IDX_mu] > 0.0) { /* slipping: the chassis' own speeds, and each wheel's slip */
        p[IDX_v] = s[9];
        p[IDX_omega] = s[10];
        p[IDX_slip_L] = slip(r_G * s[2], s[9] - L_L * s[10]);
        p[IDX_slip_R] = slip(r_G * s[3], s[9] + L_R * s[10]);
    } else {
        p[IDX_v] = r_G * (L_R * s[2] + L_L * s[3]) / D; /* eq. 7 */
        p[IDX_omega] = r_G * (s[3] - s[2]) / D;          /* eq. 8 */
        p[IDX_slip_L] = p[IDX_slip_R] = 0.0;
    }
    {
        const double u_L = clamp(p[IDX_u_L], -1.0, 1.0), u_R = clamp(p[IDX_u_R], -1.0, 1.0);
        p[IDX_SoC] = s[8];
        p[IDX_I_bat] = u_L * s[0] + u_R * s[1];
        p[IDX_U_bat] = open_circuit_voltage(p, s[8]) - p[IDX_R_bat] * p[IDX_I_bat];
    }
}
