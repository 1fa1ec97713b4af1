"""Discrete error models for the MPC (paper eqs. 19-21, corrected).

Augmented LTV error model, 9 states, 2 inputs, 3 outputs::

    Z = [x_D - x_D,ref (4);  (v, omega_B) - (v_r, omega_r) (2);  (x, y, alpha) - ref (3)]
    u = u_D - u_D,ref

    Z(k+1) = A(k) Z(k) + B(k) u(k),   Y(k) = C Z(k) = pose error

    A(k) = [ A_D    0    0   ]     B(k) = [ B_D ]
           [ C_D    0    0   ]            [ 0   ]
           [ 0      B_K  A_K ]            [ 0   ]

A_D, B_D, C_D are the ZOH discretisation of eq. 9 at Ts; A_K, B_K the forward
Euler linearisation of the kinematics (eqs. 10-12) about the reference.

This is the paper's block structure as printed (with eq. 21's ``Z(k+1)`` on
the right-hand side read as ``Z(k)``). Its second row makes the velocity block
at k+1 the velocity at k, so the pose prediction uses velocities one step
late; the alternative ``[C_D A_D 0 0]`` / ``C_D B_D`` removes that lag but
makes the velocity block a function of x_D (rank 7, not the 9 that docs/design.md
and the paper's minimal-realisation step describe), so we keep the paper's.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import disturbance_matrix, linear_matrices

if TYPE_CHECKING:
    import control

N_Z = 9
N_U = 2
N_Y = 3


def zoh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of (A, B) at sample time ``Ts`` [s]."""
    if Ts <= 0:
        raise ValueError(f"sample time Ts must be positive, got {Ts}")
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    from scipy.linalg import expm

    E = expm(M * Ts)
    return E[:n, :n], E[:n, n:]


@dataclasses.dataclass(frozen=True)
class DiscreteDynamics:
    """ZOH discretisation of eq. 9 at ``Ts``: x(k+1) = Ad x + Bd u + Ed [F_d, T_d], y = Cd x."""

    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Ts: float
    Ed: np.ndarray | None = None  # (4, 2): the disturbances held over the step

    def as_statespace(self) -> control.StateSpace:
        import control

        return control.ss(self.Ad, self.Bd, self.Cd, np.zeros((2, 2)), self.Ts)


def discrete_dynamics(p: Parameters, Ts: float, m_h: float | None = None) -> DiscreteDynamics:
    """The 4-state discrete model used for velocity tracking, with how the held disturbances enter it."""
    A, B, C = linear_matrices(p, m_h)
    Ad, Bd = zoh(A, B, Ts)
    return DiscreteDynamics(Ad, Bd, C, Ts, zoh(A, disturbance_matrix(p, m_h), Ts)[1])


def predict_step(
    dyn: DiscreteDynamics, x_D: np.ndarray, pose: np.ndarray, u: np.ndarray, d: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The state one sample on, with the duties ``u`` held over it: delay compensation's prediction.

    The dynamic states through the model, x_D(k+1) = Ad x_D + Bd u (+ Ed d
    under a held disturbance d = (F_d, T_d)); the body velocities (v, omega)
    = Cd x_D at both ends; the pose by the trapezoid rule on them, the heading
    first and the position along the mean heading. ``pose`` is (x, y, alpha).
    Returns x_D(k+1) (4,), the velocities (v, omega) at k+1 (2,) and the pose at
    k+1 (3,). ``fmu/c/mpc/mpc.c``'s ``mpc_predict`` does the same in C.
    """
    Ts = dyn.Ts
    x1 = dyn.Ad @ x_D + dyn.Bd @ u
    if d is not None and dyn.Ed is not None:
        x1 = x1 + dyn.Ed @ d
    v0, w0 = dyn.Cd @ x_D
    v1, w1 = dyn.Cd @ x1
    alpha1 = pose[2] + 0.5 * Ts * (w0 + w1)
    heading = 0.5 * (pose[2] + alpha1)
    step = 0.5 * Ts * (v0 + v1)
    return (
        x1,
        np.array([v1, w1]),
        np.array([pose[0] + step * np.cos(heading), pose[1] + step * np.sin(heading), alpha1]),
    )


def kinematic_blocks(v_r, alpha_r, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """A_K (..., 3, 3) and B_K (..., 3, 2) along the reference (vectorised over stages)."""
    v_r = np.asarray(v_r, dtype=float)
    alpha_r = np.asarray(alpha_r, dtype=float)
    shape = v_r.shape
    c, s = np.cos(alpha_r), np.sin(alpha_r)
    A_K = np.broadcast_to(np.eye(3), shape + (3, 3)).copy()
    A_K[..., 0, 2] = -v_r * s * Ts
    A_K[..., 1, 2] = v_r * c * Ts
    B_K = np.zeros(shape + (3, 2))
    B_K[..., 0, 0] = c * Ts
    B_K[..., 1, 0] = s * Ts
    B_K[..., 2, 1] = Ts
    return A_K, B_K


def augmented(dyn: DiscreteDynamics, v_r, alpha_r) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (..., 9, 9), B (..., 9, 2), C (3, 9) of eq. 21 at reference point(s) (v_r, alpha_r)."""
    A_K, B_K = kinematic_blocks(v_r, alpha_r, dyn.Ts)
    shape = A_K.shape[:-2]
    A = np.zeros(shape + (N_Z, N_Z))
    A[..., 0:4, 0:4] = dyn.Ad
    A[..., 4:6, 0:4] = dyn.Cd
    A[..., 6:9, 4:6] = B_K
    A[..., 6:9, 6:9] = A_K
    B = np.zeros(shape + (N_Z, N_U))
    B[..., 0:4, :] = dyn.Bd
    C = np.zeros((N_Y, N_Z))
    C[:, 6:9] = np.eye(3)
    return A, B, C


def augmented_statespace(
    p: Parameters, Ts: float, v_r: float, alpha_r: float, m_h: float | None = None
) -> control.StateSpace:
    """The augmented model at one (frozen) reference point, as a discrete ``StateSpace``."""
    import control

    A, B, C = augmented(discrete_dynamics(p, Ts, m_h), v_r, alpha_r)
    return control.ss(A, B, C, np.zeros((N_Y, N_U)), Ts)
