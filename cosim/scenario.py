"""Scenarios: built-in TOML files, user files with a ``base``, ``--set`` overrides, validation.

A scenario file::

    name = "my-run"
    base = "circle"            # optional: start from a built-in scenario
    description = "..."
    mode = "tracking"          # or "velocity" (4-state model, outputs v and omega)
    duration = 10.0            # s

    [reference]                # see models.trajectories.from_mapping
    type = "circle"
    radius = 1.0
    rate = 2.0

    [start]                    # initial pose
    x = 0.0
    y = 0.0
    alpha = 0.0

    [mpc]                      # MPCConfig fields
    P = 10
    m = 5

    [sim]                      # SimConfig fields
    record_step = 0.01

    [inputs.F_d]               # time functions: constant, step, ramp
    type = "step"
    time = 2.0
    value = 1.0

    [parameters]               # models.parameters overrides
    m_b = 35.0

Everything is validated before anything runs; errors name the key. This
module reads, merges and validates; the types it fills are
:mod:`cosim.config`, and every key is documented in :mod:`cosim.schema`
(``docs/scenarios.md``).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sprayer_cosim.cosim.catalog import builtin_raw, read_toml
from sprayer_cosim.cosim.config import (  # noqa: F401 - the types are part of this module's interface too
    CONTROLLERS,
    DEFAULT_MEASURED,
    MAX_HORIZON,
    MEASURABLE,
    PLANT_NAMES,
    SIGNAL_KEYS,
    SIGNAL_NAMES,
    TOP_KEYS,
    FieldConfig,
    MeasurementConfig,
    Mode,
    MPCConfig,
    PathConfig,
    PlantConfig,
    Scenario,
    Signal,
    SignalKind,
    SimConfig,
    SprayConfig,
    _finite,
    _number,
    _positive,
    c_unsupported,
    signal_stream,
    unknown_key,
)
from sprayer_cosim.cosim.errors import ScenarioError, did_you_mean
from sprayer_cosim.cosim.estimation import EstimatorConfig
from sprayer_cosim.cosim.schema import leaf_keys
from sprayer_cosim.models.field import FieldError, plan_for
from sprayer_cosim.models.parameters import ParameterError, Parameters
from sprayer_cosim.models.plant import rk4_step_limit
from sprayer_cosim.models.trajectories import TrajectoryError, from_mapping


def _measurement(table: dict) -> MeasurementConfig:
    bad = sorted(set(table) - {"noise", "delay", "outputs"})
    if bad:
        raise ScenarioError(unknown_key(f"measurement.{bad[0]}", bad[0], ("noise", "delay", "outputs")))
    outputs = table.get("outputs", list(DEFAULT_MEASURED))
    if not isinstance(outputs, list) or not outputs or any(o not in MEASURABLE for o in outputs):
        raise ScenarioError(f"measurement.outputs must be a non-empty list of {', '.join(MEASURABLE)}; got {outputs!r}")
    noise = table.get("noise", {})
    if not isinstance(noise, dict):
        raise ScenarioError(f"measurement.noise must be a table of output = standard deviation, got {noise!r}")
    for k, v in noise.items():
        if k not in MEASURABLE:
            raise ScenarioError(f"unknown output 'measurement.noise.{k}'; outputs: {', '.join(MEASURABLE)}")
        if not _finite(v) or v < 0:
            raise ScenarioError(f"measurement.noise.{k} must be a standard deviation >= 0, got {v!r}")
    delay = table.get("delay", 0)
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
        raise ScenarioError(f"measurement.delay must be a whole number of control steps >= 0, got {delay!r}")
    noise_t = tuple((k, float(noise[k])) for k in MEASURABLE if k in noise)
    return MeasurementConfig(noise_t, delay, tuple(o for o in MEASURABLE if o in outputs))


def _plant(table: dict, source: str) -> PlantConfig:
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
    return PlantConfig(fmu, tuple(sorted(names.items())))


def _estimator(table: dict) -> EstimatorConfig:
    cfg = EstimatorConfig(**_fields(EstimatorConfig, table, "estimator"))
    if cfg.type not in ("none", "kf", "ekf"):
        raise ScenarioError(f"estimator.type must be 'none', 'kf' or 'ekf', got {cfg.type!r}")
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if f.name not in ("type", "disturbance") and (not _finite(v) or v <= 0):
            raise ScenarioError(f"estimator.{f.name} must be a positive number, got {v!r}")
    if int(cfg.n_sub) != cfg.n_sub:
        raise ScenarioError(f"estimator.n_sub must be a whole number, got {cfg.n_sub!r}")
    return dataclasses.replace(cfg, n_sub=int(cfg.n_sub))


def _merge(base: dict, over: Mapping, path: str = "") -> dict:
    """The one merge rule, for a user's file over its ``base`` and for ``--set``: tables merge key by key.

    One exception makes switching kinds possible: a ``reference`` or
    ``inputs.<name>`` table whose ``type`` differs from the base's replaces
    the base's table (the old type's keys mean nothing to the new one).
    """
    out = copy.deepcopy(base)
    for k, v in over.items():
        here = f"{path}{k}"
        typed = here == "reference" or (path == "inputs." and isinstance(v, Mapping))
        if typed and isinstance(v, Mapping) and _switches_type(out.get(k), v):
            out[k] = copy.deepcopy(dict(v))
        elif isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v, f"{here}.")
        else:
            out[k] = copy.deepcopy(v)
    return out


def _switches_type(base_table: Any, over_table: Mapping) -> bool:
    if not isinstance(base_table, dict) or "type" not in over_table:
        return False
    return over_table["type"] != base_table.get("type", "constant" if "value" in base_table else None)


def parse_set_value(text: str) -> Any:
    """Parse a ``--set`` value as a TOML value (number, bool, array, string), else keep the string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(raw: dict, overrides: Mapping[str, Any]) -> dict:
    """Apply dotted-key overrides (``mpc.P``, ``inputs.F_d.value``) to a raw scenario table.

    The same rule as a file over its base (:func:`_merge`): ``--set
    reference.type=line`` switches the reference, and the base's circle keys
    are dropped; the other ``reference.*`` settings then apply to the new type.
    """
    nested: dict = {}
    for key, value in overrides.items():
        parts = key.split(".")
        if parts[0] not in TOP_KEYS:
            known = sorted(TOP_KEYS)
            raise ScenarioError(
                f"unknown setting {key!r}{did_you_mean(parts[0], known)} (top-level keys: {', '.join(known)})"
            )
        node = nested
        for part in parts[:-1]:
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                raise ScenarioError(f"setting {key!r}: {part!r} is not a table")
            node = nxt
        node[parts[-1]] = value
    for head, value in nested.items():  # a setting into a scalar key of the scenario is refused, not merged
        if isinstance(value, dict) and head in raw and not isinstance(raw[head], dict):
            raise ScenarioError(f"setting {head}.{next(iter(value))!r}: {head!r} is not a table")
    return _merge(raw, nested)


