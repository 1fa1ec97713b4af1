"""The typed configuration of a scenario: what each table holds, and the checks on one table alone.

:mod:`cosim.scenario` reads and merges scenario files into these types and
checks what spans tables; :mod:`cosim.schema` documents every field (and a
test holds the two together).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal

import numpy as np

from sprayer_cosim.cosim.errors import ScenarioError, did_you_mean
from sprayer_cosim.cosim.estimation import EstimatorConfig
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.trajectories import Harmonic, from_mapping

Mode = Literal["tracking", "velocity"]
SignalKind = Literal["constant", "step", "ramp", "noise"]
TOP_KEYS = {
    "name",
    "base",
    "description",
    "mode",
    "duration",
    "reference",
    "start",
    "mpc",
    "sim",
    "inputs",
    "parameters",
    "seed",
    "controller",
    "measurement",
    "estimator",
    "plant",
    "path",
    "model",
    "field",
    "spray",
}
DEFAULT_MEASURED = ("x", "y", "alpha", "omega_L", "omega_R")  # pose plus the wheel encoders
#: the plant's interface, as SprayerRobot.fmu names it: what the master reads, sets and parameterises
PLANT_OUTPUTS = ("x", "y", "alpha", "v", "omega", "i_L", "i_R", "omega_L", "omega_R", "m_h")
PLANT_INPUTS = ("u_L", "u_R", "F_d", "T_d", "spray")
#: outputs beyond the paper's that the master records where the plant FMU has them (the battery, the slip)
PLANT_EXTRA_OUTPUTS = ("SoC", "U_bat", "I_bat", "slip_L", "slip_R")
PLANT_PARAMETERS = (*Parameters.__dataclass_fields__, "x0", "y0", "alpha0", "h_int")
PLANT_NAMES = (*PLANT_INPUTS, *PLANT_OUTPUTS, *PLANT_PARAMETERS)
MAX_HORIZON = 500  # prediction steps: beyond that the condensed matrices (2P x 2m, P x P) stop being small
CONTROLLERS = ("ltv-mpc", "kanayama-pi", "ltv-mpc-c")
#: how the master orders the data exchange (the engines' orders: docs/fmu.md, "Exchange order")
EXCHANGES = ("zero-delay", "one-step-late", "one-step-late-zero-start")
MEASURABLE = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha", "v", "omega", "m_h")
SIGNAL_NAMES = ("F_d", "T_d", "spray")
#: the keys of each kind of input signal (besides ``type``)
SIGNAL_KEYS = {
    "constant": ("value",),
    "step": ("value", "time", "before"),
    "ramp": ("time", "before", "slope"),
    "noise": ("value", "std", "period", "seed"),
}


@dataclasses.dataclass(frozen=True)
class MPCConfig:
    """Controller settings (paper sections 3.3-4; weights are our assumption, the paper gives none)."""

    P: int = 10
    m: int = 5
    Ts: float = 0.1
    W: tuple[float, ...] = (10.0, 10.0, 10.0)
    L: tuple[float, float] = (0.1, 0.1)
    v_max: float = 1.2
    omega_max: float = 1.2
    u_max: float = 1.0
    slack_weight: float = 1e4
    # beyond the paper's eq. 27 (condensed form only): weights on and bounds of the duty increments, a terminal cost
    du_weight: tuple[float, float] = (0.0, 0.0)  # on (delta u_L, delta u_R) per step
    du_max: float = 0.0  # |delta u| per control step; 0 means no bound
    du_bound: str = "hard"  # or "soft" (a slack with slack_weight)
    terminal: str = "lqr"  # "lqr": the LQR cost-to-go of the linearised model; "none": the paper's eq. 27
    # after this many failed solves in a row the robot stops (it brakes to rest and stays there); 0: never (assumed)
    safe_stop_after: int = 5
    # the safe stop's braking current per motor [A] (assumed: about half the stall current U_0 / (R_a + R_z))
    safe_stop_current: float = 3.0
    # the pose prediction's velocity: "lagged" (eq. 21: the velocity of the step before), "current" (the
    # velocity at the step, Euler) or "trapezoid" (the mean of the step's two ends); condensed form only
    velocity_model: str = "lagged"
    # a soft corridor on the predicted lateral error (across the reference's heading) [m]; 0: none. For a sprayer:
    # stay on the row; a slack with slack_weight (condensed form, tracking mode)
    corridor: float = 0.0
    # the corridor's slack weight (assumed): heavier ones destabilise the linearised pose model when the robot is
    # outside the corridor (measured on circle-feasible: 100 and more make it diverge)
    corridor_weight: float = 10.0
    # a soft bound on each motor's current |i_L|, |i_R| [A] over the horizon (a slack with slack_weight); 0: none,
    # the paper's eq. 27, which bounds no current. A value for a robot of one's own: its motors' rated current
    # (assumed; the paper gives none), below the stall current U_0 / (R_a + R_z) = 5.5 A of Table 1's motors
    i_max: float = 0.0

    def validate(self) -> None:
        if not isinstance(self.P, int) or self.P < 1:
            raise ScenarioError(f"mpc.P must be an integer >= 1, got {self.P!r}")
        if self.P > MAX_HORIZON:
            raise ScenarioError(
                f"mpc.P must be at most {MAX_HORIZON} steps ({MAX_HORIZON * self.Ts:g} s at Ts = {self.Ts:g} s), "
                f"got {self.P}: the prediction matrices grow with P^2"
            )
        if not isinstance(self.m, int) or self.m < 1:
            raise ScenarioError(f"mpc.m must be an integer >= 1, got {self.m!r}")
        if self.P < self.m:
            raise ScenarioError(f"mpc.P must be >= mpc.m (prediction horizon {self.P} < control horizon {self.m})")
        _positive("mpc.Ts", self.Ts)
        if len(self.W) not in (2, 3):
            raise ScenarioError(
                f"mpc.W must be 2 or 3 numbers (3 in tracking mode, 2 in velocity mode), got {list(self.W)!r}"
            )
        if any(not _finite(w) or w < 0 for w in self.W):
            raise ScenarioError(f"mpc.W must be non-negative weights (each >= 0), got {list(self.W)!r}")
        if len(self.L) != 2 or any(not _finite(w) or w <= 0 for w in self.L):
            raise ScenarioError(f"mpc.L must be 2 positive numbers, got {list(self.L)!r}")
        for key in ("v_max", "omega_max", "u_max", "slack_weight", "corridor_weight", "safe_stop_current"):
            _positive(f"mpc.{key}", getattr(self, key))
        if self.u_max > 1.0:
            raise ScenarioError(f"mpc.u_max must be <= 1 (the FMU saturates duties at 1), got {self.u_max}")
        if len(self.du_weight) != 2 or any(not _finite(w) or w < 0 for w in self.du_weight):
            raise ScenarioError(f"mpc.du_weight must be 2 non-negative numbers, got {list(self.du_weight)!r}")
        if not _finite(self.du_max) or self.du_max < 0:
            raise ScenarioError(f"mpc.du_max must be >= 0 (0: no bound), got {self.du_max!r}")
        if self.du_bound not in ("hard", "soft"):
            raise ScenarioError(f"mpc.du_bound must be 'hard' or 'soft', got {self.du_bound!r}")
        n = self.safe_stop_after
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ScenarioError(f"mpc.safe_stop_after must be an integer >= 0 (0: never), got {n!r}")
        if self.terminal not in ("lqr", "none"):
            raise ScenarioError(f"mpc.terminal must be 'lqr' or 'none', got {self.terminal!r}")
        if not _finite(self.i_max) or self.i_max < 0:
            raise ScenarioError(f"mpc.i_max must be a current >= 0 A (0: no bound), got {self.i_max!r}")
        if not _finite(self.corridor) or self.corridor < 0:
            raise ScenarioError(f"mpc.corridor must be >= 0 m (0: none), got {self.corridor!r}")
        if self.velocity_model not in ("lagged", "current", "trapezoid"):
            raise ScenarioError(
                f"mpc.velocity_model must be 'lagged', 'current' or 'trapezoid', got {self.velocity_model!r}"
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


def c_unsupported(config: MPCConfig) -> str | None:
    """Why the C MPC (``controller = "ltv-mpc-c"``) cannot run ``config`` (None if it can): what it leaves to Python."""
    W = config.W
    if config.terminal == "lqr" and len(W) == 3 and W[0] != W[1]:
        return (
            "mpc.terminal = 'lqr' with W_x != W_y (its Riccati equation turns with the heading: not in C yet); "
            "make W_x = W_y or set mpc.terminal = 'none'"
        )
    if config.corridor > 0:
        return "mpc.corridor (not in C yet); leave it 0"
    if config.velocity_model != "lagged":
        return f"mpc.velocity_model = {config.velocity_model!r} (C has eq. 21's 'lagged' model only)"
    return None


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Master-loop settings."""

    record_step: float = 0.01
    h_int: float = 1e-3
    fmi_version: int = 2  # which SprayerRobot.fmu the master drives: FMI 2.0 or 3.0
    # the order of the data exchange, as the co-simulation engines run it (docs/fmu.md, "Exchange order")
    exchange: str = "zero-delay"
    # a tracking run that ends more than this far from its reference [m] (at its end and on average over its
    # tail), and not half as far as it started, has lost the robot: run.json says so and `cosim run` warns;
    # 0: never (assumed)
    lost_m: float = 0.5

    def validate(self, Ts: float) -> None:
        if self.fmi_version not in (2, 3):
            raise ScenarioError(f"sim.fmi_version must be 2 or 3, got {self.fmi_version!r}")
        if self.exchange not in EXCHANGES:
            raise ScenarioError(f"sim.exchange must be one of {', '.join(EXCHANGES)}, got {self.exchange!r}")
        _positive("sim.record_step", self.record_step)
        _positive("sim.h_int", self.h_int)
        if not _finite(self.lost_m) or self.lost_m < 0:
            raise ScenarioError(f"sim.lost_m must be a distance >= 0 m (0: never), got {self.lost_m!r}")
        n = Ts / self.record_step
        if abs(n - round(n)) > 1e-9 * n or round(n) < 1:
            raise ScenarioError(
                f"sim.record_step must divide mpc.Ts = {Ts} into whole sub-steps, got {self.record_step}"
            )


