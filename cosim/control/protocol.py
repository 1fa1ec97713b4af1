"""What a controller is to the master: each control step it takes the measurements and the reference and
returns a :class:`Plan`.

The Python MPC (:class:`cosim.control.mpc.LTVMPC`), the C MPC run as an FMU
(:class:`cosim.sim.mpc_c.CompiledMPC`), the classical baseline
(:class:`cosim.control.baseline.KanayamaPI`) and the peers' MPCs
(:mod:`cosim.control.peers`) implement :class:`Controller`; the master
(:func:`cosim.sim.runner.simulate`) relies on nothing else.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np

from sprayer_cosim.models.trajectories import ReferencePoint


@dataclasses.dataclass(frozen=True)
class Plan:
    """One controller call's outcome: the move to apply and the whole planned sequence."""

    u: np.ndarray  # (2,) duty to apply now
    sequence: np.ndarray  # (2, P) planned duties
    status: str
    solve_time: float  # wall time of the controller call [s]
    slack_max: float = float("nan")  # the largest slack of the soft bounds (NaN: none, or no solve)
    ok: bool = True  # False when the solve failed and a fallback was applied, or the robot is stopped
    safe_stop: bool = False  # True once the controller has stopped the robot (mpc.safe_stop_after failures)
    held: bool = False  # True when stopped at an earlier step: no solve was tried (not a failure)


@runtime_checkable
class Controller(Protocol):
    """A controller the master can close the loop with."""

    #: how run.json names it
    name: str
    # Optional: ``lookahead``, how many steps ahead of t_k it plans; the reference it gets then spans t_k ..
    # t_k + (P + lookahead) Ts (1 under delay compensation, :mod:`cosim.control.delay`; without it, 0).

    def solve(self, meas: Mapping[str, float], ref: ReferencePoint) -> Plan:
        """The duties of this step from the measured outputs ``meas`` and the reference over the horizon ``ref``
        (``ref``'s fields are arrays over t_k + i Ts, i = 0..P)."""
        ...

    def solve_late(self, meas: Mapping[str, float], now: Mapping[str, float], ref: ReferencePoint) -> Plan:
        """As :meth:`solve` under a one-step-late exchange: the duties come from ``meas`` (the outputs of the
        instant before); ``now`` (this instant's) is what an engine sets as the controller's inputs before its
        step, which only a controller with a state of its own of them (an FMU) sees."""
        ...


class ControllerBase:
    """:class:`Controller`'s :meth:`solve_late` for a controller that keeps no inputs of its own: the duties from
    the late outputs alone."""

    name = "controller"
    lookahead = 0

    def solve(self, meas: Mapping[str, float], ref: ReferencePoint) -> Plan:  # pragma: no cover - the protocol's
        raise NotImplementedError

    def solve_late(self, meas: Mapping[str, float], now: Mapping[str, float], ref: ReferencePoint) -> Plan:
        return self.solve(meas, ref)
