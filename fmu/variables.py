"""The one variable table of SprayerRobot.fmu (docs/design.md section 6).

Both the model description (``modelDescription.xml``) and the C header
(``config.h``) are generated from :data:`VARIABLES`; nothing types the list a
second time. Value references are explicit and stable: inputs 1-5, outputs
10-24, physical parameters from 100 in the order of the parameter table,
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
    #: for inputs: the range the FMU accepts without a warning; outside it, it saturates and returns Warning.
    min: float | None = None
    max: float | None = None
    provenance: str = ""
    #: the unit a tool shows by default (one of :data:`DISPLAY_UNITS` of ``unit``)
    display_unit: str = ""

    @property
    def variability(self) -> str:
        return "fixed" if self.causality == "parameter" else "continuous"


INPUTS = (
    Variable(
        "u_L",
        1,
        "input",
        "1",
        0.0,
        "left motor duty (voltage = u_L U_0); outside [-1, 1] saturated, with a warning",
        min=-1,
        max=1,
    ),
    Variable(
        "u_R",
        2,
        "input",
        "1",
        0.0,
        "right motor duty (voltage = u_R U_0); outside [-1, 1] saturated, with a warning",
        min=-1,
        max=1,
    ),
    Variable("F_d", 3, "input", "N", 0.0, "disturbance force along the heading"),
    Variable("T_d", 4, "input", "N.m", 0.0, "disturbance yaw torque on the chassis"),
    Variable(
        "spray", 5, "input", "1", 0.0, "spray valve command; outside [0, 1] saturated, with a warning", min=0, max=1
    ),
)

OUTPUTS = (
    Variable("x", 10, "output", "m", 0.0, "position x of point B"),
    Variable("y", 11, "output", "m", 0.0, "position y of point B"),
    Variable("alpha", 12, "output", "rad", 0.0, "heading", display_unit="deg"),
    Variable("v", 13, "output", "m/s", 0.0, "linear velocity of point B (eq. 7)"),
    Variable("omega", 14, "output", "rad/s", 0.0, "angular velocity of the chassis (eq. 8)"),
    Variable("i_L", 15, "output", "A", 0.0, "left motor current"),
    Variable("i_R", 16, "output", "A", 0.0, "right motor current"),
    Variable("omega_L", 17, "output", "rad/s", 0.0, "left motor-shaft speed", display_unit="rpm"),
    Variable("omega_R", 18, "output", "rad/s", 0.0, "right motor-shaft speed", display_unit="rpm"),
    Variable("m_h", 19, "output", "kg", 0.0, "herbicide mass in the tank"),
    # beyond the paper: the battery and the wheels' slip (a master need not read them)
    Variable("SoC", 20, "output", "1", 1.0, "battery state of charge (constant when Q_bat = 0)", min=0.0, max=1.0),
    Variable("U_bat", 21, "output", "V", 24.0, "supply voltage at the battery's terminals (U_0 when ideal)"),
    Variable("I_bat", 22, "output", "A", 0.0, "supply current drawn by the two motor drives, u_L i_L + u_R i_R"),
    Variable("slip_L", 23, "output", "1", 0.0, "left wheel's longitudinal slip (0 when mu = 0: rolling)"),
    Variable("slip_R", 24, "output", "1", 0.0, "right wheel's longitudinal slip (0 when mu = 0: rolling)"),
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
        min=0.0 if s.upper is not None else None,  # a fraction: [0, upper], checked at initialisation
        max=s.upper,
        provenance=s.source,
    )
    for k, s in enumerate(SPECS)
) + (
    Variable("x0", 140, "parameter", "m", 0.0, "initial x"),
    Variable("y0", 141, "parameter", "m", 0.0, "initial y"),
    Variable("alpha0", 142, "parameter", "rad", 0.0, "initial heading", display_unit="deg"),
    Variable(
        "h_int",
        150,
        "parameter",
        "s",
        1e-3,
        "largest RK4 substep inside doStep (each step is split into ceil(step / h_int) equal substeps); "
        "refused at initialization above RK4's stability limit for the parameters (14 ms for the defaults)",
        rule="positive",
    ),
)

VARIABLES: tuple[Variable, ...] = INPUTS + OUTPUTS + PARAMETERS
BY_NAME: dict[str, Variable] = {v.name: v for v in VARIABLES}

#: The states of the model, in the order of the C core (model.c) and the Python oracle (models.plant).
STATES = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha", "m_h", "SoC", "v_c", "omega_c")

#: Base-unit exponents (kg, m, s, A, rad) of every unit used, for <UnitDefinitions>, in Modelica's spelling.
UNITS: dict[str, dict[str, int]] = {
    "1": {},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "m": {"m": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"s": -1, "rad": 1},
    "A": {"A": 1},
    "kg": {"kg": 1},
    "s": {"s": 1},
    "Ohm": {"kg": 1, "m": 2, "s": -3, "A": -2},
    "H": {"kg": 1, "m": 2, "s": -2, "A": -2},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "V.s/rad": {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "N.m.s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N.s/m": {"kg": 1, "s": -1},
    "kg/m3": {"kg": 1, "m": -3},
    "m2": {"m": 2},
    "A.h": {"s": 1, "A": 1, "factor": 3600},
}


#: Display units per unit: name -> factor (display value = factor * value).
DISPLAY_UNITS: dict[str, dict[str, float]] = {
    "rad": {"deg": 57.29577951308232},
    "rad/s": {"rpm": 9.549296585513721, "deg/s": 57.29577951308232},
}


def _check_table() -> None:
    vrs = [v.vr for v in VARIABLES]
    if len(set(vrs)) != len(vrs):
        raise AssertionError("duplicate value reference in the variable table")
    missing = {v.unit for v in VARIABLES} - set(UNITS)
    if missing:
        raise AssertionError(f"units without a definition: {sorted(missing)}")
    for v in VARIABLES:
        if v.display_unit and v.display_unit not in DISPLAY_UNITS.get(v.unit, {}):
            raise AssertionError(f"{v.name}: display unit {v.display_unit!r} is not one of {v.unit!r}'s")


_check_table()
