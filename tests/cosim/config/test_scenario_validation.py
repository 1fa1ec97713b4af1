"""Every refusal of a scenario: one bad input per ``raise ScenarioError`` of the scenario code, its one-line message.

The last test traces the table's runs and checks that every ``raise ScenarioError`` line of ``cosim/config`` (the
tables, the declarations' checker, the validation, the loading and the catalogue) was reached: a new refusal without
a case here fails it.
"""

from __future__ import annotations

import ast
import inspect
import sys
from pathlib import Path

import pytest

from sprayer_cosim.cosim.config import catalog, scenario, spec, spraying, tables, validate
from sprayer_cosim.cosim.config.catalog import builtin_raw
from sprayer_cosim.cosim.config.scenario import apply_overrides, check_setting, load_scenario
from sprayer_cosim.cosim.errors import ScenarioError

#: (id, overrides of circle-feasible, the message's pattern)
ROWS = {"field.rows": 2, "field.length": 4.0}  # a small field over circle-feasible (its reference and start replaced)
OVERRIDES = [
    (
        "inert-corridor-velocity",
        {"mode": "velocity", "reference.type": "velocity", "mpc.W": [1.0, 1.0], "mpc.corridor": 0.05},
        r"^mpc.corridor does not act in velocity mode",
    ),
    (
        "inert-lost-velocity",
        {"mode": "velocity", "reference.type": "velocity", "mpc.W": [1.0, 1.0], "sim.lost_m": 0.2},
        r"^sim.lost_m does not act in velocity mode",
    ),
    (
        "inert-stop-current",
        {"mpc.safe_stop_after": 0, "mpc.safe_stop_current": 2.0},
        r"^mpc.safe_stop_current does not act: mpc.safe_stop_after = 0 never stops the robot",
    ),
    ("inert-estimator", {"estimator.q_force": 2.0}, r"^estimator.q_force does not act: estimator.type = 'none' runs"),
    ("inert-path", {"path.speed": 0.3}, r"^path.speed does not act: path.follow = false follows the reference in time"),
    ("inert-corridor", {"mpc.corridor_weight": 50.0}, r"^mpc.corridor_weight does not act: mpc.corridor = 0"),
    (
        "inert-solver",
        {"controller": "kanayama-pi", "mpc.solver": "daqp"},
        r"^mpc.solver = 'daqp' does not act: controller = 'kanayama-pi' solves no QP",
    ),
    ("spray-above-1", {"inputs.spray.value": 5}, r"inputs.spray must stay in \[0, 1\] .* over the run, got 5$"),
    (
        "spray-ramp-past-1",
        {"inputs.spray.type": "ramp", "inputs.spray.time": 1.0, "inputs.spray.slope": 1.0},
        r"inputs.spray must stay in \[0, 1\] .*, got 9",
    ),
    ("spray-noise", {"inputs.spray.type": "noise", "inputs.spray.std": 0.1}, r"inputs.spray cannot be noise"),
    ("step-no-time", {"inputs.F_d.type": "step", "inputs.F_d.value": 1.0}, r"a step needs time and value; time is"),
    ("step-no-value", {"inputs.F_d.type": "step", "inputs.F_d.time": 1.0}, r"a step needs time and value; value is"),
    ("ramp-no-slope", {"inputs.T_d.type": "ramp", "inputs.T_d.time": 1.0}, r"inputs.T_d: a ramp needs time and slope"),
    ("noise-no-std", {"inputs.F_d.type": "noise"}, r"inputs.F_d: a noise needs std; std is not given"),
    (
        "pil-python-mpc",
        {"pil.target": "host"},
        r"pil.target = 'host' runs the C controller on its processor in the master's zero-delay order",
    ),
    (
        "baseline-delay-compensation",
        {"controller": "kanayama-pi", "mpc.delay_compensation": True},
        r"mpc.delay_compensation plans the MPC's duties a step ahead; controller = 'kanayama-pi' has no plan",
    ),
    ("field-rows", {"field.rows": -1}, r"field.rows must be an integer >= 0 \(0: no rows\), got -1"),
    ("field-turn-radius", {**ROWS, "field.turn_radius": -1.0}, r"field.turn_radius must be >= 0 m, got -1.0"),
    ("field-side", {**ROWS, "field.side": "up"}, r"field.side must be 'left' or 'right', got 'up'"),
    ("field-two", {**ROWS, "field.waypoints": [[0, 0], [3, 0]]}, r"field.rows and field.waypoints are two fields"),
    ("field-waypoints", {"field.waypoints": [[0, 0], [3]]}, r"field.waypoints must be a list of \[x, y\] points"),
    (
        "field-waypoints-both",
        {"field.waypoints": [[0, 0], [3, 0]], "field.waypoints_file": "w.csv"},
        r"field.waypoints and field.waypoints_file: give one",
    ),
    ("field-waypoints-file", {"field.waypoints_file": "/nowhere/w.csv"}, r"field.waypoints_file /nowhere/w.csv: "),
    ("field-headland", {**ROWS, "field.headland": 0.3}, r"field: the bulb at radius 0.463 m needs 0.857 m of headland"),
    ("field-swath", {**ROWS, "spray.swath": 1.0}, r"field: the swath \(1 m, spray.swath\) is wider than the row"),
    (
        "field-corner",
        {"field.waypoints": [[0, 0], [0.3, 0], [0.3, 0.3]]},
        r"field: the corner at waypoint 2 \(90 deg\)",
    ),
    ("field-velocity", {**ROWS, "mode": "velocity", "mpc.W": [1.0, 1.0]}, r"a \[field\] is driven in tracking mode"),
    ("spray-alone", {"spray.rate": 100.0}, r"\[spray\] needs a \[field\] to spray"),
    ("spray-flow-min", {**ROWS, "spray.flow_min": -1.0}, r"spray.flow_min must be >= 0, got -1.0"),
    ("spray-pattern", {**ROWS, "spray.pattern": "cone"}, r"spray.pattern must be uniform, trapezoid or gaussian"),
    ("spray-edge", {**ROWS, "spray.edge": 1.0}, r"spray.edge must be in \[0, 1\), got 1.0"),
    ("spray-flows", {**ROWS, "spray.flow_min": 2.0}, r"spray.flow_min \(2\) must be below spray.flow_max \(1.5\)"),
    ("spray-flow-max", {**ROWS, "spray.flow_max": 5.0}, r"spray.flow_max = 5 L/min is beyond what the valve passes"),
    ("measurement-key", {"measurement.jitter": 1}, r"unknown key 'measurement.jitter'"),
    ("measurement-outputs", {"measurement.outputs": ["x", "speed"]}, r"measurement.outputs must be a non-empty list"),
    ("measurement-noise-table", {"measurement.noise": 0.1}, r"measurement.noise must be a table"),
    ("measurement-noise-output", {"measurement.noise.speed": 0.1}, r"unknown output 'measurement.noise.speed'"),
    ("measurement-noise-value", {"measurement.noise.x": -1.0}, r"measurement.noise.x must be a standard deviation"),
    ("measurement-delay", {"measurement.delay": 1.5}, r"measurement.delay must be a whole number"),
    ("plant-key", {"plant.fmi": 2}, r"unknown key 'plant.fmi'"),
    ("plant-fmu-type", {"plant.fmu": 3}, r"plant.fmu must be a path to an FMU"),
    ("plant-fmu-missing", {"plant.fmu": "/nowhere/x.fmu"}, r"plant.fmu: no such file '/nowhere/x.fmu'"),
    ("plant-names-table", {"plant.names": "x"}, r"plant.names must be a table"),
    ("plant-names-key", {"plant.names.speed": "v"}, r"unknown key 'plant.names.speed'"),
    ("plant-names-value", {"plant.names.x": ""}, r"plant.names.x must be the FMU's variable name"),
    ("estimator-type", {"estimator.type": "ukf"}, r"estimator.type must be 'none', 'kf' or 'ekf'"),
    ("estimator-positive", {"estimator.q_force": 0.0}, r"estimator.q_force must be a positive number"),
    ("estimator-n-sub", {"estimator.n_sub": 2.5}, r"estimator.n_sub must be a whole number"),
    ("setting-unknown-head", {"mpcc.P": 3}, r"unknown setting 'mpcc.P'; did you mean 'mpc'"),
    ("setting-into-a-value", {"mpc.P": 3, "mpc.P.x": 4}, r"setting 'mpc.P.x': 'P' is not a table"),
    ("setting-into-a-scalar-key", {"duration.x": 1}, r"setting duration.'x': 'duration' is not a table"),
    ("table-not-a-table", {"sim": 3}, r"sim must be a table, got 3"),
    ("field-unknown", {"sim.h": 0.1}, r"unknown key 'sim.h'"),
    ("field-list", {"mpc.W": [1, "a", 2]}, r"mpc.W must be a list of numbers"),
    ("field-integer", {"mpc.P": 10.0}, r"mpc.P must be an integer"),
    ("field-string", {"mpc.terminal": 3}, r"mpc.terminal must be a string"),
    ("field-bool", {"path.follow": 1}, r"path.follow must be true or false"),
    ("field-number", {"mpc.Ts": "fast"}, r"mpc.Ts must be a finite number"),
    ("input-table", {"inputs.F_d": 3}, r"inputs.F_d must be a table"),
    ("input-type", {"inputs.F_d.type": "sine"}, r"inputs.F_d.type must be constant, step, ramp or noise"),
    ("input-key", {"inputs.F_d.slope": 1.0}, r"unknown key 'inputs.F_d.slope' for a constant"),
    (
        "input-noise",
        {"inputs.T_d.type": "noise", "inputs.T_d.std": 1.0, "inputs.T_d.period": 0.0},
        r"a noise needs std >= 0 and period",
    ),
    (
        "input-seed",
        {"inputs.T_d.type": "noise", "inputs.T_d.std": 1.0, "inputs.T_d.seed": 2.5},
        r"inputs.T_d.seed must be a non-negative int",
    ),
    ("top-key", {"seed": 1, "colour": 2}, r"unknown setting 'colour'"),
    ("name", {"name": "a/b"}, r"name must be a non-empty string without '/'"),
    ("name-type", {"name": 5}, r"name must be a non-empty string without '/', got 5"),
    ("start-number", {"start.x": "left"}, r"start.x must be a finite number, got 'left'"),
    ("input-number", {"inputs.F_d.value": "big"}, r"inputs.F_d.value must be a finite number, got 'big'"),
    ("mode", {"mode": "position"}, r"mode must be 'tracking' or 'velocity'"),
    ("duration-positive", {"duration": -1.0}, r"duration must be a positive number"),
    ("w-in-tracking", {"mpc.W": [1.0, 1.0]}, r"mpc.W must be 3 non-negative numbers in tracking mode"),
    ("duration-whole", {"duration": 1.05}, r"duration must be a whole number of control steps"),
    ("start-key", {"start.z": 1.0}, r"unknown key 'start.z'"),
    ("reference", {"reference.raduis": 2.0}, r"raduis"),
    ("inputs-name", {"inputs.F_x.value": 1.0}, r"unknown key 'inputs.F_x'"),
    ("parameters", {"parameters.m_b": -3.0}, r"parameters: "),
    ("model", {"model.m_b": -3.0}, r"model: parameter m_b must be positive \(body mass\), got -3.0"),
    ("h-int-unstable", {"sim.h_int": 0.05}, r"above the FMU's RK4 stability limit"),
    ("seed", {"seed": -1}, r"seed must be a non-negative integer"),
    ("controller", {"controller": "pid"}, r"controller must be one of"),
    ("sim-exchange", {"sim.exchange": "gauss-seidel"}, r"sim.exchange must be one of zero-delay, one-step-late"),
    ("sim-lost", {"sim.lost_m": -1.0}, r"sim.lost_m must be a distance >= 0 m \(0: never\), got -1.0"),
    (
        "c-terminal",
        {"controller": "ltv-mpc-c", "mpc.terminal": "lqr", "mpc.W": [10.0, 5.0, 10.0]},
        r"does not support mpc.terminal = 'lqr' with W_x != W_y",
    ),
    ("c-path", {"controller": "ltv-mpc-c", "path.follow": True}, r"does not support path following"),
    (
        "c-disturbance",
        {"controller": "ltv-mpc-c", "estimator.type": "kf"},
        r"does not support disturbance estimates; set estimator.disturbance = false",
    ),
    ("mpc-P", {"mpc.P": 0}, r"mpc.P must be an integer >= 1"),
    ("mpc-P-max", {"mpc.P": 501}, r"mpc.P must be at most 500"),
    ("mpc-m", {"mpc.m": 0}, r"mpc.m must be an integer >= 1"),
    ("mpc-P-m", {"mpc.m": 11}, r"mpc.P must be >= mpc.m"),
    ("mpc-W", {"mpc.W": [1.0, -1.0, 1.0]}, r"mpc.W must be non-negative weights \(each >= 0\), got \[1.0, -1.0, 1.0\]"),
    ("mpc-W-length", {"mpc.W": [1.0, 1.0, 1.0, 1.0]}, r"mpc.W must be 2 or 3 numbers \(3 in tracking mode"),
    ("reference-radius", {"reference.radius": -1.0}, r"reference.radius of a circle must be a positive number"),
    ("reference-radius-0", {"reference.radius": 0}, r"reference.radius of a circle must be a positive number"),
    ("mpc-L", {"mpc.L": [0.0, 1.0]}, r"mpc.L must be 2 positive numbers"),
    ("mpc-u-max", {"mpc.u_max": 1.5}, r"mpc.u_max must be in \(0, 1\] \(> 0, and <= 1: the FMU saturates"),
    ("mpc-du-weight", {"mpc.du_weight": [1.0]}, r"mpc.du_weight must be 2 non-negative numbers"),
    ("mpc-du-max", {"mpc.du_max": -1.0}, r"mpc.du_max must be >= 0"),
    ("mpc-du-bound", {"mpc.du_bound": "medium"}, r"mpc.du_bound must be 'hard' or 'soft'"),
    ("mpc-safe-stop", {"mpc.safe_stop_after": -1}, r"mpc.safe_stop_after must be an integer >= 0"),
    ("mpc-terminal", {"mpc.terminal": "dare"}, r"mpc.terminal must be 'lqr' or 'none'"),
    ("mpc-corridor", {"mpc.corridor": -1.0}, r"mpc.corridor must be >= 0 m"),
    ("mpc-i-max", {"mpc.i_max": -3.0}, r"mpc.i_max must be a current >= 0 A \(0: no bound\), got -3.0"),
    ("mpc-velocity-model", {"mpc.velocity_model": "euler"}, r"mpc.velocity_model must be 'lagged', 'current'"),
    ("mpc-lag-free-lqr", {"mpc.velocity_model": "current", "mpc.terminal": "lqr"}, r"cost-to-go of eq. 21"),
    ("sim-fmi", {"sim.fmi_version": 1}, r"sim.fmi_version must be 2 or 3"),
    ("sim-record-step", {"sim.record_step": 0.03}, r"sim.record_step must divide mpc.Ts"),
    ("path-margin", {"path.margin": 2.0}, r"path.margin must be in \(0, 1\]"),
    ("path-speed", {"path.speed": -1.0}, r"path.speed must be >= 0"),
    (
        "path-on-velocity-arc",
        {"reference.type": "velocity", "path.follow": True},
        r"path.follow needs a path to follow in tracking mode .*this scenario's reference is a velocity arc",
    ),
    (
        "path-in-velocity-mode",
        {"mode": "velocity", "mpc.W": [1.0, 1.0], "reference.type": "velocity", "path.follow": True},
        r"path.follow needs a path .*this scenario's reference is velocity set-points",
    ),
    (
        "recording-too-big",
        {"duration": 1e9},
        r"duration = 1e\+09 s at sim.record_step = 0.01 s records 1e\+11 samples, about 146 TiB in memory, and "
        r"this machine has .* available: shorten the run",
    ),
]

