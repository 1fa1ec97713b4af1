"""The one variable table of SprayerRobot.fmu (DESIGN.md section 6).

Both the model description (``modelDescription.xml``) and the C header
(``config.h``) are generated from :data:`VARIABLES`; nothing types the list a
second time. Value references are explicit and stable: inputs 1-5, outputs
10-19, physical parameters from 100 in the order of the parameter table,
the initial pose 140-142 and the integration step 150.

Standard library only: the FMU is built before numpy is installed.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

from sprayer_cosim.models.parameters import SPECS

Causality = Literal["input", "output", "parameter"]

MODEL_IDENTIFIER = "SprayerRobot"


@dataclasses.dataclass(frozen=True)
class Variable:
    """One ``ScalarVariable`` of type Real."""

    name: str
    vr: int
    causality: Causality
    unit: str
    start: float
    description: str
    #: ``positive``, ``nonnegative`` or ``any`` (finite); checked by the FMU at initialisation.
    rule: str = "any"
    #: for inputs: the range the FMU saturates to (documentation only).
    min: float | None = None
    max: float | None = None
    provenance: str = ""

    @property
    def variability(self) -> str:
        return "fixed" if self.causality == "parameter" else "continuous"


INPUTS = (
    Variable("u_L", 1, "input", "1", 0.0, "left motor duty (voltage = u_L U_0), saturated to [-1, 1]", min=-1, max=1),
    Variable("u_R", 2, "input", "1", 0.0, "right motor duty (voltage = u_R U_0), saturated to [-1, 1]", min=-1, max=1),
    Variable("F_d", 3, "input", "N", 0.0, "disturbance force along the heading"),
    Variable("T_d", 4, "input", "N.m", 0.0, "disturbance yaw torque on the chassis"),
    Variable("spray", 5, "input", "1", 0.0, "spray valve command, saturated to [0, 1]", min=0, max=1),
)

OUTPUTS = (
    Variable("x", 10, "output", "m", 0.0, "position x of point B"),
    Variable("y", 11, "output", "m", 0.0, "position y of point B"),
    Variable("alpha", 12, "output", "rad", 0.0, "heading"),
    Variable("v", 13, "output", "m/s", 0.0, "linear velocity of point B (eq. 7)"),
    Variable("omega", 14, "output", "rad/s", 0.0, "angular velocity of the chassis (eq. 8)"),
    Variable("i_L", 15, "output", "A", 0.0, "left motor current"),
    Variable("i_R", 16, "output", "A", 0.0, "right motor current"),
    Variable("omega_L", 17, "output", "rad/s", 0.0, "left motor-shaft speed"),
    Variable("omega_R", 18, "output", "rad/s", 0.0, "right motor-shaft speed"),
    Variable("m_h", 19, "output", "kg", 0.0, "herbicide mass in the tank"),
)

PARAMETERS = tuple(
    Variable(
        s.name,
        100 + k,
        "parameter",
        s.unit,
        s.value,
        s.description + (" (ASSUMED: " + s.note + ")" if s.assumed else " (paper Table 1)"),
        rule=s.rule,
        provenance=s.source,
    )
    for k, s in enumerate(SPECS)
) + (
    Variable("x0", 140, "parameter", "m", 0.0, "initial x"),
    Variable("y0", 141, "parameter", "m", 0.0, "initial y"),
    Variable("alpha0", 142, "parameter", "rad", 0.0, "initial heading"),
    Variable("h_int", 150, "parameter", "s", 1e-3, "fixed RK4 step inside doStep", rule="positive"),
)

VARIABLES: tuple[Variable, ...] = INPUTS + OUTPUTS + PARAMETERS
BY_NAME: dict[str, Variable] = {v.name: v for v in VARIABLES}

#: SI base-unit exponents (kg, m, s, A) of every unit used, for <UnitDefinitions>.
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "m": {"m": 1},
    "rad": {},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"s": -1},
    "A": {"A": 1},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "V.s/rad": {"kg": 1, "m": 2, "s": -2, "A": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1},
    "N.s/m": {"kg": 1, "s": -1},
    "kg/m3": {"kg": 1, "m": -3},
    "m2": {"m": 2},
}


def _check_table() -> None:
    vrs = [v.vr for v in VARIABLES]
    if len(set(vrs)) != len(vrs):
        raise AssertionError("duplicate value reference in the variable table")
    missing = {v.unit for v in VARIABLES} - set(UNITS)
    if missing:
        raise AssertionError(f"units without a definition: {sorted(missing)}")


_check_table()