def check_setting(key: str, base: Mapping | None = None) -> None:
    """Refuse a dotted setting that names no scenario key (for sweeps, before anything runs).

    ``base`` is the raw scenario the setting will apply to; ``reference.*``
    keys are checked against its reference table (their names depend on the
    reference type).
    """
    parts = key.split(".")
    head, rest = parts[0], parts[1:]
    known: dict[str, Any] = {
        "mpc": {f.name for f in dataclasses.fields(MPCConfig)},
        "sim": {f.name for f in dataclasses.fields(SimConfig)},
        "parameters": set(Parameters.__dataclass_fields__),
        "model": set(Parameters.__dataclass_fields__),
        "start": {"x", "y", "alpha"},
        "inputs": {n: {"type", *(k for keys in SIGNAL_KEYS.values() for k in keys)} for n in SIGNAL_NAMES},
        "measurement": {"delay": None, "outputs": None, "noise": set(MEASURABLE)},
        "estimator": {f.name for f in dataclasses.fields(EstimatorConfig)},
        "reference": set((base or {}).get("reference", {})) | {"type"},
        "plant": {"fmu": None, "names": set(PLANT_NAMES)},
        "path": {f.name for f in dataclasses.fields(PathConfig)},
        "field": {f.name for f in dataclasses.fields(FieldConfig)},
        "spray": {f.name for f in dataclasses.fields(SprayConfig)},
    }
    if head not in TOP_KEYS or head == "base":
        top = sorted(TOP_KEYS - {"base"})
        raise ScenarioError(f"unknown setting {key!r}{did_you_mean(head, top)} (top-level keys: {', '.join(top)})")
    node: Any = known.get(head)
    path = head
    for part in rest:
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, set) and part in node:
            node = None
        else:
            known_here = sorted(node) if isinstance(node, dict | set) else []
            hint = did_you_mean(part, known_here, show=lambda c, where=path: repr(f"{where}.{c}"))
            listed = ", ".join(known_here) or "none"
            raise ScenarioError(f"unknown setting {key!r}: {path!r} has no key {part!r}{hint} (known: {listed})")
        path += f".{part}"
    if node is not None and head in known:
        raise ScenarioError(f"setting {key!r} names a table, not a value")


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name or a user's TOML file, apply overrides, validate."""
    text = str(name_or_path)
    path = Path(text)
    if text.endswith(".toml") or path.exists():
        own = read_toml(path, "scenario file")
        source, raw = str(path), own
        if "base" in own:
            base = own["base"]
            if not isinstance(base, str):
                raise ScenarioError(f"base must be a scenario name, got {base!r}")
            raw = _merge(builtin_raw(base), {k: v for k, v in own.items() if k != "base"})
        if "name" not in own:  # the file's own name, not its base's (whose results folder it would share)
            raw["name"] = path.stem
    else:
        raw = builtin_raw(text)
        source = "built-in"
    if overrides:
        raw = apply_overrides(raw, overrides)
    scenario = validate(raw, source)
    if source != "built-in":
        scenario = _keep_defaults(scenario, raw, path, set(overrides or ()))
    return scenario


