"""The condensing: the states of eq. 27 eliminated, so that the QP is over the m moves alone.

With u the m moves stacked (2m) and the predictions affine in them, Y = G_y u
+ h_y and V = G_v u + h_v (:meth:`Condenser.prediction`), the cost of eq. 27
is ||F u + f||^2 = ||R u||^2 + q'u + const with R the Cholesky factor of F'F;
the bounds are those of the stage-by-stage form (which ``tests/cosim/control/mpc_sparse.py``
keeps as the oracle). :meth:`Condenser.values` gives the parameter values of
:class:`~cosim.control.mpc.problem.CondensedProblem` for one solve.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.linalg.lapack import dpotrf, dtrtri

from sprayer_cosim.cosim.config.settings import Mode
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc.problem import CondensedProblem, output_weights
from sprayer_cosim.models.error_model import DiscreteDynamics


@dataclasses.dataclass(frozen=True)
class Stages:
    """The per-stage data of one solve (i = 0..P-1), shared by both formulations."""

    z0: np.ndarray  # (n_z,) error state now
    dD: np.ndarray  # (4, P) drift of the moving steady state
    dV: np.ndarray  # (2, P) drift of the velocity reference
    ak: np.ndarray  # (2, P) pose block: -v_r sin(a_r) Ts, v_r cos(a_r) Ts
    bk: np.ndarray  # (2, P) pose block: cos(a_r) Ts, sin(a_r) Ts
    u_ref: np.ndarray  # (2, P) steady-state duties
    v_ref: np.ndarray  # (2, P) (v_r, omega_r) at stages 1..P
    i_ref: np.ndarray | None = None  # (2, P) the steady-state currents at stages 1..P (for mpc.i_max)


class Condenser:
    """The condensed form's matrices for one controller: constant ones built once, the model's per mass.

    Parameters
    ----------
    config : MPCConfig
    mode : {"tracking", "velocity"}
    Cd : ndarray
        The velocity output matrix of the dynamic block (C_D).
    """

    def __init__(self, config: MPCConfig, mode: Mode, Cd: np.ndarray):
        self.config, self.mode, self._Cd = config, mode, Cd
        self.hold = hold_matrix(config.m, config.P)
        c = config
        P = c.P
        self._Hflat = np.kron(self.hold.T, np.eye(2))  # (2P, 2m): u~(i) = u~(min(i, m-1))
        # square roots of the stage weights, stacked over the horizon (constant: built once)
        self._w_y = np.sqrt(np.tile(output_weights(c, mode), P))
        self._w_u = np.sqrt(np.tile(np.asarray(c.L, float), P))
        self._w_du = np.sqrt(np.tile(np.asarray(c.du_weight, float), P))
        diff = np.eye(2 * P) - np.eye(2 * P, k=-2)
        self._Dflat = diff @ self._Hflat
        self._diff = diff
        F_u = self._w_u[:, None] * self._Hflat
        self._F_du = self._w_du[:, None] * self._Dflat
        self._H_const = F_u.T @ F_u + self._F_du.T @ self._F_du
        self.R = self.q = self.Rinv = None  # the moves' cost ||R u||^2 + q'u of the last solve (set by values)

    def prediction(self, st: Stages) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The predictions as affine maps of the moves: Y = G_y u + h_y and V = G_v u + h_v (stages 1..P).

        Y stacks the weighted outputs (pose errors, or (v, omega) errors in
        velocity mode) stage by stage, V the (v, omega) errors; u stacks the m
        moves u~(0..m-1), each held after the control horizon. These are the
        sparse form's dynamics solved forward: the dynamic block's part
        (``_Mx``, ``_T``) depends only on the mass and is precomputed in
        :meth:`set_mass`; the pose block is a running sum over the stages.
        """
        c = self.config
        P, Ts = c.P, c.Ts
        z0 = st.z0
        # x_D(i) - x_ref(i) = A^i z(0) + sum_{j<i} A^(i-1-j) d_D(j), stages 0..P
        xa = (self._Apow_flat @ z0[0:4] + self._T_flat @ st.dD.T.reshape(-1)).reshape(P + 1, 4)
        self._xa = xa
        if self.mode == "velocity":
            Gv = self._Vx[1:].reshape(2 * P, -1)
            hv = (xa[1:] @ self._Cd.T).reshape(-1)
            self._zP = (self._Mx[P], xa[P])  # the state at stage P, for the terminal cost
            return Gv, hv, Gv, hv
        Vs, As, Vuse = self._Vs, self._As, self._Vuse  # precomputed per mass
        if c.velocity_model == "lagged":
            # velocity errors at stages 0..P: vel(0) = measured, vel(i) = C_D x_D(i-1) + d_V(i-1) (eq. 21)
            va = np.empty((P + 1, 2))
            va[0] = z0[4:6]
            va[1:] = xa[:P] @ self._Cd.T + st.dV.T
            vuse, vb = va[:P], va[1:]
        else:  # the velocity at the stage itself: C_D (x_D - x_D,ref) (the steady state holds the reference's)
            va = xa @ self._Cd.T
            vuse = va[:P] if c.velocity_model == "current" else 0.5 * (va[:P] + va[1:])
            vb = va[1:]
        # heading error: alpha(i) = alpha(0) + Ts sum_{k<i} vel_omega(k)
        aa = np.empty(P + 1)
        aa[0] = z0[8]
        np.cumsum(vuse[:, 1], out=aa[1:])
        aa[1:] = z0[8] + Ts * aa[1:]
        # position errors: e(i) = e(0) + sum_{k<i} (b_k vel_v(k) + a_k alpha(k)), as maps of the moves (Gy) ...
        Gy = np.empty((P, 3, Vs.shape[2]))
        step = st.bk.T[:, :, None] * Vuse[:, 0][:, None, :] + st.ak.T[:, :, None] * As[:P][:, None, :]
        np.cumsum(step, axis=0, out=Gy[:, :2])
        Gy[:, 2] = As[1:]
        # ... and their values at u = 0 (hy)
        hy = np.empty((P, 3))
        np.cumsum(st.bk.T * vuse[:, :1] + st.ak.T * aa[:P, None], axis=0, out=hy[:, :2])
        hy[:, :2] += z0[6:8]
        hy[:, 2] = aa[1:]
        # the whole error state at stage P, for the terminal cost (eq. 21's lagged model only)
        GzP = np.vstack([self._Mx[P], Vs[P], Gy[P - 1]])
        hzP = np.concatenate([xa[P], va[P], hy[P - 1]])
        self._zP = (GzP, hzP)
        return Gy.reshape(3 * P, -1), hy.reshape(-1), self._Vbound.reshape(2 * P, -1), vb.reshape(-1)

    def set_dynamics(self, dyn: DiscreteDynamics) -> None:
        """The mass-dependent part of :meth:`prediction`: powers of A_D and the move sensitivities."""
        c = self.config
        P = c.P
        Ad, Bd, Cd = dyn.Ad, dyn.Bd, self._Cd
        Apow = np.empty((P + 1, 4, 4))
        Apow[0] = np.eye(4)
        for i in range(P):
            Apow[i + 1] = Ad @ Apow[i]
        # x_D(i) = A^i x0 + sum_{j<i} A^(i-1-j) (B u~(j) + d_D(j))
        lag = np.arange(P + 1)[:, None] - 1 - np.arange(P)[None, :]  # i - 1 - j
        T = np.where((lag >= 0)[:, :, None, None], Apow[np.maximum(lag, 0)], 0.0)
        Mstage = np.einsum("ijab,bc->ijac", T, Bd)  # (P+1, P, 4, 2): d x_D(i) / d u~(j)
        Mx = Mstage.transpose(0, 2, 1, 3).reshape(P + 1, 4, 2 * P) @ self._Hflat  # per move, not per stage
        self._Apow, self._T, self._Mx = Apow, T, Mx
        self._Apow_flat = Apow.reshape(4 * (P + 1), 4)
        self._T_flat = T.transpose(0, 2, 1, 3).reshape(4 * (P + 1), 4 * P)  # acting on d_D stacked by stage
        self._Vx = np.einsum("ab,ibk->iak", Cd, Mx)  # (P+1, 2, 2m): C_D x_D(i)
        Vs = np.zeros_like(self._Vx)
        Vs[1:] = self._Vx[:P]
        self._Vs = Vs
        # the velocity each step's pose update uses (eq. 21: the step before's), and the stages' velocities
        Vx = self._Vx
        Vuse = {"lagged": Vs[:P], "current": Vx[:P], "trapezoid": 0.5 * (Vx[:P] + Vx[1:])}[c.velocity_model]
        self._Vuse = Vuse
        self._Vbound = Vs[1:] if c.velocity_model == "lagged" else Vx[1:]
        As = np.zeros((P + 1, Vs.shape[2]))  # heading error per move: Ts sum_{k<i} of the omega used
        As[1:] = c.Ts * np.cumsum(Vuse[:, 1], axis=0)
        self._As = As

    def values(self, st: Stages, ref, last_u: np.ndarray, terminal, problem: CondensedProblem) -> dict:
        """The parameter values of ``problem`` for one solve: stages ``st`` along ``ref``, from duty ``last_u``.

        ``terminal`` gives the terminal weight's factor (:meth:`TerminalCost.factor`) where ``mpc.terminal`` is
        ``lqr``. Sets :attr:`R`, :attr:`q` (the moves' cost ||R u||^2 + q'u) and :attr:`Rinv`.
        """
        c = self.config
        P, m = c.P, c.m
        Gy, hy, Gv, hv = self.prediction(st)
        # the cost ||F u + f||^2 of eq. 27 (plus the options), F stacked from blocks: H = F'F and q = 2 F'f
        Fy = self._w_y[:, None] * Gy
        fy = self._w_y * hy
        H = Fy.T @ Fy + self._H_const  # the moves' weights (and the increments' weights): constant
        g = Fy.T @ fy
        u_ref = st.u_ref.reshape(-1, order="F")
        delta0 = None
        if any(c.du_weight) or c.du_max > 0:
            delta0 = self._diff @ u_ref
            delta0[:2] -= last_u
            if any(c.du_weight):
                g += self._F_du.T @ (self._w_du * delta0)
        if c.terminal == "lqr":
            Lf = terminal.factor(float(ref.v[P]), float(ref.alpha[P]), float(ref.omega[P]))
            if Lf is not None:
                GzP, hzP = self._zP
                if any(c.du_weight):  # the tail's state carries the last move: u~(P-1)
                    GzP = np.vstack([GzP, self._Hflat[2 * P - 2 :]])
                    hzP = np.concatenate([hzP, np.zeros(2)])
                Ft = Lf @ GzP
                H += Ft.T @ Ft
                g += Ft.T @ (Lf @ hzP)
        R, info = dpotrf(H, lower=0, clean=1)  # upper triangular, R'R = H
        if info != 0:
            raise np.linalg.LinAlgError(f"the QP Hessian is not positive definite (dpotrf info {info})")
        Rinv, info = dtrtri(R, lower=0)
        self.R, self.q, self.Rinv = R, 2.0 * g, Rinv
        # the duty bounds per move: the held last move takes the tightest of its stages'
        hi = np.empty((2, m))
        lo = np.empty((2, m))
        hi[:, : m - 1] = st.u_ref[:, : m - 1]
        lo[:, : m - 1] = st.u_ref[:, : m - 1]
        hi[:, m - 1] = st.u_ref[:, m - 1 :].max(axis=1)
        lo[:, m - 1] = st.u_ref[:, m - 1 :].min(axis=1)
        v = {}
        v[problem.q_w] = Rinv.T @ self.q
        v[problem.R_inv] = Rinv
        v[problem.G_w] = Gv @ Rinv
        v[problem.h_v] = hv + st.v_ref.reshape(-1, order="F")
        v[problem.u_hi] = c.u_max - hi.reshape(-1, order="F")
        v[problem.u_lo] = -c.u_max - lo.reshape(-1, order="F")
        if c.du_max > 0:
            v[problem.D_w] = self._Dflat @ Rinv
            v[problem.delta0] = held_increments(delta0, m, c.du_max)
        if problem.G_n is not None:  # the lateral errors: across the reference's heading at each stage
            a = np.asarray(ref.alpha, float)[1 : P + 1]
            sn, cs = -np.sin(a), np.cos(a)
            G3 = Gy.reshape(P, 3, -1)
            h3 = hy.reshape(P, 3)
            v[problem.G_n] = (sn[:, None] * G3[:, 0] + cs[:, None] * G3[:, 1]) @ Rinv
            v[problem.h_n] = sn * h3[:, 0] + cs * h3[:, 1]
        if problem.G_i is not None:  # the currents at stages 1..P: the steady state's plus the error's
            v[problem.G_i] = self._Mx[1:, 0:2].reshape(2 * P, -1) @ Rinv
            v[problem.h_i] = (st.i_ref.T + self._xa[1:, 0:2]).reshape(-1)
        return v


def held_increments(delta0: np.ndarray, m: int, du_max: float) -> np.ndarray:
    """The increments' constant part as the bound on them sees it: the held stages' rows within ``du_max``.

    Beyond the control horizon the move is held, so the duty's increment at
    stage i >= m is the steady-state duty's own change, u_ref(i) - u_ref(i - 1):
    no move can change it. Bounding it would make the QP infeasible at every
    step wherever the reference's duty changes faster than ``du_max`` (a
    weave); the rows i >= m are therefore held within the bound. The rows of
    the free moves (i < m), and the increments' weights, are untouched.
    """
    out = np.array(delta0, float)
    out[2 * m :] = np.clip(out[2 * m :], -du_max, du_max)
    return out


def hold_matrix(m: int, P: int) -> np.ndarray:
    """(m, P) selection: stage i applies move min(i, m - 1)."""
    hold = np.zeros((m, P))
    hold[np.minimum(np.arange(P), m - 1), np.arange(P)] = 1.0
    return hold
    return hold