@dataclasses.dataclass(frozen=True)
class MeasurementConfig:
    """What the controller sees: the FMU outputs plus Gaussian noise, ``delay`` control steps late.

    ``noise`` maps output names to standard deviations (in the output's unit);
    the noise is drawn from the scenario's ``seed``, so a run is repeatable.
    """

    noise: tuple[tuple[str, float], ...] = ()
    delay: int = 0
    outputs: tuple[str, ...] = DEFAULT_MEASURED  # what an estimator gets (the paper's MPC reads the full state)

    @property
    def noise_std(self) -> dict[str, float]:
        return dict(self.noise)

    def as_dict(self) -> dict:
        return {"noise": dict(self.noise), "delay": self.delay, "outputs": list(self.outputs)}


@dataclasses.dataclass(frozen=True)
class PathConfig:
    """``[path]``: follow the reference as a path, its progress governed (:mod:`cosim.governor`)."""

    follow: bool = False  # false: track the reference in time (the paper)
    speed: float = 0.0  # target ground speed [m/s]; 0: as fast as the bounds allow
    margin: float = 0.9  # the fraction of v_max, omega_max and u_max the governed reference may demand (assumed)
    wait: float = 1.0  # [m]: the progress halves at this position error (assumed)
    accel: float = 0.5  # [m/s^2]: how fast the governed ground speed may change (assumed)

    def validate(self) -> None:
        if not _finite(self.margin) or not 0 < self.margin <= 1:
            raise ScenarioError(f"path.margin must be in (0, 1], got {self.margin!r}")
        if not _finite(self.speed) or self.speed < 0:
            raise ScenarioError(f"path.speed must be >= 0 (0: as fast as feasible), got {self.speed!r}")
        _positive("path.wait", self.wait)
        _positive("path.accel", self.accel)


