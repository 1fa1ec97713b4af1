"""The terminal cost: the LQR cost-to-go of the linearised model beyond the horizon (``mpc.terminal = "lqr"``).

The tail beyond stage P follows the reference at its stage-P speeds; in the
reference's own frame its model is time-invariant, so one discrete Riccati
equation per (v_r, omega_r) gives the weight (by structure-preserving
doubling, :func:`dare_doubling`, the C controller's algorithm). Where W_x !=
W_y the cost turns with the heading, and a periodic Riccati recursion gives it.
"""

from __future__ import annotations

import math

import numpy as np

from sprayer_cosim.cosim.config.settings import Mode
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc.problem import error_size, output_weights
from sprayer_cosim.models.error_model import DiscreteDynamics, augmented


class TerminalCost:
    """The terminal weight of one controller's configuration, cached per tail (the model is set per mass).

    Parameters
    ----------
    config : MPCConfig
    mode : {"tracking", "velocity"}
    Cd : ndarray
        The velocity output matrix of the dynamic block (C_D).
    """

    def __init__(self, config: MPCConfig, mode: Mode, Cd: np.ndarray):
        self.config, self.mode, self._Cd = config, mode, Cd
        self.n_z = error_size(mode)
        self._cache: dict[tuple, np.ndarray | None] = {}
        self.dyn: DiscreteDynamics | None = None

    def set_dynamics(self, dyn: DiscreteDynamics) -> None:
        """The dynamic model of the tail (the controller relinearises it as the tank drains)."""
        self.dyn = dyn
        self._cache.clear()

    def _output_weights(self) -> np.ndarray:
        return output_weights(self.config, self.mode)

    def weight(self, v_r: float, alpha_r: float, omega_r: float = 0.0) -> np.ndarray | None:
        """The LQR cost-to-go beyond the horizon, z' (P_lqr - Q) z, for the reference continued at (v_r, omega_r).

        The tail beyond stage P follows the reference at its stage-P speeds
        (v_r, omega_r), from its stage-P heading alpha_r, with eq. 27's stage
        weights Q = C'WC and L (and ``du_weight`` on the increments: the
        state is then [z; u~ of the stage before] and the weight is 11 x 11).
        The stage-P output cost is already in the sum, hence P_lqr - Q.

        In the reference's own frame (the position errors rotated by
        -alpha_r(k)) the tail's model is time-invariant. So is the cost when
        W_x = W_y: P_lqr solves one discrete Riccati equation per (v_r,
        omega_r), and is rotated into the world at alpha_r. When W_x != W_y
        the cost in that frame turns with the heading: for omega_r = 0 the
        Riccati equation is solved at alpha_r itself; otherwise the periodic
        Riccati recursion is run backward over the tail from far enough out
        (a few hundred steps) that its start no longer matters. None when no
        stabilising solution exists (e.g. v_r = 0, where e_y cannot be
        steered).
        """
        W = self._tail_weight(v_r, alpha_r, omega_r)
        if W is None or self.mode == "velocity":
            return W
        T = self._frame_rotation(alpha_r)
        return T.T @ W @ T

    def _frame_rotation(self, alpha_r: float) -> np.ndarray:
        """World-frame error state -> the reference frame at heading alpha_r (the position errors rotated)."""
        n = self._n_tail
        ca, sa = math.cos(alpha_r), math.sin(alpha_r)
        T = np.eye(n)
        T[6:8, 6:8] = [[ca, sa], [-sa, ca]]
        return T

    @property
    def _n_tail(self) -> int:
        return self.n_z + (2 if any(self.config.du_weight) else 0)

    def _isotropic(self) -> bool:
        w = self._output_weights()
        return self.mode == "velocity" or w[0] == w[1]

    def _periodic(self, omega_r: float) -> bool:
        """Whether the tail's cost turns with the heading (W_x != W_y on a turning reference)."""
        return not self._isotropic() and abs(omega_r) > 1e-12

    def _tail_key(self, v_r: float, alpha_r: float, omega_r: float) -> tuple:
        """What the tail's weight depends on (in the reference frame): the speeds, and the heading if W_x != W_y."""
        return (round(v_r, 6), round(omega_r, 6)) + (() if self._isotropic() else (round(alpha_r, 9),))

    def tail_model(self, v_r: float, omega_r: float):
        """(A, B, S, R) of the tail in the reference frame, and the stage weight Q(alpha) as a function.

        S is the cross weight of state and move (from ``du_weight``); Q(alpha)
        the stage weight of the frame's state when the reference heads at alpha.
        """
        c = self.config
        Ts = c.Ts
        w_y = np.diag(self._output_weights())
        if self.mode == "tracking":
            A, B, C = augmented(self.dyn, v_r, 0.0)  # the model at heading 0 is the frame's, but for the turn
            turn = np.array([[math.cos(omega_r * Ts), math.sin(omega_r * Ts)],
                             [-math.sin(omega_r * Ts), math.cos(omega_r * Ts)]])  # fmt: skip
            A[6:8] = turn @ A[6:8]  # the frame turns by omega_r Ts per step: e~(k+1) = Rot(-omega_r Ts) (...)
        else:
            A, B, C = self.dyn.Ad, self.dyn.Bd, self._Cd
        n = A.shape[0]
        L = np.diag(np.asarray(c.L, float))
        du = np.diag(np.asarray(c.du_weight, float))
        if np.any(du):  # the previous move becomes a state: [z; u_p], u_p+ = u; stage cost adds (u - u_p)' du (u - u_p)
            A = np.block([[A, np.zeros((n, 2))], [np.zeros((2, n + 2))]])
            B = np.vstack([B, np.eye(2)])
            S = np.vstack([np.zeros((n, 2)), -du])
            R = L + du
        else:
            S, R = np.zeros((n, 2)), L

        def Q(alpha: float) -> np.ndarray:
            Cw = C.copy()
            if self.mode == "tracking" and not self._isotropic():
                ca, sa = math.cos(alpha), math.sin(alpha)
                Cw[0:2, 6:8] = [[ca, -sa], [sa, ca]]  # world position errors from the frame's
            q = Cw.T @ w_y @ Cw
            out = np.zeros((A.shape[0], A.shape[0]))
            out[:n, :n] = q
            if out.shape[0] > n:
                out[n:, n:] = du
            return out

        return A, B, S, R, Q, n

    def _tail_weight(self, v_r: float, alpha_r: float, omega_r: float) -> np.ndarray | None:
        """The terminal weight in the reference frame at alpha_r (the world's in velocity mode)."""
        from scipy.linalg import solve_discrete_are

        periodic = self._periodic(omega_r)
        key = self._tail_key(v_r, alpha_r, omega_r)
        if not periodic and key in self._cache:
            return self._cache[key]
        A, B, S, R, Q, n = self.tail_model(v_r, omega_r)
        Q0 = Q(alpha_r)
        try:
            if not periodic:  # the C controller's doubling algorithm (0.8 ms against scipy's 1.7); QZ where it fails
                Pd = dare_doubling(A, B, Q0, R, S)
                if Pd is None:
                    Pd = solve_discrete_are(A, B, Q0, R, s=S)
            else:  # the periodic Riccati recursion, backward from far out in the tail
                Pd = self._periodic_riccati(A, B, S, R, Q, alpha_r, omega_r)
        except (np.linalg.LinAlgError, ValueError):
            Pd = None
        if Pd is None or not np.all(np.isfinite(Pd)):
            W = None
        else:
            W = Pd.copy()
            W[:n, :n] -= Q0[:n, :n]  # the stage-P output cost, already in the horizon's sum
            W = 0.5 * (W + W.T)
        if not periodic:
            self._cache[key] = W
        return W

    def _periodic_riccati(self, A, B, S, R, Q, alpha_r: float, omega_r: float) -> np.ndarray:
        """P at the tail's first stage of P_k = Q_k + A'P_k+1 A - (A'P_k+1 B + S) (R + B'P_k+1 B)^-1 (...)'.

        Started from the Riccati solution with the weights' mean (isotropic)
        at N steps out, N from that solution's closed-loop decay so that the
        start weighs less than 1e-12; at most 3000 steps.
        """
        from scipy.linalg import solve_discrete_are

        c = self.config
        w = self._output_weights()
        mean = 0.5 * (w[0] + w[1])
        iso_Q = Q(0.0).copy()
        iso_Q[6:8, 6:8] = np.eye(2) * mean
        P = solve_discrete_are(A, B, iso_Q, R, s=S)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)
        rho = max(float(np.max(np.abs(np.linalg.eigvals(A - B @ K)))), 1e-3)
        N = 3000 if rho >= 1.0 else min(3000, int(math.ceil(math.log(1e-12) / (2 * math.log(rho)))) + 1)
        for k in range(N, -1, -1):  # in Joseph's form, which keeps P symmetric and positive semi-definite
            K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)
            Acl = A - B @ K
            P = Q(alpha_r + k * omega_r * c.Ts) + Acl.T @ P @ Acl + K.T @ R @ K - S @ K - K.T @ S.T
            P = 0.5 * (P + P.T)
        return P

    def factor(self, v_r: float, alpha_r: float, omega_r: float = 0.0) -> np.ndarray | None:
        """A matrix L_f with L_f' L_f = the terminal weight (an eigen-factor: the weight may be singular).

        The weight is T' W0 T with T the rotation of the position errors into
        the reference's frame (:meth:`weight`), so its factor is W0's
        factor times T; with W_x = W_y, W0 and its eigen-decomposition are
        computed once per (v_r, omega_r).
        """
        key = ("factor", *self._tail_key(v_r, alpha_r, omega_r))
        L0 = self._cache.get(key)
        if L0 is None:
            W0 = self._tail_weight(v_r, alpha_r, omega_r)
            if W0 is None:
                return None
            vals, vecs = np.linalg.eigh(W0)
            L0 = (vecs * np.sqrt(np.clip(vals, 0.0, None))).T
            if not self._periodic(omega_r):
                self._cache[key] = L0
        return L0 if self.mode == "velocity" else L0 @ self._frame_rotation(alpha_r)


