"""The paper's linear time-varying MPC (eq. 27) written in cvxpy, solved by Clarabel.

Per stage i = 0..P-1 of the horizon, along the reference at t_k + i Ts:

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

The states are eliminated (:mod:`.condensing`): only the m moves (whitened,
w = R u: :mod:`.problem`) and the slacks remain, 30 canonical variables and
80 rows instead of 130 variables, so Clarabel is 2-3x faster than on the
stage-by-stage form (``tests/cosim/control/mpc_sparse.py``, which a test holds equal). The
problem is built once per structure with ``cp.Parameter``s and is DPP, so a
solve only maps new parameter values into the cached canonical form, through
:class:`cosim.control.qp.CompiledQP`, which calls Clarabel directly
(``fast_path=False`` uses ``problem.solve``; a test holds the two equal to
1e-6). ``python benchmarks/peers.py`` measures the result.
"""

from __future__ import annotations

import time

import cvxpy as cp
import numpy as np

from sprayer_cosim.cosim.config.settings import Mode
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc.condensing import Condenser
from sprayer_cosim.cosim.control.mpc.horizon import Stages
from sprayer_cosim.cosim.control.mpc.problem import OK_STATUSES, error_size, output_weights, shared_problem
from sprayer_cosim.cosim.control.mpc.terminal import TerminalCost
from sprayer_cosim.cosim.control.protocol import ControllerBase, Plan
from sprayer_cosim.cosim.control.qp import SETTINGS, CompiledQP
from sprayer_cosim.models.error_model import DiscreteDynamics, discrete_dynamics
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import mass_moved, steady_state_maps, velocity_output_matrix
from sprayer_cosim.models.trajectories import ReferencePoint, wrap_scalar


