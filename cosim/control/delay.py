"""Delay compensation (``mpc.delay_compensation``): the MPC plans each step's duties one step ahead.

A controller whose duties of t_k come from the outputs of t_k acts at once,
which no computer does; one that exchanges in Jacobi order (libcosim, Ecos)
or runs on the robot applies the duties of t_k one step late. The standard
remedy: at t_k, with the duty u_k already sent for [t_k, t_k + Ts), predict
the state at t_k + Ts through the model (:func:`models.error_model.predict_step`)
and solve from there, along the reference from t_k + Ts; the result is
applied at t_k + Ts. The duties then never depend on the outputs of the
instant they act at, so the loop is the same in every exchange order
(docs/fmu.md, "Delay compensation"). At the first step there is no plan yet:
the duties of t_0 come from the outputs of t_0, as without compensation.

:class:`DelayCompensation` wraps :class:`cosim.control.mpc.LTVMPC`; the C
controller does the same inside SprayerMPC.fmu (``fmu/c/mpc/controller.c``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping

import numpy as np

from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.control.protocol import ControllerBase, Plan
from sprayer_cosim.models.error_model import predict_step
from sprayer_cosim.models.trajectories import ReferencePoint

_FIELDS = tuple(f.name for f in dataclasses.fields(ReferencePoint))


def _window(ref: ReferencePoint, start: int, n: int) -> ReferencePoint:
    return ReferencePoint(*(np.asarray(getattr(ref, f))[start : start + n] for f in _FIELDS))


def predicted_outputs(mpc: LTVMPC, meas: Mapping[str, float], u: np.ndarray) -> dict[str, float]:
    """The outputs ``meas`` one sample on with the duties ``u`` held, through ``mpc``'s model at the measured tank
    mass (and under an estimator's disturbance ``d_F``, ``d_T``, where ``meas`` has one)."""
    mpc.set_mass(meas.get("m_h", mpc.params.m_h0))
    x_D = np.array([meas["i_L"], meas["i_R"], meas["omega_L"], meas["omega_R"]])
    pose = np.array([meas["x"], meas["y"], meas["alpha"]])
    d = np.array([meas.get("d_F", 0.0), meas.get("d_T", 0.0)])
    x1, vel, pose1 = predict_step(mpc.dyn, x_D, pose, np.asarray(u, float), d if d.any() else None)
    out = dict(meas)
    out |= dict(zip(("i_L", "i_R", "omega_L", "omega_R"), x1.tolist(), strict=True))
    out |= {"v": float(vel[0]), "omega": float(vel[1]), "x": float(pose1[0]), "y": float(pose1[1])}
    out["alpha"] = float(pose1[2])
    return out


class DelayCompensation(ControllerBase):
    """``mpc``'s plans one step ahead: each call returns the plan made at the call before, and makes the next.

    The master gives it the reference over P + 2 instants (:attr:`lookahead` = 1):
    t_k .. t_k + (P + 1) Ts.
    """

    lookahead = 1

    def __init__(self, mpc: LTVMPC):
        self.mpc = mpc
        self.name = f"{mpc.name}+delay-compensation"
        self._next: Plan | None = None

    def solve(self, meas: Mapping[str, float], ref: ReferencePoint) -> Plan:
        return self.solve_late(meas, meas, ref)

    def solve_late(self, meas: Mapping[str, float], now: Mapping[str, float], ref: ReferencePoint) -> Plan:
        """The plan of this instant (from ``meas`` at the first call, else the one made at the call before), and
        the next one from ``now`` predicted a step on with this plan's duties: as SprayerMPC.fmu, which reads
        ``meas`` when its outputs are read and ``now`` when it steps."""
        t0 = time.perf_counter()
        n = self.mpc.config.P + 1
        plan = self._next if self._next is not None else self.mpc.solve(meas, _window(ref, 0, n))
        self._next = self.mpc.solve(predicted_outputs(self.mpc, now, plan.u), _window(ref, 1, n))
        return dataclasses.replace(plan, solve_time=time.perf_counter() - t0)

    def reset(self) -> None:
        self.mpc.reset()
        self._next = None