@dataclasses.dataclass(frozen=True)
class FieldConfig:
    """``[field]``: a field of straight rows, or a waypoint path, driven under path following (docs/field.md)."""

    rows: int = 0  # the rows' count; 0: no field (then waypoints, if any)
    length: float = 20.0  # [m]
    spacing: float = 0.75  # centre to centre [m]
    heading: float = 0.0  # the first row's direction of travel [rad]
    origin: tuple[float, float] = (0.0, 0.0)  # where the first row's centreline starts [m]
    side: str = "left"  # where the next rows lie, seen along the first row
    headland: float = 3.0  # room beyond each row's end for the turn [m]
    turn_radius: float = 0.0  # [m]; 0: the least the working speed allows, speed / (path.margin omega_max)
    lead_in: float = 1.0  # straight before the first row [m] (the robot comes up to speed)
    run_out: float = 1.0  # straight after the last row [m]
    speed: float = 0.5  # the working ground speed [m/s] (assumed: a spot sprayer's pace)
    waypoints: tuple[tuple[float, float], ...] = ()  # a path of points instead of rows; every leg is sprayed
    waypoints_file: str = ""  # a CSV of x,y beside the scenario, instead of waypoints

    @property
    def active(self) -> bool:
        return self.rows > 0 or bool(self.waypoints)

    def validate(self) -> None:
        if isinstance(self.rows, bool) or not isinstance(self.rows, int) or self.rows < 0:
            raise ScenarioError(f"field.rows must be an integer >= 0 (0: no rows), got {self.rows!r}")
        for key in ("length", "spacing", "headland", "speed"):
            _positive(f"field.{key}", getattr(self, key))
        for key in ("turn_radius", "lead_in", "run_out"):
            if not _finite(getattr(self, key)) or getattr(self, key) < 0:
                raise ScenarioError(f"field.{key} must be >= 0 m, got {getattr(self, key)!r}")
        if self.side not in ("left", "right"):
            raise ScenarioError(f"field.side must be 'left' or 'right', got {self.side!r}")
        if self.rows and self.waypoints:
            raise ScenarioError("field.rows and field.waypoints are two fields: give one (rows = 0 for waypoints)")