def _keep_defaults(scenario: Scenario, raw: dict, path: Path, overridden: set[str]) -> Scenario:
    """A value that `cosim show` marked as a default stays a default while it holds the default's value.

    So a shown, edited and re-run file keeps its provenance: a parameter the
    user did not touch is still the paper's or an assumption in the report,
    and one the user changed (or set with ``--set``) is the user's.
    """
    from sprayer_cosim.cosim.schema import marked_defaults

    marked = marked_defaults(path.read_text(errors="replace")) - overridden
    if not marked:
        return scenario
    bare = copy.deepcopy(raw)
    for key in marked:
        *heads, last = key.split(".")
        node = bare
        for h in heads:
            node = node.get(h, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict):
            node.pop(last, None)
    try:
        default = validate(bare, scenario.source)
    except ScenarioError:
        return scenario  # without them the file is no scenario: keep every key as set
    ours, theirs = scenario.as_dict(), default.as_dict()

    def value(d: dict, key: str):
        for part in key.split("."):
            d = d.get(part) if isinstance(d, dict) else None
        return d

    unset = {k for k in marked if k not in default.set_keys and value(ours, k) == value(theirs, k)}
    return dataclasses.replace(scenario, set_keys=scenario.set_keys - unset)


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


def _table(raw: dict, key: str) -> dict:
    value = raw.get(key, {})
    if not isinstance(value, dict):
        raise ScenarioError(f"{key} must be a table, got {value!r}")
    return value


INTEGER_KEYS = ("P", "m", "fmi_version", "safe_stop_after", "rows")  # the fields that take whole numbers only


def _fields(cls, table: dict, prefix: str) -> dict:
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ScenarioError(unknown_key(f"{prefix}.{unknown[0]}", unknown[0], list(names)))
    out = {}
    for k, v in table.items():
        default = names[k].default
        if isinstance(default, tuple):
            if not isinstance(v, list | tuple) or not all(_finite(x) for x in v):
                raise ScenarioError(f"{prefix}.{k} must be a list of numbers, got {v!r}")
            out[k] = tuple(float(x) for x in v)
        elif isinstance(default, int) and not isinstance(default, bool) and k in INTEGER_KEYS:
            if isinstance(v, bool) or not isinstance(v, int):
                raise ScenarioError(f"{prefix}.{k} must be an integer, got {v!r}")
            out[k] = v
        elif isinstance(default, str):
            if not isinstance(v, str):
                raise ScenarioError(f"{prefix}.{k} must be a string, got {v!r}")
            out[k] = v
        elif isinstance(default, bool):
            if not isinstance(v, bool):
                raise ScenarioError(f"{prefix}.{k} must be true or false, got {v!r}")
            out[k] = v
        else:
            out[k] = _number(f"{prefix}.{k}", v)
    return out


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
    values = {k: _number(f"inputs.{name}.{k}", v) for k, v in table.items()}
    if kind == "noise" and (values.get("std", 0.0) < 0 or values.get("period", 0.1) <= 0):
        raise ScenarioError(f"inputs.{name}: a noise needs std >= 0 and period > 0")
    if "seed" in values and (values["seed"] != int(values["seed"]) or values["seed"] < 0):
        raise ScenarioError(f"inputs.{name}.seed must be a non-negative integer, got {table['seed']!r}")
    return Signal(kind=kind, **values, stream=signal_stream(name, seed, values.get("seed")))


def _field(raw: dict, source: str, mpc: MPCConfig, path: PathConfig, params: Parameters):
    """The [field] and [spray] tables, and the field's path (None without a field)."""
    table = dict(_table(raw, "field"))
    points = table.pop("waypoints", ())
    field = FieldConfig(**_fields(FieldConfig, table, "field"))
    if points:
        if not isinstance(points, list | tuple) or not all(
            isinstance(p, list | tuple) and len(p) == 2 and all(_finite(c) for c in p) for p in points
        ):
            raise ScenarioError(f"field.waypoints must be a list of [x, y] points, got {points!r}")
        field = dataclasses.replace(field, waypoints=tuple((float(a), float(b)) for a, b in points))
    if field.waypoints_file:
        if field.waypoints:
            raise ScenarioError("field.waypoints and field.waypoints_file: give one")
        field = dataclasses.replace(field, waypoints=_read_waypoints(field.waypoints_file, source))
    field.validate()
    spray = SprayConfig(**_fields(SprayConfig, _table(raw, "spray"), "spray"))
    spray.validate(60.0 * 1000.0 * params.spray_rate / params.rho)
    if not field.active:
        if _table(raw, "spray"):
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


