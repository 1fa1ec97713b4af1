"""cosim/config beyond its refusals: what a minimal scenario gets by default, what each field carries through,
the merge rule's type switch and copies, a [plant] FMU relative to its file, and the full one-line messages.

What mutation testing of cosim/config/scenario.py found unchecked (benchmarks/mutation.py).
"""

import copy
import os
import re

import pytest

from sprayer_cosim.cosim.config.scenario import _merge, apply_overrides, check_setting, load_scenario, validate
from sprayer_cosim.cosim.config.settings import TOP_KEYS, Signal
from sprayer_cosim.cosim.config.tables import EstimatorConfig, MeasurementConfig, PathConfig
from sprayer_cosim.cosim.errors import ScenarioError

MINIMAL = {"name": "m", "reference": {"type": "circle"}}


def test_a_minimal_scenario_gets_the_documented_defaults():
    sc = validate(dict(MINIMAL))
    assert sc.duration == 10.0 and sc.mode == "tracking" and sc.start == (0.0, 0.0, 0.0) and sc.seed == 0
    assert sc.description == "" and sc.source == "built-in" and sc.controller == "ltv-mpc"
    assert sc.inputs == {k: Signal("constant", 0.0) for k in ("F_d", "T_d", "spray")}
    default = MeasurementConfig()
    assert sc.measurement.delay == default.delay == 0 and sc.measurement.noise == default.noise
    assert set(sc.measurement.outputs) == set(default.outputs)
    assert sc.estimator == EstimatorConfig() and sc.path == PathConfig()
    assert sc.set_keys == {"reference.type"}  # the name and description are not settings


def test_every_field_carries_what_the_scenario_says():
    raw = {
        "name": "mine",
        "description": "a test",
        "reference": {"type": "circle"},
        "duration": 4.0,
        "start": {"x": 0.5, "y": -0.25, "alpha": 0.125},
        "seed": 7,
        "controller": "kanayama-pi",
        "estimator": {"type": "ekf", "n_sub": 2.0},
        "path": {"follow": True},
        "measurement": {"delay": 2, "outputs": ["x", "y", "alpha"], "noise": {"x": 0.01}},
        "inputs": {"F_d": {"type": "noise", "value": 0.5, "std": 0.0}},
    }
    sc = validate(raw, "/some/where.toml")
    assert sc.description == "a test" and sc.duration == 4.0 and sc.start == (0.5, -0.25, 0.125)
    assert sc.seed == 7 and sc.source == "/some/where.toml" and sc.controller == "kanayama-pi"
    assert sc.estimator.type == "ekf" and sc.estimator.n_sub == 2 and type(sc.estimator.n_sub) is int
    assert sc.path.follow is True
    assert sc.measurement.delay == 2 and sc.measurement.outputs == ("x", "y", "alpha")
    assert dict(sc.measurement.noise)["x"] == 0.01
    noise = sc.inputs["F_d"]
    assert noise.kind == "noise" and noise.value == 0.5 and noise.std == 0.0 and noise.period == 0.1
    assert sc.set_keys >= {"measurement.noise.x", "estimator.n_sub", "start.alpha", "inputs.F_d.type", "seed"}
    assert not sc.set_keys & {"name", "description"}


def test_a_noise_signal_is_refused_by_its_own_key():
    with pytest.raises(ScenarioError, match=r"^inputs\.F_d\.std must be a finite number, got 'a'$"):
        validate({**MINIMAL, "inputs": {"F_d": {"type": "noise", "std": "a"}}})
    for bad in ({"std": -1.0}, {"period": 0.0}):
        with pytest.raises(ScenarioError, match="inputs.T_d"):
            validate({**MINIMAL, "inputs": {"T_d": {"type": "noise", **bad}}})
    ok = validate({**MINIMAL, "inputs": {"T_d": {"type": "noise", "std": 0.0, "period": 0.05}}})
    assert ok.inputs["T_d"].period == 0.05


