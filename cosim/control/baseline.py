"""A classical baseline beside the MPC: Kanayama's kinematic tracking law over wheel-speed PI loops.

The paper claims its MPC beats PID-type controllers but shows no comparison;
this is the comparison (issue 5, "beyond the paper"). It drives the same
FMU through the same master loop (:func:`cosim.sim.runner.simulate`) with the
same ``solve(meas, ref) -> Plan`` interface and the same duty saturation.

Outer loop (Kanayama et al., 1990, "A stable tracking control method for an
autonomous mobile robot"), on the pose error in the robot frame::

    e1 =  cos(a) (x_r - x) + sin(a) (y_r - y)
    e2 = -sin(a) (x_r - x) + cos(a) (y_r - y)
    e3 =  a_r - a
    v_c     = v_r cos(e3) + K_x e1
    omega_c = omega_r + v_r (K_y e2 + K_theta sin(e3))

clipped to the |v|, |omega| bounds. In ``velocity`` mode the commands are
the reference velocities themselves (there is no pose to track).

Inner loop: one PI per motor shaft speed with the steady-state duty of
eq. 9 as feed-forward, tuned by internal-model control on the slow
(mechanical) pole: ``K_p = (tau_m / tau_cl) G0^-1`` and ``K_i = K_p / tau_m``
where ``G0`` is the static gain from duties to shaft speeds (a 2x2 matrix,
since the chassis couples the wheels). The integrators stop while a duty is
saturated (conditional integration, the usual anti-windup).

All gains are our assumptions (the paper gives no baseline); the defaults
are chosen so that the outer loop (natural frequency 1 rad/s at v_r = 1 m/s)
is a few times slower than the inner one (tau_cl = 0.3 s).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from sprayer_cosim.cosim.config.settings import Mode
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.protocol import ControllerBase, Plan
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import linear_model, mass_moved, steady_state_maps, wheel_speeds
from sprayer_cosim.models.trajectories import ReferencePoint, wrap_angle


@dataclasses.dataclass(frozen=True)
class KanayamaGains:
    """Baseline gains (assumptions: the paper gives none)."""

    K_x: float = 0.25  # 1/s
    K_y: float = 2.0  # 1/m^2
    K_theta: float = 2.0  # 1/m
    tau_cl: float = 0.3  # s, wanted closed-loop time constant of the wheel-speed loops

    def validate(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ScenarioError(f"baseline.{f.name} must be a positive number, got {value!r}")


class KanayamaPI(ControllerBase):
    """Kanayama tracking law over wheel-speed PI loops; a drop-in for :class:`~cosim.control.mpc.LTVMPC`."""

    name = "kanayama-pi"

    def __init__(
        self, config: MPCConfig, params: Parameters, mode: Mode = "tracking", gains: KanayamaGains | None = None
    ):
        config.validate()
        self.gains = gains or KanayamaGains()
        self.gains.validate()
        self.config, self.params, self.mode = config, params, mode
        self._model_mass: float | None = None
        self.set_mass(params.m_h0)
        self.reset()

    def set_mass(self, m_h: float) -> None:
        """Re-derive the feed-forward and the PI gains for herbicide mass ``m_h`` [kg]."""
        m_h = max(float(m_h), 0.0)
        if not mass_moved(self._model_mass, m_h):
            return
        self._model_mass = m_h
        p = self.params
        # Columns for (v, omega) = (1, 0) and (0, 1): duties and shaft speeds are linear in them.
        ss = steady_state_maps(p, m_h)
        self._u_of_ref = ss.u_of_ref
        w_of_ref = ss.x_of_ref[2:4]
        G0 = w_of_ref @ np.linalg.inv(self._u_of_ref)  # shaft speeds per duty, static
        tau_m = 1.0 / float(np.min(np.abs(linear_model(p, m_h).poles().real)))
        self.Kp = (tau_m / self.gains.tau_cl) * np.linalg.inv(G0)
        self.Ki = self.Kp / tau_m

    def reset(self) -> None:
        self._integral = np.zeros(2)

    def commands(self, meas: dict[str, float], ref: ReferencePoint) -> tuple[float, float]:
        """(v_c, omega_c) from the outer loop, clipped to the speed bounds."""
        v_r, w_r = float(ref.v[0]), float(ref.omega[0])
        if self.mode == "tracking":
            g = self.gains
            a = meas["alpha"]
            dx, dy = float(ref.x[0]) - meas["x"], float(ref.y[0]) - meas["y"]
            e1 = math.cos(a) * dx + math.sin(a) * dy
            e2 = -math.sin(a) * dx + math.cos(a) * dy
            e3 = float(wrap_angle(float(ref.alpha[0]) - a))
            v_c = v_r * math.cos(e3) + g.K_x * e1
            w_c = w_r + v_r * (g.K_y * e2 + g.K_theta * math.sin(e3))
        else:
            v_c, w_c = v_r, w_r
        c = self.config
        return float(np.clip(v_c, -c.v_max, c.v_max)), float(np.clip(w_c, -c.omega_max, c.omega_max))

    def solve(self, meas: dict[str, float], ref: ReferencePoint) -> Plan:
        t0 = time.perf_counter()
        self.set_mass(meas.get("m_h", self.params.m_h0))
        v_c, w_c = self.commands(meas, ref)
        w_target = np.array(wheel_speeds(self.params, v_c, w_c))
        err = w_target - np.array([meas["omega_L"], meas["omega_R"]])
        u_ff = self._u_of_ref @ np.array([v_c, w_c])
        u_max = self.config.u_max
        u_free = u_ff + self.Kp @ err + self.Ki @ (self._integral + err * self.config.Ts)
        if np.all(np.abs(u_free) <= u_max):  # conditional integration: no wind-up while saturated
            self._integral += err * self.config.Ts
        u = np.clip(u_ff + self.Kp @ err + self.Ki @ self._integral, -u_max, u_max)
        P = self.config.P
        return Plan(u, np.repeat(u[:, None], P, axis=1), "pi", time.perf_counter() - t0, 0.0)
