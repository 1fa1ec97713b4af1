"""Every scenario key, documented once: type, unit, default, allowed range and meaning.

This table is the scenario reference. ``docs/scenarios.md`` is generated
from it (``python -m sprayer_cosim.cosim.schema > docs/scenarios.md``), and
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

import dataclasses
import math
from typing import Any

#: (dotted key, type, unit, allowed range, meaning); the defaults come from the code itself
Row = tuple[str, str, str, str, str]

TOP: list[Row] = [
    ("name", "string", "", "no '/'", "the run's name: its result folder is OUT/<name>/ (default: the file's stem)"),
    ("base", "string", "", "a built-in scenario", "start from this built-in scenario; everything else merges over it"),
    ("description", "string", "", "", "one line, shown by `cosim scenarios` and in the report"),
    ("mode", "string", "", "tracking, velocity", "tracking: the 9-state error model; velocity: the 4-state model"),
    ("duration", "float", "s", "> 0, a whole number of mpc.Ts", "simulated time"),
    (
        "seed",
        "int",
        "",
        ">= 0",
        "seeds the measurement noise and every noise input without its own seed (each input its own stream)",
    ),
    (
        "controller",
        "string",
        "",
        "ltv-mpc, kanayama-pi, ltv-mpc-c",
        "the paper's MPC, the classical baseline, or the MPC compiled to C (SprayerMPC.fmu)",
    ),
]

MPC: dict[str, tuple[str, str, str, str]] = {
    "P": ("int", "steps", "1..500, >= m", "prediction horizon"),
    "m": ("int", "steps", "1..P", "control horizon: the moves are held after m"),
    "Ts": ("float", "s", "> 0", "sample time of the controller (the communication step)"),
    "W": (
        "list of 3 floats",
        "1/m^2, 1/m^2, 1/rad^2",
        ">= 0 each",
        "output weights on (e_x, e_y, e_alpha); in velocity mode the first two weigh (e_v, e_omega)",
    ),
    "L": ("list of 2 floats", "1", "> 0 each", "weights on the duty moves (u_L, u_R)"),
    "v_max": ("float", "m/s", "> 0", "soft bound on |v| over the horizon"),
    "omega_max": ("float", "rad/s", "> 0", "soft bound on |omega| over the horizon"),
    "u_max": ("float", "1", "0 < u_max <= 1", "hard bound on the duties |u_L|, |u_R|"),
    "slack_weight": ("float", "", "> 0", "weight of the soft bounds' slacks (exact penalty)"),
    "du_weight": ("list of 2 floats", "1", ">= 0 each", "weights on the duty increments (beyond eq. 27)"),
    "du_max": ("float", "1 per step", ">= 0 (0: none)", "bound on |delta u| per control step (beyond eq. 27)"),
    "du_bound": ("string", "", "hard, soft", "how du_max binds"),
    "terminal": (
        "string",
        "",
        "lqr, none",
        "terminal weight: the LQR cost-to-go, or none (the paper's eq. 27). Every built-in scenario sets none; "
        "a file without a base gets lqr, whose Riccati solve each step costs several times the time per step: on "
        "the eight 6.2 ms against 0.71 ms median (`cosim run eight --set mpc.terminal=lqr`; in C, 0.14 ms)",
    ),
    "velocity_model": (
        "string",
        "",
        "lagged, current, trapezoid",
        "the pose prediction's velocity: eq. 21's of the step before, the step's own (Euler), or the mean of its ends",
    ),
    "corridor": (
        "float",
        "m",
        ">= 0",
        "a soft corridor on the predicted lateral error (stay on the row; a slack at slack_weight); 0: none",
    ),
    "corridor_weight": ("float", "", "> 0", "the corridor slack's weight (assumed; 100 and more destabilise)"),
    "i_max": (
        "float",
        "A",
        ">= 0",
        "a soft bound on each motor's |current| at the controller's samples over the horizon (a slack at "
        "slack_weight; Python and C); 0: none, the paper's eq. 27. Set it to your motors' rated current; between "
        "samples the current can rise past it (8 % on velocity-step at 3 A)",
    ),
    "safe_stop_after": (
        "int",
        "solves",
        ">= 0",
        "after this many failed solves in a row, the robot brakes to rest and stays there, its spray valve "
        "closed; 0: never (assumed)",
    ),
    "safe_stop_current": (
        "float",
        "A",
        "> 0",
        "the safe stop's braking current per motor (assumed: about half the stall current)",
    ),
}

SIM: dict[str, tuple[str, str, str, str]] = {
    "record_step": ("float", "s", "> 0, divides mpc.Ts", "grid of the recorded time series (sub-steps of Ts)"),
    "h_int": ("float", "s", "> 0, <= RK4's limit (14 ms at the defaults)", "the FMU's largest RK4 substep"),
    "fmi_version": ("int", "", "2, 3", "which SprayerRobot.fmu the master drives"),
    "exchange": (
        "string",
        "",
        "zero-delay, one-step-late, one-step-late-zero-start",
        "the order of the data exchange: the controller reads the plant at the same instant (zero-delay), or "
        "its duties come from the plant outputs of the instant before, after an initial exchange (one-step-late: "
        "libcosim, Ecos) or from inputs starting at 0 (one-step-late-zero-start: FMPy's simulate_ssp)",
    ),
    "lost_m": (
        "float",
        "m",
        ">= 0 (0: never)",
        "a tracking run whose position error ends beyond this (at the end and over the tail), and not half as far "
        "as it started, has lost the robot: run.json's `lost` says since when, `cosim run` warns and "
        "`cosim review` fails (assumed)",
    ),
}

START: list[Row] = [
    ("start.x", "float", "m", "finite", "initial x of the robot"),
    ("start.y", "float", "m", "finite", "initial y"),
    ("start.alpha", "float", "rad", "finite", "initial heading"),
]

MEASUREMENT: list[Row] = [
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

PATH: dict[str, tuple[str, str, str, str]] = {
    "follow": ("bool", "", "", "follow the reference as a path, its progress governed (false: in time, the paper)"),
    "speed": ("float", "m/s", ">= 0", "target ground speed of the governed reference; 0: as fast as the bounds allow"),
    "margin": ("float", "", "(0, 1]", "the fraction of v_max, omega_max, u_max the reference may demand (assumed)"),
    "wait": ("float", "m", "> 0", "the progress halves at this position error: the reference waits (assumed)"),
    "accel": ("float", "m/s^2", "> 0", "how fast the governed ground speed may change (assumed)"),
}

FIELD: dict[str, tuple[str, str, str, str]] = {
    "rows": ("int", "", ">= 0", "the rows' count; 0: no rows (a waypoint path, or no field at all)"),
    "length": ("float", "m", "> 0", "each row's length"),
    "spacing": ("float", "m", "> 0, >= spray.swath", "centre to centre of neighbouring rows"),
    "heading": ("float", "rad", "finite", "the first row's direction of travel"),
    "origin": ("list of 2 floats", "m", "finite", "where the first row's centreline starts"),
    "side": ("string", "", "left, right", "where the next rows lie, seen along the first row's travel"),
    "headland": ("float", "m", "> 0, fits the turn", "room beyond each row's end for the headland turn"),
    "turn_radius": (
        "float",
        "m",
        ">= 0",
        "the turns' radius; 0: the least the working speed allows, speed / (path.margin mpc.omega_max). Below half "
        "the spacing a U-turn, else a bulb turn (docs/field.md)",
    ),
    "lead_in": ("float", "m", ">= 0", "straight driving before the first row (the robot comes up to speed)"),
    "run_out": ("float", "m", ">= 0", "straight driving after the last row; the run ends there"),
    "speed": ("float", "m/s", "> 0", "the working ground speed (assumed: a spot sprayer's pace)"),
    "waypoints": (
        "list of [x, y]",
        "m",
        "2 or more points, corners that fit",
        "a path of points instead of rows (field.rows = 0); corners rounded at field.turn_radius; all sprayed",
    ),
    "waypoints_file": (
        "string",
        "",
        "a CSV of x,y",
        "the waypoints from a file beside the scenario (a header allowed)",
    ),
}

SPRAY: dict[str, tuple[str, str, str, str]] = {
    "rate": ("float", "L/ha", "> 0", "the target application rate (assumed: a herbicide band rate)"),
    "swath": ("float", "m", "> 0, <= field.spacing", "the width one pass sprays; the rows' target band"),
    "pattern": ("string", "", "uniform, trapezoid, gaussian", "the spray's distribution across the swath"),
    "edge": ("float", "", "[0, 1)", "a trapezoid's ramp each side, as a fraction of the swath (assumed)"),
    "tau": ("float", "s", "> 0", "the nozzle's flow lag, first order (assumed: a solenoid nozzle valve)"),
    "flow_min": ("float", "L/min", ">= 0, < flow_max", "the nozzle's least flow while open (assumed)"),
    "flow_max": ("float", "L/min", "> 0, <= the valve's full-open flow", "the nozzle's greatest flow (assumed)"),
    "v_min": ("float", "m/s", ">= 0", "the valve stays closed below this ground speed (assumed)"),
}

PLANT: list[Row] = [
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

ESTIMATOR: dict[str, tuple[str, str, str, str]] = {
    "type": ("string", "", "none, kf, ekf", "none: the paper's full state; kf along the reference; ekf"),
    "disturbance": ("bool", "", "", "integrating disturbance states on the chassis force and torque (offset-free)"),
    "q_force": ("float", "N", "> 0", "process noise: white force on the chassis, per step (assumed)"),
    "q_torque": ("float", "N.m", "> 0", "process noise: white yaw torque (assumed)"),
    "q_dist_force": ("float", "N", "> 0", "random-walk step of the force disturbance (assumed)"),
    "q_dist_torque": ("float", "N.m", "> 0", "random-walk step of the torque disturbance (assumed)"),
    "q_pose": ("float", "m or rad", "> 0", "pose slip per step (assumed)"),
    "p0_pose": ("float", "m or rad", "> 0", "initial pose uncertainty (assumed)"),
    "p0_speed": ("float", "rad/s", "> 0", "initial shaft-speed uncertainty (assumed)"),
    "p0_current": ("float", "A", "> 0", "initial current uncertainty (assumed)"),
    "p0_dist_force": ("float", "N", "> 0", "initial force-disturbance uncertainty (assumed)"),
    "p0_dist_torque": ("float", "N.m", "> 0", "initial torque-disturbance uncertainty (assumed)"),
    "n_sub": ("int", "", ">= 1", "sub-steps of the pose integration per control step"),
}

INPUTS: list[Row] = [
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


def _default(cls, name: str) -> Any:
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default


def _keyed(table: str, cls, spec: dict[str, tuple[str, str, str, str]]) -> list:
    """A table's rows (key, type, unit, default, range, meaning), the defaults from its dataclass ``cls``."""
    return [(f"{table}.{k}", t, u, _default(cls, k), r, m) for k, (t, u, r, m) in spec.items()]