@dataclasses.dataclass(frozen=True)
class SprayConfig:
    """``[spray]``: the nozzle, its rate control and its valve logic (docs/field.md); used with a [field]."""

    rate: float = 200.0  # the target application rate [L/ha] (assumed: a herbicide band rate)
    swath: float = 0.75  # the sprayed width per pass [m], at most the row spacing
    pattern: str = "trapezoid"  # across the swath: uniform, trapezoid or gaussian
    edge: float = 0.2  # a trapezoid's ramps, as a fraction of the swath on each side (assumed)
    tau: float = 0.05  # the nozzle's flow lag [s] (assumed: a solenoid nozzle valve)
    flow_min: float = 0.05  # the nozzle's flow range [L/min] (assumed)
    flow_max: float = 1.5
    v_min: float = 0.1  # the valve closes below this ground speed [m/s] (assumed)

    def validate(self, spray_rate_l_min: float) -> None:
        for key in ("rate", "swath", "tau", "flow_max"):
            _positive(f"spray.{key}", getattr(self, key))
        for key in ("flow_min", "v_min"):
            if not _finite(getattr(self, key)) or getattr(self, key) < 0:
                raise ScenarioError(f"spray.{key} must be >= 0, got {getattr(self, key)!r}")
        if self.pattern not in ("uniform", "trapezoid", "gaussian"):
            raise ScenarioError(f"spray.pattern must be uniform, trapezoid or gaussian, got {self.pattern!r}")
        if not _finite(self.edge) or not 0 <= self.edge < 1:
            raise ScenarioError(f"spray.edge must be in [0, 1), got {self.edge!r}")
        if self.flow_min >= self.flow_max:
            raise ScenarioError(f"spray.flow_min ({self.flow_min:g}) must be below spray.flow_max ({self.flow_max:g})")
        if self.flow_max > spray_rate_l_min * (1 + 1e-9):
            raise ScenarioError(
                f"spray.flow_max = {self.flow_max:g} L/min is beyond what the valve passes fully open, "
                f"{spray_rate_l_min:.3g} L/min (rho A_pipe v_flow)"
            )


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """``[plant]``: the co-simulation FMU the master drives, if not the package's own SprayerRobot.fmu.

    ``names`` maps our variable names (the plant's inputs, outputs and
    parameters, as SprayerRobot.fmu names them) to the FMU's, for those that
    differ.
    """

    fmu: str = ""  # a path; relative to the scenario file's folder; "" is the package's SprayerRobot.fmu
    names: tuple[tuple[str, str], ...] = ()

    def as_dict(self) -> dict:
        return {"fmu": self.fmu, "names": dict(self.names)}


@dataclasses.dataclass(frozen=True)
class Signal:
    """A scalar time function: constant, step (at ``time``, from ``before`` to ``value``), ramp, or noise.

    ``noise``: ``value`` plus Gaussian noise of standard deviation ``std``,
    held over intervals of ``period`` seconds (for example a random force on
    the chassis: process noise for estimator tests). Its draws come from
    ``stream``: the scenario's seed (or the input's own ``seed``, where one is
    given) and the input's name, so two inputs never share draws, and a new
    scenario seed gives every input new ones.
    """

    kind: SignalKind = "constant"
    value: float = 0.0
    time: float = 0.0
    before: float = 0.0
    slope: float = 0.0
    std: float = 0.0
    period: float = 0.1
    seed: float | None = None  # the input's own seed; None: the scenario's
    stream: tuple[int, ...] = dataclasses.field(default=(0,), repr=False, compare=False)  # the draws' seed sequence

    def __call__(self, t: float) -> float:
        if self.kind == "constant":
            return self.value
        if self.kind == "step":
            return self.value if t >= self.time - 1e-12 else self.before
        if self.kind == "noise":
            return self.value + self.std * float(self._draws(int(t / self.period + 1e-9)))
        return self.before if t < self.time else self.before + self.slope * (t - self.time)

    def _draws(self, k: int) -> float:
        block, i = divmod(k, 4096)  # blocks of draws, each from (seed, block): any t, in any order
        cache = self.__dict__.setdefault("_cache", {})
        if block not in cache:
            cache[block] = np.random.default_rng([*self.stream, block]).standard_normal(4096)
        return cache[block][i]

    def as_dict(self) -> dict:
        fields = dataclasses.asdict(self)
        return {
            "type": self.kind,
            **{k: v for k, v in fields.items() if k not in ("kind", "stream") and not (k == "seed" and v is None)},
        }


