"""Path following: the reference's progress governed so that its demand stays within the bounds.

A reference given as a function of time runs away from the robot when it
demands more than the bounds allow (the paper's circle asks for 2 m/s and
2 rad/s against bounds of 1.2; its figure-eight for up to 2.24 m/s and 5.8
rad/s), and the errors then grow without bound. A sprayer needs the
opposite: to stay on its row at a controlled ground speed (the dose goes as
1/v); when it gets there does not matter.

So the path p(s) keeps its shape and the time it takes is governed. The
reference point moves along the path at ds/dt = sigma(s) g(e), where

- sigma(s) <= 1 is the largest rate at which the path's demand at s, its
  speed sigma v_p(s), turn rate sigma omega_p(s) and the steady duties that
  hold them, stays within ``margin`` of the MPC's bounds (and at or below the
  target ground ``speed``, if one is set), and the ground speed it gives
  changes by at most ``accel`` m/s^2 (slowing before a bend, not in it; and
  from rest at the start): a time scaling of the path, computed once on a
  grid of s by a backward and a forward pass over the path's length;
- g(e) = 1 / (1 + (e / wait)^2) slows the progress while the robot is far from
  the reference point (e, the position error): the reference waits for the
  robot instead of pulling it off the path.

The MPC is the paper's, unchanged: over its horizon it tracks the governed
reference, p(s_i) with (v_r, omega_r) = sigma(s_i) (v_p, omega_p)(s_i) and s_i
advancing at sigma (a plan assumes the robot keeps up).

Why a governor and not a contouring MPC (progress as a decision variable):
it keeps eq. 27 and its QP exactly as they are, so everything this project
checks about the controller still holds, and its rate is a closed form of
the path's geometry. A contouring MPC would trade progress against error
inside one optimisation, but needs a non-convex or re-linearised progress
model, a new QP, and new checks.
"""

from __future__ import annotations

import math

import numpy as np

from sprayer_cosim.cosim.config.tables import MPCConfig, PathConfig
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import steady_state_maps
from sprayer_cosim.models.trajectories import ReferencePoint, Trajectory, reference


class ProgressGovernor:
    """The governed reference of a path: its rate sigma(s), a horizon from s, and one step of progress."""

    def __init__(self, path: Trajectory, cfg: PathConfig, mpc: MPCConfig, params: Parameters, s_max: float):
        self.path, self.cfg, self.mpc = path, cfg, mpc
        duty_of = steady_state_maps(params).u_of_ref  # steady duties of (v, omega), at the start mass
        ds = min(0.01, mpc.Ts / 10)
        s = np.arange(0.0, s_max + 2 * ds, ds)
        r = reference(path, s)
        v, w = np.abs(r.v), np.abs(r.omega)
        duty = np.abs(duty_of @ np.vstack([r.v, r.omega])).max(axis=0)
        k = cfg.margin
        with np.errstate(divide="ignore"):
            limits = [np.ones_like(v), k * mpc.v_max / v, k * mpc.omega_max / w, k * mpc.u_max / duty]
            if cfg.speed > 0:
                limits.append(cfg.speed / v)
        speed = np.minimum.reduce(limits) * v  # the ground speed each point allows
        dl = 0.5 * (v[1:] + v[:-1]) * ds  # path length between grid points
        speed[0] = 0.0  # from rest
        for i in range(len(s) - 2, -1, -1):  # slow down before: v_i^2 <= v_i+1^2 + 2 a dl
            speed[i] = min(speed[i], math.sqrt(speed[i + 1] ** 2 + 2 * cfg.accel * dl[i]))
        for i in range(len(s) - 1):  # speed up after: v_i+1^2 <= v_i^2 + 2 a dl
            speed[i + 1] = min(speed[i + 1], math.sqrt(speed[i] ** 2 + 2 * cfg.accel * dl[i]))
        with np.errstate(divide="ignore", invalid="ignore"):
            sigma = np.where(v > 1e-9, speed / v, 1.0)
        sigma[0] = sigma[1]  # at rest the rate of a path that starts moving is that of its first step
        self._s, self._sigma = s, np.clip(sigma, 1e-3, 1.0)

    def sigma(self, s):
        """The path's time scale at s (array or float)."""
        return np.interp(s, self._s, self._sigma)

    def wait(self, error: float) -> float:
        """The progress factor g(e) for a position error e [m]."""
        return 1.0 / (1.0 + (error / self.cfg.wait) ** 2)

    def horizon(self, s0: float, n: int) -> ReferencePoint:
        """The governed reference at s0 and n control steps on, progressing at sigma(s).

        The plan assumes the robot keeps up (g = 1): holding today's g over
        the horizon was tried and tracks worse (a slower reference the robot
        then converges to more slowly).
        """
        Ts = self.mpc.Ts
        s = np.empty(n + 1)
        s[0] = s0
        for i in range(n):  # Heun's rule on ds/dt = sigma(s)
            a = float(self.sigma(s[i]))
            s[i + 1] = s[i] + 0.5 * Ts * (a + float(self.sigma(s[i] + Ts * a)))
        return self.at(s)

    def at(self, s) -> ReferencePoint:
        """The governed reference at progress s: the path's pose there, its speeds times sigma(s)."""
        s = np.asarray(s, float)
        r = reference(self.path, s)
        rate = self.sigma(s)
        return ReferencePoint(r.x, r.y, r.alpha, r.v * rate, r.omega * rate)

    def advance(self, s: float, error: float, dt: float) -> float:
        """The progress after dt [s] at position error ``error`` [m] (held over dt)."""
        g = self.wait(error)
        a = float(self.sigma(s))
        return s + 0.5 * dt * g * (a + float(self.sigma(s + dt * g * a)))


def lateral_error(ref: ReferencePoint, x, y):
    """The robot's signed distance from the path, across the reference's heading (left positive) [m]."""
    return -np.sin(ref.alpha) * (np.asarray(x) - ref.x) + np.cos(ref.alpha) * (np.asarray(y) - ref.y)


__all__ = ["ProgressGovernor", "lateral_error"]
