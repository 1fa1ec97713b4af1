/*
 * linalg.h -- the controller's small dense linear-algebra kit (linalg.c). Row-major matrices.
 */
#ifndef MPC_LINALG_H
#define MPC_LINALG_H

#include "mpc_real.h"

/* E = expm(M) for a 6x6 M (scaling and squaring with a Taylor series); NaN where M is not finite. */
void mpc_expm6(const mpc_real *M, mpc_real *E);

/* C = A B for n x n matrices (A' B with ta). */
void mpc_matmul(int n, const mpc_real *A, const mpc_real *B, mpc_real *C, int ta);

/* Y := M^-1 Y (n x n each) by Gauss-Jordan elimination with partial pivoting; M is destroyed. 0 on success. */
int mpc_solve_n(int n, mpc_real *M, mpc_real *Y);

/* The stabilising solution P (n x n, n <= MPC_TAIL) of the discrete Riccati equation with cross weight S (n x 2)
 * and a diagonal R (2): 0 when the doubling converged. */
int mpc_dare(int n, const mpc_real *A, const mpc_real *B, const mpc_real *Q, const mpc_real *R, const mpc_real *S, mpc_real *P);

#endif /* MPC_LINALG_H */