def signal_stream(name: str, scenario_seed: int, own_seed: float | None = None) -> tuple[int, ...]:
    """The seed sequence of input ``name``'s noise: (the input's own seed or the scenario's, the name's CRC-32)."""
    import zlib

    return (int(scenario_seed if own_seed is None else own_seed), zlib.crc32(name.encode()))


@dataclasses.dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    mode: Mode
    duration: float
    reference_spec: dict
    start: tuple[float, float, float]
    mpc: MPCConfig
    sim: SimConfig
    inputs: dict[str, Signal]
    parameters: Parameters
    seed: int = 0
    source: str = "built-in"
    controller: str = "ltv-mpc"
    measurement: MeasurementConfig = MeasurementConfig()
    estimator: EstimatorConfig = EstimatorConfig()
    plant: PlantConfig = PlantConfig()
    path: PathConfig = PathConfig()
    field: FieldConfig = FieldConfig()
    spray: SprayConfig = SprayConfig()
    #: the field's path (models.field.FieldPlan), when there is a field; set by the scenario's validation
    field_plan: Any = dataclasses.field(default=None, compare=False, repr=False)
    #: what the controller, the estimator, the path governor and the brake believe of the plant: the plant's
    #: [parameters] with the scenario's [model] over them (so a Monte Carlo over the plant can keep a nominal model)
    model_overrides: tuple[tuple[str, float], ...] = ()
    #: the dotted keys that the scenario's files or overrides set (the rest are defaults; reports mark the
    #: defaults that the paper does not give as assumed, and only those)
    set_keys: frozenset[str] = frozenset()

    @property
    def reference(self) -> Harmonic:
        if self.field_plan is not None:
            return self.field_plan.path
        return from_mapping(self.reference_spec)

    @property
    def model(self) -> Parameters:
        """What the controller (its model, estimator, governor and brake) believes: the plant's, [model] over them."""
        return self.parameters.replace(**dict(self.model_overrides)) if self.model_overrides else self.parameters

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.mpc.Ts))

    def fmu_parameters(self) -> dict[str, float]:
        """Every FMU parameter of the scenario: the physical ones, the start pose and h_int."""
        p = self.parameters.as_dict()
        p.update(x0=self.start[0], y0=self.start[1], alpha0=self.start[2], h_int=self.sim.h_int)
        return p

    def as_dict(self) -> dict:
        """The scenario as run, in the TOML schema (for run.json)."""
        return {
            "name": self.name,
            "description": self.description,
            "mode": self.mode,
            "duration": self.duration,
            "seed": self.seed,
            "source": self.source,
            "controller": self.controller,
            "measurement": self.measurement.as_dict(),
            "estimator": dataclasses.asdict(self.estimator),
            "reference": self.reference_spec,
            "start": dict(zip(("x", "y", "alpha"), self.start, strict=True)),
            "mpc": dataclasses.asdict(self.mpc),
            "sim": dataclasses.asdict(self.sim),
            "inputs": {k: s.as_dict() for k, s in self.inputs.items()},
            "parameters": self.parameters.as_dict(),
            "model": dict(self.model_overrides),
            "plant": self.plant.as_dict(),
            "path": dataclasses.asdict(self.path),
            **(
                {"field": dataclasses.asdict(self.field), "spray": dataclasses.asdict(self.spray)}
                if self.field.active
                else {}
            ),
            "set_keys": sorted(self.set_keys),
        }


def unknown_key(where: str, key: str, known, what: str = "") -> str:
    """One line for an unknown key: where it is, the closest known key (dotted as ``where``), and every known key."""
    prefix = where[: len(where) - len(key)] if where.endswith(key) else ""
    hint = did_you_mean(key, known, show=lambda c: repr(prefix + c))
    return f"unknown key {where!r}{what}{hint} (known: {', '.join(known)})"


def _finite(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _positive(key: str, value: Any) -> None:
    if not _finite(value) or value <= 0:
        raise ScenarioError(f"{key} must be a positive number, got {value!r}")


def _number(key: str, value: Any) -> float:
    if not _finite(value):
        raise ScenarioError(f"{key} must be a finite number, got {value!r}")
    return float(value)