def rows() -> list[tuple[str, list[tuple[str, str, str, Any, str, str]]]]:
    """Every key, by table: (key, type, unit, default, range, meaning)."""
    from sprayer_cosim.cosim.config import FieldConfig, MPCConfig, PathConfig, SimConfig, SprayConfig
    from sprayer_cosim.cosim.estimation import EstimatorConfig
    from sprayer_cosim.models.parameters import SPECS
    from sprayer_cosim.models.trajectories import POSITIVE_KEYS, REFERENCE_KEYS

    defaults = {"mode": "tracking", "duration": 10.0, "seed": 0, "controller": "ltv-mpc"}
    out = [("top level", [(k, t, u, defaults.get(k, ""), r, m) for k, t, u, r, m in TOP])]
    out.append(("[mpc]", _keyed("mpc", MPCConfig, MPC)))
    out.append(("[sim]", _keyed("sim", SimConfig, SIM)))
    out.append(("[start]", [(k, t, u, 0.0, r, m) for k, t, u, r, m in START]))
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
    out.append(("[inputs.*]", [(k, t, u, "", r, m) for k, t, u, r, m in INPUTS]))
    out.append(("[measurement]", [(k, t, u, "", r, m) for k, t, u, r, m in MEASUREMENT]))
    out.append(("[estimator]", _keyed("estimator", EstimatorConfig, ESTIMATOR)))
    out.append(("[path]", _keyed("path", PathConfig, PATH)))
    out.append(("[field]", _keyed("field", FieldConfig, FIELD)))
    out.append(("[spray]", _keyed("spray", SprayConfig, SPRAY)))
    out.append(("[plant]", [(k, t, u, "", r, m) for k, t, u, r, m in PLANT]))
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
        "<!-- Generated by `python -m sprayer_cosim.cosim.schema > docs/scenarios.md`; a test keeps it current. -->",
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
    from sprayer_cosim.cosim.identity import scenario_content

    d = scenario_content(scenario.as_dict())  # what makes the run: not where the file was, nor what was explicit
    from sprayer_cosim.cosim.config import SIGNAL_KEYS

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
    header = (
        f"# {scenario.name}: resolved by `cosim show` (every key; edit and run with `cosim run FILE.toml`).\n"
        f"# '{DEFAULT_MARK}' marks a value that nobody set: while it keeps that value, reports still call it a\n"
        f"# default (and an assumption where the paper does not give it); edit the value and it is yours.\n"
    )
    return header + to_toml(d, comments=default_comments(scenario, d)) + "\n"


#: The comment `cosim show` writes after a value that nobody set (the loader reads it back: see
#: :func:`cosim.scenario.load_scenario`).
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
