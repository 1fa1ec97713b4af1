"""The same robot under the MPC tools users would otherwise pick: do-mpc and python-control.

Both are drop-ins for :class:`~cosim.control.mpc.LTVMPC` (``solve(meas, ref) -> Plan``)
and drive the same FMU through the same master loop, so
``benchmarks/peers.py`` compares like with like. The problem is ours in
their words:

- horizon P steps of Ts, duty bounds |u| <= u_max (hard), |v|, |omega| <=
  1.2 (soft in do-mpc, with our slack weight; python-control has no soft
  constraints, so there they are hard);
- cost sum_{i=1..P} ||W^1/2 pose error(i)||^2 + ||L^1/2 (u(i-1) - u_ref(i-1))||^2
  (velocity mode: the (v, omega) errors instead of the pose).

The differences are stated, not hidden: do-mpc's MPC is **nonlinear** (the
8-state plant of ``models.plant.rhs`` written in CasADi, orthogonal
collocation, IPOPT) and moves every step (no control horizon m);
python-control's ``OptimalControlProblem`` works on the paper's augmented
linear model frozen at the current reference point (LTI over the horizon,
not LTV), solved by SciPy's SLSQP.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
import warnings

import numpy as np

from sprayer_cosim.cosim.config.settings import Mode
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc.problem import output_weights
from sprayer_cosim.cosim.control.protocol import ControllerBase, Plan
from sprayer_cosim.models.error_model import augmented, discrete_dynamics
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import mass_moved, steady_state_maps
from sprayer_cosim.models.trajectories import ReferencePoint, wrap_angle

STATE_NAMES = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha")


class DoMPC(ControllerBase):
    """do-mpc's nonlinear MPC of the robot (CasADi + IPOPT)."""

    name = "do-mpc"

    def __init__(self, config: MPCConfig, params: Parameters, mode: Mode = "tracking"):
        with warnings.catch_warnings():  # do-mpc warns about its optional features at import
            warnings.simplefilter("ignore")
            import do_mpc
        import casadi as ca

        config.validate()
        self.config, self.params, self.mode = config, params, mode
        p = params
        model = do_mpc.model.Model("continuous")
        x = {n: model.set_variable("_x", n) for n in STATE_NAMES}
        u_L, u_R = model.set_variable("_u", "u_L"), model.set_variable("_u", "u_R")
        tvp = {n: model.set_variable("_tvp", n) for n in ("m_h", "x_r", "y_r", "a_r", "v_r", "w_r", "uL_r", "uR_r")}
        # eqs. 1-12 and 25-26 as in models.plant.rhs (no disturbance: the MPC does not know it)
        m = p.m_b + tvp["m_h"]
        rG2_D = p.r_G**2 / p.D
        a_l, a_r = p.K_r + p.K_v * rG2_D * p.L_R, p.K_r + p.K_v * rG2_D * p.L_L
        b_l, b_r = p.J_m + m * rG2_D * p.L_R, p.J_m + m * rG2_D * p.L_L
        c_l, c_r = p.K_r * p.L_L + p.K_w * rG2_D, p.K_r * p.L_R + p.K_w * rG2_D
        d_l, d_r = p.J_m * p.L_L + p.J_B * rG2_D, p.J_m * p.L_R + p.J_B * rG2_D
        S = b_l * d_r + b_r * d_l
        i_L, i_R, w_L, w_R = x["i_L"], x["i_R"], x["omega_L"], x["omega_R"]
        i_sum = i_L + i_R
        r1 = p.K_b * i_sum - a_l * w_L - a_r * w_R
        r2 = p.K_b * (p.L_L * i_L - p.L_R * i_R) - c_l * w_L + c_r * w_R
        g = p.r_G / p.D
        v = g * (p.L_R * w_L + p.L_L * w_R)
        omega = g * (w_R - w_L)
        model.set_rhs("i_L", (p.U_0 * u_L - p.R_a * i_L - p.R_z * i_sum - p.K_b * w_L) / p.L_a)
        model.set_rhs("i_R", (p.U_0 * u_R - p.R_a * i_R - p.R_z * i_sum - p.K_b * w_R) / p.L_a)
        model.set_rhs("omega_L", (d_r * r1 + b_r * r2) / S)
        model.set_rhs("omega_R", (d_l * r1 - b_l * r2) / S)
        model.set_rhs("x", v * ca.cos(x["alpha"]))
        model.set_rhs("y", v * ca.sin(x["alpha"]))
        model.set_rhs("alpha", omega)
        model.set_expression("v", v)
        model.set_expression("omega", omega)
        model.setup()

        c = config
        w = output_weights(c, mode)
        # after setup, the controller must use the model's own symbols
        x = {n: model.x[n] for n in STATE_NAMES}
        u_L, u_R = model.u["u_L"], model.u["u_R"]
        tvp = {n: model.tvp[n] for n in tvp}
        v, omega = model.aux["v"], model.aux["omega"]
        if mode == "tracking":
            err = (x["x"] - tvp["x_r"], x["y"] - tvp["y_r"], x["alpha"] - tvp["a_r"])
        else:
            err = (v - tvp["v_r"], omega - tvp["w_r"])
        y_cost = sum(wi * e**2 for wi, e in zip(w, err, strict=True))
        u_cost = c.L[0] * (u_L - tvp["uL_r"]) ** 2 + c.L[1] * (u_R - tvp["uR_r"]) ** 2
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = c.P
        mpc.settings.t_step = c.Ts
        mpc.settings.store_full_solution = False
        mpc.settings.supress_ipopt_output()
        # stage cost at k = 0..P-1 plus the terminal cost at P: pose at 1..P, moves at 0..P-1, as ours
        mpc.set_objective(lterm=y_cost + u_cost, mterm=y_cost)
        mpc.set_rterm(u_L=0.0, u_R=0.0)
        for name in ("u_L", "u_R"):
            mpc.bounds["lower", "_u", name] = -c.u_max
            mpc.bounds["upper", "_u", name] = c.u_max
        for name, expr, bound in (("v", v, c.v_max), ("omega", omega, c.omega_max)):
            for sign, tag in ((1, "hi"), (-1, "lo")):
                mpc.set_nl_cons(
                    f"{name}_{tag}", sign * expr, ub=bound, soft_constraint=True, penalty_term_cons=c.slack_weight
                )
        self._tvp = mpc.get_tvp_template()
        mpc.set_tvp_fun(lambda t_now: self._tvp)
        with contextlib.redirect_stdout(io.StringIO()):
            mpc.setup()
        self.mpc = mpc
        self._started = False
        self._mass = None
        self._u_of_ref = None

    def _steady_duties(self, m_h: float) -> np.ndarray:
        if mass_moved(self._mass, m_h):
            self._mass = m_h
            self._u_of_ref = steady_state_maps(self.params, m_h).u_of_ref
        return self._u_of_ref

    def solve(self, meas: dict[str, float], ref: ReferencePoint) -> Plan:
        t0 = time.perf_counter()
        m_h = max(float(meas.get("m_h", self.params.m_h0)), 0.0)
        u_ref = self._steady_duties(m_h) @ np.vstack([ref.v, ref.omega])
        a_meas = meas["alpha"]
        a_ref = a_meas + wrap_angle(np.asarray(ref.alpha) - a_meas)  # the branch nearest the robot's heading
        for k in range(self.config.P + 1):
            values = (m_h, ref.x[k], ref.y[k], a_ref[k], ref.v[k], ref.omega[k], u_ref[0, k], u_ref[1, k])
            for name, value in zip(("m_h", "x_r", "y_r", "a_r", "v_r", "w_r", "uL_r", "uR_r"), values, strict=True):
                self._tvp["_tvp", k, name] = float(value)
        x0 = np.array([meas[n] for n in STATE_NAMES]).reshape(-1, 1)
        if not self._started:
            self.mpc.x0 = x0
            self.mpc.set_initial_guess()
            self._started = True
        with contextlib.redirect_stdout(io.StringIO()):
            u = np.asarray(self.mpc.make_step(x0), float).reshape(-1)
        stats = self.mpc.solver_stats
        status = str(stats.get("return_status", "?"))
        ok = bool(stats.get("success", status == "Solve_Succeeded"))
        u = np.clip(u, -1.0, 1.0)
        return Plan(u, np.repeat(u[:, None], self.config.P, axis=1), status, time.perf_counter() - t0, math.nan, ok)


