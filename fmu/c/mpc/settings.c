/*
 * settings.c -- SprayerMPC's parameters, as the FMU's value array holds them (indexed as the generated config.h
 * says), read into the MPCSettings of mpc.h and checked: shared by the FMU (controller.c) and the
 * processor-in-the-loop target (pil/target.c), which receives the same array from the master.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#include "config.h"
#include "mpc.h"

static void axis(const double *v, int offset, int rate, int terms, const int *amp, MPCAxis *a) {
    int k;
    a->offset = v[offset];
    a->rate = v[rate];
    a->n_terms = (int)v[terms];
    for (k = 0; k < MPC_TERMS; k++) {
        a->amp[k] = v[amp[3 * k]];
        a->freq[k] = v[amp[3 * k + 1]];
        a->phase[k] = v[amp[3 * k + 2]];
    }
}

static int integer(const char *name, double value, char *why, int size) {
    if (value == floor(value) && fabs(value) < 1e9) return 1;
    MPC_WHY(why, size, "parameter %s must be an integer, got %g", name, value);
    return 0;
}

const char *mpc_settings_from(const double *v, MPCSettings *out, char *why, int size) {
    static const int xs[12] = {IDX_ref_x_amp1, IDX_ref_x_freq1, IDX_ref_x_phase1, IDX_ref_x_amp2, IDX_ref_x_freq2,
                               IDX_ref_x_phase2, IDX_ref_x_amp3, IDX_ref_x_freq3, IDX_ref_x_phase3, IDX_ref_x_amp4,
                               IDX_ref_x_freq4, IDX_ref_x_phase4};
    static const int ys[12] = {IDX_ref_y_amp1, IDX_ref_y_freq1, IDX_ref_y_phase1, IDX_ref_y_amp2, IDX_ref_y_freq2,
                               IDX_ref_y_phase2, IDX_ref_y_amp3, IDX_ref_y_freq3, IDX_ref_y_phase3, IDX_ref_y_amp4,
                               IDX_ref_y_freq4, IDX_ref_y_phase4};
    MPCSettings s;
    if (!integer("mpc_P", v[IDX_mpc_P], why, size) || !integer("mpc_m", v[IDX_mpc_m], why, size) ||
        !integer("mode", v[IDX_mode], why, size) || !integer("mpc_safe_stop_after", v[IDX_mpc_safe_stop_after], why, size) ||
        !integer("ref_x_terms", v[IDX_ref_x_terms], why, size) || !integer("ref_y_terms", v[IDX_ref_y_terms], why, size) ||
        !integer("mpc_terminal", v[IDX_mpc_terminal], why, size) || !integer("mpc_du_soft", v[IDX_mpc_du_soft], why, size) ||
        !integer("mpc_delay_compensation", v[IDX_mpc_delay_compensation], why, size) ||
        !integer("exchange_order", v[IDX_exchange_order], why, size))
        return why;
    if (v[IDX_exchange_order] != 0.0 && v[IDX_exchange_order] != 1.0) {
        MPC_WHY(why, size, "exchange_order must be 0 (Jacobi) or 1 (Gauss-Seidel, the controller first), got %g",
                v[IDX_exchange_order]);
        return why;
    }
    memset(&s, 0, sizeof s);
    s.P = (int)v[IDX_mpc_P];
    s.m = (int)v[IDX_mpc_m];
    s.mode = (int)v[IDX_mode];
    s.safe_stop_after = (int)v[IDX_mpc_safe_stop_after];
    s.Ts = v[IDX_mpc_Ts];
    s.W[0] = v[IDX_mpc_W_x];
    s.W[1] = v[IDX_mpc_W_y];
    s.W[2] = v[IDX_mpc_W_alpha];
    s.L[0] = v[IDX_mpc_L_u_L];
    s.L[1] = v[IDX_mpc_L_u_R];
    s.v_max = v[IDX_mpc_v_max];
    s.omega_max = v[IDX_mpc_omega_max];
    s.u_max = v[IDX_mpc_u_max];
    s.slack_weight = v[IDX_mpc_slack_weight];
    s.terminal = (int)v[IDX_mpc_terminal];
    s.du_weight[0] = v[IDX_mpc_du_weight_L];
    s.du_weight[1] = v[IDX_mpc_du_weight_R];
    s.du_max = v[IDX_mpc_du_max];
    s.du_soft = (int)v[IDX_mpc_du_soft];
    s.i_max = v[IDX_mpc_i_max];
    s.delay_comp = (int)v[IDX_mpc_delay_compensation];
    s.R_a = v[IDX_R_a];
    s.L_a = v[IDX_L_a];
    s.K_b = v[IDX_K_b];
    s.R_z = v[IDX_R_z];
    s.U_0 = v[IDX_U_0];
    s.J_m = v[IDX_J_m];
    s.K_r = v[IDX_K_r];
    s.P_G = v[IDX_P_G];
    s.r_w = v[IDX_r_w];
    s.m_b = v[IDX_m_b];
    s.m_h0 = v[IDX_m_h0];
    s.J_B = v[IDX_J_B];
    s.L_L = v[IDX_L_L];
    s.L_R = v[IDX_L_R];
    s.K_v = v[IDX_K_v];
    s.K_w = v[IDX_K_w];
    axis(v, IDX_ref_x_offset, IDX_ref_x_rate, IDX_ref_x_terms, xs, &s.ref_x);
    axis(v, IDX_ref_y_offset, IDX_ref_y_rate, IDX_ref_y_terms, ys, &s.ref_y);
    if (mpc_check(&s, why, size)) return why;
    *out = s;
    return NULL;
}

