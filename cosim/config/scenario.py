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
:mod:`cosim.config.settings`, and every key is documented in :mod:`cosim.config.schema`
(``docs/scenarios.md``).
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sprayer_cosim.cosim.config.catalog import scenario_raw
from sprayer_cosim.cosim.config.settings import SIGNAL_KEYS, SIGNAL_NAMES, TOP_KEYS, Scenario
from sprayer_cosim.cosim.config.spraying import FieldConfig, SprayConfig
from sprayer_cosim.cosim.config.tables import (
    MEASURABLE,
    PLANT_NAMES,
    EstimatorConfig,
    MPCConfig,
    PathConfig,
    PILConfig,
    SimConfig,
)
from sprayer_cosim.cosim.config.validate import validate
from sprayer_cosim.cosim.errors import ScenarioError, did_you_mean
from sprayer_cosim.models.parameters import Parameters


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
    return _merge(_under_field(raw, nested), nested)


def _under_field(base: dict, layer: Mapping) -> dict:
    """A layer that gives a [field] over a base without one: the field's plan replaces the base's reference, start
    and spray command, which go (a layer that gives them itself beside its field is refused in validation)."""
    if "field" not in layer or "field" in base:
        return base
    out = {k: v for k, v in base.items() if k not in ("reference", "start")}
    if isinstance(base.get("inputs"), dict):
        out["inputs"] = {k: v for k, v in base["inputs"].items() if k != "spray"}
    return out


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
        "pil": {f.name for f in dataclasses.fields(PILConfig)},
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


def _based(own: dict, path: Path, seen: tuple[Path, ...] = ()) -> dict:
    """A scenario file's table over its ``base`` (a built-in's name, or a file relative to this one, which may have
    a base of its own)."""
    if "base" not in own:
        return own
    base = own["base"]
    if not isinstance(base, str) or not base:
        raise ScenarioError(f"{path}: base must be a built-in scenario's name or a scenario file, got {base!r}")
    base_path, base_raw = scenario_raw(base, path.parent, "base scenario")
    if base_path is not None:
        here = base_path.resolve()
        if here in seen or here == path.resolve():
            raise ScenarioError(f"{path}: base {base!r} leads back to a file that names it (a cycle of bases)")
        base_raw = _based(base_raw, base_path, (*seen, path.resolve()))
        base_raw.pop("name", None)  # a file's own name is its own, not its children's
    layer = {k: v for k, v in own.items() if k != "base"}
    return _merge(_under_field(base_raw, layer), layer)


def load_scenario(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name or a user's TOML file (:func:`cosim.config.catalog.is_path`'s rule: a
    path holds a ``/`` or ends in ``.toml``), apply overrides, validate."""
    path, own = scenario_raw(name_or_path)
    if path is None:
        raw, source = own, "built-in"
    else:
        source, raw = str(path), _based(own, path)
        if "name" not in own:  # the file's own name, not its base's (whose results folder it would share)
            raw["name"] = path.stem
    if overrides:
        raw = apply_overrides(raw, overrides)
    scenario = validate(raw, source)
    if source != "built-in":
        scenario = _keep_defaults(scenario, raw, path, set(overrides or ()))
    refuse_inert(scenario)
    return scenario


#: (a table's settings, whether they act in a scenario, why not): a setting given there and away from its default,
#: where it does not act, is refused rather than ignored
INERT = [
    ("estimator", "type", lambda sc: sc.estimator.type != "none", "estimator.type = 'none' runs no estimator"),
    ("path", "follow", lambda sc: sc.path.follow, "path.follow = false follows the reference in time"),
]


def refuse_inert(sc: Scenario) -> None:
    """Refuse a setting the scenario gives (away from its default) where nothing reads it, in one line."""
    from sprayer_cosim.cosim.config.tables import EstimatorConfig, MPCConfig, PathConfig, SimConfig

    defaults = {"estimator": EstimatorConfig(), "path": PathConfig()}
    mpc, sim = MPCConfig(), SimConfig()
    for table, switch, acts, why in INERT:
        if acts(sc):
            continue
        for key in sorted(k for k in sc.set_keys if k.startswith(f"{table}.") and k != f"{table}.{switch}"):
            name = key.split(".", 1)[1]
            if getattr(getattr(sc, table), name, None) != getattr(defaults[table], name, None):
                raise ScenarioError(f"{key} does not act: {why} (set {table}.{switch} too, or remove {key})")
    if sc.mpc.corridor == 0 and "mpc.corridor_weight" in sc.set_keys and sc.mpc.corridor_weight != mpc.corridor_weight:
        raise ScenarioError("mpc.corridor_weight does not act: mpc.corridor = 0 has no corridor (set mpc.corridor)")
    if sc.mode == "velocity" and sc.mpc.corridor > 0:
        raise ScenarioError("mpc.corridor does not act in velocity mode: there is no path, so no lateral error")
    if sc.mode == "velocity" and "sim.lost_m" in sc.set_keys and sc.sim.lost_m != sim.lost_m:
        raise ScenarioError("sim.lost_m does not act in velocity mode: it tracks no pose to be lost from")
    if (
        not sc.mpc.safe_stop_after
        and "mpc.safe_stop_current" in sc.set_keys
        and sc.mpc.safe_stop_current != mpc.safe_stop_current
    ):
        raise ScenarioError("mpc.safe_stop_current does not act: mpc.safe_stop_after = 0 never stops the robot")
    if sc.controller == "kanayama-pi" and sc.mpc.solver != "clarabel":
        raise ScenarioError(f"mpc.solver = {sc.mpc.solver!r} does not act: controller = 'kanayama-pi' solves no QP")


def _keep_defaults(scenario: Scenario, raw: dict, path: Path, overridden: set[str]) -> Scenario:
    """A value that `cosim show` marked as a default stays a default while it holds the default's value.

    So a shown, edited and re-run file keeps its provenance: a parameter the
    user did not touch is still the paper's or an assumption in the report,
    and one the user changed (or set with ``--set``) is the user's.
    """
    from sprayer_cosim.cosim.config.schema import marked_defaults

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
