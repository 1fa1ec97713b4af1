"""The condensing: the states of eq. 27 eliminated, so that the QP is over the m moves alone.

With u the m moves stacked (2m) and the predictions affine in them, Y = G_y u
+ h_y and V = G_v u + h_v (:meth:`Condenser.prediction`), the cost of eq. 27
is ||F u + f||^2 = ||R u||^2 + q'u + const with R the Cholesky factor of F'F;
the bounds are those of the stage-by-stage form (which ``tests/cosim/control/mpc_sparse.py``
keeps as the oracle). :meth:`Condenser.values` gives the parameter values of
:class:`~cosim.control.mpc.problem.CondensedProblem` for one solve.

A solve's data split in two. Everything but the position errors is affine in
the step's inputs, one matrix-vector product per step (:mod:`.horizon`). The
position errors are bilinear: the reference's heading turns the velocity and
heading errors into them; with its rotations at each stage they are one
product of a (2P x 2P + 2) matrix with the moves' sensitivities
(:meth:`Condenser.positions`), and the Hessian and linear cost one product
E'E of the cost's rows (:meth:`Condenser.values`). A step so takes a few dozen
small array operations (``python benchmarks/peers.py`` times it).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpotrf, dtrtri

from sprayer_cosim.cosim.config.settings import Mode
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc.horizon import Horizon, Stages
from sprayer_cosim.cosim.control.mpc.problem import CondensedProblem, output_weights
from sprayer_cosim.models.error_model import DiscreteDynamics
from sprayer_cosim.models.plant import SteadyStateMaps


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
        P, m = c.P, c.m
        self._Hflat = np.kron(self.hold.T, np.eye(2))  # (2P, 2m): u~(i) = u~(min(i, m-1))
        # square roots of the stage weights, stacked over the horizon (constant: built once)
        self._w_y = np.sqrt(np.tile(output_weights(c, mode), P))
        self._w_u = np.sqrt(np.tile(np.asarray(c.L, float), P))
        self._w_du = np.sqrt(np.tile(np.asarray(c.du_weight, float), P))
        diff = np.eye(2 * P) - np.eye(2 * P, k=-2)
        self._Dflat = diff @ self._Hflat
        self._diff = diff
        self._F_u = self._w_u[:, None] * self._Hflat
        self._F_du = self._w_du[:, None] * self._Dflat
        self._H_const = self._F_u.T @ self._F_u + self._F_du.T @ self._F_du
        self._du_weighted = bool(any(c.du_weight))
        self._held = np.arange(m)  # np.minimum.reduceat's segments: moves 0..m-2 one stage each, the last the rest
        self._seq = np.minimum(np.arange(P), m - 1)  # stage i applies move min(i, m - 1)
        if mode == "tracking":
            w = output_weights(c, mode)
            self._w_xy = np.sqrt(np.repeat(w[:2], P))[:, None]  # the position rows [x stages 1..P; y stages 1..P]
            tril = np.tril(np.ones((P, P)))
            # (2, P, 2P + 2): position c at stage i sums stages k <= i of both terms (times Ts), plus e(0)'s
            self._tril2 = np.zeros((2, P, 2 * P + 2))
            for k in range(2):
                self._tril2[k, :, :P] = c.Ts * tril
                self._tril2[k, :, P : 2 * P] = c.Ts * tril
                self._tril2[k, :, 2 * P + k] = 1.0
        self.R = self.q = self.Rinv = None  # the moves' cost ||R u||^2 + q'u of the last solve (set by values)

    # -- per model -------------------------------------------------------------------------------------------------
    def set_dynamics(self, dyn: DiscreteDynamics, ss: SteadyStateMaps) -> None:
        """The model's part at one mass (:class:`.horizon.Horizon`), and the cost's rows that depend on it.

        ``ss`` is the equilibrium's maps at the same mass (the steady states of the reference and the disturbance).
        """
        c = self.config
        P, m = c.P, c.m
        n = 2 * m
        h = self.horizon = Horizon(c, self.mode, self._Cd, dyn, ss, self._Hflat)
        if self.mode == "velocity":
            Fy = self._w_y[:, None] * h.Gv  # the outputs are the speeds: Y = V
            self._H_model = self._H_const + Fy.T @ Fy
            self._Gz = h.Mx[P]  # the state at stage P, for the terminal cost
        else:
            # [the moves' sensitivities | the step's constant part]: [v used (P); heading (P); e(0) (2)]
            self._K = np.zeros((2 * P + 2, n + 1))
            self._K[:P, :n] = h.Vuse[:, 0]
            self._K[P : 2 * P, :n] = h.As[:P]
            self._Gz = np.vstack([h.Mx[P], h.Vs[P], np.zeros((2, n)), h.As[P]])  # the positions set per step
            # eq. 27's cost as ||E [u; 1]||^2 + const: rows [weighted positions (2P, per step); heading (P); the
            # moves' weights (2P); the increments' (2P, their constant part per step)]
            w_a = np.sqrt(output_weights(c, self.mode)[2])
            rows = [np.zeros((2 * P, n + 1)), np.column_stack([w_a * h.As[1:], np.zeros(P)])]
            rows.append(np.column_stack([self._F_u, np.zeros(2 * P)]))
            if self._du_weighted:
                rows.append(np.column_stack([self._F_du, np.zeros(2 * P)]))
            self._E = np.vstack(rows)
        self._GvT = np.ascontiguousarray(h.Gv.T)

    # -- per step --------------------------------------------------------------------------------------------------
    def stages(self, v_r, omega_r, alpha, y, d: tuple[float, float]) -> Stages:
        """The step's :class:`~.horizon.Stages` (:meth:`.horizon.Horizon.stages`)."""
        return self.horizon.stages(v_r, omega_r, alpha, y, d)

    def measured(self, z0: np.ndarray, v_r0: float, omega_r0: float, d: tuple[float, float]) -> np.ndarray:
        """The measured state whose error state is ``z0`` (:meth:`.horizon.Horizon.measured`)."""
        return self.horizon.measured(z0, v_r0, omega_r0, d)

    def positions(self, st: Stages) -> np.ndarray:
        """The position errors (x at stages 1..P, then y) as affine maps of the moves: (2P, 2m + 1), the last
        column their values at u = 0.

        e(i) = e(0) + sum_{k<i} (b_k vel_v(k) + a_k alpha(k)), with vel_v and alpha affine in the moves (their
        sensitivities per model in ``_K``, their values at u = 0 the step's linear output ``k``).
        """
        K = self._K
        K[:, -1] = st.out("k")
        M = (self._tril2 * st.coef[:, None, :]).reshape(2 * self.config.P, -1)
        return M.dot(K)

    def prediction(self, st: Stages) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The predictions as affine maps of the moves: Y = G_y u + h_y and V = G_v u + h_v (stages 1..P).

        Y stacks the weighted outputs (pose errors, or (v, omega) errors in
        velocity mode) stage by stage, V the (v, omega) errors; u stacks the m
        moves u~(0..m-1), each held after the control horizon.
        """
        P = self.config.P
        vb = st.out("vb").reshape(-1)
        if self.mode == "velocity":
            return self.horizon.Gv, vb, self.horizon.Gv, vb
        Gh = self.positions(st)
        Gy = np.empty((P, 3, Gh.shape[1] - 1))
        Gy[:, 0], Gy[:, 1], Gy[:, 2] = Gh[:P, :-1], Gh[P:, :-1], self.horizon.As[1:]
        hy = np.column_stack([Gh[:P, -1], Gh[P:, -1], st.out("ha")])
        return Gy.reshape(3 * P, -1), hy.reshape(-1), self.horizon.Gv, vb

    def values(self, st: Stages, ref, last_u: np.ndarray, terminal, problem: CondensedProblem, out=None) -> dict:
        """The parameter values of ``problem`` for one solve: stages ``st`` along ``ref``, from duty ``last_u``.

        ``terminal`` gives the terminal weight's factor (:meth:`TerminalCost.factor`) where ``mpc.terminal`` is
        ``lqr``. Sets :attr:`R`, :attr:`q` (the moves' cost ||R u||^2 + q'u) and :attr:`Rinv`. The values are
        written into ``out`` (arrays per parameter, e.g. :meth:`CompiledQP.parameter_views`) where it is given.
        """
        c = self.config
        P, m = c.P, c.m
        n = 2 * m
        delta0 = None
        if self._du_weighted or c.du_max > 0:  # the increments at u = 0: of u_ref, the first from the last duty
            delta0 = self._diff.dot(st.out("u_ref").reshape(-1))
            delta0[:2] -= last_u
        # the cost ||F u + f||^2 of eq. 27 (plus the options): H = F'F and q = 2 F'f
        Gh = None
        if self.mode == "tracking":
            E, Gh = self._E, self.positions(st)
            np.multiply(self._w_xy, Gh, out=E[: 2 * P])
            E[2 * P : 3 * P, n] = st.out("fa")
            if self._du_weighted:
                E[5 * P :, n] = self._w_du * delta0
            Q = E.T.dot(E)
            H, g = Q[:n, :n], Q[:n, n]
        else:
            H, g = self._H_model, st.out("g")
            if self._du_weighted:
                g = g + self._F_du.T.dot(self._w_du * delta0)
        if c.terminal == "lqr":
            Lf = terminal.factor(float(ref.v[P]), float(ref.alpha[P]), float(ref.omega[P]))
            if Lf is not None:
                Z = np.column_stack([self._Gz, st.out("zP")])  # the error state at stage P, [G | h]
                if Gh is not None:
                    Z[6], Z[7] = Gh[P - 1], Gh[2 * P - 1]
                if self._du_weighted:  # the tail's state carries the last move: u~(P-1)
                    Z = np.vstack([Z, np.column_stack([self._Hflat[2 * P - 2 :], np.zeros(2)])])
                Ft = Lf.dot(Z)
                Qt = Ft.T.dot(Ft)
                H = H + Qt[:n, :n]
                g = g + Qt[:n, n]
        R, info = dpotrf(H, lower=0, clean=1)  # upper triangular, R'R = H
        if info != 0:
            raise np.linalg.LinAlgError(f"the QP Hessian is not positive definite (dpotrf info {info})")
        Rinv, info = dtrtri(R, lower=0)
        self.R, self.q, self.Rinv = R, 2.0 * g, Rinv
        v = out if out is not None else {p: np.empty(p.shape, order="F") for p in problem.parameters()}
        np.dot(Rinv.T, self.q, out=v[problem.q_w])
        v[problem.R_inv][...] = Rinv
        np.dot(Rinv.T, self._GvT, out=v[problem.G_w].T)
        v[problem.h_v][...] = st.out("h_v").reshape(-1)
        # the duty bounds per move: the held last move takes the tightest of its stages'
        np.minimum.reduceat(st.out("hi"), self._held, axis=0, out=v[problem.u_hi].reshape(m, 2))
        np.maximum.reduceat(st.out("lo"), self._held, axis=0, out=v[problem.u_lo].reshape(m, 2))
        if c.du_max > 0:
            np.matmul(self._Dflat, Rinv, out=v[problem.D_w])
            v[problem.delta0][...] = held_increments(delta0, m, c.du_max)
        if problem.G_n is not None:  # the lateral errors: across the reference's heading at each stage
            a = np.asarray(ref.alpha, float)[1 : P + 1]
            N = -np.sin(a)[:, None] * Gh[:P] + np.cos(a)[:, None] * Gh[P:]
            np.matmul(N[:, :n], Rinv, out=v[problem.G_n])
            v[problem.h_n][...] = N[:, n]
        if problem.G_i is not None:  # the currents at stages 1..P: the steady state's plus the error's
            np.matmul(self.horizon.Gi, Rinv, out=v[problem.G_i])
            v[problem.h_i][...] = st.out("h_i").reshape(-1)
        return v

    def moves_to_duties(self, moves: np.ndarray, st: Stages) -> np.ndarray:
        """The planned duties (2, P) of the moves (2, m): each held after the control horizon, plus u_ref."""
        return moves[:, self._seq] + st.u_ref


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
