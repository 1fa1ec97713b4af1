"""Validation of a raw scenario table into a :class:`~cosim.config.settings.Scenario`: each table parsed against
its declared settings (:mod:`cosim.config.spec`), then what spans tables (the horizon in the duration, the RK4
limit of the plant, the field's path, what the C controller runs), every refusal one line naming the key."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from sprayer_cosim.cosim.config.c_support import c_controller_refusal
from sprayer_cosim.cosim.config.schema import leaf_keys
from sprayer_cosim.cosim.config.settings import (
    SIGNAL_KEYS,
    SIGNAL_NAMES,
    TOP_KEYS,
    Scenario,
    Signal,
    TopLevel,
    signal_stream,
)
from sprayer_cosim.cosim.config.spec import check, convert, finite, parse_table, specs, unknown_key
from sprayer_cosim.cosim.config.spraying import FieldConfig, SprayConfig
from sprayer_cosim.cosim.config.tables import (
    EstimatorConfig,
    MeasurementConfig,
    MPCConfig,
    PathConfig,
    PILConfig,
    PlantConfig,
    SimConfig,
    StartConfig,
)
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.models.field import FieldError, plan_for
from sprayer_cosim.models.parameters import ParameterError, Parameters
from sprayer_cosim.models.plant import rk4_step_limit
from sprayer_cosim.models.trajectories import TrajectoryError, from_mapping

#: Peak memory per recorded sample of a run [bytes]: measured (a 200 s run against a 10 s one, `/usr/bin/time`),
#: since the recording, its table and its CSV text each hold the run's ~60 columns at once.
RECORD_BYTES = 1600


def available_memory() -> int:
    """The memory this machine can give a run now [bytes] (MemAvailable; the physical memory where unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import os

    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # (unreachable)


def check_recording_fits(duration: float, record_step: float) -> None:
    """Refuse a run whose recording would not fit in this machine's memory, saying how much it would need."""
    samples = duration / record_step + 1
    need, have = samples * RECORD_BYTES, available_memory()
    if need > have:
        raise ScenarioError(
            f"duration = {duration:g} s at sim.record_step = {record_step:g} s records {samples:.3g} samples, "
            f"about {_bytes(need)} in memory, and this machine has {_bytes(have)} available: "
            f"shorten the run or record more coarsely (a larger sim.record_step, up to mpc.Ts)"
        )


def table_in(raw: dict, key: str) -> dict:
    """``raw[key]``, which must be a table (an empty one where absent)."""
    value = raw.get(key, {})
    if not isinstance(value, dict):
        raise ScenarioError(f"{key} must be a table, got {value!r}")
    return value


def _top(raw: dict, key: str) -> Any:
    """A top-level setting of ``raw`` (its default where absent), converted and checked against its declaration."""
    field, spec = specs(TopLevel)[key]
    value = convert(key, spec.kind, raw[key]) if key in raw else field.default
    check(key, spec, value)
    return value


#: the keys each kind of input must give (a default would change the run in silence: a step at t = 0, a noise of 0)
SIGNAL_REQUIRED = {"constant": (), "step": ("time", "value"), "ramp": ("time", "slope"), "noise": ("std",)}


def _signal(name: str, table: Any, seed: int = 0) -> Signal:
    if not isinstance(table, dict):
        raise ScenarioError(f"inputs.{name} must be a table, got {table!r}")
    table = dict(table)
    kind = table.pop("type", "constant")
    if kind not in ("constant", "step", "ramp", "noise"):
        raise ScenarioError(f"inputs.{name}.type must be constant, step, ramp or noise, got {kind!r}")
    allowed = set(SIGNAL_KEYS[kind])
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ScenarioError(unknown_key(f"inputs.{name}.{unknown[0]}", unknown[0], sorted(allowed), f" for a {kind}"))
    missing = [k for k in SIGNAL_REQUIRED[kind] if k not in table]
    if missing:
        needs = " and ".join(SIGNAL_REQUIRED[kind])
        raise ScenarioError(f"inputs.{name}: a {kind} needs {needs}; {missing[0]} is not given")
    values = {k: convert(f"inputs.{name}.{k}", "float", v) for k, v in table.items()}
    if kind == "noise" and (values.get("std", 0.0) < 0 or values.get("period", 0.1) <= 0):
        raise ScenarioError(f"inputs.{name}: a noise needs std >= 0 and period > 0")
    if "seed" in values and (values["seed"] != int(values["seed"]) or values["seed"] < 0):
        raise ScenarioError(f"inputs.{name}.seed must be a non-negative integer, got {table['seed']!r}")
    return Signal(kind=kind, **values, stream=signal_stream(name, seed, values.get("seed")))


def _field(raw: dict, source: str, mpc: MPCConfig, path: PathConfig, params: Parameters):
    """The [field] and [spray] tables, and the field's path (None without a field)."""
    table = dict(table_in(raw, "field"))
    points = table.pop("waypoints", ())
    field = parse_table(FieldConfig, table, "field")
    if points:
        if not isinstance(points, list | tuple) or not all(
            isinstance(p, list | tuple) and len(p) == 2 and all(finite(c) for c in p) for p in points
        ):
            raise ScenarioError(f"field.waypoints must be a list of [x, y] points, got {points!r}")
        field = dataclasses.replace(field, waypoints=tuple((float(a), float(b)) for a, b in points))
    if field.waypoints_file:
        if field.waypoints:
            raise ScenarioError("field.waypoints and field.waypoints_file: give one")
        field = dataclasses.replace(field, waypoints=_read_waypoints(field.waypoints_file, source))
    field.validate()
    spray = parse_table(SprayConfig, table_in(raw, "spray"), "spray")
    spray.validate(60.0 * 1000.0 * params.spray_rate / params.rho)
    if not field.active:
        if table_in(raw, "spray"):
            raise ScenarioError("[spray] needs a [field] to spray (field.rows or field.waypoints)")
        return field, spray, None
    if raw.get("mode", "tracking") != "tracking":
        raise ScenarioError("a [field] is driven in tracking mode (mode = 'tracking')")
    omega = path.margin * mpc.omega_max
    try:
        plan = plan_for(dataclasses.asdict(field), omega, spray.swath)
    except FieldError as exc:
        raise ScenarioError(f"field: {exc}") from None
    return field, spray, plan


def _read_waypoints(name: str, source: str) -> tuple[tuple[float, float], ...]:
    """The x,y rows of a CSV file (a header line allowed), relative to the scenario file's folder."""
    base = Path(source).parent if source not in ("built-in", "") else Path.cwd()
    path = Path(name) if Path(name).is_absolute() else base / name
    try:
        lines = [ln.strip() for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    except OSError as exc:
        raise ScenarioError(f"field.waypoints_file {path}: {exc.strerror or exc}") from None
    out = []
    for k, line in enumerate(lines):
        cells = [c.strip() for c in line.split(",")]
        try:
            x, y = (float(c) for c in cells[:2])
        except ValueError:
            if k == 0:
                continue  # a header
            raise ScenarioError(f"field.waypoints_file {path}, line {k + 1}: not two numbers x,y: {line!r}") from None
        if len(cells) != 2 or not (math.isfinite(x) and math.isfinite(y)):
            raise ScenarioError(f"field.waypoints_file {path}, line {k + 1}: not two finite numbers x,y: {line!r}")
        out.append((x, y))
    return tuple(out)


def _refuse_under_field(raw: dict, ref: dict) -> None:
    """With a [field], the settings its plan replaces would be ignored: each is refused in one line."""
    extra = sorted(k for k in ref if not (k == "type" and ref[k] == "field"))
    if extra:
        raise ScenarioError(
            f"reference.{extra[0]} does not apply with a [field]: the field's path is the reference "
            f"(set the rows in [field], or remove [field] to track a reference)"
        )
    if table_in(raw, "start"):
        key = sorted(table_in(raw, "start"))[0]
        raise ScenarioError(f"start.{key} does not apply with a [field]: the robot starts where the field's path does")
    if "spray" in table_in(raw, "inputs"):
        raise ScenarioError(
            "inputs.spray does not apply with a [field]: the sprayer's valve logic opens it on the rows ([spray])"
        )


def _spray_command(signal: Signal, duration: float) -> None:
    """The spray command is a valve opening in [0, 1]: a value the plant would clamp is refused."""
    if signal.kind == "noise" and signal.std > 0:
        raise ScenarioError("inputs.spray cannot be noise: the valve's command is an opening in [0, 1]")
    ends = [signal(0.0), signal(duration)]
    if signal.kind == "step":
        ends.append(signal.value)
    bad = next((v for v in ends if not 0.0 <= v <= 1.0), None)
    if bad is not None:
        raise ScenarioError(
            f"inputs.spray must stay in [0, 1] (the valve's opening: 1 is fully open) over the run, got {bad:g}"
        )


def validate(raw: dict, source: str = "built-in") -> Scenario:
    """Turn a raw scenario table into a :class:`Scenario`, refusing anything malformed."""
    unknown = sorted(set(raw) - TOP_KEYS)
    if unknown:
        raise ScenarioError(unknown_key(unknown[0], unknown[0], sorted(TOP_KEYS)))
    if not isinstance(raw.get("name"), str):  # (a file without one gets its stem: a name is always given)
        raise ScenarioError(f"name must be a non-empty string without '/', got {raw.get('name')!r}")
    name, mode = _top(raw, "name"), _top(raw, "mode")
    duration = _top(raw, "duration")
    mpc = parse_table(MPCConfig, table_in(raw, "mpc"), "mpc")
    mpc.validate()
    if mode == "tracking" and len(mpc.W) != 3:
        raise ScenarioError(
            f"mpc.W must be 3 non-negative numbers in tracking mode (weights on e_x, e_y, e_alpha), got {list(mpc.W)}"
        )
    sim = parse_table(SimConfig, table_in(raw, "sim"), "sim")
    sim.validate(mpc.Ts)
    n = duration / mpc.Ts
    if abs(n - round(n)) > 1e-9 * n:
        raise ScenarioError(f"duration must be a whole number of control steps mpc.Ts = {mpc.Ts}, got {duration}")
    check_recording_fits(duration, sim.record_step)
    start = parse_table(StartConfig, table_in(raw, "start"), "start")
    pose = (start.x, start.y, start.alpha)
    ref = table_in(raw, "reference")
    if table_in(raw, "field"):  # a field is the reference (its path) and sets the start (its path's start)
        _refuse_under_field(raw, ref)
        ref = {"type": "field"}
    try:
        if not table_in(raw, "field"):
            from_mapping(ref)
    except TrajectoryError as exc:
        raise ScenarioError(str(exc)) from None
    inputs_raw = table_in(raw, "inputs")
    bad = sorted(set(inputs_raw) - set(SIGNAL_NAMES))
    if bad:
        raise ScenarioError(unknown_key(f"inputs.{bad[0]}", bad[0], SIGNAL_NAMES))
    seed = _top(raw, "seed")
    inputs = {k: _signal(k, inputs_raw.get(k, {"type": "constant", "value": 0.0}), seed) for k in SIGNAL_NAMES}
    _spray_command(inputs["spray"], duration)
    try:
        params = Parameters.from_mapping(table_in(raw, "parameters"))
    except ParameterError as exc:
        raise ScenarioError(f"parameters: {exc}") from None
    model_table = table_in(raw, "model")
    try:
        Parameters.from_mapping(model_table, base=params)
    except ParameterError as exc:
        raise ScenarioError(f"model: {exc}") from None
    model = tuple(sorted((k, float(v)) for k, v in model_table.items()))
    limit = rk4_step_limit(params)
    if sim.h_int > limit.h_max:
        raise ScenarioError(
            f"sim.h_int = {sim.h_int:g} s is above the FMU's RK4 stability limit {limit.h_max:.4g} s for this plant "
            f"(fastest pole {limit.pole.real:.0f} 1/s); the run would diverge. Use sim.h_int <= {limit.h_max:.4g}"
        )
    path = parse_table(PathConfig, table_in(raw, "path"), "path")
    pil = parse_table(PILConfig, table_in(raw, "pil"), "pil")
    field, spray, plan = _field(raw, source, mpc, path, params)
    if plan is not None:  # a field is driven under path following, at its working speed, from its path's start
        if table_in(raw, "path").get("follow") is False:
            raise ScenarioError("path.follow = false does not act with a [field]: a field's path is always followed")
        path = dataclasses.replace(path, follow=True, speed=path.speed or field.speed)
        first = plan.path.segments[0]
        pose = (*first.start, first.heading)
        if "duration" not in raw:  # its time at the working speed, and room for the slower turns and the start
            duration = math.ceil((1.25 * plan.path.duration + 10.0) / mpc.Ts) * mpc.Ts
            duration = round(duration, 9)
            check_recording_fits(duration, sim.record_step)
    if path.follow and (mode == "velocity" or ref.get("type") == "velocity"):
        raise ScenarioError(
            "path.follow needs a path to follow in tracking mode (a circle, eight, line or harmonic reference); "
            f"this scenario's reference is {'velocity set-points' if mode == 'velocity' else 'a velocity arc'}: "
            "use reference.type = 'circle' or 'line' for an arc's path, or path.follow = false"
        )
    controller = _top(raw, "controller")
    estimator = parse_table(EstimatorConfig, table_in(raw, "estimator"), "estimator")
    scenario = Scenario(
        name=name,
        description=str(_top(raw, "description")),
        mode=mode,
        duration=float(duration),
        reference_spec=dict(ref),
        start=pose,  # type: ignore[arg-type]
        mpc=mpc,
        sim=sim,
        inputs=inputs,
        parameters=params,
        model_overrides=model,
        seed=seed,
        source=source,
        controller=controller,
        measurement=MeasurementConfig.from_table(table_in(raw, "measurement")),
        estimator=estimator,
        plant=PlantConfig.from_table(table_in(raw, "plant"), source),
        path=path,
        pil=pil,
        field=field,
        spray=spray,
        field_plan=plan,
        set_keys=frozenset(leaf_keys({k: v for k, v in raw.items() if k not in ("name", "description")})),
    )
    if controller == "kanayama-pi" and mpc.delay_compensation:
        raise ScenarioError(
            "mpc.delay_compensation plans the MPC's duties a step ahead; controller = 'kanayama-pi' has no plan: "
            "use controller = 'ltv-mpc' or 'ltv-mpc-c', or leave mpc.delay_compensation false"
        )
    if pil.target != "none" and (controller != "ltv-mpc-c" or sim.exchange != "zero-delay"):
        raise ScenarioError(
            f"pil.target = {pil.target!r} runs the C controller on its processor in the master's zero-delay order: "
            "set controller = 'ltv-mpc-c' and leave sim.exchange at 'zero-delay' (the target's own delay: "
            "mpc.delay_compensation)"
        )
    if controller == "ltv-mpc-c":
        why = c_controller_refusal(scenario)
        if why:
            raise ScenarioError(f"controller = 'ltv-mpc-c' does not support {why}")
    return scenario
