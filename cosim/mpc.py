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
"""

from __future__ import annotations

import dataclasses
import time

import cvxpy as cp
import numpy as np

from cosim.errors import SolverError
from cosim.scenario import Mode, MPCConfig
from models.error_model import DiscreteDynamics, discrete_dynamics
from models.parameters import Parameters
from models.plant import steady_state, velocity_output_matrix
from models.trajectories import ReferencePoint, wrap_angle

OK_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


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

    def __init__(self, config: MPCConfig, params: Parameters, mode: Mode = "tracking"):
        config.validate()
        self.config = config
        self.params = params
        self.mode = mode
        self._model_mass: float | None = None
        self._previous: np.ndarray | None = None  # last planned duties (2, P)
        self._build()
        self.set_mass(params.m_h0)

    # -- problem -------------------------------------------------------------
    def _build(self) -> None:
        c = self.config
        P, m = c.P, c.m
        self.n_z = 9 if self.mode == "tracking" else 4
        nz = self.n_z
        Z = cp.Variable((nz, P + 1), name="Z")
        U = cp.Variable((2, m), name="u_tilde")
        S = cp.Variable((2, P), nonneg=True, name="slack")
        hold = np.zeros((m, P))
        for i in range(P):
            hold[min(i, m - 1), i] = 1.0
        Uh = U @ hold  # (2, P): u~ held after m

        self.p_z0 = cp.Parameter(nz, name="z0")
        self.p_Ad = cp.Parameter((4, 4), name="A_D")
        self.p_Bd = cp.Parameter((4, 2), name="B_D")
        self.p_dD = cp.Parameter((4, P), name="d_D")
        self.p_uref = cp.Parameter((2, P), name="u_ref")
        self.p_vref = cp.Parameter((2, P), name="y_ref")  # (v_r, omega_r) at stages 1..P
        Cd = self._Cd = self._output_matrix()
        cons = [Z[:, 0] == self.p_z0]
        cons.append(Z[0:4, 1:] == self.p_Ad @ Z[0:4, :P] + self.p_Bd @ Uh + self.p_dD)
        if self.mode == "tracking":
            self.p_dV = cp.Parameter((2, P), name="d_V")
            self.p_ak = cp.Parameter((2, P), name="A_K")  # -v_r sin(a_r) Ts, v_r cos(a_r) Ts
            self.p_bk = cp.Parameter((2, P), name="B_K")  # cos(a_r) Ts, sin(a_r) Ts
            cons.append(Z[4:6, 1:] == Cd @ Z[0:4, :P] + self.p_dV)
            cons += [
                Z[6, 1:] == Z[6, :P] + cp.multiply(self.p_bk[0], Z[4, :P]) + cp.multiply(self.p_ak[0], Z[8, :P]),
                Z[7, 1:] == Z[7, :P] + cp.multiply(self.p_bk[1], Z[4, :P]) + cp.multiply(self.p_ak[1], Z[8, :P]),
                Z[8, 1:] == Z[8, :P] + c.Ts * Z[5, :P],
            ]
            Y = Z[6:9, 1:]
            V = Z[4:6, 1:]
            w = np.sqrt(np.asarray(c.W[:3] if len(c.W) == 3 else (*c.W, c.W[-1])))
        else:
            V = Cd @ Z[0:4, 1:]
            Y = V
            w = np.sqrt(np.asarray(c.W[:2]))
        # soft speed bounds on the predicted (v, omega) = ref + error
        vmax = np.array([[c.v_max], [c.omega_max]])
        cons += [V + self.p_vref <= vmax + S, V + self.p_vref >= -vmax - S]
        cons += [Uh + self.p_uref <= c.u_max, Uh + self.p_uref >= -c.u_max]
        sqrtL = np.sqrt(np.asarray(c.L))
        cost = (
            cp.sum_squares(np.diag(w) @ Y)
            + cp.sum_squares(np.diag(sqrtL) @ Uh)
            + c.slack_weight * (cp.sum_squares(S) + cp.sum(S))
        )
        self.problem = cp.Problem(cp.Minimize(cost), cons)
        assert self.problem.is_dcp(dpp=True), "MPC problem must be DPP so that solves never re-canonicalise"
        self._U, self._S, self._hold = U, S, hold

    def _output_matrix(self) -> np.ndarray:
        return velocity_output_matrix(self.params)

    def set_mass(self, m_h: float) -> None:
        """Relinearise the dynamic model at herbicide mass ``m_h`` [kg] (the tank drains)."""
        m_h = max(float(m_h), 0.0)
        if self._model_mass is not None and abs(m_h - self._model_mass) < 1e-3:
            return
        self._model_mass = m_h
        self.dyn: DiscreteDynamics = discrete_dynamics(self.params, self.config.Ts, m_h)
        self.p_Ad.value = self.dyn.Ad
        self.p_Bd.value = self.dyn.Bd
        # The equilibrium is linear in (v_r, omega_r): precompute its two columns.
        cols = [steady_state(self.params, *e, m_h) for e in ((1.0, 0.0), (0.0, 1.0))]
        self._x_of_ref = np.column_stack([c[0] for c in cols])  # (4, 2)
        self._u_of_ref = np.column_stack([c[1] for c in cols])  # (2, 2)

    # -- references ------------------------------------------------------------
    def steady_states(self, v_r: np.ndarray, omega_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x_D,ref (4, n) and u_D,ref (2, n) for arrays of (v_r, omega_r)."""
        r = np.vstack([np.asarray(v_r, float), np.asarray(omega_r, float)])
        return self._x_of_ref @ r, self._u_of_ref @ r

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
        x_ref, u_ref = self.steady_states(ref.v, ref.omega)  # (4, P+1), (2, P+1)
        Ad, Bd = self.dyn.Ad, self.dyn.Bd
        self.p_z0.value = self.error_state(meas, _at(ref, 0), x_ref[:, 0])
        self.p_dD.value = Ad @ x_ref[:, :P] + Bd @ u_ref[:, :P] - x_ref[:, 1:]
        self.p_uref.value = u_ref[:, :P]
        self.p_vref.value = np.vstack([ref.v[1:], ref.omega[1:]])
        if self.mode == "tracking":
            self.p_dV.value = np.vstack([ref.v[:P] - ref.v[1:], ref.omega[:P] - ref.omega[1:]])
            a, v = ref.alpha[:P], ref.v[:P]
            self.p_ak.value = np.vstack([-v * np.sin(a) * c.Ts, v * np.cos(a) * c.Ts])
            self.p_bk.value = np.vstack([np.cos(a) * c.Ts, np.sin(a) * c.Ts])
        status = self._solve_qp()
        ok = status in OK_STATUSES
        if ok:
            seq = self._U.value @ self._hold + u_ref[:, :P]
            self._previous = seq
            slack = float(np.max(self._S.value))
        else:
            seq = self._fallback(u_ref[:, :P])
            status = f"{status}: applied previous plan shifted"
            slack = float("nan")
        u = np.clip(seq[:, 0], -1.0, 1.0)
        return Plan(u, seq, status, time.perf_counter() - t0, slack, ok)

    def _solve_qp(self) -> str:
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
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


def _at(ref: ReferencePoint, i: int) -> ReferencePoint:
    return ReferencePoint(*(np.asarray(getattr(ref, f))[i] for f in ("x", "y", "alpha", "v", "omega")))


__all__ = ["LTVMPC", "Plan", "SolverError"]