class LTVMPC(ControllerBase):
    """The paper's MPC over the augmented error model (``tracking``) or the 4-state model (``velocity``).

    Parameters
    ----------
    config : MPCConfig
        Horizons, sample time, weights and bounds.
    params : Parameters
        Plant parameters used for the prediction model.
    mode : {"tracking", "velocity"}
    fast_path : bool
        Solve through :class:`~cosim.control.qp.CompiledQP` (the default), else through ``problem.solve``.
    """

    name = "LTVMPC"

    def __init__(self, config: MPCConfig, params: Parameters, mode: Mode = "tracking", fast_path: bool = True):
        config.validate()
        self.config = config
        self.params = params
        self.mode = mode
        self.fast_path = fast_path
        self._model_mass: float | None = None
        self._previous: np.ndarray | None = None  # last planned duties (2, P)
        self.solver: CompiledQP | None = None  # its own Clarabel solver over the shared compiled problem
        self._values: dict[cp.Parameter, np.ndarray] = {}  # parameter values of the next solve
        self._last_u = np.zeros(2)  # the duty applied last (the robot starts at rest)
        self._failures_in_row = 0
        self.stopped = False  # latched by a safe stop: the robot stays stopped for the rest of the run
        self.last_stages: Stages | None = None  # the stages of the last solve
        self.n_z = error_size(mode)
        self._Cd = velocity_output_matrix(params)
        self.terminal = TerminalCost(config, mode, self._Cd)
        self._build()
        self.set_mass(params.m_h0)

    # -- the problem (a subclass may pose another form of it: tests/cosim/control/mpc_sparse.py) ---------------------
    def _build(self) -> None:
        """The condensed problem of this structure (shared per process: :func:`.problem.shared_problem`)."""
        self.condenser = Condenser(self.config, self.mode, self._Cd)
        self.hold = self.condenser.hold
        self.qp = shared_problem(self.config, self.mode)
        self.problem = self.qp.problem

    def _set_model(self, dyn: DiscreteDynamics) -> None:
        self.condenser.set_dynamics(dyn, self._ss)

    def _pose(self, stages: Stages, ref: ReferencePoint) -> None:
        """Set the problem's parameter values for ``stages`` along ``ref`` (on the fast path, straight into the
        solver's parameter vector)."""
        out = None
        if self.fast_path:
            if self.solver is None:
                self.solver = self._new_solver()
            out = self.solver.parameter_views()
        self._values = self.condenser.values(stages, ref, self._last_u, self.terminal, self.qp, out)

    def _moves(self) -> np.ndarray:
        """The solved moves u~ (2, m)."""
        return self.condenser.Rinv.dot(self._value(self.qp.w)).reshape(self.config.m, 2).T

    def _slack(self) -> float:
        return float(self._value(self.qp.S).max())

    def _new_solver(self) -> CompiledQP:
        return self.qp.solver().with_backend(self.config.solver)

    @property
    def parameter_values(self) -> dict[cp.Parameter, np.ndarray]:
        """The problem's parameter values of the last solve."""
        return self._values

    def output_weights(self) -> np.ndarray:
        return output_weights(self.config, self.mode)

    def set_mass(self, m_h: float) -> None:
        """Relinearise the dynamic model at herbicide mass ``m_h`` [kg] (the tank drains)."""
        m_h = max(float(m_h), 0.0)
        if not mass_moved(self._model_mass, m_h):
            return
        self._model_mass = m_h
        self.dyn: DiscreteDynamics = discrete_dynamics(self.params, self.config.Ts, m_h)
        self._ss = steady_state_maps(self.params, m_h)  # the equilibrium, linear in (v_r, omega_r) and (F_d, T_d)
        self._set_model(self.dyn)
        self.terminal.set_dynamics(self.dyn)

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
        z = np.array(self._measured(meas, float(ref0.x), float(ref0.y), float(ref0.alpha)))
        z[:4] -= x_ref0
        if self.mode == "tracking":
            z[4:6] -= (float(ref0.v), float(ref0.omega))
        return z

    def _measured(self, meas: dict[str, float], x0: float, y0: float, alpha0: float) -> list[float]:
        """The measured state of :meth:`.horizon.Horizon.stages`: the currents and shaft speeds (and v, omega and
        the pose errors from the reference's pose now, x0, y0, alpha0)."""
        y = [meas["i_L"], meas["i_R"], meas["omega_L"], meas["omega_R"]]
        if self.mode == "tracking":
            y += (meas["v"], meas["omega"], meas["x"] - x0, meas["y"] - y0, wrap_scalar(meas["alpha"] - alpha0))
        return y

    def stages(self, ref: ReferencePoint, meas: dict[str, float] | None = None, z0: np.ndarray | None = None):
        """The per-stage data of a solve along ``ref`` (i = 0..P), and the steady-state duties (2, P).

        The error state is from the measured outputs ``meas`` (and an
        estimator's disturbance ``d_F``, ``d_T`` in them), or ``z0`` as given.
        """
        stages = self._stages(ref, meas, z0)
        return stages, stages.u_ref

    def _stages(self, ref: ReferencePoint, meas: dict[str, float] | None, z0: np.ndarray | None) -> Stages:
        meas = meas or {}
        d = (meas.get("d_F", 0.0), meas.get("d_T", 0.0))  # an estimator's disturbance, if any
        if z0 is None:
            y = self._measured(meas, float(ref.x[0]), float(ref.y[0]), float(ref.alpha[0]))
        else:
            y = self.condenser.measured(z0, float(ref.v[0]), float(ref.omega[0]), d)
        return self.condenser.stages(ref.v, ref.omega, ref.alpha, y, d)

    def condense(self, stages: Stages, ref: ReferencePoint) -> tuple[np.ndarray, np.ndarray]:
        """The moves' cost ||R u||^2 + q'u of the QP for ``stages`` along ``ref``: (R, q)."""
        self._pose(stages, ref)
        return self.condenser.R, self.condenser.q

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
        if self.stopped:
            return self._stop_plan(t0, "safe stop (held)", held=True)
        self.set_mass(meas.get("m_h", self.params.m_h0))
        stages = self.last_stages = self._stages(ref, meas, None)
        self._pose(stages, ref)
        status = self._solve_qp()
        ok = status in OK_STATUSES
        self._failures_in_row = 0 if ok else self._failures_in_row + 1
        if not ok and c.safe_stop_after and self._failures_in_row >= c.safe_stop_after:
            self.stopped = True
            return self._stop_plan(t0, f"{status}: safe stop after {self._failures_in_row} failed solves in a row")
        if ok:
            seq = self.condenser.moves_to_duties(self._moves(), stages)
            self._previous = seq
            slack = self._slack()
        else:
            seq = self._fallback(stages.u_ref)
            status = f"{status}: applied previous plan shifted"
            slack = float("nan")
        u = np.minimum(np.maximum(seq[:, 0], -1.0), 1.0)
        self._last_u = u
        return Plan(u, seq, status, time.perf_counter() - t0, slack, ok)

    def solve_late(self, meas: dict[str, float], now: dict[str, float], ref: ReferencePoint) -> Plan:
        """:meth:`solve` under a one-step-late exchange, as SprayerMPC.fmu (whose reads change no state): the duties
        from ``meas``, the memory it keeps (last duty, model mass, fallback plan, failures) from ``now``."""
        if now is meas:
            return self.solve(meas, ref)
        kept = (self._model_mass, self._previous, self._last_u, self._failures_in_row, self.stopped)
        plan = self.solve(meas, ref)
        mass, self._previous, self._last_u, self._failures_in_row, self.stopped = kept
        if mass != self._model_mass:
            self._model_mass = None  # relinearise at the remembered mass
            self.set_mass(mass)
        self.solve(now, ref)
        return plan

    def terminal_weight(self, v_r: float, alpha_r: float, omega_r: float = 0.0) -> np.ndarray | None:
        """The LQR cost-to-go beyond the horizon (:meth:`.terminal.TerminalCost.weight`)."""
        return self.terminal.weight(v_r, alpha_r, omega_r)

    def terminal_factor(self, v_r: float, alpha_r: float, omega_r: float = 0.0) -> np.ndarray | None:
        """A factor L_f of the terminal weight, L_f' L_f = W (:meth:`.terminal.TerminalCost.factor`)."""
        return self.terminal.factor(v_r, alpha_r, omega_r)

    def _solve_qp(self) -> str:
        try:
            if self.fast_path:
                if self.solver is None:
                    self.solver = self._new_solver()
                return self.solver.solve(self._values, assign=False)
            for param, value in self._values.items():
                param.value = value
            if self.config.solver == "daqp":
                self.problem.solve(solver=cp.DAQP)
            else:
                self.problem.solve(solver=cp.CLARABEL, **SETTINGS)
        except (cp.error.SolverError, ValueError) as exc:
            return f"solver_error ({str(exc).splitlines()[0][:80]})"
        return str(self.problem.status)

    def _stop_plan(self, t0: float, status: str, held: bool = False) -> Plan:
        """Duties 0 from now on; the master brakes the robot to rest (:mod:`cosim.control.brake`)."""
        seq = np.zeros((2, self.config.P))
        self._last_u = seq[:, 0]
        return Plan(seq[:, 0], seq, status, time.perf_counter() - t0, float("nan"), ok=False, safe_stop=True, held=held)

    def _value(self, var: cp.Variable) -> np.ndarray:
        return var.value if self.solver is None else self.solver.value(var)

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
