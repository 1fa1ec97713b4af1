"""The sprayer on a field run: the valve logic, the rate control and the nozzle's lag (docs/field.md).

At every recording step the master decides what the spray valve is asked:

- **valve logic**: on only inside a row (the robot's pose, looked ahead by
  the nozzle's lag, within a row's length and half a spacing of its
  centreline, heading along it), at or above ``spray.v_min``, with the tank
  not empty, and while the controller is in control (never on its
  fallback or in a safe stop);
- **rate control**: the flow that puts ``spray.rate`` on the ground at the
  robot's ground speed, rate x swath x v, within the nozzle's range
  [``flow_min``, ``flow_max``] (outside it the dose deviates, and the run
  records where: the ``spray_clipped`` column);
- **the nozzle**: the actual flow follows the command with a first-order
  lag of ``spray.tau`` (exact over each step), and is what the FMU's tank
  drains by: its ``spray`` input is the flow over the valve's full-open flow.
"""

from __future__ import annotations

import math

from sprayer_cosim.cosim.config.settings import Scenario


class Sprayer:
    """The valve, the rate control and the nozzle of one field run."""

    def __init__(self, sc: Scenario, h: float):
        self.cfg = sc.spray
        p = sc.parameters
        self.full_open = p.spray_rate / p.rho * 1000.0 * 60.0  # L/min with the valve fully open
        self.decay = math.exp(-h / self.cfg.tau)
        self.flow = 0.0  # the nozzle's actual flow [L/min]
        self.rows = sc.field_plan.rows  # none for a waypoint path: every leg is sprayed
        self.half_spacing = sc.field.spacing / 2

    def in_row(self, x: float, y: float, alpha: float, v: float) -> bool:
        """Whether the pose, looked ahead by the nozzle's lag, is inside a row and heading along it."""
        if not self.rows:
            return True
        ahead = v * self.cfg.tau
        x, y = x + ahead * math.cos(alpha), y + ahead * math.sin(alpha)
        for seg in self.rows:
            along, across = seg.frame(x, y)
            if 0.0 <= along <= seg.length and abs(across) <= self.half_spacing and math.cos(alpha - seg.heading) > 0.7:
                return True
        return False

    def step(self, y: dict, in_control: bool) -> tuple[float, float, bool, bool]:
        """The valve input for the next step from outputs ``y``: (spray input, commanded flow, on, clipped)."""
        v = y["v"]
        on = in_control and y["m_h"] > 0.0 and v >= self.cfg.v_min and self.in_row(y["x"], y["y"], y["alpha"], v)
        clipped = False
        command = 0.0
        if on:
            want = target_flow(self.cfg.rate, self.cfg.swath, v)
            command = min(max(want, self.cfg.flow_min), self.cfg.flow_max)
            clipped = command != want
        # the flow after the step's lag toward the command (held over the step: the tank drains by it); closing,
        # the nozzle's check valve seals once the flow is down to a hundredth of its least
        self.flow = command + (self.flow - command) * self.decay
        if command == 0.0 and self.flow < 0.01 * max(self.cfg.flow_min, 1e-3):
            self.flow = 0.0
        return self.flow / self.full_open, command, on, clipped


def target_flow(rate_l_ha: float, swath: float, v):
    """The flow [L/min] that puts ``rate_l_ha`` on a ``swath`` [m] band at ground speed ``v`` [m/s] (float or array)."""
    return rate_l_ha / 10000.0 * swath * v * 60.0
