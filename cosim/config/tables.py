"""The tables of a scenario that set the controller and the master: ``[mpc]``, ``[sim]``, ``[estimator]``,
``[measurement]``, ``[path]`` and ``[plant]``; each setting declared once (:func:`cosim.config.spec.setting`).

The field's tables are :mod:`cosim.config.spraying`; the scenario that holds
them all, :mod:`cosim.config.settings`. Values the paper does not give are
marked "(assumed)" in their meaning, which the report repeats.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import ClassVar

from sprayer_cosim.cosim.config.spec import (
    at_least,
    check_instance,
    each,
    finite,
    interval,
    one_of,
    positive,
    setting,
    unknown_key,
    whole_at_least,
)
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.models.parameters import Parameters

#: a docs row: (dotted key, type, unit, allowed range, meaning)
Row = tuple[str, str, str, str, str]

MAX_HORIZON = 500  # prediction steps: beyond that the condensed matrices (2P x 2m, P x P) stop being small
#: how the master orders the data exchange (the engines' orders: docs/fmu.md, "Exchange order")
EXCHANGES = ("zero-delay", "one-step-late", "one-step-late-zero-start")
MEASURABLE = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha", "v", "omega", "m_h")
DEFAULT_MEASURED = ("x", "y", "alpha", "omega_L", "omega_R")  # pose plus the wheel encoders
#: the plant's interface, as SprayerRobot.fmu names it: what the master reads, sets and parameterises
PLANT_OUTPUTS = ("x", "y", "alpha", "v", "omega", "i_L", "i_R", "omega_L", "omega_R", "m_h")
PLANT_INPUTS = ("u_L", "u_R", "F_d", "T_d", "spray")
#: outputs beyond the paper's that the master records where the plant FMU has them (the battery, the slip)
PLANT_EXTRA_OUTPUTS = ("SoC", "U_bat", "I_bat", "slip_L", "slip_R")
PLANT_PARAMETERS = (*Parameters.__dataclass_fields__, "x0", "y0", "alpha0", "h_int")
PLANT_NAMES = (*PLANT_INPUTS, *PLANT_OUTPUTS, *PLANT_PARAMETERS)

_TERMINAL_DOC = (
    "terminal weight: the LQR cost-to-go, or none (the paper's eq. 27). The paper's scenarios and circle-feasible "
    "set none; the fields, and a file without a base, get lqr, whose Riccati solve each step costs several times the "
    "time per step: on the eight 6.2 ms against 0.71 ms median (`cosim run eight --set mpc.terminal=lqr`; in C, "
    "0.14 ms)"
)
_I_MAX_DOC = (
    "a soft bound on each motor's |current| at the controller's samples over the horizon (a slack at slack_weight; "
    "Python and C); 0: none, the paper's eq. 27. Set it to your motors' rated current (the paper gives none; below "
    "the stall current U_0 / (R_a + R_z) = 5.5 A of Table 1's motors); between samples the current can rise past it "
    "(8 % on velocity-step at 3 A)"
)

_DELAY_DOC = (
    "plan each step's duties one step ahead: from the state predicted at t_k + Ts through the model, with the duty "
    "applied over the step, and apply them at t_k + Ts. The controller then has a step to compute (a real robot's "
    'delay) and acts the same in every exchange order (docs/fmu.md, "Delay compensation"); false: the duties of '
    "t_k from the outputs at t_k (the paper). The exported closed-loop SSP has it on unless the scenario sets it"
)


@dataclasses.dataclass(frozen=True)
class MPCConfig:
    """``[mpc]``: the controller (paper sections 3.3-4; the weights are our assumption, the paper gives none)."""

    P: int = setting(10, "steps", "prediction horizon", rule=whole_at_least(1), range="1..500, >= m")
    m: int = setting(5, "steps", "control horizon: the moves are held after m", rule=whole_at_least(1), range="1..P")
    Ts: float = setting(0.1, "s", "sample time of the controller (the communication step)", rule=positive())
    W: tuple[float, ...] = setting(
        (10.0, 10.0, 10.0),
        "1/m^2, 1/m^2, 1/rad^2",
        "output weights on (e_x, e_y, e_alpha); in velocity mode the first two weigh (e_v, e_omega)",
        rule=each(at_least(0.0), (), "non-negative weights (each >= 0)"),
        type_text="list of 3 floats",
    )
    L: tuple[float, float] = setting(
        (0.1, 0.1),
        "1",
        "weights on the duty moves (u_L, u_R) (assumed)",
        rule=each(positive(), (2,), "2 positive numbers"),
        type_text="list of 2 floats",
    )
    v_max: float = setting(1.2, "m/s", "soft bound on |v| over the horizon", rule=positive())
    omega_max: float = setting(1.2, "rad/s", "soft bound on |omega| over the horizon", rule=positive())
    u_max: float = setting(
        1.0,
        "1",
        "hard bound on the duties |u_L|, |u_R|",
        rule=interval(0.0, 1.0, "(]", says="in (0, 1] (> 0, and <= 1: the FMU saturates duties at 1)"),
    )
    slack_weight: float = setting(1e4, "", "weight of the soft bounds' slacks (exact penalty)", rule=positive())
    # beyond the paper's eq. 27 (condensed form only): weights on and bounds of the duty increments, a terminal cost
    du_weight: tuple[float, float] = setting(
        (0.0, 0.0),
        "1",
        "weights on the duty increments (beyond eq. 27)",
        rule=each(at_least(0.0), (2,), "2 non-negative numbers"),
        type_text="list of 2 floats",
    )
    du_max: float = setting(
        0.0,
        "1 per step",
        "bound on |delta u| per control step (beyond eq. 27)",
        rule=at_least(0.0, ">= 0 (0: no bound)", ">= 0 (0: none)"),
    )
    du_bound: str = setting("hard", "", "how du_max binds", rule=one_of("hard", "soft"))
    terminal: str = setting("lqr", "", _TERMINAL_DOC, rule=one_of("lqr", "none"))
    safe_stop_after: int = setting(
        5,
        "solves",
        "after this many failed solves in a row, the robot brakes to rest and stays there, its spray valve closed; "
        "0: never (assumed)",
        rule=whole_at_least(0, "an integer >= 0 (0: never)"),
    )
    safe_stop_current: float = setting(
        3.0, "A", "the safe stop's braking current per motor (assumed: about half the stall current)", rule=positive()
    )
    velocity_model: str = setting(
        "lagged",
        "",
        "the pose prediction's velocity: eq. 21's of the step before, the step's own (Euler), or the mean of its ends",
        rule=one_of("lagged", "current", "trapezoid"),
    )
    corridor: float = setting(
        0.0,
        "m",
        "a soft corridor on the predicted lateral error (stay on the row; a slack at slack_weight); 0: none",
        rule=at_least(0.0, ">= 0 m (0: none)"),
    )
    corridor_weight: float = setting(
        10.0,
        "",
        "the corridor slack's weight (assumed; on circle-feasible 100 and more make the linearised pose model "
        "diverge when the robot is outside the corridor)",
        rule=positive(),
    )
    i_max: float = setting(0.0, "A", _I_MAX_DOC, rule=at_least(0.0, "a current >= 0 A (0: no bound)"))
    delay_compensation: bool = setting(False, "", _DELAY_DOC)
    solver: str = setting(
        "clarabel",
        "",
        "the Python MPC's QP solver on the same problem: Clarabel (interior point, the default) or DAQP (dual active "
        "set, dense; installed with the project); the C controller has its own",
        rule=one_of("clarabel", "daqp"),
    )

    def validate(self) -> None:
        check_instance(self, "mpc")
        if self.P > MAX_HORIZON:
            raise ScenarioError(
                f"mpc.P must be at most {MAX_HORIZON} steps ({MAX_HORIZON * self.Ts:g} s at Ts = {self.Ts:g} s), "
                f"got {self.P}: the prediction matrices grow with P^2"
            )
        if self.P < self.m:
            raise ScenarioError(f"mpc.P must be >= mpc.m (prediction horizon {self.P} < control horizon {self.m})")
        if len(self.W) not in (2, 3):
            raise ScenarioError(
                f"mpc.W must be 2 or 3 numbers (3 in tracking mode, 2 in velocity mode), got {list(self.W)!r}"
            )
        if self.velocity_model != "lagged" and self.terminal == "lqr":
            raise ScenarioError(
                "mpc.terminal = 'lqr' is the cost-to-go of eq. 21's lagged model; with "
                f"mpc.velocity_model = {self.velocity_model!r} set mpc.terminal = 'none'"
            )

    @property
    def beyond_paper(self) -> bool:
        """True when the cost or the bounds go beyond eq. 27 (then only the condensed form applies)."""
        return (
            self.terminal != "none"
            or any(self.du_weight)
            or self.du_max > 0
            or self.velocity_model != "lagged"
            or self.corridor > 0
            or self.i_max > 0
        )


_EXCHANGE_DOC = (
    "the order of the data exchange: the controller reads the plant at the same instant (zero-delay), or its duties "
    "come from the plant outputs of the instant before, after an initial exchange (one-step-late: libcosim, Ecos) or "
    "from inputs starting at 0 (one-step-late-zero-start: FMPy's simulate_ssp; its signal source's inputs to the "
    "plant start at 0 too)"
)
_LOST_DOC = (
    "a tracking run whose position error ends beyond this (at the end and over the tail), not half as far as it "
    "started and not closing in over the tail, has lost the robot: run.json's `lost` says since when, its mission "
    "fails (`cosim run` exits 1) and `cosim review` fails (assumed)"
)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """``[sim]``: the master loop."""

    record_step: float = setting(
        0.01, "s", "grid of the recorded time series (sub-steps of Ts)", rule=positive(), range="> 0, divides mpc.Ts"
    )
    h_int: float = setting(
        1e-3, "s", "the FMU's largest RK4 substep", rule=positive(), range="> 0, <= RK4's limit (14 ms at the defaults)"
    )
    fmi_version: int = setting(2, "", "which SprayerRobot.fmu the master drives", rule=one_of(2, 3))
    exchange: str = setting(
        "zero-delay", "", _EXCHANGE_DOC, rule=one_of(*EXCHANGES, says=f"one of {', '.join(EXCHANGES)}")
    )
    lost_m: float = setting(0.5, "m", _LOST_DOC, rule=at_least(0.0, "a distance >= 0 m (0: never)", ">= 0 (0: never)"))
    track_tolerance: float = setting(
        0.05,
        "m",
        "`cosim review` warns when the run's mean position error over its tail is beyond this: what the task "
        "allows (assumed: a row sprayer keeps its band within some centimetres; 0: no such check)",
        rule=at_least(0.0, "a distance >= 0 m (0: no check)", ">= 0 (0: no check)"),
    )
    plausible_current: float = setting(
        50.0,
        "A",
        "`cosim run` warns when a motor's stall current U_0 / (R_a + R_z) is beyond this: a drive of a field robot's "
        "size (Table 1's motors stall at 5.5 A) draws no more, so the parameters likely hold a typo (assumed)",
        rule=positive(),
    )

    def validate(self, Ts: float) -> None:
        check_instance(self, "sim")
        n = Ts / self.record_step
        if abs(n - round(n)) > 1e-9 * n or round(n) < 1:
            raise ScenarioError(
                f"sim.record_step must divide mpc.Ts = {Ts} into whole sub-steps, got {self.record_step}"
            )


@dataclasses.dataclass(frozen=True)
class EstimatorConfig:
    """``[estimator]``: the state estimator. Every standard deviation is an assumption, per control step."""

    type: str = setting(
        "none", "", "none: the paper's full state; kf along the reference; ekf", rule=one_of("none", "kf", "ekf")
    )
    disturbance: bool = setting(
        True, "", "integrating disturbance states on the chassis force and torque (offset-free)"
    )
    q_force: float = setting(0.5, "N", "process noise: white force on the chassis, per step (assumed)", rule=positive())
    q_torque: float = setting(0.1, "N.m", "process noise: white yaw torque (assumed)", rule=positive())
    q_dist_force: float = setting(1.0, "N", "random-walk step of the force disturbance (assumed)", rule=positive())
    q_dist_torque: float = setting(0.1, "N.m", "random-walk step of the torque disturbance (assumed)", rule=positive())
    q_pose: float = setting(1e-4, "m or rad", "pose slip per step (assumed)", rule=positive())
    p0_pose: float = setting(0.05, "m or rad", "initial pose uncertainty (assumed)", rule=positive())
    p0_speed: float = setting(1.0, "rad/s", "initial shaft-speed uncertainty (assumed)", rule=positive())
    p0_current: float = setting(0.5, "A", "initial current uncertainty (assumed)", rule=positive())
    p0_dist_force: float = setting(10.0, "N", "initial force-disturbance uncertainty (assumed)", rule=positive())
    p0_dist_torque: float = setting(1.0, "N.m", "initial torque-disturbance uncertainty (assumed)", rule=positive())
    n_sub: int = setting(
        10, "", "sub-steps of the pose integration per control step", kind="whole", rule=positive(), range=">= 1"
    )


@dataclasses.dataclass(frozen=True)
class MeasurementConfig:
    """``[measurement]``: what the controller sees: the FMU outputs plus Gaussian noise, ``delay`` control steps late.

    ``noise`` maps output names to standard deviations (in the output's unit);
    the noise is drawn from the scenario's ``seed``, so a run is repeatable.
    A map of outputs rather than fixed fields: its keys are declared in
    :attr:`KEYS` (the docs' rows) beside :meth:`from_table`, their checks.
    """

    #: (dotted key, type, unit, allowed range, meaning) of each key, as docs/scenarios.md shows it
    KEYS: ClassVar[list[Row]] = [
        (
            "measurement.outputs",
            "list of strings",
            "",
            "FMU outputs",
            "what an estimator gets (default: x, y, alpha, omega_L, omega_R)",
        ),
        ("measurement.noise.<output>", "float", "the output's", ">= 0", "standard deviation of Gaussian noise on it"),
        ("measurement.delay", "int", "control steps", ">= 0", "the controller sees the outputs this many steps late"),
    ]

    noise: tuple[tuple[str, float], ...] = ()
    delay: int = 0
    outputs: tuple[str, ...] = DEFAULT_MEASURED  # what an estimator gets (the paper's MPC reads the full state)

    @property
    def noise_std(self) -> dict[str, float]:
        return dict(self.noise)

    def as_dict(self) -> dict:
        return {"noise": dict(self.noise), "delay": self.delay, "outputs": list(self.outputs)}

    @classmethod
    def from_table(cls, table: dict) -> MeasurementConfig:
        bad = sorted(set(table) - {"noise", "delay", "outputs"})
        if bad:
            raise ScenarioError(unknown_key(f"measurement.{bad[0]}", bad[0], ("noise", "delay", "outputs")))
        outputs = table.get("outputs", list(DEFAULT_MEASURED))
        if not isinstance(outputs, list) or not outputs or any(o not in MEASURABLE for o in outputs):
            raise ScenarioError(
                f"measurement.outputs must be a non-empty list of {', '.join(MEASURABLE)}; got {outputs!r}"
            )
        noise = table.get("noise", {})
        if not isinstance(noise, dict):
            raise ScenarioError(f"measurement.noise must be a table of output = standard deviation, got {noise!r}")
        for k, v in noise.items():
            if k not in MEASURABLE:
                raise ScenarioError(f"unknown output 'measurement.noise.{k}'; outputs: {', '.join(MEASURABLE)}")
            if not finite(v) or v < 0:
                raise ScenarioError(f"measurement.noise.{k} must be a standard deviation >= 0, got {v!r}")
        delay = table.get("delay", 0)
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
            raise ScenarioError(f"measurement.delay must be a whole number of control steps >= 0, got {delay!r}")
        noise_t = tuple((k, float(noise[k])) for k in MEASURABLE if k in noise)
        return cls(noise_t, delay, tuple(o for o in MEASURABLE if o in outputs))


#: a position's range: far beyond any field in metres (a UTM northing is below 1e7 m), short of what overflows
_COORDINATE = "a coordinate within 1e7 m of the origin (a UTM coordinate fits)"


@dataclasses.dataclass(frozen=True)
class StartConfig:
    """``[start]``: the robot's initial pose (at rest)."""

    x: float = setting(0.0, "m", "initial x of the robot", rule=interval(-1e7, 1e7, says=_COORDINATE))
    y: float = setting(0.0, "m", "initial y", rule=interval(-1e7, 1e7, says=_COORDINATE))
    alpha: float = setting(0.0, "rad", "initial heading", range="finite")


#: the processors the C controller runs on in the loop (fmu/targets.py)
PIL_TARGETS = ("none", "host", "host-float", "aarch64", "cortex-m7", "cortex-m4f")


@dataclasses.dataclass(frozen=True)
class PILConfig:
    """``[pil]``: the C controller on an emulated processor, processor-in-the-loop (:mod:`cosim.sim.pil`)."""

    target: str = setting(
        "none",
        "",
        "the processor the C controller (controller = 'ltv-mpc-c') runs on, the master exchanging frames with it "
        "each step: host (a native program), host-float (its single-precision build), aarch64 (Linux, under "
        "qemu-aarch64), cortex-m7 (bare, under qemu-system-arm, its instructions counted), cortex-m4f (the same, "
        "the single-precision build); none: in the master's process, as SprayerMPC.fmu",
        rule=one_of(*PIL_TARGETS),
    )
    timeout: float = setting(10.0, "s", "how long the master waits for the target's answer to a frame", rule=positive())


@dataclasses.dataclass(frozen=True)
class PathConfig:
    """``[path]``: follow the reference as a path, its progress governed (:mod:`cosim.control.governor`)."""

    follow: bool = setting(
        False, "", "follow the reference as a path, its progress governed (false: in time, the paper)"
    )
    speed: float = setting(
        0.0,
        "m/s",
        "target ground speed of the governed reference; 0: as fast as the bounds allow",
        rule=at_least(0.0, ">= 0 (0: as fast as feasible)"),
    )
    margin: float = setting(
        0.9,
        "",
        "the fraction of v_max, omega_max, u_max the reference may demand (assumed)",
        rule=interval(0.0, 1.0, "(]"),
    )
    wait: float = setting(
        1.0, "m", "the progress halves at this position error: the reference waits (assumed)", rule=positive()
    )
    accel: float = setting(0.5, "m/s^2", "how fast the governed ground speed may change (assumed)", rule=positive())

    def validate(self) -> None:
        check_instance(self, "path")


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """``[plant]``: the co-simulation FMU the master drives, if not the package's own SprayerRobot.fmu.

    ``names`` maps our variable names (the plant's inputs, outputs and
    parameters, as SprayerRobot.fmu names them) to the FMU's, for those that
    differ.
    """

    #: (dotted key, type, unit, allowed range, meaning) of each key, as docs/scenarios.md shows it
    KEYS: ClassVar[list[Row]] = [
        (
            "plant.fmu",
            "string",
            "",
            "a co-simulation FMU with the plant's inputs and outputs",
            "the FMU the master drives; a path relative to the scenario file; default: the package's SprayerRobot.fmu",
        ),
        (
            "plant.names.<our name>",
            "string",
            "",
            "the FMU's variable",
            "the FMU's name of one of our inputs, outputs or parameters, where it names it otherwise",
        ),
    ]

    fmu: str = ""  # a path; relative to the scenario file's folder; "" is the package's SprayerRobot.fmu
    names: tuple[tuple[str, str], ...] = ()

    def as_dict(self) -> dict:
        return {"fmu": self.fmu, "names": dict(self.names)}

    @classmethod
    def from_table(cls, table: dict, source: str) -> PlantConfig:
        bad = sorted(set(table) - {"fmu", "names"})
        if bad:
            raise ScenarioError(unknown_key(f"plant.{bad[0]}", bad[0], ("fmu", "names")))
        fmu = table.get("fmu", "")
        if not isinstance(fmu, str):
            raise ScenarioError(f"plant.fmu must be a path to an FMU, got {fmu!r}")
        if fmu:
            path = Path(fmu).expanduser()
            if not path.is_absolute() and source != "built-in":
                path = Path(source).resolve().parent / path  # relative to the scenario file
            if not path.is_file():
                raise ScenarioError(f"plant.fmu: no such file {str(path)!r}")
            fmu = str(path.resolve())
        names = table.get("names", {})
        if not isinstance(names, dict):
            raise ScenarioError(f"plant.names must be a table of our name = the FMU's name, got {names!r}")
        for k, v in names.items():
            if k not in PLANT_NAMES:
                raise ScenarioError(unknown_key(f"plant.names.{k}", k, PLANT_NAMES))
            if not isinstance(v, str) or not v:
                raise ScenarioError(f"plant.names.{k} must be the FMU's variable name, got {v!r}")
        return cls(fmu, tuple(sorted(names.items())))
