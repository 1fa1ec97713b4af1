"""A safe stop that brakes: the duties that bring both wheels to rest, each motor's current within a bound.

Duties of 0 leave the robot to its back-EMF: from 1 m/s it rolls about 1.3 m
(the mechanical time constant is about 1.3 s). A stop brakes instead. Each
control step it asks for the duties that would bring the shaft speeds to 0
at the next control instant, on the discrete 4-state motor model (eq. 9 held
over Ts, :func:`models.error_model.discrete_dynamics`), and moves them
toward back-EMF braking where that needs more current than ``i_max``: the
steady current at the step's start, ``R i = U_0 u - K_b omega``, stays within
``+-i_max``. As a shaft slows during the step its braking current falls, so
the bound holds over the whole step.

The model is flat, so on its own it would brake toward a speed at which the
grade's pull balances its error, and creep (1.75 m in 14.6 s down 10 %).
The brake has integral action: each step it compares the shaft speeds with
what its model predicted from the state and the duties it applied, and moves
its estimate of the ground's pull (a grade, a constant force, the soil) half
way toward that difference; the next duties cancel the estimate too. At rest
the duties are those that hold: the current of :func:`holding_current`
(tested against the plant), within the same bound. Where the grade needs
more than the bound, :func:`cosim.sim.review.plausibility_warnings` says so
before the run and ``run.json``'s ``safe_stop`` after it (not at rest, or
its ``drift_m`` after rest). Integral action in the brake was chosen over
a parking brake in the plant (a feature the paper's robot does not have) and
over the estimator's disturbance states (off by default, and not every
controller has them).

The stop is the master's (:func:`cosim.sim.runner.simulate`), so it is the same
for every controller that reports a safe stop. SprayerMPC.fmu alone, run in
another engine, still sets duties 0 when it stops.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sprayer_cosim.models.error_model import discrete_dynamics
from sprayer_cosim.models.parameters import GRAVITY, Parameters


@dataclasses.dataclass
class Brake:
    """Braking duties for plant ``p`` at sample time ``Ts``, each motor's current within ``i_max`` [A]."""

    p: Parameters
    Ts: float
    i_max: float

    #: how far each step moves the estimate of the ground's pull toward the step's unexplained speed change
    gain: float = 0.5

    def __post_init__(self):
        self._mass: float | None = None
        self._pull = np.zeros(2)  # the shaft speeds' change over a step that the flat model does not explain
        self._last: tuple[np.ndarray, np.ndarray] | None = None  # the state and the duties of the step before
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
        if self._last is not None:  # what the step before did that the model did not predict: a grade, the soil
            x0, u0 = self._last
            self._pull = self._pull + self.gain * (omega - (self._A @ x0 + self._B @ u0) - self._pull)
        u = np.linalg.solve(self._B, -self._A @ x - self._pull)  # both shafts at rest at the next instant
        p = self.p
        current = np.linalg.solve(self._R, p.U_0 * u - p.K_b * omega)  # what those duties draw at once
        limited = np.clip(current, -self.i_max, self.i_max)
        u = np.clip((self._R @ limited + p.K_b * omega) / p.U_0, -1.0, 1.0)
        self._last = (x, u)
        return u


def holding_current(p: Parameters, m_h: float | None = None) -> float:
    """The current per motor [A] that holds the robot at rest on its steepest heading, the tank at ``m_h``
    (full by default): the grade's pull m g s / sqrt(1 + s^2) with s = |(grade_x, grade_y)|, carried by the
    wheels in the lever ratio of the tread (L_L i_L = L_R i_R), K_b i = r_G F on a shaft at rest. Rolling
    resistance fades at rest (Coulomb below V_COULOMB), so it holds nothing."""
    s = math.hypot(p.grade_x, p.grade_y)
    mass = p.m_b + (p.m_h0 if m_h is None else m_h)
    pull = mass * GRAVITY * s / math.sqrt(1.0 + s * s)
    r_G, D = p.r_w / p.P_G, p.L_L + p.L_R
    return r_G * pull / p.K_b * max(p.L_L, p.L_R) / D


def stopping(
    time: np.ndarray, v: np.ndarray, omega: np.ndarray, t_stop: float, still: float = 0.01, x=None, y=None
) -> dict:
    """From the safe stop at ``t_stop``: the time and distance [s, m] to rest, and the drift after it.

    At rest means |v| and |omega| below ``still`` from then to the end of the run (a robot that comes to rest
    and then rolls away is not). ``at_rest`` is False when the robot was still moving at the end of the run;
    the time and distance are then those up to the end. ``drift_m`` is how far (x, y) moved from the instant of
    rest to the end of the run (None without ``x`` and ``y``).
    """
    time, v, omega = (np.asarray(a, float) for a in (time, v, omega))
    after = time >= t_stop - 1e-9
    t, speed, turn = time[after], np.abs(v[after]), np.abs(omega[after])
    moving = np.flatnonzero((speed >= still) | (turn >= still))
    at_rest = len(t) > 0 and (len(moving) == 0 or moving[-1] < len(t) - 1)
    end = (int(moving[-1]) + 1 if len(moving) else 0) if at_rest else len(t) - 1
    distance = float(np.sum(0.5 * (speed[1 : end + 1] + speed[:end]) * np.diff(t[: end + 1]))) if end else 0.0
    drift = None
    if x is not None and y is not None:
        px, py = np.asarray(x, float)[after], np.asarray(y, float)[after]
        drift = float(np.hypot(px[-1] - px[end], py[-1] - py[end]))
    return {"time_s": float(t[end] - t_stop), "distance_m": distance, "at_rest": bool(at_rest), "drift_m": drift}