#: (id, the file's text, the message's pattern): what only a scenario file can say
FILES = [
    (
        "base",
        "base = 3\nduration = 2.0\n",
        r"mine.toml: base must be a built-in scenario.s name or a scenario file, got 3",
    ),
    ("empty", "", r"scenario file .*mine.toml is empty \(`cosim show NAME > mine.toml` writes one to edit\)"),
    ("top-key", 'base = "circle"\ncolour = 2\n', r"unknown key 'colour'"),
    ("invalid-toml", "duration = = 2\n", r"is not valid TOML"),
    ("not-text", b"\xff\xfe\x00bad", r"is not a text file"),
]


@pytest.mark.parametrize("overrides, pattern", [c[1:] for c in OVERRIDES], ids=[c[0] for c in OVERRIDES])
def test_a_bad_setting_is_refused_in_one_line(overrides, pattern):
    with pytest.raises(ScenarioError, match=pattern) as err:
        load_scenario("circle-feasible", overrides)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("text, pattern", [c[1:] for c in FILES], ids=[c[0] for c in FILES])
def test_a_bad_scenario_file_is_refused_in_one_line(tmp_path, text, pattern):
    f = tmp_path / "mine.toml"
    f.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ScenarioError, match=pattern):
        load_scenario(f)


def test_a_missing_file_a_folder_and_an_unknown_name_are_refused(tmp_path):
    with pytest.raises(ScenarioError, match=r"scenario file .*nowhere.toml does not exist"):
        load_scenario(tmp_path / "nowhere.toml")
    (tmp_path / "folder.toml").mkdir()
    with pytest.raises(ScenarioError, match=r"is a directory, not a TOML file"):
        load_scenario(tmp_path / "folder.toml")
    with pytest.raises(ScenarioError, match=r"unknown scenario 'circl'; did you mean 'circle'"):
        load_scenario("circl")


