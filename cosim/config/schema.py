"""Every scenario key, documented once: type, unit, default, allowed range and meaning.

This table is the scenario reference. ``docs/scenarios.md`` is generated
from it (``python -m sprayer_cosim.cosim.config.schema > docs/scenarios.md``), and
``cosim show SCENARIO`` prints a resolved scenario as a TOML file in its order.
Tests keep the three in step with the code:

- every field of the configuration dataclasses has a row here, and no row
  names a field that does not exist;
- the committed ``docs/scenarios.md`` equals the generated one;
- every range stated here is enforced: a value just outside it is refused,
  one inside is accepted;
- ``cosim show`` round-trips: the TOML it prints loads as the same scenario.
"""

from __future__ import annotations

import math
from typing import Any


def _keyed(table: str, cls) -> list:
    """A table's rows (key, type, unit, default, range, meaning), each from its field's declaration."""
    from sprayer_cosim.cosim.config.spec import specs

    prefix = f"{table}." if table else ""
    return [(f"{prefix}{k}", sp.type_text, sp.unit, f.default, sp.range, sp.doc) for k, (f, sp) in specs(cls).items()]


def rows() -> list[tuple[str, list[tuple[str, str, str, Any, str, str]]]]:
    """Every key, by table: (key, type, unit, default, range, meaning)."""
    from sprayer_cosim.cosim.config.settings import Signal, TopLevel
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
    from sprayer_cosim.models.parameters import SPECS
    from sprayer_cosim.models.trajectories import POSITIVE_KEYS, REFERENCE_KEYS

    shown = ("mode", "duration", "seed", "controller")  # the top level's defaults that a table shows
    out = [("top level", [(k, t, u, d if k in shown else "", r, m) for k, t, u, d, r, m in _keyed("", TopLevel)])]
    out.append(("[mpc]", _keyed("mpc", MPCConfig)))
    out.append(("[sim]", _keyed("sim", SimConfig)))
    out.append(("[start]", _keyed("start", StartConfig)))
    ref = [("reference.type", "string", "", "", ", ".join(REFERENCE_KEYS), "which reference the robot tracks")]
    for kind, keys in REFERENCE_KEYS.items():
        for key, (vk, default, unit, meaning) in keys.items():
            kind_text = {"number": "float", "pair": "list of 2 floats", "triple": "list of 3 floats"}.get(vk, "table")
            ref.append(
                (
                    f"reference.{key} ({kind})",
                    kind_text,
                    unit,
                    default if default is not None else "",
                    "> 0" if (kind, key) in POSITIVE_KEYS else "finite",
                    meaning,
                )
            )
    out.append(("[reference]", ref))
    out.append(("[inputs.*]", [(k, t, u, "", r, m) for k, t, u, r, m in Signal.KEYS]))
    out.append(("[measurement]", [(k, t, u, "", r, m) for k, t, u, r, m in MeasurementConfig.KEYS]))
    out.append(("[estimator]", _keyed("estimator", EstimatorConfig)))
    out.append(("[path]", _keyed("path", PathConfig)))
    out.append(("[pil]", _keyed("pil", PILConfig)))
    out.append(("[field]", _keyed("field", FieldConfig)))
    out.append(("[spray]", _keyed("spray", SprayConfig)))
    out.append(("[plant]", [(k, t, u, "", r, m) for k, t, u, r, m in PlantConfig.KEYS]))
    params = [
        (f"parameters.{s.name}", "float", s.unit, s.value, s.rule, f"{s.description} ({s.source})") for s in SPECS
    ]
    out.append(("[parameters]", params))
    out.append(
        (
            "[model]",
            [
                (
                    "model.<parameter>",
                    "float",
                    "the parameter's",
                    "",
                    "the parameter's rule",
                    "what the controller believes of that plant parameter (its MPC, estimator, path governor and "
                    "safe-stop brake); default: the plant's [parameters] value. A Monte Carlo over the plant keeps "
                    "a nominal controller by fixing these",
                )
            ],
        )
    )
    return out


