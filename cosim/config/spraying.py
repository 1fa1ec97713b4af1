"""The tables of a scenario that describe its field and its sprayer: ``[field]`` and ``[spray]`` (docs/field.md);
each setting declared once (:func:`cosim.config.spec.setting`)."""

from __future__ import annotations

import dataclasses

from sprayer_cosim.cosim.config.spec import (
    at_least,
    check_instance,
    interval,
    one_of,
    positive,
    setting,
    whole_at_least,
)
from sprayer_cosim.cosim.errors import ScenarioError

_TURN_DOC = (
    "the turns' radius; 0: the least the working speed allows, speed / (path.margin mpc.omega_max). Below half the "
    "spacing a U-turn, else a bulb turn (docs/field.md)"
)


@dataclasses.dataclass(frozen=True)
class FieldConfig:
    """``[field]``: a field of straight rows, or a waypoint path, driven under path following (docs/field.md)."""

    rows: int = setting(
        0,
        "",
        "the rows' count; 0: no rows (a waypoint path, or no field at all)",
        rule=whole_at_least(0, "an integer >= 0 (0: no rows)"),
    )
    length: float = setting(20.0, "m", "each row's length", rule=positive())
    spacing: float = setting(
        0.75, "m", "centre to centre of neighbouring rows", rule=positive(), range="> 0, >= spray.swath"
    )
    heading: float = setting(0.0, "rad", "the first row's direction of travel", range="finite")
    origin: tuple[float, float] = setting(
        (0.0, 0.0), "m", "where the first row's centreline starts", range="finite", type_text="list of 2 floats"
    )
    side: str = setting(
        "left", "", "where the next rows lie, seen along the first row's travel", rule=one_of("left", "right")
    )
    headland: float = setting(
        3.0, "m", "room beyond each row's end for the headland turn", rule=positive(), range="> 0, fits the turn"
    )
    turn_radius: float = setting(0.0, "m", _TURN_DOC, rule=at_least(0.0, ">= 0 m"))
    lead_in: float = setting(
        1.0, "m", "straight driving before the first row (the robot comes up to speed)", rule=at_least(0.0, ">= 0 m")
    )
    run_out: float = setting(
        1.0, "m", "straight driving after the last row; the run ends there", rule=at_least(0.0, ">= 0 m")
    )
    speed: float = setting(0.5, "m/s", "the working ground speed (assumed: a spot sprayer's pace)", rule=positive())
    waypoints: tuple[tuple[float, float], ...] = setting(
        (),
        "m",
        "a path of points instead of rows (field.rows = 0); corners rounded at field.turn_radius; all sprayed",
        range="2 or more points, corners that fit",
        type_text="list of [x, y]",
    )
    waypoints_file: str = setting(
        "", "", "the waypoints from a file beside the scenario (a header allowed)", range="a CSV of x,y"
    )

    @property
    def active(self) -> bool:
        return self.rows > 0 or bool(self.waypoints)

    def validate(self) -> None:
        check_instance(self, "field")
        if self.rows and self.waypoints:
            raise ScenarioError("field.rows and field.waypoints are two fields: give one (rows = 0 for waypoints)")


@dataclasses.dataclass(frozen=True)
class SprayConfig:
    """``[spray]``: the nozzle, its rate control and its valve logic (docs/field.md); used with a [field]."""

    rate: float = setting(
        200.0, "L/ha", "the target application rate (assumed: a herbicide band rate)", rule=positive()
    )
    swath: float = setting(
        0.75,
        "m",
        "the width one pass sprays; the rows' target band",
        rule=positive(),
        range="> 0, <= field.spacing",
    )
    pattern: str = setting(
        "trapezoid",
        "",
        "the spray's distribution across the swath",
        rule=one_of("uniform", "trapezoid", "gaussian", says="uniform, trapezoid or gaussian"),
    )
    edge: float = setting(
        0.2,
        "",
        "a trapezoid's ramp each side, as a fraction of the swath (assumed)",
        rule=interval(0.0, 1.0, "[)"),
    )
    tau: float = setting(
        0.05, "s", "the nozzle's flow lag, first order (assumed: a solenoid nozzle valve)", rule=positive()
    )
    flow_min: float = setting(
        0.05, "L/min", "the nozzle's least flow while open (assumed)", rule=at_least(0.0), range=">= 0, < flow_max"
    )
    flow_max: float = setting(
        1.5,
        "L/min",
        "the nozzle's greatest flow (assumed)",
        rule=positive(),
        range="> 0, <= the valve's full-open flow",
    )
    v_min: float = setting(0.1, "m/s", "the valve stays closed below this ground speed (assumed)", rule=at_least(0.0))
    clipped_share: float = setting(
        0.05,
        "",
        "the mission fails if the nozzle's flow is clipped to its range for more than this share of the run "
        "(assumed: the dose is no longer the rate asked for)",
        rule=interval(0.0, 1.0, "[]"),
    )

    def validate(self, spray_rate_l_min: float) -> None:
        check_instance(self, "spray")
        if self.flow_min >= self.flow_max:
            raise ScenarioError(f"spray.flow_min ({self.flow_min:g}) must be below spray.flow_max ({self.flow_max:g})")
        if self.flow_max > spray_rate_l_min * (1 + 1e-9):
            raise ScenarioError(
                f"spray.flow_max = {self.flow_max:g} L/min is beyond what the valve passes fully open, "
                f"{spray_rate_l_min:.3g} L/min (rho A_pipe v_flow)"
            )
