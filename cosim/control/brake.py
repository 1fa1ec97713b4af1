"""A safe stop that brakes: the duties that bring both wheels to rest, each motor's current within a bound.

Duties of 0 leave the robot to its back-EMF: from 1 m/s it rolls about 1.3 m
(the mechanical time constant is about 1.3 s). A stop brakes instead. Each
control step it asks for the duties that would bring the shaft speeds to 0
at the next control instant, on the discrete 4-state motor model (eq. 9 held
over Ts, :func:`models.error_model.discrete_dynamics`), and moves them
toward back-EMF braking where that needs more current than ``i_max``: the
steady current at the step's start, ``R i = U_0 u - K_b omega``, stays within
``+-i_max``. As a shaft slows during the step its braking current falls, so
the bound holds over the whole step. At rest the duties are 0.

The stop is the master's (:func:`cosim.sim.runner.simulate`), so it is the same
for every controller that reports a safe stop. SprayerMPC.fmu alone, run in
another engine, still sets duties 0 when it stops.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sprayer_cosim.models.error_model import discrete_dynamics
from sprayer_cosim.models.parameters import Parameters


@dataclasses.dataclass
class Brake:
    """Braking duties for plant ``p`` at sample time ``Ts``, each motor's current within ``i_max`` [A]."""

    p: Parameters
    Ts: float
    i_max: float

    def __post_init__(self):
        self._mass: float | None = None
        # the armature circuit: R i = U_0 u - K_b omega, the two motors coupled by their shared resistance R_z
        p = self.p
        self._R = np.array([[p.R_a + p.R_z, p.R_z], [p.R_z, p.R_a + p.R_z]])

    def _model(self, m_h: float) -> None:
        if self._mass is None or abs(m_h - self._mass) > 0.05:  # the tank drains: relinearise now and then
            d = discrete_dynamics(self.p, self.Ts, m_h)
            self._A, self._B = d.Ad[2:4], d.Bd[2:4]  # the shaft speeds at the next control instant
            self._mass = m_h

    def duties(self, y: dict[str, float]) -> np.ndarray:
        """The duties (u_L, u_R) for the measured state ``y`` (i_L, i_R, omega_L, omega_R, m_h)."""
        self._model(max(float(y["m_h"]), 0.0))
        x = np.array([y["i_L"], y["i_R"], y["omega_L"], y["omega_R"]], float)
        omega = x[2:4]
        u = np.linalg.solve(self._B, -self._A @ x)  # both shafts at rest at the next instant
        p = self.p
        current = np.linalg.solve(self._R, p.U_0 * u - p.K_b * omega)  # what those duties draw at once
        limited = np.clip(current, -self.i_max, self.i_max)
        u = (self._R @ limited + p.K_b * omega) / p.U_0
        return np.clip(u, -1.0, 1.0)


def stopping(time: np.ndarray, v: np.ndarray, omega: np.ndarray, t_stop: float, still: float = 0.01) -> dict:
    """From the safe stop at ``t_stop``: the time and distance [s, m] to rest (|v| and |omega| below ``still``).

    ``at_rest`` is False when the robot was still moving at the end of the
    run; the time and distance are then those up to the end.
    """
    time, v, omega = (np.asarray(a, float) for a in (time, v, omega))
    after = time >= t_stop - 1e-9
    t, speed, turn = time[after], np.abs(v[after]), np.abs(omega[after])
    rest = np.flatnonzero((speed < still) & (turn < still))
    end = int(rest[0]) if len(rest) else len(t) - 1
    distance = float(np.sum(0.5 * (speed[1 : end + 1] + speed[:end]) * np.diff(t[: end + 1]))) if end else 0.0
    return {"time_s": float(t[end] - t_stop), "distance_m": distance, "at_rest": bool(len(rest))}