def test_a_sweeps_settings_are_checked_as_keys():
    with pytest.raises(ScenarioError, match=r"unknown setting 'colour' \(top-level keys: "):
        check_setting("colour")
    with pytest.raises(ScenarioError, match=r"'mpc' has no key 'Q'"):
        check_setting("mpc.Q")
    with pytest.raises(ScenarioError, match=r"setting 'mpc' names a table, not a value"):
        check_setting("mpc")
    with pytest.raises(ScenarioError, match=r"unknown setting 'bogus.x'"):
        apply_overrides(builtin_raw("circle"), {"bogus.x": 1})


def _raise_lines(module) -> set[int]:
    """The line numbers of every ``raise ScenarioError`` statement in ``module``."""
    tree = ast.parse(Path(inspect.getsourcefile(module)).read_text())
    return {
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Raise)
        and isinstance(node.exc, ast.Call)
        and getattr(node.exc.func, "id", None) == "ScenarioError"
    }


def test_every_refusal_of_the_scenario_code_has_a_case_here(tmp_path):
    modules = {
        Path(inspect.getsourcefile(m)).resolve(): _raise_lines(m)
        for m in (tables, spraying, spec, validate, scenario, catalog)
    }
    hit: dict[Path, set[int]] = {p: set() for p in modules}
    files = {str(p): p for p in modules}

    def tracer(frame, event, arg):
        path = files.get(frame.f_code.co_filename)
        if path is None:
            return tracer if event == "call" else None
        if event == "line":
            hit[path].add(frame.f_lineno)
        return tracer

    sys.settrace(tracer)
    try:
        for _, overrides, _ in OVERRIDES:
            with pytest.raises(ScenarioError):
                load_scenario("circle-feasible", overrides)
        for i, (_, text, _) in enumerate(FILES):
            f = tmp_path / f"f{i}.toml"
            f.write_bytes(text if isinstance(text, bytes) else text.encode())
            with pytest.raises(ScenarioError):
                load_scenario(f)
        (tmp_path / "sub").mkdir()
        test_a_missing_file_a_folder_and_an_unknown_name_are_refused(tmp_path / "sub")
        test_a_sweeps_settings_are_checked_as_keys()
        test_a_waypoint_file_is_read_beside_its_scenario_and_bad_lines_named(tmp_path)
        for _, overrides, _ in UNDER_FIELD:
            with pytest.raises(ScenarioError):
                load_scenario("field", overrides)
        for i, test in enumerate(
            (
                test_one_naming_rule_whatever_the_current_folder_holds,
                test_a_base_may_be_a_file_beside_the_scenario_and_have_a_base_of_its_own,
            )
        ):
            (tmp_path / f"names{i}").mkdir()
            with pytest.MonkeyPatch.context() as mp:
                test(tmp_path / f"names{i}", mp)
    finally:
        sys.settrace(None)
    missed = {f"{path.name}:{line}" for path, lines in modules.items() for line in lines if line not in hit[path]}
    assert not missed, f"refusals with no case in this module: {sorted(missed)}"


