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
  only the m moves (whitened: w = R u, see :func:`_condensed_problem`) and
  the slacks remain; 30 canonical variables and 80 rows instead of 130
  variables, so Clarabel is 2-3x faster. A test holds the two together.

By default the problem is re-solved through :class:`cosim.qp.CompiledQP`,
which maps the parameter values into cvxpy's canonical data and calls
Clarabel directly (``fast_path=False`` uses ``problem.solve``; a test holds
the two equal to 1e-6). ``python benchmarks/peers.py`` measures the result.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from typing import Literal

import cvxpy as cp
import numpy as np
from scipy.linalg.lapack import dpotrf, dtrtri

from sprayer_cosim.cosim import mpc_sparse
from sprayer_cosim.cosim.errors import SolverError
from sprayer_cosim.cosim.qp import SETTINGS, CompiledQP
from sprayer_cosim.cosim.scenario import Mode, MPCConfig
from sprayer_cosim.models.error_model import DiscreteDynamics, augmented, discrete_dynamics
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import mass_moved, steady_state_maps, velocity_output_matrix
from sprayer_cosim.models.trajectories import ReferencePoint, wrap_scalar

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
    corridor = (c.corridor, c.corridor_weight) if mode == "tracking" and c.corridor > 0 else None
    return (mode, c.P, c.m, c.v_max, c.omega_max, c.u_max, c.slack_weight, c.du_max, c.du_bound, corridor, c.i_max)


_CACHE = threading.local()  # per thread: a compiled problem's parameter values are set, then solved


def _structure_cache() -> dict:
    if not hasattr(_CACHE, "problems"):
        _CACHE.problems = {}
    return _CACHE.problems


@dataclasses.dataclass
class _SharedProblem:
    """One condensed problem (variables, parameters, cvxpy problem) and, once solved, its compiled form."""

    problem: cp.Problem
    w: cp.Variable
    S: cp.Variable
    p_qw: cp.Parameter
    p_Rinv: cp.Parameter
    p_Gw: cp.Parameter
    p_hv: cp.Parameter
    p_ulo: cp.Parameter
    p_uhi: cp.Parameter
    p_Dw: cp.Parameter | None
    p_delta0: cp.Parameter | None
    p_Gn: cp.Parameter | None = None
    p_hn: cp.Parameter | None = None
    p_Gi: cp.Parameter | None = None
    p_hi: cp.Parameter | None = None
    compiled: CompiledQP | None = None