#: The units of the plant's outputs (what measurement noise is given in) and of its disturbance inputs.
OUTPUT_UNITS = {
    "x": "m", "y": "m", "alpha": "rad", "v": "m/s", "omega": "rad/s", "i_L": "A", "i_R": "A",
    "omega_L": "rad/s", "omega_R": "rad/s", "m_h": "kg",
}  # fmt: skip
INPUT_UNITS = {"F_d": "N", "T_d": "N m", "spray": "1"}


def unit_of(key: str) -> str:
    """The unit of a dotted scenario key (``mpc.Ts`` gives ``s``); ``""`` where it has none or is unknown."""
    parts = key.split(".")
    if parts[0] == "measurement" and parts[1:2] == ["noise"] and len(parts) == 3:
        return OUTPUT_UNITS.get(parts[2], "")
    if parts[0] == "inputs" and len(parts) == 3:
        base = INPUT_UNITS.get(parts[1], "")
        return {"time": "s", "period": "s", "seed": "", "type": "", "slope": f"{base}/s"}.get(parts[2], base)
    for _, entries in rows():
        for k, _t, unit, *_ in entries:
            if k.split(" (")[0] == key:  # reference keys carry their kind: "reference.radius (circle)"
                return str(unit) if unit not in ("1", "the output's") else ""
    return ""


def _cell(value: Any) -> str:
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_cell(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value).replace("|", "\\|")


#: Examples printed under a table of docs/scenarios.md (a test loads each as a scenario).
EXAMPLES = {
    "[reference]": [
        "A `harmonic` reference gives each axis as `offset + rate t + sum of amp cos(freq t + phase)`; `terms` is",
        "a list of `[amp, freq, phase]` triples (m, rad/s, rad). This one is an ellipse, 2 m by 1 m, once around",
        "in 4 pi s, drifting 0.1 m/s along x:",
        "",
        "```toml",
        "[reference]",
        'type = "harmonic"',
        "x = { offset = 0.0, rate = 0.1, terms = [[2.0, 0.5, 0.0]] }",
        "y = { offset = 0.0, terms = [[1.0, 0.5, -1.5707963267948966]] }",
        "```",
        "",
    ],
}


def reference_markdown() -> str:
    """``docs/scenarios.md``: the scenario reference, generated from this module."""
    lines = [
        "# Scenario reference",
        "",
        "<!-- Generated by `python -m sprayer_cosim.cosim.config.schema > docs/scenarios.md`; a test keeps it "
        "current. -->",
        "",
        "A scenario is a TOML file. A user's file names a built-in `base` and changes only what differs: tables",
        "merge key by key, for a file over its base and for `--set key=value` alike; a `[reference]` of another",
        "`type` replaces the base's reference. `cosim show NAME [--set ...]` prints any scenario, resolved, as a",
        "file to copy and edit. Every key is checked before anything runs; a mistyped one gets a suggestion.",
        "Values the paper does not give are assumptions (the MPC weights, the chassis, the estimator's noises).",
        "",
    ]
    for table, entries in rows():
        lines += [
            f"## {table}",
            "",
            "| key | type | unit | default | range | meaning |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        lines += [
            f"| `{k}` | {t} | {_cell(u)} | {_cell(d)} | {_cell(r)} | {_cell(m)} |" for k, t, u, d, r, m in entries
        ]
        lines.append("")
        lines += EXAMPLES.get(table, [])
    return "\n".join(lines)


# -- TOML out (the standard library reads TOML but does not write it) -------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML has no value for {v!r} here")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {type(v).__name__}")