def test_a_waypoint_file_is_read_beside_its_scenario_and_bad_lines_named(tmp_path):
    (tmp_path / "w.csv").write_text("x,y\n0,0\n5,0\n5,4\n")
    f = tmp_path / "wp.toml"
    f.write_text('name = "wp"\n[field]\nwaypoints_file = "w.csv"\n')
    sc = load_scenario(f)
    assert sc.field.waypoints == ((0.0, 0.0), (5.0, 0.0), (5.0, 4.0)) and sc.start == (0.0, 0.0, 0.0)
    (tmp_path / "w.csv").write_text("x,y\n0,0\n5,zero\n")
    with pytest.raises(ScenarioError, match=r"w.csv, line 3: not two numbers x,y: '5,zero'"):
        load_scenario(f)
    (tmp_path / "w.csv").write_text("0,0\n5,0,1\n")
    with pytest.raises(ScenarioError, match=r"w.csv, line 2: not two finite numbers x,y: '5,0,1'"):
        load_scenario(f)


#: (id, overrides on the built-in field, the message's pattern): what a field's plan replaces is refused, not ignored
UNDER_FIELD = [
    ("path-follow-off", {"path.follow": False}, r"^path.follow = false does not act with a \[field\]"),
    ("reference-type", {"reference.type": "circle"}, r"^reference.type does not apply with a \[field\]: the field's"),
    ("reference-key", {"reference.radius": 2.0}, r"^reference.radius does not apply with a \[field\]"),
    ("start", {"start.x": 3.0}, r"^start.x does not apply with a \[field\]: the robot starts where the field's path"),
    ("spray-input", {"inputs.spray.value": 0.5}, r"^inputs.spray does not apply with a \[field\]: the sprayer's valve"),
]


