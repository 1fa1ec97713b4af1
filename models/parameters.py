"""Physical parameters of the spraying robot, with units and provenance.

This module uses only the standard library so that the FMU build (which runs
before numpy is installed) can read the default values from it.

Every value the paper (Mekonen, Salau et al. 2024, Table 1) does not give is an
*assumption* and is marked ``source="assumed"``; reports print that column.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

Rule = Literal["positive", "nonnegative", "any"]


class ParameterError(ValueError):
    """A parameter value is missing, unknown, or breaks its physical rule."""


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """One row of the parameter table.

    Attributes
    ----------
    name : str
        Symbol used in code, the FMU and TOML files.
    value : float
        Default value, in ``unit``.
    unit : str
        SI unit.
    source : str
        ``"paper Table 1"`` or ``"assumed"`` (with the reason in ``note``).
    rule : {"positive", "nonnegative", "any"}
        The physical rule a value must obey (and be finite; ``any``: finite only).
    description : str
        What the parameter is.
    note : str
        Why an assumed value was chosen.
    upper : float or None
        The largest value allowed (a fraction's 1), where there is one.
    """

    name: str
    value: float
    unit: str
    source: str
    rule: Rule
    description: str
    note: str = ""
    upper: float | None = None

    @property
    def assumed(self) -> bool:
        return self.source == "assumed"


PAPER = "paper Table 1"
ASSUMED = "assumed"

#: The parameter table of docs/design.md section 2, in its order.
SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec("R_a", 4.0, "Ohm", PAPER, "positive", "armature winding resistance"),
    ParameterSpec("L_a", 0.024, "H", PAPER, "positive", "armature inductance"),
    ParameterSpec("K_b", 0.1, "V.s/rad", PAPER, "positive", "motor constant (back-emf = torque constant)"),
    ParameterSpec("R_z", 0.4, "Ohm", PAPER, "nonnegative", "shared source resistance"),
    ParameterSpec("U_0", 24.0, "V", PAPER, "positive", "source voltage"),
    ParameterSpec("J_m", 0.0025, "kg.m2", PAPER, "positive", "rotor inertia"),
    ParameterSpec("K_r", 5e-5, "N.m.s/rad", PAPER, "nonnegative", "rotor viscous friction"),
    ParameterSpec("P_G", 25.0, "1", PAPER, "positive", "gear ratio"),
    ParameterSpec("r_w", 0.17, "m", ASSUMED, "positive", "wheel radius", "typical field-robot wheel"),
    ParameterSpec("m_b", 30.0, "kg", ASSUMED, "positive", "body mass", "small field robot"),
    ParameterSpec("m_h0", 10.0, "kg", ASSUMED, "nonnegative", "initial herbicide mass", "10 L tank"),
    ParameterSpec("J_B", 3.0, "kg.m2", ASSUMED, "positive", "chassis yaw inertia", "0.8 m x 0.6 m body"),
    ParameterSpec("L_L", 0.25, "m", ASSUMED, "positive", "left wheel to point B", "0.5 m track, B midway"),
    ParameterSpec("L_R", 0.25, "m", ASSUMED, "positive", "right wheel to point B", "0.5 m track, B midway"),
    ParameterSpec(
        "K_v",
        20.0,
        "N.s/m",
        ASSUMED,
        "nonnegative",
        "translational resistance",
        "rolling resistance about 0.05 m g at 1 m/s",
    ),
    ParameterSpec(
        "K_w",
        1.5,
        "N.m.s/rad",
        ASSUMED,
        "nonnegative",
        "resistance to turning",
        "chosen so omega = 1 rad/s is reachable",
    ),
    ParameterSpec("rho", 1000.0, "kg/m3", ASSUMED, "positive", "herbicide density", "water-based spray"),
    ParameterSpec("A_pipe", 1.0e-5, "m2", ASSUMED, "nonnegative", "spray pipe cross-section", "gives 0.05 kg/s"),
    ParameterSpec("v_flow", 5.0, "m/s", ASSUMED, "nonnegative", "flow speed in the pipe", "0.5 kg drained in 10 s"),
    # the ground (beyond the paper): each 0 by default, which leaves the paper's plant exactly as it is
    ParameterSpec(
        "C_rr",
        0.0,
        "1",
        ASSUMED,
        "nonnegative",
        "Coulomb rolling resistance coefficient (force C_rr m g cos(slope) against the motion)",
        "0: none, the paper's plant; about 0.05-0.15 on field soil",
    ),
    ParameterSpec("grade_x", 0.0, "1", ASSUMED, "any", "ground slope along world x (rise over run)", "0: flat"),
    ParameterSpec("grade_y", 0.0, "1", ASSUMED, "any", "ground slope along world y (rise over run)", "0: flat"),
    # the battery (beyond the paper): Q_bat = R_bat = 0 and a full pack leave the paper's ideal U_0 supply
    ParameterSpec(
        "Q_bat",
        0.0,
        "A.h",
        ASSUMED,
        "nonnegative",
        "battery capacity; the state of charge drains with the supply current",
        "0: an ideal source that never drains, the paper's; about 20 A h for a small field robot's pack",
    ),
    ParameterSpec(
        "R_bat",
        0.0,
        "Ohm",
        ASSUMED,
        "nonnegative",
        "battery internal resistance: the supply sags by R_bat times its current",
        "0: no sag, the paper's; about 0.05-0.2 Ohm for a 24 V pack",
    ),
    ParameterSpec(
        "ocv_drop",
        0.15,
        "1",
        ASSUMED,
        "nonnegative",
        "open-circuit voltage lost from full to empty, as a fraction of U_0 (the curve in docs/design.md)",
        "a lead-acid or NMC pack loses about 15 % of its voltage over its charge",
        1.0,
    ),
    ParameterSpec("SoC0", 1.0, "1", ASSUMED, "nonnegative", "initial state of charge (0..1)", "a full pack", 1.0),
    # traction (beyond the paper): mu = 0 is rolling without slip, the paper's plant
    ParameterSpec(
        "mu",
        0.0,
        "1",
        ASSUMED,
        "nonnegative",
        "peak traction coefficient of wheel on ground (longitudinal slip; the traction curve in docs/design.md)",
        "0: rolling without slip, the paper's; about 0.6-0.8 on dry soil, 0.3-0.4 on wet clay",
    ),
    ParameterSpec(
        "s_0",
        0.1,
        "1",
        ASSUMED,
        "positive",
        "slip constant of the traction curve F = mu N (1 - exp(-s / s_0)) (Janosi-Hanamoto's form)",
        "about 0.05-0.2 on agricultural soil",
    ),
)

#: gravity [m/s^2], and the speed below which Coulomb rolling resistance fades to 0 (tanh(v / V_COULOMB)) [m/s]
GRAVITY = 9.81
V_COULOMB = 0.01
#: the speed [m/s] below which a wheel's slip is measured against it, not against the wheel's own speed (so the
#: slip stays finite at rest)
V_SLIP = 0.1

SPEC_BY_NAME: dict[str, ParameterSpec] = {s.name: s for s in SPECS}


@dataclasses.dataclass(frozen=True)
class Parameters:
    """A validated, immutable parameter set (SI units).

    Build with :meth:`default`, :meth:`from_mapping` or :meth:`from_toml`;
    derive variants with :meth:`replace`. Construction validates every value.
    """

    R_a: float = SPEC_BY_NAME["R_a"].value
    L_a: float = SPEC_BY_NAME["L_a"].value
    K_b: float = SPEC_BY_NAME["K_b"].value
    R_z: float = SPEC_BY_NAME["R_z"].value
    U_0: float = SPEC_BY_NAME["U_0"].value
    J_m: float = SPEC_BY_NAME["J_m"].value
    K_r: float = SPEC_BY_NAME["K_r"].value
    P_G: float = SPEC_BY_NAME["P_G"].value
    r_w: float = SPEC_BY_NAME["r_w"].value
    m_b: float = SPEC_BY_NAME["m_b"].value
    m_h0: float = SPEC_BY_NAME["m_h0"].value
    J_B: float = SPEC_BY_NAME["J_B"].value
    L_L: float = SPEC_BY_NAME["L_L"].value
    L_R: float = SPEC_BY_NAME["L_R"].value
    K_v: float = SPEC_BY_NAME["K_v"].value
    K_w: float = SPEC_BY_NAME["K_w"].value
    rho: float = SPEC_BY_NAME["rho"].value
    A_pipe: float = SPEC_BY_NAME["A_pipe"].value
    v_flow: float = SPEC_BY_NAME["v_flow"].value
    C_rr: float = SPEC_BY_NAME["C_rr"].value
    grade_x: float = SPEC_BY_NAME["grade_x"].value
    grade_y: float = SPEC_BY_NAME["grade_y"].value
    Q_bat: float = SPEC_BY_NAME["Q_bat"].value
    R_bat: float = SPEC_BY_NAME["R_bat"].value
    ocv_drop: float = SPEC_BY_NAME["ocv_drop"].value
    SoC0: float = SPEC_BY_NAME["SoC0"].value
    mu: float = SPEC_BY_NAME["mu"].value
    s_0: float = SPEC_BY_NAME["s_0"].value

    def __post_init__(self) -> None:
        for spec in SPECS:
            raw = getattr(self, spec.name)
            if isinstance(raw, bool) or not isinstance(raw, int | float):
                raise ParameterError(f"parameter {spec.name} must be a number, got {raw!r}")
            value = float(raw)
            object.__setattr__(self, spec.name, value)
            check_value(spec.name, value)

    # -- construction -----------------------------------------------------
    @classmethod
    def default(cls) -> Parameters:
        return cls()

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], base: Parameters | None = None) -> Parameters:
        """Override ``base`` (default: the defaults) with ``values``; unknown names are refused."""
        unknown = sorted(set(values) - set(SPEC_BY_NAME))
        if unknown:
            raise ParameterError(f"unknown parameter {unknown[0]!r}; known: {', '.join(SPEC_BY_NAME)}")
        return dataclasses.replace(base or cls(), **dict(values))

    @classmethod
    def from_toml(cls, path: str | Path, table: str | None = "parameters") -> Parameters:
        """Read overrides from a TOML file (its ``[parameters]`` table, or the top level)."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise ParameterError(f"parameter file {path} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"parameter file {path} is not valid TOML: {exc}") from None
        if table is not None:
            data = data.get(table, {})
        return cls.from_mapping(data)

    def replace(self, **changes: float) -> Parameters:
        return self.from_mapping(changes, base=self)

    # -- views --------------------------------------------------------------
    def as_dict(self) -> dict[str, float]:
        return {s.name: getattr(self, s.name) for s in SPECS}

    # -- derived quantities (docs/design.md section 2) --------------------------
    @property
    def r_G(self) -> float:
        """Wheel radius over gear ratio [m]: wheel ground speed per motor-shaft rad/s."""
        return self.r_w / self.P_G

    @property
    def D(self) -> float:
        """Track width L_L + L_R [m]."""
        return self.L_L + self.L_R

    @property
    def spray_rate(self) -> float:
        """Mass flow with the valve fully open, rho A_pipe v_flow [kg/s]."""
        return self.rho * self.A_pipe * self.v_flow


def check_value(name: str, value: float) -> None:
    """Raise :class:`ParameterError` naming ``name`` if ``value`` breaks its rule."""
    spec = SPEC_BY_NAME[name]
    if not math.isfinite(value):
        raise ParameterError(f"parameter {name} must be finite, got {value!r}")
    if spec.rule == "positive" and value <= 0:
        raise ParameterError(f"parameter {name} must be positive ({spec.description}), got {value!r}")
    if spec.rule == "nonnegative" and value < 0:
        raise ParameterError(f"parameter {name} must be non-negative ({spec.description}), got {value!r}")
    if spec.upper is not None and value > spec.upper:
        raise ParameterError(f"parameter {name} must be at most {spec.upper:g} ({spec.description}), got {value!r}")


def assumed_parameters() -> list[ParameterSpec]:
    """The rows whose values the paper does not give."""
    return [s for s in SPECS if s.assumed]