def to_toml(table: dict, prefix: str = "", comments: dict[str, str] | None = None) -> str:
    """A nested dict of TOML values as a TOML document (scalars first, then sub-tables).

    ``comments`` maps dotted keys to a comment written after the key's value.
    """
    comments = comments or {}
    out, subs = [], []
    for k, v in table.items():
        if isinstance(v, dict):
            subs.append((k, v))
        else:
            note = comments.get(f"{prefix}{k}")
            out.append(f"{k} = {_toml_value(v)}" + (f"  # {note}" if note else ""))
    for k, v in subs:
        name = f"{prefix}{k}"
        body = to_toml(v, f"{name}.", comments)
        scalars = any(not isinstance(x, dict) for x in v.values())
        out += ["", f"[{name}]", body] if scalars else ["", body]
    return "\n".join(out).strip("\n")


def show(scenario) -> str:
    """The resolved scenario as a TOML file that loads back as the same scenario."""
    from sprayer_cosim.cosim.config.identity import scenario_content

    d = scenario_content(scenario.as_dict())  # what makes the run: not where the file was, nor what was explicit
    from sprayer_cosim.cosim.config.settings import SIGNAL_KEYS

    d.pop("plant_fmu_sha256", None)  # the identity's, not a key
    if d["plant"] == {"fmu": "", "names": {}}:
        del d["plant"]  # the package's own plant
    if not d["path"]["follow"]:
        del d["path"]  # time tracking, the paper's
    if not d.get("model"):
        d.pop("model", None)  # the controller's model is the plant's
    d["inputs"] = {  # only the keys of each input's kind
        name: {k: v for k, v in sig.items() if k == "type" or k in SIGNAL_KEYS[sig["type"]]}
        for name, sig in d["inputs"].items()
    }
    if scenario.field_plan is not None:  # the field's plan sets these: a file that gave them would be refused
        d.pop("start", None)
        d["inputs"].pop("spray", None)
        d["reference"] = {"type": "field"}
    header = (
        f"# {scenario.name}: resolved by `cosim show` (every key; edit and run with `cosim run FILE.toml`).\n"
        f"# '{DEFAULT_MARK}' marks a value that nobody set: while it keeps that value, reports still call it a\n"
        f"# default (and an assumption where the paper does not give it); edit the value and it is yours.\n"
    )
    return header + to_toml(d, comments=default_comments(scenario, d)) + "\n"


#: The comment `cosim show` writes after a value that nobody set (the loader reads it back: see
#: :func:`cosim.config.scenario.load_scenario`).
DEFAULT_MARK = "default"


def default_comments(scenario, table: dict) -> dict[str, str]:
    """A ``default`` comment (with the parameter's source) for every leaf key of ``table`` that nobody set."""
    from sprayer_cosim.models.parameters import SPECS

    sources = {f"parameters.{s.name}": s.source for s in SPECS}
    out = {}
    for key in leaf_keys(table):
        if key in scenario.set_keys or key in ("name", "description"):
            continue
        out[key] = f"{DEFAULT_MARK}: {sources[key]}" if key in sources else DEFAULT_MARK
    return out


def leaf_keys(table, prefix: str = "") -> list[str]:
    """The leaf keys of a nested table, dotted: ``{"mpc": {"P": 8}}`` gives ``["mpc.P"]``."""
    from collections.abc import Mapping

    out = []
    for k, v in table.items():
        if isinstance(v, Mapping):
            out += leaf_keys(v, f"{prefix}{k}.")
        else:
            out.append(f"{prefix}{k}")
    return out


def marked_defaults(text: str) -> set[str]:
    """The dotted keys of a TOML text that carry ``cosim show``'s default mark (the lines it writes)."""
    import re

    table, out = "", set()
    for line in text.splitlines():
        header = re.match(r"^\s*\[([A-Za-z0-9_.\-]+)\]\s*(#.*)?$", line)
        if header:
            table = header.group(1) + "."
            continue
        key = re.match(rf"^\s*([A-Za-z0-9_\-]+)\s*=.*\s#\s*{DEFAULT_MARK}\b[^#\"']*$", line)
        if key:
            out.add(table + key.group(1))
    return out


if __name__ == "__main__":
    print(reference_markdown(), end="")