def _condensed_problem(c: MPCConfig, mode: Mode = "tracking") -> _SharedProblem:
    """Eq. 27 over the whitened moves w = R u (R' R the Hessian of the moves), so the Hessian is constant.

    The moves u = R^-1 w. In w the tracking cost ||R u||^2 + q'u is
    ||w||^2 + (R^-T q)'w: cvxpy then needs no auxiliary variable for the
    quadratic term (it would add one per move and as many equality rows),
    and the Hessian is the identity. The duty bounds |u~(i) + u_ref(i)| <=
    u_max of the stages that hold the last move are one bound on that move,
    the tightest (``u_lo``, ``u_hi``): the same feasible set in fewer rows.
    """
    P, m = c.P, c.m
    w = cp.Variable(2 * m, name="w")  # R u~, u~ = [u~(0); u~(1); ...], each (u_L, u_R)
    S = cp.Variable(2 * P, name="slack")  # per stage (v, omega), >= 0 by a constraint
    p_qw = cp.Parameter(2 * m, name="q_w")
    p_Rinv = cp.Parameter((2 * m, 2 * m), name="R_inv")
    p_Gw = cp.Parameter((2 * P, 2 * m), name="G_w")  # G_v R^-1
    p_hv = cp.Parameter(2 * P, name="h_v")  # V at u = 0, plus the reference speeds
    p_ulo = cp.Parameter(2 * m, name="u_lo")
    p_uhi = cp.Parameter(2 * m, name="u_hi")
    V = p_Gw @ w + p_hv
    u = p_Rinv @ w
    vmax = np.tile([c.v_max, c.omega_max], P)
    cons = [S >= 0, V <= vmax + S, V >= -vmax - S, u <= p_uhi, u >= p_ulo]
    cost = cp.sum_squares(w) + p_qw @ w + c.slack_weight * (cp.sum_squares(S) + cp.sum(S))
    # duty increments: delta = D u + delta0 (delta0: the increments of u_ref, the first from the last duty)
    p_Dw = p_delta0 = None
    if c.du_max > 0:
        p_Dw = cp.Parameter((2 * P, 2 * m), name="D_w")  # D R^-1
        p_delta0 = cp.Parameter(2 * P, name="delta0")
        dU = p_Dw @ w + p_delta0
        if c.du_bound == "soft":
            S_du = cp.Variable(2 * P, name="slack_du")
            cons += [S_du >= 0, dU <= c.du_max + S_du, dU >= -c.du_max - S_du]
            cost = cost + c.slack_weight * (cp.sum_squares(S_du) + cp.sum(S_du))
        else:
            cons += [dU <= c.du_max, dU >= -c.du_max]
    p_Gn = p_hn = None
    if c.corridor > 0 and mode == "tracking":  # |lateral error(i)| <= corridor + slack, i = 1..P
        p_Gn = cp.Parameter((P, 2 * m), name="G_n")  # the lateral errors' map of w
        p_hn = cp.Parameter(P, name="h_n")
        S_n = cp.Variable(P, name="slack_lateral")
        lateral = p_Gn @ w + p_hn
        cons += [S_n >= 0, lateral <= c.corridor + S_n, lateral >= -c.corridor - S_n]
        cost = cost + c.corridor_weight * (cp.sum_squares(S_n) + cp.sum(S_n))
    p_Gi = p_hi = None
    if c.i_max > 0:  # |i_L(i)|, |i_R(i)| <= i_max + slack, i = 1..P: the motor currents, states of the model
        p_Gi = cp.Parameter((2 * P, 2 * m), name="G_i")  # the currents' map of w
        p_hi = cp.Parameter(2 * P, name="h_i")  # the currents at w = 0
        S_i = cp.Variable(2 * P, name="slack_i")
        current = p_Gi @ w + p_hi
        cons += [S_i >= 0, current <= c.i_max + S_i, current >= -c.i_max - S_i]
        cost = cost + c.slack_weight * (cp.sum_squares(S_i) + cp.sum(S_i))
    problem = cp.Problem(cp.Minimize(cost), cons)
    assert problem.is_dcp(dpp=True), "MPC problem must be DPP so that solves never re-canonicalise"
    return _SharedProblem(problem, w, S, p_qw, p_Rinv, p_Gw, p_hv, p_ulo, p_uhi, p_Dw, p_delta0, p_Gn, p_hn, p_Gi, p_hi)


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
    ok: bool = True  # False when the solve failed and a fallback was applied, or the robot is stopped
    safe_stop: bool = False  # True once the controller has stopped the robot (mpc.safe_stop_after failures)
    held: bool = False  # True when stopped at an earlier step: no solve was tried (not a failure)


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
        self._failures_in_row = 0
        self.stopped = False  # latched by a safe stop: the robot stays stopped for the rest of the run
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
        Y = G_y u + h_y and V = G_v u + h_v (built by :meth:`prediction`), the
        cost of eq. 27 is ||F u + f||^2 = ||R u||^2 + q'u + const with R the
        Cholesky factor of F'F; the bounds are those of the sparse form. The
        QP is posed in w = R u (:func:`_condensed_problem`).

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
        F_u = self._w_u[:, None] * self._Hflat
        self._F_du = self._w_du[:, None] * self._Dflat
        self._H_const = F_u.T @ F_u + self._F_du.T @ self._F_du
        cache = _structure_cache()
        key = structure_key(c, self.mode)
        if key not in cache:
            cache[key] = _condensed_problem(c, self.mode)
        shared = cache[key]
        self._shared = shared
        self.problem, self._S = shared.problem, shared.S
        self.R = self.q = None  # the moves' cost ||R u||^2 + q'u of the last solve (set by _set_condensed)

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
        ss = steady_state_maps(self.params, m_h)  # the equilibrium, linear in (v_r, omega_r) and (F_d, T_d)
        self._ss = ss
        Ad, Bd = self.dyn.Ad, self.dyn.Bd
        self._drift_of_ref = Ad @ ss.x_of_ref + Bd @ ss.u_of_ref  # x_ref(i+1) is subtracted per stage
        self._drift_of_d = Ad @ ss.x_of_d + Bd @ ss.u_of_d + self.dyn.Ed - ss.x_of_d
        self._terminal_cache.clear()

    # -- references ------------------------------------------------------------
    def steady_states(self, v_r: np.ndarray, omega_r: np.ndarray, d: np.ndarray | None = None):
        """x_D,ref (4, n) and u_D,ref (2, n) for arrays of (v_r, omega_r), under the disturbance d = (F_d, T_d).

        With an estimated disturbance this is the offset-free target: the duties
        that hold the reference speeds against the load.
        """
        return self._steady(np.stack([np.asarray(v_r, float), np.asarray(omega_r, float)]), d)

    def _steady(self, r: np.ndarray, d: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`steady_states` of r = (v_r, omega_r) stacked, (2, n)."""
        ss = self._ss
        x, u = ss.x_of_ref @ r, ss.u_of_ref @ r
        if d is not None and d.any():
            x = x + (ss.x_of_d @ d)[:, None]
            u = u + (ss.u_of_d @ d)[:, None]
        return x, u

    def error_state(self, meas: dict[str, float], ref0: ReferencePoint, x_ref0: np.ndarray) -> np.ndarray:
        """Z(0) from the measured outputs and the reference at the current time."""
        x_D = np.array([meas["i_L"], meas["i_R"], meas["omega_L"], meas["omega_R"]])
        if self.mode == "velocity":
            return x_D - x_ref0
        z = np.empty(9)
        z[:4] = x_D - x_ref0
        z[4:] = (
            meas["v"] - float(ref0.v),
            meas["omega"] - float(ref0.omega),
            meas["x"] - float(ref0.x),
            meas["y"] - float(ref0.y),
            wrap_scalar(meas["alpha"] - float(ref0.alpha)),
        )
        return z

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
        P, Ts = c.P, c.Ts
        if self.stopped:
            return self._stop_plan(t0, "safe stop (held)", held=True)
        self.set_mass(meas.get("m_h", self.params.m_h0))
        d = np.array([meas.get("d_F", 0.0), meas.get("d_T", 0.0)])  # an estimator's disturbance, if any
        r = np.empty((2, P + 1))  # (v_r, omega_r) over the horizon
        r[0], r[1] = ref.v, ref.omega
        x_ref, u_ref = self._steady(r, d)  # (4, P+1), (2, P+1)
        # the drift of the moving steady state, A_D x_ref(i) + B_D u_ref(i) + E_D d - x_ref(i+1), as maps of r
        dD = self._drift_of_ref @ r[:, :P] - self._ss.x_of_ref @ r[:, 1:]
        if d.any():
            dD += (self._drift_of_d @ d)[:, None]
        alpha = np.asarray(ref.alpha, float)[:P]
        ca, sa = np.cos(alpha), np.sin(alpha)
        vTs = r[0, :P] * Ts
        stages = Stages(
            z0=self.error_state(meas, ReferencePoint(ref.x[0], ref.y[0], ref.alpha[0], r[0, 0], r[1, 0]), x_ref[:, 0]),
            dD=dD,
            dV=r[:, :P] - r[:, 1:],
            ak=np.stack([-vTs * sa, vTs * ca]),
            bk=np.stack([ca * Ts, sa * Ts]),
            u_ref=u_ref[:, :P],
            v_ref=r[:, 1:],
            i_ref=x_ref[0:2, 1:],
        )
        self._last_stages = stages
        if self.formulation == "condensed":
            self._set_condensed(stages, ref)
        else:
            mpc_sparse.set_values(self, stages)
        status = self._solve_qp()
        ok = status in OK_STATUSES
        self._failures_in_row = 0 if ok else self._failures_in_row + 1
        if not ok and c.safe_stop_after and self._failures_in_row >= c.safe_stop_after:
            self.stopped = True
            return self._stop_plan(t0, f"{status}: safe stop after {self._failures_in_row} failed solves in a row")
        if ok:
            if self.formulation == "condensed":
                U = (self._Rinv @ self._value(self._shared.w)).reshape(2, c.m, order="F")
            else:
                U = self._value(self._U)
            seq = U @ self._hold + u_ref[:, :P]
            self._previous = seq
            slack = float(np.max(self._value(self._S)))
        else:
            seq = self._fallback(u_ref[:, :P])
            status = f"{status}: applied previous plan shifted"
            slack = float("nan")
        u = np.clip(seq[:, 0], -1.0, 1.0)
        self._last_u = u
        return Plan(u, seq, status, time.perf_counter() - t0, slack, ok)

    def terminal_weight(self, v_r: float, alpha_r: float, omega_r: float = 0.0) -> np.ndarray | None:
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

    def _tail_model(self, v_r: float, omega_r: float):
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
        if not periodic and key in self._terminal_cache:
            return self._terminal_cache[key]
        A, B, S, R, Q, n = self._tail_model(v_r, omega_r)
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
            self._terminal_cache[key] = W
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

    def terminal_factor(self, v_r: float, alpha_r: float, omega_r: float = 0.0) -> np.ndarray | None:
        """A matrix L_f with L_f' L_f = the terminal weight (an eigen-factor: the weight may be singular).

        The weight is T' W0 T with T the rotation of the position errors into
        the reference's frame (:meth:`terminal_weight`), so its factor is W0's
        factor times T; with W_x = W_y, W0 and its eigen-decomposition are
        computed once per (v_r, omega_r).
        """
        key = ("factor", *self._tail_key(v_r, alpha_r, omega_r))
        L0 = self._terminal_cache.get(key)
        if L0 is None:
            W0 = self._tail_weight(v_r, alpha_r, omega_r)
            if W0 is None:
                return None
            vals, vecs = np.linalg.eigh(W0)
            L0 = (vecs * np.sqrt(np.clip(vals, 0.0, None))).T
            if not self._periodic(omega_r):
                self._terminal_cache[key] = L0
        return L0 if self.mode == "velocity" else L0 @ self._frame_rotation(alpha_r)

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

    def _set_condensed(self, st: Stages, ref: ReferencePoint) -> None:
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
            delta0[:2] -= self._last_u
            if any(c.du_weight):
                g += self._F_du.T @ (self._w_du * delta0)
        if c.terminal == "lqr":
            Lf = self.terminal_factor(float(ref.v[P]), float(ref.alpha[P]), float(ref.omega[P]))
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
        self.R, self.q = R, 2.0 * g
        self._Rinv = Rinv
        # the duty bounds per move: the held last move takes the tightest of its stages'
        hi = np.empty((2, m))
        lo = np.empty((2, m))
        hi[:, : m - 1] = st.u_ref[:, : m - 1]
        lo[:, : m - 1] = st.u_ref[:, : m - 1]
        hi[:, m - 1] = st.u_ref[:, m - 1 :].max(axis=1)
        lo[:, m - 1] = st.u_ref[:, m - 1 :].min(axis=1)
        v = self._values
        v[self._shared.p_qw] = Rinv.T @ self.q
        v[self._shared.p_Rinv] = Rinv
        v[self._shared.p_Gw] = Gv @ Rinv
        v[self._shared.p_hv] = hv + st.v_ref.reshape(-1, order="F")
        v[self._shared.p_uhi] = c.u_max - hi.reshape(-1, order="F")
        v[self._shared.p_ulo] = -c.u_max - lo.reshape(-1, order="F")
        if c.du_max > 0:
            v[self._shared.p_Dw] = self._Dflat @ Rinv
            v[self._shared.p_delta0] = held_increments(delta0, m, c.du_max)
        if self._shared.p_Gn is not None:  # the lateral errors: across the reference's heading at each stage
            a = np.asarray(ref.alpha, float)[1 : P + 1]
            sn, cs = -np.sin(a), np.cos(a)
            G3 = Gy.reshape(P, 3, -1)
            h3 = hy.reshape(P, 3)
            v[self._shared.p_Gn] = (sn[:, None] * G3[:, 0] + cs[:, None] * G3[:, 1]) @ Rinv
            v[self._shared.p_hn] = sn * h3[:, 0] + cs * h3[:, 1]
        if self._shared.p_Gi is not None:  # the currents at stages 1..P: the steady state's plus the error's
            v[self._shared.p_Gi] = self._Mx[1:, 0:2].reshape(2 * P, -1) @ Rinv
            v[self._shared.p_hi] = (st.i_ref.T + self._xa[1:, 0:2]).reshape(-1)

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
                return self._compiled.solve(self._values, assign=False)
            for param, value in self._values.items():
                param.value = value
            self.problem.solve(solver=cp.CLARABEL, **SETTINGS)
        except (cp.error.SolverError, ValueError) as exc:
            return f"solver_error ({str(exc).splitlines()[0][:80]})"
        return str(self.problem.status)

    def _stop_plan(self, t0: float, status: str, held: bool = False) -> Plan:
        """Duties 0 from now on; the master brakes the robot to rest (:mod:`cosim.brake`)."""
        seq = np.zeros((2, self.config.P))
        self._last_u = seq[:, 0]
        return Plan(seq[:, 0], seq, status, time.perf_counter() - t0, float("nan"), ok=False, safe_stop=True, held=held)

    def _value(self, var: cp.Variable) -> np.ndarray:
        return var.value if self._compiled is None else self._compiled.value(var)

    def _fallback(self, u_ref: np.ndarray) -> np.ndarray:
        """The previous plan shifted by one step (its last move repeated); without one, the steady state.

        Either way the move from the duty applied last is held within
        ``mpc.du_max`` (where it is set): from rest, the fallback ramps toward
        the steady state as the QP would, never steps to it.
        """
        if self._previous is None:
            seq = np.clip(u_ref, -1.0, 1.0)
        else:
            seq = np.concatenate([self._previous[:, 1:], self._previous[:, -1:]], axis=1)
            self._previous = seq
        du_max = self.config.du_max
        if du_max > 0:
            seq = seq.copy()
            seq[:, 0] = self._last_u + np.clip(seq[:, 0] - self._last_u, -du_max, du_max)
        return seq

    def reset(self) -> None:
        self._previous = None
        self._failures_in_row = 0
        self.stopped = False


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


def dare_doubling(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, S: np.ndarray, tol: float = 1e-13, iterations: int = 80
) -> np.ndarray | None:
    """The stabilising solution of P = Q + A'PA - (A'PB + S)(R + B'PB)^-1 (B'PA + S'), by structure-preserving
    doubling (fmu/c/mpc/mpc.c's ``dare``), or None where it does not converge.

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


def _hold_matrix(m: int, P: int) -> np.ndarray:
    """(m, P) selection: stage i applies move min(i, m - 1)."""
    hold = np.zeros((m, P))
    hold[np.minimum(np.arange(P), m - 1), np.arange(P)] = 1.0
    return hold


__all__ = ["LTVMPC", "Plan", "SolverError"]