def test_small_refusals_of_names_seeds_durations_and_counts():
    for name in (5, "", "a/b"):
        with pytest.raises(ScenarioError, match="^name must be a non-empty string without '/'"):
            validate({**MINIMAL, "name": name})
    with pytest.raises(ScenarioError, match="^seed must be an integer, got True$"):
        validate({**MINIMAL, "seed": True})
    assert validate({**MINIMAL, "duration": 10.000000005}).duration == 10.000000005  # within 1e-9 of 100 steps
    with pytest.raises(ScenarioError, match="whole number of control steps"):
        validate({**MINIMAL, "duration": 10.00001})
    with pytest.raises(ScenarioError, match=r"^mpc\.P must be an integer, got True$"):
        validate({**MINIMAL, "mpc": {"P": True}})  # a bool is not a count
    with pytest.raises(ScenarioError, match=r"^measurement\.outputs must be a non-empty list of i_L, i_R, omega_L"):
        validate({**MINIMAL, "measurement": {"outputs": "x"}})
    with pytest.raises(ScenarioError, match=r"^unknown output 'measurement\.noise\.q'; outputs: i_L, i_R, omega_L"):
        validate({**MINIMAL, "measurement": {"noise": {"q": 0.1}}})
    assert dict(validate({**MINIMAL, "measurement": {"noise": {"x": 0.0}}}).measurement.noise)["x"] == 0.0


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"start": {"z": 1}}, "unknown key 'start.z' (known: x, y, alpha)"),
        (
            {"measurement": {"dly": 1}},
            "unknown key 'measurement.dly'; did you mean 'measurement.delay'? (known: noise, delay, outputs)",
        ),
        ({"plant": {"fmus": "x"}}, "unknown key 'plant.fmus'; did you mean 'plant.fmu'? (known: fmu, names)"),
        ({"estimator": {"kind": "kf"}}, "unknown key 'estimator.kind'"),
    ],
    ids=["start", "measurement", "plant", "estimator"],
)
def test_an_unknown_key_names_where_it_is_and_every_known_one(raw, message):
    with pytest.raises(ScenarioError) as err:
        validate({**MINIMAL, **raw})
    assert str(err.value).startswith(message), str(err.value)


def test_unknown_settings_list_the_top_level_keys():
    keys = sorted(TOP_KEYS - {"base"})
    with pytest.raises(ScenarioError) as err:
        check_setting("nope.x")
    assert str(err.value) == f"unknown setting 'nope.x' (top-level keys: {', '.join(keys)})"
    with pytest.raises(ScenarioError) as err:
        apply_overrides({"name": "m"}, {"nope": 1})
    assert str(err.value) == f"unknown setting 'nope' (top-level keys: {', '.join(sorted(TOP_KEYS))})"


def test_the_merge_switches_a_reference_or_input_type_and_never_shares_the_bases_tables():
    base = {"reference": {"type": "circle", "radius": 2.0}, "inputs": {"F_d": {"value": 1.0}}, "mpc": {"W": [1, 2]}}
    before = copy.deepcopy(base)
    merged = _merge(base, {"reference": {"type": "line", "speed": 0.5}, "inputs": {"F_d": {"type": "step"}}})
    assert merged["reference"] == {"type": "line", "speed": 0.5}  # the circle's radius means nothing to a line
    assert merged["inputs"]["F_d"] == {"type": "step"}  # a constant's table (no type, a value) switched to a step
    same = _merge(base, {"reference": {"type": "circle", "rate": 3.0}, "inputs": {"F_d": {"type": "constant"}}})
    assert same["reference"] == {"type": "circle", "radius": 2.0, "rate": 3.0}  # the same type merges key by key
    assert same["inputs"]["F_d"] == {"value": 1.0, "type": "constant"}
    other = _merge({"mpc": {"type": "a", "x": 1}}, {"mpc": {"type": "b"}})
    assert other["mpc"] == {"type": "b", "x": 1}  # only reference and inputs switch by type
    flat = _merge({"inputs": {"type": "x", "a": 1}}, {"inputs": {"type": "y"}})
    assert flat["inputs"] == {"type": "y", "a": 1}  # `inputs` itself is not a signal
    merged["mpc"]["W"].append(3)
    same["reference"]["radius"] = 9.0
    switched = _merge(base, {"inputs": {"F_d": {"type": "step"}}})
    switched["inputs"]["F_d"]["type"] = "ramp"
    assert base == before
    over = {"mpc": {"W": [5]}, "reference": {"type": "eight", "center": [1, 2]}}
    result = _merge(base, over)
    result["mpc"]["W"].append(6)
    result["reference"]["center"].append(3)
    assert over == {"mpc": {"W": [5]}, "reference": {"type": "eight", "center": [1, 2]}}  # nor the override's