class PythonControlMPC(ControllerBase):
    """python-control's ``OptimalControlProblem`` on the augmented linear model at the current reference point."""

    name = "python-control"

    def __init__(self, config: MPCConfig, params: Parameters, mode: Mode = "tracking"):
        import control  # noqa: F401 - fail early if missing

        config.validate()
        self.config, self.params, self.mode = config, params, mode
        self._mass = None

    def _dynamics(self, m_h: float):
        if mass_moved(self._mass, m_h):
            self._mass = m_h
            self.dyn = discrete_dynamics(self.params, self.config.Ts, m_h)
            self._ss = steady_state_maps(self.params, m_h)
        return self.dyn

    def solve(self, meas: dict[str, float], ref: ReferencePoint) -> Plan:
        import control
        import control.optimal as opt

        t0 = time.perf_counter()
        c = self.config
        m_h = max(float(meas.get("m_h", self.params.m_h0)), 0.0)
        dyn = self._dynamics(m_h)
        v_r, w_r, a_r = float(ref.v[0]), float(ref.omega[0]), float(ref.alpha[0])
        x_ref = self._ss.x_of_ref @ np.array([v_r, w_r])
        u_ref = self._ss.u_of_ref @ np.array([v_r, w_r])
        x_D = np.array([meas["i_L"], meas["i_R"], meas["omega_L"], meas["omega_R"]]) - x_ref
        w = output_weights(c, self.mode)
        if self.mode == "tracking":
            A, B, C = augmented(dyn, v_r, a_r)
            z0 = np.concatenate(
                [
                    x_D,
                    [meas["v"] - v_r, meas["omega"] - w_r],
                    [meas["x"] - ref.x[0], meas["y"] - ref.y[0], float(wrap_angle(meas["alpha"] - a_r))],
                ]
            )
            Q = C.T @ np.diag(w) @ C
            speed_rows = (4, 5)
        else:
            A, B, C = dyn.Ad, dyn.Bd, dyn.Cd
            z0 = x_D
            Q = C.T @ np.diag(w) @ C
            speed_rows = None
        sys = control.ss(A, B, np.eye(A.shape[0]), 0, c.Ts)
        timepts = np.arange(c.P + 1) * c.Ts
        cost = opt.quadratic_cost(sys, Q, np.diag(c.L))
        cons = [opt.input_range_constraint(sys, -c.u_max - u_ref, c.u_max - u_ref)]
        if speed_rows is not None:
            lb = np.full(A.shape[0], -np.inf)
            ub = np.full(A.shape[0], np.inf)
            lb[list(speed_rows)] = [-c.v_max - v_r, -c.omega_max - w_r]
            ub[list(speed_rows)] = [c.v_max - v_r, c.omega_max - w_r]
            cons.append(opt.state_range_constraint(sys, lb, ub))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = opt.solve_ocp(sys, timepts, z0, cost, cons, print_summary=False)
        ok = bool(res.success)
        u_tilde = np.asarray(res.inputs)[:, 0] if ok else np.zeros(2)
        u = np.clip(u_tilde + u_ref, -1.0, 1.0)
        status = "optimal" if ok else f"failed: {str(res.message)[:60]}"
        return Plan(u, np.repeat(u[:, None], c.P, axis=1), status, time.perf_counter() - t0, math.nan, ok)