def dare_doubling(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, S: np.ndarray, tol: float = 1e-13, iterations: int = 80
) -> np.ndarray | None:
    """The stabilising solution of P = Q + A'PA - (A'PB + S)(R + B'PB)^-1 (B'PA + S'), by structure-preserving
    doubling (fmu/c/mpc/linalg.c's ``mpc_dare``), or None where it does not converge.

    On (A - B R^-1 S', B R^-1 B', Q - S R^-1 S'), H_k converges quadratically
    to P: 9 iterations for the eight's tail, about half the time of scipy's
    ``solve_discrete_are`` (QZ), which a test holds it to.
    """
    n = A.shape[0]
    Rinv_St = np.linalg.solve(R, S.T)
    Ak = A - B @ Rinv_St
    G = B @ np.linalg.solve(R, B.T)
    H = Q - S @ Rinv_St
    eye = np.eye(n)
    for _ in range(iterations):
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # a diverging iteration is judged below, not warned of
                T = np.linalg.solve(eye + G @ H, np.hstack([Ak, G]))
        except np.linalg.LinAlgError:
            return None
        MA, MG = T[:, :n], T[:, n:]
        with np.errstate(over="ignore", invalid="ignore"):
            dH = Ak.T @ (H @ MA)
            H = H + dH
            G = G + Ak @ MG @ Ak.T
            Ak = Ak @ MA
        size = abs(H).max()
        if not size < np.inf:
            return None
        if abs(dH).max() <= tol * size:
            return 0.5 * (H + H.T)
    return None