def test_a_plant_fmu_is_found_beside_its_scenario_file_whatever_the_working_folder(tmp_path, monkeypatch):
    (tmp_path / "robots").mkdir()
    fmu = tmp_path / "robots" / "mine.fmu"
    fmu.write_bytes(b"PK")  # only its existence is checked here
    f = tmp_path / "robots" / "mine.toml"
    f.write_text('base = "circle-feasible"\nname = "mine"\n[plant]\nfmu = "mine.fmu"\n[plant.names]\nu_L = "uL"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    sc = load_scenario(str(f))
    assert sc.plant.fmu == str(fmu.resolve()) and dict(sc.plant.names) == {"u_L": "uL"}
    assert sc.source == str(f) and sc.name == "mine"
    with pytest.raises(ScenarioError, match=re.escape("plant.fmu: no such file 'mine.fmu'")):
        validate({**MINIMAL, "plant": {"fmu": "mine.fmu"}})  # a built-in's relative path: the working folder
    os.chdir(tmp_path / "robots")
    assert validate({**MINIMAL, "plant": {"fmu": "mine.fmu"}}).plant.fmu == str(fmu.resolve())
    with pytest.raises(ScenarioError, match=r"^plant\.names\.u_L must be the FMU's variable name, got ''$"):
        validate({**MINIMAL, "plant": {"names": {"u_L": ""}}})
    with pytest.raises(ScenarioError, match=r"^plant\.names\.u_L must be the FMU's variable name, got 3$"):
        validate({**MINIMAL, "plant": {"names": {"u_L": 3}}})


def test_a_file_without_a_name_takes_its_own_and_a_built_in_its_source():
    sc = load_scenario("circle-feasible")
    assert sc.source == "built-in" and sc.name == "circle-feasible"


def test_the_c_controller_takes_an_estimator_without_disturbance_states():
    ok = load_scenario("circle-feasible", {"controller": "ltv-mpc-c", "estimator.type": "ekf",
                                           "estimator.disturbance": False})  # fmt: skip
    assert ok.controller == "ltv-mpc-c"
    assert load_scenario("circle-feasible", {"controller": "ltv-mpc-c"}).controller == "ltv-mpc-c"
    with pytest.raises(ScenarioError, match="does not support disturbance estimates"):
        load_scenario("circle-feasible", {"controller": "ltv-mpc-c", "estimator.type": "ekf"})


def test_the_small_rules_a_file_and_its_values_follow(tmp_path):
    f = tmp_path / "based.toml"
    f.write_text('base = "circle-feasible"\nduration = 2.0\n')
    sc = load_scenario(str(f))
    assert sc.name == "based" and "base" not in sc.set_keys and "duration" in sc.set_keys  # the file's, not the base's
    assert sc.description == load_scenario("circle-feasible").description  # the rest is the base's
    f.write_text('base = "circle-feasible"\nname = "mine"\n')
    assert load_scenario(str(f)).name == "mine"  # a name of its own
    f = tmp_path / "nameless.toml"
    f.write_text('[reference]\ntype = "circle"\n')
    assert load_scenario(str(f)).name == "nameless"  # no base, no name: the file's
    with pytest.raises(ScenarioError, match=r"^start\.x must be a finite number, got 'a'$"):
        validate({**MINIMAL, "start": {"x": "a"}})
    with pytest.raises(ScenarioError) as err:
        validate({**MINIMAL, "controller": "pid"})
    assert str(err.value) == "controller must be one of ltv-mpc, kanayama-pi, ltv-mpc-c, got 'pid'"
    # a signal table with neither a type nor a value is not a constant: a new type replaces it
    assert _merge({"inputs": {"F_d": {"time": 2.0}}}, {"inputs": {"F_d": {"type": "constant"}}}) == {
        "inputs": {"F_d": {"type": "constant"}}
    }
    over = {"mpc": {"W": [[1.0]]}}  # a value's nested parts are copied too
    merged = _merge({"mpc": {}}, over)
    merged["mpc"]["W"][0].append(2.0)
    assert over == {"mpc": {"W": [[1.0]]}}
