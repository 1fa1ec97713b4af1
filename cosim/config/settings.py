"""A scenario as run: its top-level settings, its input signals, and the :class:`Scenario` that holds its tables.

:mod:`cosim.config.scenario` reads and merges scenario files into these types
and checks what spans tables; the tables are :mod:`cosim.config.tables` and
:mod:`cosim.config.spraying`, each setting declared once
(:mod:`cosim.config.spec`), and :mod:`cosim.config.schema` documents them.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar, Literal

import numpy as np

from sprayer_cosim.cosim.config.spec import Rule, one_of, positive, setting, whole_at_least
from sprayer_cosim.cosim.config.spraying import FieldConfig, SprayConfig
from sprayer_cosim.cosim.config.tables import (
    EstimatorConfig,
    MeasurementConfig,
    MPCConfig,
    PathConfig,
    PILConfig,
    PlantConfig,
    SimConfig,
)
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.trajectories import Harmonic, from_mapping

Mode = Literal["tracking", "velocity"]
SignalKind = Literal["constant", "step", "ramp", "noise"]
TABLES = (
    "reference", "start", "mpc", "sim", "inputs", "parameters", "measurement", "estimator", "plant", "path", "model",
    "field", "spray", "pil",
)  # fmt: skip
CONTROLLERS = ("ltv-mpc", "kanayama-pi", "ltv-mpc-c")
SIGNAL_NAMES = ("F_d", "T_d", "spray")
#: the keys of each kind of input signal (besides ``type``)
SIGNAL_KEYS = {
    "constant": ("value",),
    "step": ("value", "time", "before"),
    "ramp": ("time", "before", "slope"),
    "noise": ("value", "std", "period", "seed"),
}


@dataclasses.dataclass(frozen=True)
class TopLevel:
    """A scenario's top-level keys besides its tables (checked by :func:`cosim.config.validate.validate`)."""

    name: str = setting(
        "",
        "",
        "the run's name: its result folder is OUT/<name>/ (default: the file's stem)",
        rule=Rule("no '/'", "a non-empty string without '/'", lambda v: bool(v) and "/" not in v, ("a/b",), ("run",)),
    )
    base: str = setting(
        "", "", "start from this built-in scenario; everything else merges over it", range="a built-in scenario"
    )
    description: str = setting("", "", "one line, shown by `cosim scenarios` and in the report")
    mode: str = setting(
        "tracking",
        "",
        "tracking: the 9-state error model; velocity: the 4-state model",
        rule=one_of("tracking", "velocity"),
    )
    duration: float = setting(10.0, "s", "simulated time", rule=positive(), range="> 0, a whole number of mpc.Ts")
    seed: int = setting(
        0,
        "",
        "seeds the measurement noise and every noise input without its own seed (each input its own stream)",
        rule=whole_at_least(0, "a non-negative integer"),
    )
    controller: str = setting(
        "ltv-mpc",
        "",
        "the paper's MPC, the classical baseline, or the MPC compiled to C (SprayerMPC.fmu)",
        rule=one_of(*CONTROLLERS, says=f"one of {', '.join(CONTROLLERS)}"),
    )


TOP_KEYS = {*(f.name for f in dataclasses.fields(TopLevel)), *TABLES}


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

    #: (dotted key, type, unit, allowed range, meaning) of each key, as docs/scenarios.md shows it (the checks:
    #: :func:`cosim.config.validate`'s ``_signal``)
    KEYS: ClassVar[list[tuple[str, str, str, str, str]]] = [
        ("inputs.<F_d|T_d|spray>.type", "string", "", "constant, step, ramp, noise", "the input's time function"),
        (
            "inputs.<name>.value",
            "float",
            "N, N.m or 1",
            "finite",
            "constant: the value; step: after the step; noise: the mean",
        ),
        ("inputs.<name>.time", "float", "s", "finite", "step and ramp: when it starts"),
        ("inputs.<name>.before", "float", "N, N.m or 1", "finite", "step and ramp: the value before"),
        ("inputs.<name>.slope", "float", "per s", "finite", "ramp: the rate"),
        ("inputs.<name>.std", "float", "N, N.m or 1", ">= 0", "noise: standard deviation"),
        ("inputs.<name>.period", "float", "s", "> 0", "noise: how long each draw is held"),
        (
            "inputs.<name>.seed",
            "int",
            "",
            ">= 0",
            "noise: its own seed (default: the scenario's seed; either way the stream also depends on the input's "
            "name, so two inputs never share draws)",
        ),
    ]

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
    pil: PILConfig = PILConfig()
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
            **({"pil": dataclasses.asdict(self.pil)} if self.pil.target != "none" else {}),
            "set_keys": sorted(self.set_keys),
        }