def validate(raw: dict, source: str = "built-in") -> Scenario:
    """Turn a raw scenario table into a :class:`Scenario`, refusing anything malformed."""
    unknown = sorted(set(raw) - TOP_KEYS)
    if unknown:
        raise ScenarioError(unknown_key(unknown[0], unknown[0], sorted(TOP_KEYS)))
    name = raw.get("name")
    if not isinstance(name, str) or not name or "/" in name:
        raise ScenarioError(f"name must be a non-empty string without '/', got {name!r}")
    mode = raw.get("mode", "tracking")
    if mode not in ("tracking", "velocity"):
        raise ScenarioError(f"mode must be 'tracking' or 'velocity', got {mode!r}")
    duration = raw.get("duration", 10.0)
    _positive("duration", duration)
    mpc = MPCConfig(**_fields(MPCConfig, _table(raw, "mpc"), "mpc"))
    mpc.validate()
    if mode == "tracking" and len(mpc.W) != 3:
        raise ScenarioError(
            f"mpc.W must be 3 non-negative numbers in tracking mode (weights on e_x, e_y, e_alpha), got {list(mpc.W)}"
        )
    sim = SimConfig(**_fields(SimConfig, _table(raw, "sim"), "sim"))
    sim.validate(mpc.Ts)
    n = duration / mpc.Ts
    if abs(n - round(n)) > 1e-9 * n:
        raise ScenarioError(f"duration must be a whole number of control steps mpc.Ts = {mpc.Ts}, got {duration}")
    check_recording_fits(duration, sim.record_step)
    start = _table(raw, "start")
    bad = sorted(set(start) - {"x", "y", "alpha"})
    if bad:
        raise ScenarioError(unknown_key(f"start.{bad[0]}", bad[0], ("x", "y", "alpha")))
    pose = tuple(_number(f"start.{k}", start.get(k, 0.0)) for k in ("x", "y", "alpha"))
    ref = _table(raw, "reference")
    if _table(raw, "field"):  # a field is the reference (its path) and sets the start (its path's start)
        ref = {"type": "field"}
    try:
        if not _table(raw, "field"):
            from_mapping(ref)
    except TrajectoryError as exc:
        raise ScenarioError(str(exc)) from None
    inputs_raw = _table(raw, "inputs")
    bad = sorted(set(inputs_raw) - set(SIGNAL_NAMES))
    if bad:
        raise ScenarioError(unknown_key(f"inputs.{bad[0]}", bad[0], SIGNAL_NAMES))
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"seed must be a non-negative integer, got {seed!r}")
    inputs = {k: _signal(k, inputs_raw.get(k, {"type": "constant", "value": 0.0}), seed) for k in SIGNAL_NAMES}
    try:
        params = Parameters.from_mapping(_table(raw, "parameters"))
    except ParameterError as exc:
        raise ScenarioError(f"parameters: {exc}") from None
    model_table = _table(raw, "model")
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
    path = PathConfig(**_fields(PathConfig, _table(raw, "path"), "path"))
    path.validate()
    field, spray, plan = _field(raw, source, mpc, path, params)
    if plan is not None:  # a field is driven under path following, at its working speed, from its path's start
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
    controller = raw.get("controller", "ltv-mpc")
    if controller not in CONTROLLERS:
        raise ScenarioError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    estimator = _estimator(_table(raw, "estimator"))
    if controller == "ltv-mpc-c":
        why = c_unsupported(mpc)
        if why is None and path.follow:
            why = "path following (path.follow); use controller = 'ltv-mpc'"
        if why is None and estimator.type != "none" and estimator.disturbance:
            why = "disturbance estimates; set estimator.disturbance = false or use controller = 'ltv-mpc'"
        if why:
            raise ScenarioError(f"controller = 'ltv-mpc-c' does not support {why}")
    return Scenario(
        name=name,
        description=str(raw.get("description", "")),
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
        measurement=_measurement(_table(raw, "measurement")),
        estimator=estimator,
        plant=_plant(_table(raw, "plant"), source),
        path=path,
        field=field,
        spray=spray,
        field_plan=plan,
        set_keys=frozenset(leaf_keys({k: v for k, v in raw.items() if k not in ("name", "description")})),
    )