@pytest.mark.parametrize("overrides, pattern", [c[1:] for c in UNDER_FIELD], ids=[c[0] for c in UNDER_FIELD])
def test_a_setting_that_a_field_replaces_is_refused_not_ignored(overrides, pattern):
    with pytest.raises(ScenarioError, match=pattern) as err:
        load_scenario("field", overrides)
    assert "\n" not in str(err.value)


def test_a_shown_field_loads_back_as_itself(tmp_path):
    from sprayer_cosim.cosim.config.schema import show

    sc = load_scenario("field", {"field.rows": 2})
    (tmp_path / "f.toml").write_text(show(sc))
    again = load_scenario(tmp_path / "f.toml")
    assert show(again).splitlines()[3:] == show(sc).splitlines()[3:]  # but the header's name line
    assert again.field_plan.row_spans == sc.field_plan.row_spans and again.start == sc.start


def test_one_naming_rule_whatever_the_current_folder_holds(tmp_path, monkeypatch):
    """A name is a built-in's; a path holds a / or ends in .toml. A folder ``circle`` or a file ``field`` in the
    current folder changes neither what ``circle`` loads nor what ``field`` is refused as."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "circle").mkdir()
    (tmp_path / "mine").write_text('base = "circle"\nduration = 2.0\n')
    assert load_scenario("circle").source == "built-in"
    with pytest.raises(ScenarioError, match=r"unknown scenario 'mine' .*; for the file mine, write \./mine$"):
        load_scenario("mine")
    own = load_scenario("./mine")
    assert own.duration == 2.0 and own.name == "mine" and own.source == "mine"
    assert load_scenario(tmp_path / "mine").duration == 2.0  # a Path is always a path


def test_a_base_may_be_a_file_beside_the_scenario_and_have_a_base_of_its_own(tmp_path, monkeypatch):
    folder = tmp_path / "robots"
    folder.mkdir()
    (folder / "heavy.toml").write_text('base = "circle"\nname = "heavy"\nduration = 3.0\n[parameters]\nm_b = 30.0\n')
    (folder / "heavy-slow.toml").write_text('base = "heavy.toml"\nduration = 2.0\n')
    monkeypatch.chdir(tmp_path)  # not the files' folder: the base is found beside the file that names it
    sc = load_scenario("robots/heavy-slow.toml")
    assert sc.parameters.m_b == 30.0 and sc.duration == 2.0
    assert sc.name == "heavy-slow"  # its own name, not its base's
    assert sc.reference_spec == load_scenario("circle").reference_spec
    (folder / "a.toml").write_text('base = "b.toml"\n')
    (folder / "b.toml").write_text('base = "a.toml"\n')
    with pytest.raises(ScenarioError, match=r"a cycle of bases"):
        load_scenario(folder / "a.toml")
    (folder / "c.toml").write_text('base = "nowhere.toml"\n')
    with pytest.raises(ScenarioError, match=r"base scenario file .*robots/nowhere.toml does not exist"):
        load_scenario(folder / "c.toml")


def test_a_setting_at_its_default_where_it_does_not_act_is_no_refusal(tmp_path):
    """A file `cosim show` wrote gives every key; those where nothing reads them hold their defaults: it loads."""
    assert load_scenario("circle-feasible", {"estimator.q_force": 0.5, "path.speed": 0.0}).estimator.type == "none"
    assert load_scenario("circle-feasible", {"estimator.type": "kf", "estimator.q_force": 2.0}).estimator.q_force == 2.0
