"""State estimation for the MPC: a Kalman filter along the reference, or an extended one, with disturbance states.

The paper feeds its MPC the true state. Here the controller sees only the
measured outputs (``[measurement] outputs``, default pose plus the two
encoders), with noise and an optional delay, and an estimator rebuilds the
state the MPC needs:

    s = [i_L, i_R, omega_L, omega_R, x, y, alpha]  (+ [d_F, d_T] when ``disturbance = true``)

Model (per control step Ts, duties and spray held, as the master applies them):

- the four dynamic states: the exact ZOH discretisation of eq. 9 at the
  current tank mass, x_D+ = A_D x_D + B_D u + E_D d, taken over ``n_sub`` sub-steps;
- the pose: eqs. 10-12 integrated over the same sub-steps (trapezoidal rule
  on v and omega);
- d = (F_d, T_d): integrating (random-walk) disturbances on the chassis force
  and the yaw torque.

**Why input disturbances and not MATLAB's default (an integrator on each
measured output):** a load (a slope, a dragging hose) is a force on the
chassis; an integrator on the pose outputs would read it as a drifting pose
offset and leave the velocity biased, while (d_F, d_T) enter where the load
acts, are observable from pose plus encoders (``cosim review`` checks the
rank), and give the MPC a steady-state target that holds the speed under the
load: offset-free tracking.

``type = "kf"`` linearises the model along the reference (a time-varying
Kalman filter on the model that the MPC's augmented model comes from);
``type = "ekf"`` linearises at the estimate and predicts with the nonlinear
model. Noise covariances: R from the measurement noise of the scenario (a
floor of 1e-6 for an output measured without noise), Q from the
``[estimator]`` settings, all **assumed**. A measurement ``delay`` of d
steps is handled exactly: the filter runs at the measurement's time and the
estimate is predicted d steps forward with the duties applied since.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from sprayer_cosim.models.error_model import discrete_dynamics
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import mass_moved, steady_state_maps, velocity_output_matrix
from sprayer_cosim.models.trajectories import wrap_scalar

STATE = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha")
DIST = ("d_F", "d_T")


class KalmanEstimator:
    """Kalman filter (``kf``, along the reference) or extended Kalman filter (``ekf``) of the robot's state.

    Parameters
    ----------
    config : EstimatorConfig
    params : Parameters
        The model the estimator believes (the nominal one).
    Ts : float
        Control step.
    measured : sequence of str
        Names of the measured FMU outputs.
    noise_std : dict
        Measurement noise standard deviation per output name.
    start : (x0, y0, alpha0)
        The scenario's start pose (the filter's initial pose; the robot starts at rest).
    delay : int
        Measurement delay in whole control steps.
    """

    def __init__(self, config, params: Parameters, Ts: float, measured, noise_std, start, delay: int = 0):
        self.cfg, self.p, self.Ts = config, params, Ts
        self.ekf = config.type == "ekf"
        self.measured = tuple(measured)
        self.nd = 2 if config.disturbance else 0
        self.n = len(STATE) + self.nd
        self.delay = int(delay)
        filtered = [n for n in self.measured if n != "m_h"]  # m_h, if measured, sets the model's mass instead
        self.filtered = tuple(filtered)
        self.R = np.diag([max(float(noise_std.get(n, 0.0)), 1e-6) ** 2 for n in filtered])
        c = config
        self.x = np.zeros(self.n)
        self.x[4:7] = start
        p0 = [c.p0_current] * 2 + [c.p0_speed] * 2 + [c.p0_pose] * 3 + [c.p0_dist_force, c.p0_dist_torque][: self.nd]
        self.P = np.diag(np.square(p0))
        self.m_h = params.m_h0
        self._mass = None
        self._history: deque = deque(maxlen=self.delay + 1)  # duties applied since the measured instant
        self._H = self._measurement_matrix()
        self._eye = np.eye(self.n)
        self._alpha_row = filtered.index("alpha") if "alpha" in filtered else None
        self.innovation = np.zeros(len(filtered))
        self.nis = float("nan")

    # -- model ---------------------------------------------------------------------------------
    def _relinearise(self, m_h: float) -> None:
        if not mass_moved(self._mass, m_h):
            return
        self._mass = m_h
        sub = discrete_dynamics(self.p, self.Ts / self.cfg.n_sub, m_h)
        self.Ad, self.Bd, self.Ed, self.Cd = sub.Ad, sub.Bd, sub.Ed, sub.Cd
        self._ss = steady_state_maps(self.p, m_h)
        q = self.cfg
        # white force/torque held over one control step, mapped through the whole-step ZOH
        E_step = discrete_dynamics(self.p, self.Ts, m_h).Ed
        Qd = E_step @ np.diag([q.q_force**2, q.q_torque**2]) @ E_step.T + np.eye(4) * 1e-10
        Q = np.zeros((self.n, self.n))
        Q[:4, :4] = Qd
        Q[4:7, 4:7] = np.eye(3) * q.q_pose**2
        if self.nd:
            Q[7:, 7:] = np.diag([q.q_dist_force**2, q.q_dist_torque**2])
        self.Q = Q
        self._precompute_substeps()

    def _precompute_substeps(self) -> None:
        """The sub-steps' linear part, as maps of the state: what :meth:`f` and :meth:`jacobian` share.

        Over the n sub-steps the dynamic states are linear in the initial ones
        and in the drive B_D u + E_D d: x_D(k) = A^k x_D(0) + G_k drive, with
        G_k = sum_{j<k} A^j; so are (v, omega) = C_D x_D and the heading (the
        trapezoid over omega). Only the position depends non-linearly on the
        state, through cos and sin of the heading.
        """
        N, n = self.cfg.n_sub, self.n
        Apow = np.empty((N + 1, 4, 4))
        G = np.zeros((N + 1, 4, 4))
        Apow[0] = np.eye(4)
        for k in range(N):
            Apow[k + 1] = self.Ad @ Apow[k]
            G[k + 1] = G[k] + Apow[k]
        self._Apow, self._G = Apow, G
        # d x_D(k) / d s, (N+1, 4, n): the initial dynamic states and, through E_D, the disturbances
        dxD = np.zeros((N + 1, 4, n))
        dxD[:, :, :4] = Apow
        if self.nd:
            dxD[:, :, 7:9] = G @ self.Ed
        dvw = np.einsum("ab,kbn->kan", self.Cd, dxD)  # (N+1, 2, n): d (v, omega)(k) / d s
        h = self.Ts / N
        da = np.zeros((N + 1, n))  # d alpha(k) / d s
        da[:, 6] = 1.0
        da[1:] += 0.5 * h * np.cumsum(dvw[:-1, 1] + dvw[1:, 1], axis=0)
        self._dS = dvw[:-1, 0] + dvw[1:, 0]  # (N, n): d (v_k + v_k+1) / d s
        self._dam = 0.5 * (da[:-1] + da[1:])  # (N, n): d (heading at the sub-step's middle) / d s
        J = np.zeros((n, n))
        J[:4] = dxD[N]
        J[4, 4] = J[5, 5] = 1.0
        J[6] = da[N]
        J[7:, 7:] = np.eye(self.nd)
        self._J_linear = J

    def _substeps(self, s: np.ndarray, u: np.ndarray):
        """x_D at the end, and per sub-step k: v_k + v_k+1 and the mid-step heading, plus the final heading."""
        d = s[7:9] if self.nd else np.zeros(2)
        drive = self.Bd @ np.clip(u, -1.0, 1.0) + self.Ed @ d
        xD = self._Apow @ s[:4] + self._G @ drive  # (N+1, 4)
        vw = xD @ self.Cd.T
        h = self.Ts / self.cfg.n_sub
        a = np.empty(len(vw))
        a[0] = s[6]
        a[1:] = s[6] + 0.5 * h * np.cumsum(vw[:-1, 1] + vw[1:, 1])
        return xD[-1], vw[:-1, 0] + vw[1:, 0], 0.5 * (a[:-1] + a[1:]), a[-1]

    def f(self, s: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One control step of the estimator's model from state ``s`` with duties ``u`` held."""
        return self.f_and_jacobian(s, u, jacobian=False)[0]

    def jacobian(self, s: np.ndarray, u: np.ndarray) -> np.ndarray:
        """d f / d s, analytic: the linear rows are precomputed, the two position rows follow the heading."""
        return self.f_and_jacobian(s, u)[1]

    def f_and_jacobian(self, s: np.ndarray, u: np.ndarray, jacobian: bool = True):
        """:meth:`f` and, unless ``jacobian`` is False, :meth:`jacobian` at (s, u), from one pass over the sub-steps."""
        xD, S, am, a = self._substeps(s, u)
        h = self.Ts / self.cfg.n_sub
        c, sn = np.cos(am), np.sin(am)
        out = np.empty_like(s)
        out[:4] = xD
        out[4] = s[4] + 0.5 * h * (S @ c)  # the trapezoid on v along the mid-step heading
        out[5] = s[5] + 0.5 * h * (S @ sn)
        out[6] = a
        out[7:] = s[7:]
        if not jacobian:
            return out, None
        J = self._J_linear.copy()  # the dynamic states, the heading and the disturbances: constant rows
        J[4] += 0.5 * h * (c @ self._dS - (S * sn) @ self._dam)
        J[5] += 0.5 * h * (sn @ self._dS + (S * c) @ self._dam)
        return out, J

    def jacobian_fd(self, s: np.ndarray, u: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        """d f / d s by central differences: the oracle of :meth:`jacobian` (tests hold the two together)."""
        J = np.empty((self.n, self.n))
        for k in range(self.n):
            ds = np.zeros(self.n)
            ds[k] = eps * max(1.0, abs(s[k]))
            J[:, k] = (self.f(s + ds, u) - self.f(s - ds, u)) / (2 * ds[k])
        return J

    def _measurement_matrix(self) -> np.ndarray:
        C = velocity_output_matrix(self.p)
        rows = {n: np.eye(self.n)[k] for k, n in enumerate(STATE)}
        for k, n in enumerate(("v", "omega")):
            r = np.zeros(self.n)
            r[:4] = C[k]
            rows[n] = r
        unknown = [n for n in self.measured if n not in rows and n != "m_h"]
        if unknown:
            raise ValueError(f"the estimator cannot use measured output {unknown[0]!r}")
        return np.array([rows[n] for n in self.filtered])

    # -- filter -----------------------------------------------------------------------------------
    def _predict(self, u: np.ndarray, s_lin: np.ndarray | None) -> None:
        if self.ekf or s_lin is None:
            self.x, F = self.f_and_jacobian(self.x, u)
        else:  # linearised along the reference: x+ = f(s_ref) + F (x - s_ref)
            s_lin = s_lin.copy()
            s_lin[6] = self.x[6] + wrap_scalar(s_lin[6] - self.x[6])  # the heading branch of the estimate
            f_lin, F = self.f_and_jacobian(s_lin, u)
            self.x = f_lin + F @ (self.x - s_lin)
        self.P = F @ self.P @ F.T + self.Q

    def _update(self, y: np.ndarray) -> None:
        H, R = self._H, self.R
        r = y - H @ self.x
        if self._alpha_row is not None:
            r[self._alpha_row] = wrap_scalar(r[self._alpha_row])
        S = H @ self.P @ H.T + R
        K = np.linalg.solve(S, H @ self.P).T
        self.x = self.x + K @ r
        I_KH = self._eye - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T  # Joseph form: stays symmetric positive definite
        self.innovation = r
        self.nis = float(r @ np.linalg.solve(S, r))  # normalised innovation squared: chi-square, len(y) dof

    def reference_state(self, x, y, alpha, v, omega) -> np.ndarray:
        """The state on the reference (steady currents and shaft speeds at the model's mass, reference pose, d)."""
        self._relinearise(self.m_h)
        s = np.empty(self.n)
        s[:4] = self._ss.x_of_ref @ np.array([float(v), float(omega)])
        s[4:7] = (x, y, alpha)
        s[7:] = self.x[7:]
        return s

    def step(
        self, y: dict[str, float], u_prev: np.ndarray | None, s_ref: np.ndarray | None = None, spray: float = 0.0
    ) -> dict[str, float]:
        """Advance one control step and fold in the measurement ``y`` (of the state ``delay`` steps ago).

        ``u_prev`` are the duties applied over the step that just ended (None
        at the first call); ``s_ref`` the reference state where that step began
        (``kf`` linearises there); ``spray`` the valve command over that step
        (the tank mass follows it unless ``m_h`` is measured). Returns the
        estimate now, as the MPC's measurement dictionary.
        """
        if "m_h" in y:
            self.m_h = float(y["m_h"])
        elif u_prev is not None:
            self.m_h = max(0.0, self.m_h - self.p.spray_rate * min(max(spray, 0.0), 1.0) * self.Ts)
        self._relinearise(self.m_h)
        if u_prev is not None:
            self._history.append(np.asarray(u_prev, float))
            if len(self._history) > self.delay:  # the step that leads to the measured instant
                self._predict(self._history[0], s_ref)
        self._update(np.array([y[n] for n in self.measured if n != "m_h"]))
        est = self.x.copy()
        for u in list(self._history)[1:] if len(self._history) > self.delay else []:
            est = self.f(est, u)  # forward over the delay with the duties applied since
        return self.as_measurement(est)

    def as_measurement(self, s: np.ndarray) -> dict[str, float]:
        v, w = self.Cd @ s[:4]
        out = dict(zip(STATE, (float(x) for x in s[:7]), strict=True))
        out.update(v=float(v), omega=float(w), m_h=self.m_h)
        if self.nd:
            out.update(d_F=float(s[7]), d_T=float(s[8]))
        return out

    @property
    def names(self) -> tuple[str, ...]:
        return STATE + DIST[: self.nd]
