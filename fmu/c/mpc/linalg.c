/*
 * linalg.c -- the controller's small dense linear-algebra kit: the matrix exponential of the discretisation,
 * matrix products, a linear solve, and the discrete Riccati equation of the terminal cost (by
 * structure-preserving doubling: models/plant.py's discretisation and cosim/control/mpc/terminal.py's
 * dare_doubling are the Python side). Row-major n x n matrices, no heap.
 */
#include "linalg.h"

#include <math.h>
#include <string.h>

#include "mpc.h"

/* E = expm(M) for a 6x6 M: scaling and squaring with a Taylor series (terms until they vanish). */
void mpc_expm6(const mpc_real *M, mpc_real *E) {
    mpc_real S[36], T[36], U[36], norm = 0.0;
    int i, j, k, s = 0, term;
    for (i = 0; i < 6; i++) {
        mpc_real row = 0.0;
        for (j = 0; j < 6; j++) row += m_fabs(M[i * 6 + j]);
        if (row > norm) norm = row;
    }
    if (!isfinite(norm)) { /* extreme parameters: no exponential; the step's factorisation then fails */
        for (i = 0; i < 36; i++) E[i] = NAN;
        return;
    }
    while (norm > 0.5) {
        norm *= 0.5;
        s++;
    }
    for (i = 0; i < 36; i++) S[i] = M[i] / m_ldexp(1.0, s);
    memset(E, 0, 36 * sizeof *E);
    memset(T, 0, sizeof T);
    for (i = 0; i < 6; i++) E[i * 6 + i] = T[i * 6 + i] = 1.0;
    for (term = 1; term <= 30; term++) {
        mpc_real big = 0.0;
        for (i = 0; i < 6; i++)
            for (j = 0; j < 6; j++) {
                mpc_real v = 0.0;
                for (k = 0; k < 6; k++) v += T[i * 6 + k] * S[k * 6 + j];
                U[i * 6 + j] = v / term;
            }
        memcpy(T, U, sizeof T);
        for (i = 0; i < 36; i++) {
            E[i] += T[i];
            if (m_fabs(T[i]) > big) big = m_fabs(T[i]);
        }
        if (big < 1e-18) break;
    }
    for (; s > 0; s--) {
        for (i = 0; i < 6; i++)
            for (j = 0; j < 6; j++) {
                mpc_real v = 0.0;
                for (k = 0; k < 6; k++) v += E[i * 6 + k] * E[k * 6 + j];
                U[i * 6 + j] = v;
            }
        memcpy(E, U, sizeof U);
    }
}

/* C = A B for n x n row-major matrices (or A' B with ta). */
void mpc_matmul(int n, const mpc_real *A, const mpc_real *B, mpc_real *C, int ta) {
    int i, j, k;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            mpc_real v = 0.0;
            for (k = 0; k < n; k++) v += (ta ? A[k * n + i] : A[i * n + k]) * B[k * n + j];
            C[i * n + j] = v;
        }
}

/* X = M^-1 Y (n x n each) by Gauss-Jordan elimination with partial pivoting; M is destroyed. 0 on success. */
int mpc_solve_n(int n, mpc_real *M, mpc_real *Y) {
    int i, j, k;
    for (k = 0; k < n; k++) {
        int p = k;
        mpc_real piv;
        for (i = k + 1; i < n; i++)
            if (m_fabs(M[i * n + k]) > m_fabs(M[p * n + k])) p = i;
        if (!(m_fabs(M[p * n + k]) > 0.0)) return 1; /* singular (or NaN) */
        if (p != k)
            for (j = 0; j < n; j++) {
                mpc_real t = M[k * n + j];
                M[k * n + j] = M[p * n + j];
                M[p * n + j] = t;
                t = Y[k * n + j];
                Y[k * n + j] = Y[p * n + j];
                Y[p * n + j] = t;
            }
        piv = M[k * n + k];
        for (j = 0; j < n; j++) {
            M[k * n + j] /= piv;
            Y[k * n + j] /= piv;
        }
        for (i = 0; i < n; i++)
            if (i != k && M[i * n + k] != 0.0) {
                const mpc_real f = M[i * n + k];
                for (j = 0; j < n; j++) {
                    M[i * n + j] -= f * M[k * n + j];
                    Y[i * n + j] -= f * Y[k * n + j];
                }
            }
    }
    return 0;
}

/* The stabilising solution of P = Q + A'PA - (A'PB + S)(R + B'PB)^-1 (B'PA + S') for a diagonal R, by the
 * structure-preserving doubling algorithm on (A - B R^-1 S', B R^-1 B', Q - S R^-1 S'). 0 when it converged. */
int mpc_dare(int n, const mpc_real *A, const mpc_real *B, const mpc_real *Q, const mpc_real *R, const mpc_real *S,
                mpc_real *P) {
    mpc_real Ak[MPC_TAIL * MPC_TAIL], G[MPC_TAIL * MPC_TAIL], H[MPC_TAIL * MPC_TAIL], M[MPC_TAIL * MPC_TAIL];
    mpc_real T1[MPC_TAIL * MPC_TAIL], T2[MPC_TAIL * MPC_TAIL], X[MPC_TAIL * MPC_TAIL];
    int i, j, k, it;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            mpc_real a = A[i * n + j], g = 0.0, h = Q[i * n + j];
            for (k = 0; k < 2; k++) {
                a -= B[i * 2 + k] * S[j * 2 + k] / R[k];
                g += B[i * 2 + k] * B[j * 2 + k] / R[k];
                h -= S[i * 2 + k] * S[j * 2 + k] / R[k];
            }
            Ak[i * n + j] = a;
            G[i * n + j] = g;
            H[i * n + j] = h;
        }
    for (it = 0; it < 80; it++) {
        mpc_real change = 0.0, size = 0.0;
        mpc_matmul(n, G, H, M, 0); /* M = I + G H */
        for (i = 0; i < n; i++) M[i * n + i] += 1.0;
        memcpy(T1, Ak, n * n * sizeof *T1);
        memcpy(X, M, n * n * sizeof *X);
        if (mpc_solve_n(n, X, T1)) return 1; /* T1 = M^-1 A */
        memcpy(T2, G, n * n * sizeof *T2);
        memcpy(X, M, n * n * sizeof *X);
        if (mpc_solve_n(n, X, T2)) return 1; /* T2 = M^-1 G */
        mpc_matmul(n, H, T1, X, 0);          /* H_next = H + A' H M^-1 A */
        mpc_matmul(n, Ak, X, M, 1);
        for (i = 0; i < n * n; i++) {
            change = m_fmax(change, m_fabs(M[i]));
            H[i] += M[i];
            size = m_fmax(size, m_fabs(H[i]));
        }
        mpc_matmul(n, Ak, T2, X, 0); /* G_next = G + A M^-1 G A' */
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) {
                mpc_real v = 0.0;
                for (k = 0; k < n; k++) v += X[i * n + k] * Ak[j * n + k];
                G[i * n + j] += v;
            }
        mpc_matmul(n, Ak, T1, X, 0); /* A_next = A M^-1 A */
        memcpy(Ak, X, n * n * sizeof *X);
        if (!isfinite(size)) return 1;
        if (change <= 1e-13 * size) {
            for (i = 0; i < n; i++)
                for (j = 0; j < n; j++) P[i * n + j] = 0.5 * (H[i * n + j] + H[j * n + i]);
            return 0;
        }
    }
    return 1;
}
