"""The paper's linear time-varying MPC (eq. 27) written in cvxpy, solved by Clarabel.

The QP is built once with ``cp.Parameter``s and is DPP, so a solve only maps
new parameter values into the cached canonical form. Per stage i = 0..P-1 of
the horizon, along the reference at t_k + i Ts:

    Z_D(i+1) = A_D Z_D(i) + B_D u~(i) + d_D(i)              (4 dynamic states)
    Z_V(i+1) = C_D Z_D(i) + d_V(i)                          (velocity errors)
    Z_K(i+1) = A_K(i) Z_K(i) + B_K(i) Z_V(i)                 (pose errors)

with u~ = u - u_ref held after the control horizon m. ``d_D`` and ``d_V`` are
the exact drifts of the moving steady state (A_D x_ref(i) + B_D u_ref(i) -
x_ref(i+1), and v_ref(i) - v_ref(i+1)); they vanish for constant (v_r, omega_r)
such as the circles. Cost (eq. 27): sum_{i=1..P} ||W^1/2 Y(i)||^2 +
||L^1/2 u~(i-1)||^2 plus a heavy penalty on the slacks of the soft bounds
|v|, |omega| <= 1.2; the duty bounds are hard.

In ``velocity`` mode the model is the 4-state one with outputs (v, omega).

Two formulations of the same QP, both in cvxpy:

- ``sparse``: the stage-by-stage form above, states as variables; the
  readable reference;
- ``condensed`` (default): the states eliminated (:meth:`LTVMPC.prediction`),
  only the m moves and the slacks remain; about 40 canonical variables
  instead of 130, so Clarabel is 2-3x faster. A test holds the two together.

By default the problem is re-solved through :class:`cosim.qp.CompiledQP`,
which maps the parameter values into cvxpy's canonical data and calls
Clarabel directly (``fast_path=False`` uses ``problem.solve``; a test holds
the two equal to 1e-6). ``python benchmarks/peers.py`` measures the result.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Literal

import cvxpy as cp
import numpy as np

from sprayer_cosim.cosim import mpc_sparse
from sprayer_cosim.cosim.errors import SolverError
from sprayer_cosim.cosim.qp import CompiledQP
from sprayer_cosim.cosim.scenario import Mode, MPCConfig
from sprayer_cosim.models.error_model import DiscreteDynamics, augmented, discrete_dynamics
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import mass_moved, steady_state_maps, velocity_output_matrix
from sprayer_cosim.models.trajectories import ReferencePoint, wrap_angle

OK_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
Formulation = Literal["condensed", "sparse"]


def structure_key(config: MPCConfig, mode: Mode) -> tuple:
    """What the condensed cvxpy problem is made of: two configs with one key share one compiled problem.

    The horizons and mode size it; the speed, duty and increment bounds, the
    bound kind and the slack weight are written into it as constants. The
    weights W, L and du_weight, Ts, the terminal weight, the plant parameters
    and the reference are parameter values, set before every solve.
    """
    c = config
    return (mode, c.P, c.m, c.v_max, c.omega_max, c.u_max, c.slack_weight, c.du_max, c.du_bound)


_CACHE = threading.local()  # per thread: a compiled problem's parameter values are set, then solved


def _structure_cache() -> dict:
    if not hasattr(_CACHE, "problems"):
        _CACHE.problems = {}
    return _CACHE.problems


@dataclasses.dataclass
class _SharedProblem:
    """One condensed problem (variables, parameters, cvxpy problem) and, once solved, its compiled form."""

    problem: cp.Problem
    u: cp.Variable
    S: cp.Variable
    p_R: cp.Parameter
    p_q: cp.Parameter
    p_Gv: cp.Parameter
    p_hv: cp.Parameter
    p_uref_flat: cp.Parameter
    p_delta0: cp.Parameter | None
    compiled: CompiledQP | None = None


def _condensed_problem(c: MPCConfig, Hflat: np.ndarray, Dflat: np.ndarray) -> _SharedProblem:
    P, m = c.P, c.m
    u = cp.Variable(2 * m, name="u_tilde")  # [u~(0); u~(1); ...], each (u_L, u_R)
    S = cp.Variable(2 * P, name="slack")  # per stage (v, omega), >= 0 by a constraint
    p_R = cp.Parameter((2 * m, 2 * m), name="R")
    p_q = cp.Parameter(2 * m, name="q")
    p_Gv = cp.Parameter((2 * P, 2 * m), name="G_v")
    p_hv = cp.Parameter(2 * P, name="h_v")  # V at u = 0, plus the reference speeds
    p_uref_flat = cp.Parameter(2 * P, name="u_ref")
    V = p_Gv @ u + p_hv
    Uh = Hflat @ u + p_uref_flat
    vmax = np.tile([c.v_max, c.omega_max], P)
    cons = [S >= 0, V <= vmax + S, V >= -vmax - S, Uh <= c.u_max, Uh >= -c.u_max]
    cost = cp.sum_squares(p_R @ u) + p_q @ u + c.slack_weight * (cp.sum_squares(S) + cp.sum(S))
    # duty increments: delta = D u + delta0 (delta0: the increments of u_ref, the first from the last duty)
    p_delta0 = None
    if c.du_max > 0:
        p_delta0 = cp.Parameter(2 * P, name="delta0")
        dU = Dflat @ u + p_delta0
        if c.du_bound == "soft":
            S_du = cp.Variable(2 * P, name="slack_du")
            cons += [S_du >= 0, dU <= c.du_max + S_du, dU >= -c.du_max - S_du]
            cost = cost + c.slack_weight * (cp.sum_squares(S_du) + cp.sum(S_du))
        else:
            cons += [dU <= c.du_max, dU >= -c.du_max]
    problem = cp.Problem(cp.Minimize(cost), cons)
    assert problem.is_dcp(dpp=True), "MPC problem must be DPP so that solves never re-canonicalise"
    return _SharedProblem(problem, u, S, p_R, p_q, p_Gv, p_hv, p_uref_flat, p_delta0)


def output_weights(config: MPCConfig, mode: Mode) -> np.ndarray:
    """The diagonal of W for the weighted outputs: (e_x, e_y, e_alpha) in tracking mode, (e_v, e_omega) else."""
    W = config.W  # validated: 3 weights in tracking mode; 2 or 3 (the first two used) in velocity mode
    return np.asarray(W[:3] if mode == "tracking" else W[:2], float)


@dataclasses.dataclass(frozen=True)
class Plan:
    """One solve's outcome: the move to apply and the whole planned sequence."""

    u: np.ndarray  # (2,) duty to apply now
    sequence: np.ndarray  # (2, P) planned duties
    status: str
    solve_time: float  # wall time of the controller call [s]
    slack_max: float
    ok: bool = True  # False when the solve failed and a fallback was applied


class LTVMPC:
    """The paper's MPC over the augmented error model (``tracking``) or the 4-state model (``velocity``).

    Parameters
    ----------
    config : MPCConfig
        Horizons, sample time, weights and bounds.
    params : Parameters
        Plant parameters used for the prediction model.
    mode : {"tracking", "velocity"}
    """

    name = "LTVMPC"

    def __init__(
        self,
        config: MPCConfig,
        params: Parameters,
        mode: Mode = "tracking",
        formulation: Formulation = "condensed",
        fast_path: bool = True,
    ):
        config.validate()
        if formulation not in ("condensed", "sparse"):
            raise ValueError(f"formulation must be 'condensed' or 'sparse', got {formulation!r}")
        if formulation == "sparse" and config.beyond_paper:
            raise ValueError(
                "the sparse form is eq. 27 as the paper writes it; mpc.terminal, du_weight and du_max need "
                "formulation='condensed'"
            )
        self.config = config
        self.params = params
        self.mode = mode
        self.formulation = formulation
        self._model_mass: float | None = None
        self._previous: np.ndarray | None = None  # last planned duties (2, P)
        self.fast_path = fast_path
        self._compiled: CompiledQP | None = None
        self._values: dict[cp.Parameter, np.ndarray] = {}  # parameter values of the next solve
        self._last_u = np.zeros(2)  # the duty applied last (the robot starts at rest)
        self._terminal_cache: dict[tuple, np.ndarray | None] = {}
        self.n_z = 9 if mode == "tracking" else 4
        self._Cd = velocity_output_matrix(params)
        self._hold = _hold_matrix(config.m, config.P)
        if formulation == "condensed":
            self._build_condensed()
        else:
            mpc_sparse.build(self)
        self.set_mass(params.m_h0)

    # -- problem -------------------------------------------------------------
    def _output_weights(self) -> np.ndarray:
        return output_weights(self.config, self.mode)

    def _build_condensed(self) -> None:
        """The fast form of the same QP: the states are eliminated, only the moves and slacks remain.

        With u the m moves stacked (2m) and the predictions affine in them,
        Y = G_y u + h_y and V = G_v u + h_v (built by :meth:`_condense`), the
        cost of eq. 27 is ||F u + f||^2 = ||R u||^2 + q'u + const with R the
        Cholesky factor of F'F; the bounds are those of the sparse form.

        The cvxpy problem and its compiled Clarabel form depend only on the
        structure (:func:`structure_key`: horizons, mode and the bounds and
        slack weight written into it as constants); the weights, the model and
        the reference enter as parameter values. So a process reuses one
        compiled problem for every controller of the same structure (a
        sweep's runs) instead of canonicalising it again (about 26 ms).
        """
        c = self.config
        P = c.P
        self._Hflat = np.kron(self._hold.T, np.eye(2))  # (2P, 2m): u~(i) = u~(min(i, m-1))
        # square roots of the stage weights, stacked over the horizon (constant: built once)
        self._w_y = np.sqrt(np.tile(self._output_weights(), P))
        self._w_u = np.sqrt(np.tile(np.asarray(c.L, float), P))
        self._w_du = np.sqrt(np.tile(np.asarray(c.du_weight, float), P))
        diff = np.eye(2 * P) - np.eye(2 * P, k=-2)
        self._Dflat = diff @ self._Hflat
        self._diff = diff
        cache = _structure_cache()
        key = structure_key(c, self.mode)
        if key not in cache:
            cache[key] = _condensed_problem(c, self._Hflat, self._Dflat)
        shared = cache[key]
        self._shared = shared
        self.problem, self._u, self._S = shared.problem, shared.u, shared.S
        self.p_R, self.p_q, self.p_Gv, self.p_hv = shared.p_R, shared.p_q, shared.p_Gv, shared.p_hv
        self.p_uref_flat = shared.p_uref_flat
        if shared.p_delta0 is not None:
            self.p_delta0 = shared.p_delta0

    def set_mass(self, m_h: float) -> None:
        """Relinearise the dynamic model at herbicide mass ``m_h`` [kg] (the tank drains)."""
        m_h = max(float(m_h), 0.0)
        if not mass_moved(self._model_mass, m_h):
            return
        self._model_mass = m_h
        self.dyn: DiscreteDynamics = discrete_dynamics(self.params, self.config.Ts, m_h)
        if self.formulation == "sparse":
            self._values[self.p_Ad] = self.dyn.Ad
            self._values[self.p_Bd] = self.dyn.Bd
        else:
            self._precompute_dynamics()
        self._ss = steady_state_maps(self.params, m_h)  # the equilibrium, linear in (v_r, omega_r) and (F_d, T_d)
        self._terminal_cache.clear()

    # -- references ------------------------------------------------------------
    def steady_states(self, v_r: np.ndarray, omega_r: np.ndarray, d: np.ndarray | None = None):
        """x_D,ref (4, n) and u_D,ref (2, n) for arrays of (v_r, omega_r), under the disturbance d = (F_d, T_d).

        With an estimated disturbance this is the offset-free target: the duties
        that hold the reference speeds against the load.
        """
        r = np.vstack([np.asarray(v_r, float), np.asarray(omega_r, float)])
        ss = self._ss
        x, u = ss.x_of_ref @ r, ss.u_of_ref @ r
        if d is not None and np.any(d):
            x = x + (ss.x_of_d @ d)[:, None]
            u = u + (ss.u_of_d @ d)[:, None]
        return x, u

    def error_state(self, meas: dict[str, float], ref0: ReferencePoint, x_ref0: np.ndarray) -> np.ndarray:
        """Z(0) from the measured outputs and the reference at the current time."""
        x_D = np.array([meas["i_L"], meas["i_R"], meas["omega_L"], meas["omega_R"]])
        z = x_D - x_ref0
        if self.mode == "velocity":
            return z
        vel = np.array([meas["v"] - float(ref0.v), meas["omega"] - float(ref0.omega)])
        pose = np.array(
            [meas["x"] - float(ref0.x), meas["y"] - float(ref0.y), float(wrap_angle(meas["alpha"] - float(ref0.alpha)))]
        )
        return np.concatenate([z, vel, pose])

    # -- solve -------------------------------------------------------------------
    def solve(self, meas: dict[str, float], ref: ReferencePoint) -> Plan:
        """One controller call.

        Parameters
        ----------
        meas : dict
            The FMU outputs (full state: currents, shaft speeds, pose, v, omega, m_h).
        ref : ReferencePoint
            The reference at t_k + i Ts for i = 0..P (arrays of length P + 1).
        """
        t0 = time.perf_counter()
        c = self.config
        P = c.P
        self.set_mass(meas.get("m_h", self.params.m_h0))
        d = np.array([meas.get("d_F", 0.0), meas.get("d_T", 0.0)])  # an estimator's disturbance, if any
        x_ref, u_ref = self.steady_states(ref.v, ref.omega, d)  # (4, P+1), (2, P+1)
        Ad, Bd = self.dyn.Ad, self.dyn.Bd
        stages = Stages(
            z0=self.error_state(meas, _at(ref, 0), x_ref[:, 0]),
            dD=Ad @ x_ref[:, :P] + Bd @ u_ref[:, :P] + (self.dyn.Ed @ d)[:, None] - x_ref[:, 1:],
            dV=np.vstack([ref.v[:P] - ref.v[1:], ref.omega[:P] - ref.omega[1:]]),
            ak=np.vstack([-ref.v[:P] * np.sin(ref.alpha[:P]) * c.Ts, ref.v[:P] * np.cos(ref.alpha[:P]) * c.Ts]),
            bk=np.vstack([np.cos(ref.alpha[:P]) * c.Ts, np.sin(ref.alpha[:P]) * c.Ts]),
            u_ref=u_ref[:, :P],
            v_ref=np.vstack([ref.v[1:], ref.omega[1:]]),
        )
        if self.formulation == "condensed":
            self._set_condensed(stages, ref)
        else:
            mpc_sparse.set_values(self, stages)
        status = self._solve_qp()
        ok = status in OK_STATUSES
        if ok:
            U = self._u.value.reshape(2, c.m, order="F") if self.formulation == "condensed" else self._U.value
            seq = U @ self._hold + u_ref[:, :P]
            self._previous = seq
            slack = float(np.max(self._S.value))
        else:
            seq = self._fallback(u_ref[:, :P])
            status = f"{status}: applied previous plan shifted"
            slack = float("nan")
        u = np.clip(seq[:, 0], -1.0, 1.0)
        self._last_u = u
        return Plan(u, seq, status, time.perf_counter() - t0, slack, ok)

    def terminal_weight(self, v_r: float, alpha_r: float) -> np.ndarray | None:
        """The LQR cost-to-go beyond the horizon, z' (P_dare - Q) z, at the reference point (v_r, alpha_r).

        P_dare solves the discrete Riccati equation of the linearised model (the
        augmented model of eq. 21 in tracking mode, eq. 9 discretised in velocity
        mode) with the stage weights Q = C'WC and L. The stage-P output cost is
        already in the sum, hence P_dare - Q. The tracking model depends on the
        heading only through a rotation of the pose errors, so P_dare is solved
        once per speed (in the reference's own frame) and rotated. None when no
        stabilising solution exists (e.g. v_r = 0, where e_y cannot be steered).
        """
        key = (round(v_r, 6), self.mode)
        if key not in self._terminal_cache:
            self._terminal_cache[key] = self._solve_dare(v_r)
        P0 = self._terminal_cache[key]
        if P0 is None or self.mode == "velocity":
            return P0
        ca, sa = np.cos(alpha_r), np.sin(alpha_r)
        T = np.eye(9)
        T[6:8, 6:8] = [[ca, sa], [-sa, ca]]  # world-frame position errors -> the reference's frame
        return T.T @ P0 @ T

    def _solve_dare(self, v_r: float) -> np.ndarray | None:
        from scipy.linalg import solve_discrete_are

        c = self.config
        if self.mode == "tracking":
            A, B, C = augmented(self.dyn, v_r, 0.0)
        else:
            A, B, C = self.dyn.Ad, self.dyn.Bd, self._Cd
        Q = C.T @ np.diag(self._output_weights()) @ C
        try:
            Pd = solve_discrete_are(A, B, Q, np.diag(np.asarray(c.L, float)))
        except (np.linalg.LinAlgError, ValueError):
            return None
        if not np.all(np.isfinite(Pd)):
            return None
        W = Pd - Q
        return 0.5 * (W + W.T)

    def terminal_factor(self, v_r: float, alpha_r: float) -> np.ndarray | None:
        """A matrix L_f with L_f' L_f = the terminal weight (an eigen-factor: the weight may be singular)."""
        W = self.terminal_weight(v_r, alpha_r)
        if W is None:
            return None
        vals, vecs = np.linalg.eigh(W)
        return (vecs * np.sqrt(np.clip(vals, 0.0, None))).T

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
        xa = np.einsum("iab,b->ia", self._Apow, st.z0[0:4]) + np.einsum("ijab,jb->ia", self._T, st.dD.T)
        if self.mode == "velocity":
            Gv = self._Vx[1:].reshape(2 * P, -1)
            hv = (xa[1:] @ self._Cd.T).reshape(-1)
            self._zP = (self._Mx[P], xa[P])  # the state at stage P, for the terminal cost
            return Gv, hv, Gv, hv
        # velocity errors at stages 0..P: vel(0) = measured, vel(i) = C_D x_D(i-1) + d_V(i-1)
        Vs = self._Vs  # (P+1, 2, 2m), precomputed: C_D Mx(i-1), zero at i = 0
        va = np.empty((P + 1, 2))
        va[0] = st.z0[4:6]
        va[1:] = xa[:P] @ self._Cd.T + st.dV.T
        # heading error: alpha(i) = alpha(0) + Ts sum_{k<i} vel_omega(k)
        As = np.zeros((P + 1, Vs.shape[2]))
        As[1:] = Ts * np.cumsum(Vs[:P, 1], axis=0)
        aa = np.empty(P + 1)
        aa[0] = st.z0[8]
        aa[1:] = st.z0[8] + Ts * np.cumsum(va[:P, 1])
        # position errors: e(i) = e(0) + sum_{k<i} (b_k vel_v(k) + a_k alpha(k))
        bx, by, ax, ay = st.bk[0][:, None], st.bk[1][:, None], st.ak[0][:, None], st.ak[1][:, None]
        Xs = np.cumsum(bx * Vs[:P, 0] + ax * As[:P], axis=0)
        Ys = np.cumsum(by * Vs[:P, 0] + ay * As[:P], axis=0)
        xe = st.z0[6] + np.cumsum(bx[:, 0] * va[:P, 0] + ax[:, 0] * aa[:P])
        ye = st.z0[7] + np.cumsum(by[:, 0] * va[:P, 0] + ay[:, 0] * aa[:P])
        Gy = np.stack([Xs, Ys, As[1:]], axis=1).reshape(3 * P, -1)
        hy = np.stack([xe, ye, aa[1:]], axis=1).reshape(-1)
        # the whole error state at stage P, for the terminal cost
        GzP = np.vstack([self._Mx[P], Vs[P], Xs[P - 1], Ys[P - 1], As[P]])
        hzP = np.concatenate([xa[P], va[P], [xe[P - 1], ye[P - 1], aa[P]]])
        self._zP = (GzP, hzP)
        return Gy, hy, Vs[1:].reshape(2 * P, -1), va[1:].reshape(-1)

    def _precompute_dynamics(self) -> None:
        """The mass-dependent part of :meth:`prediction`: powers of A_D and the move sensitivities."""
        c = self.config
        P = c.P
        Ad, Bd, Cd = self.dyn.Ad, self.dyn.Bd, self._Cd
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
        self._Vx = np.einsum("ab,ibk->iak", Cd, Mx)  # (P+1, 2, 2m): C_D x_D(i)
        Vs = np.zeros_like(self._Vx)
        Vs[1:] = self._Vx[:P]
        self._Vs = Vs

    def _set_condensed(self, st: Stages, ref: ReferencePoint) -> None:
        c = self.config
        Gy, hy, Gv, hv = self.prediction(st)
        w = self._w_y
        Fs, fs = [w[:, None] * Gy, self._w_u[:, None] * self._Hflat], [w * hy, np.zeros(2 * c.P)]
        if any(c.du_weight) or c.du_max > 0:
            delta0 = self._diff @ st.u_ref.reshape(-1, order="F")
            delta0[:2] -= self._last_u
            if any(c.du_weight):
                Fs.append(self._w_du[:, None] * self._Dflat)
                fs.append(self._w_du * delta0)
            if c.du_max > 0:
                self._values[self.p_delta0] = delta0
        if c.terminal == "lqr":
            Lf = self.terminal_factor(float(ref.v[c.P]), float(ref.alpha[c.P]))
            if Lf is not None:
                GzP, hzP = self._zP
                Fs.append(Lf @ GzP)
                fs.append(Lf @ hzP)
        F, f = np.vstack(Fs), np.concatenate(fs)
        self._values[self.p_R] = np.linalg.cholesky(F.T @ F).T
        self._values[self.p_q] = 2.0 * F.T @ f
        self._values[self.p_Gv] = Gv
        self._values[self.p_hv] = hv + st.v_ref.reshape(-1, order="F")
        self._values[self.p_uref_flat] = st.u_ref.reshape(-1, order="F")

    def _solve_qp(self) -> str:
        try:
            if self.fast_path:
                if self._compiled is None:
                    shared = getattr(self, "_shared", None)
                    if shared is None:  # the sparse form: one per controller
                        self._compiled = CompiledQP(self.problem)
                    else:  # the condensed form: compiled once per structure and process, a solver each
                        if shared.compiled is None:
                            shared.compiled = CompiledQP(self.problem)
                        self._compiled = shared.compiled.fork()
                return self._compiled.solve(self._values)
            for param, value in self._values.items():
                param.value = value
            self.problem.solve(solver=cp.CLARABEL)
        except (cp.error.SolverError, ValueError) as exc:
            return f"solver_error ({str(exc).splitlines()[0][:80]})"
        return str(self.problem.status)

    def _fallback(self, u_ref: np.ndarray) -> np.ndarray:
        """The previous plan shifted by one step (its last move repeated); at rest if there is none."""
        if self._previous is None:
            return np.clip(u_ref, -1.0, 1.0)
        seq = np.concatenate([self._previous[:, 1:], self._previous[:, -1:]], axis=1)
        self._previous = seq
        return seq

    def reset(self) -> None:
        self._previous = None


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


def _hold_matrix(m: int, P: int) -> np.ndarray:
    """(m, P) selection: stage i applies move min(i, m - 1)."""
    hold = np.zeros((m, P))
    hold[np.minimum(np.arange(P), m - 1), np.arange(P)] = 1.0
    return hold


def _at(ref: ReferencePoint, i: int) -> ReferencePoint:
    return ReferencePoint(*(np.asarray(getattr(ref, f))[i] for f in ("x", "y", "alpha", "v", "omega")))


__all__ = ["LTVMPC", "Plan", "SolverError"]
