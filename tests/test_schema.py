"""The scenario reference (cosim/schema.py, docs/scenarios.md, cosim show) against the code it documents."""

import dataclasses
from pathlib import Path

import pytest

from sprayer_cosim.cosim import schema
from sprayer_cosim.cosim.catalog import builtin_scenarios
from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config import FieldConfig, SprayConfig
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.cosim.estimation import EstimatorConfig
from sprayer_cosim.cosim.scenario import SIGNAL_KEYS, TOP_KEYS, MPCConfig, Signal, SimConfig, load_scenario
from sprayer_cosim.models.parameters import SPECS, ParameterError

ROOT = Path(__file__).resolve().parent.parent


def _fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def test_every_key_of_the_code_has_one_row_and_no_row_is_stale():
    assert set(schema.MPC) == _fields(MPCConfig)
    assert set(schema.SIM) == _fields(SimConfig)
    assert set(schema.ESTIMATOR) == _fields(EstimatorConfig)
    tables = {"reference", "start", "mpc", "sim", "inputs", "parameters", "measurement", "estimator", "plant", "path",
              "model", "field", "spray"}  # fmt: skip
    assert set(schema.FIELD) == _fields(FieldConfig) and set(schema.SPRAY) == _fields(SprayConfig)
    assert {row[0] for row in schema.TOP} == TOP_KEYS - tables
    signal_keys = {row[0].rsplit(".", 1)[1] for row in schema.INPUTS}
    assert (
        signal_keys
        == (_fields(Signal) - {"kind", "stream"}) | {"type"}  # the stream is derived (the seeds and the name)
        == {"type", *{k for v in SIGNAL_KEYS.values() for k in v}}
    )
    params = next(entries for table, entries in schema.rows() if table == "[parameters]")
    assert [row[0] for row in params] == [f"parameters.{s.name}" for s in SPECS]


def test_the_committed_reference_is_the_generated_one():
    committed = (ROOT / "docs" / "scenarios.md").read_text()
    assert committed == schema.reference_markdown(), (
        "regenerate: python -m sprayer_cosim.cosim.schema > docs/scenarios.md"
    )


@pytest.mark.parametrize("name", builtin_scenarios())
def test_show_prints_a_file_that_loads_as_the_same_scenario(name, tmp_path):
    for overrides in ({}, {"mpc.W": [20.0, 20.0, 5.0], "parameters.m_b": 45.0, "inputs.F_d.type": "noise"}):
        sc = load_scenario(name, overrides)
        f = tmp_path / f"{name}.toml"
        f.write_text(schema.show(sc))
        again = load_scenario(f)
        strip = lambda d: {k: v for k, v in d.items() if k not in ("source", "set_keys")}  # noqa: E731
        assert strip(again.as_dict()) == strip(sc.as_dict())


def test_cosim_show_prints_the_resolved_scenario(capsys):
    assert main(["show", "circle", "--set", "reference.radius=2"]) == 0
    out = capsys.readouterr().out
    assert '[reference]\ntype = "circle"\nradius = 2\nrate = 2.0' in out and "[mpc]\nP = 10" in out


#: (key, a value just outside its documented range, one inside)
OUTSIDE = [
    ("mpc.P", 0, 10),
    ("mpc.P", 501, 500),
    ("mpc.m", 0, 1),
    ("mpc.m", 11, 10),
    ("mpc.Ts", 0.0, 0.05),
    ("mpc.W", [-1e-9, 1.0, 1.0], [0.0, 1.0, 1.0]),
    ("mpc.L", [0.0, 0.1], [1e-6, 0.1]),
    ("mpc.v_max", 0.0, 0.5),
    ("mpc.u_max", 1.0000001, 1.0),
    ("mpc.u_max", 0.0, 0.1),
    ("mpc.slack_weight", 0.0, 1.0),
    ("mpc.du_weight", [-1.0, 0.0], [0.0, 0.0]),
    ("mpc.du_max", -1e-9, 0.0),
    ("mpc.du_bound", "medium", "soft"),
    ("mpc.terminal", "dare", "none"),
    ("mpc.safe_stop_after", -1, 0),
    ("mpc.corridor", -0.01, 0.0),
    ("mpc.i_max", -0.01, 0.0),
    ("mpc.corridor_weight", 0.0, 1.0),
    ("path.margin", 0.0, 1.0),
    ("path.margin", 1.01, 0.5),
    ("path.speed", -0.1, 0.0),
    ("path.wait", 0.0, 0.1),
    ("mpc.safe_stop_after", 2.5, 3),
    ("mpc.safe_stop_current", 0.0, 0.5),
    ("sim.lost_m", -0.1, 0.0),
    ("sim.record_step", 0.0, 0.05),
    ("sim.record_step", 0.03, 0.02),  # must divide Ts
    ("sim.h_int", 0.0, 0.005),
    ("sim.h_int", 0.0141, 0.0139),
    ("sim.fmi_version", 1, 3),
    ("estimator.type", "ukf", "ekf"),
    ("estimator.q_force", 0.0, 0.1),
    ("estimator.n_sub", 0, 1),
    ("duration", 0.0, 0.1),
    ("duration", 1.05, 1.1),  # a whole number of Ts
    ("seed", -1, 0),
    ("mode", "position", "velocity"),
    ("controller", "pid", "kanayama-pi"),
    ("measurement.delay", -1, 1),
    ("measurement.noise.x", -0.1, 0.1),
    ("inputs.F_d.type", "sine", "ramp"),
]


@pytest.mark.parametrize("key, outside, inside", OUTSIDE, ids=[f"{k}={o}" for k, o, _ in OUTSIDE])
def test_every_documented_range_is_enforced(key, outside, inside):
    base = "velocity-step" if key == "mode" else "circle-feasible"
    with pytest.raises(ScenarioError):
        load_scenario(base, {key: outside})
    load_scenario(base, {key: inside})


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_every_parameter_rule_is_enforced(spec):
    bad = {"positive": 0.0, "nonnegative": -1.0}.get(spec.rule, float("nan"))  # "any": finite only
    with pytest.raises((ScenarioError, ParameterError)):
        load_scenario("circle-feasible", {f"parameters.{spec.name}": bad})


def test_a_shown_file_keeps_the_provenance_of_its_values(tmp_path):
    """The README tour: `cosim show ... > my.toml`, `cosim run my.toml`: what nobody set stays a default."""
    shown = load_scenario("circle-feasible", {"mpc.W": [20.0, 20.0, 5.0]})
    text = schema.show(shown)
    assert "\nr_w = 0.17  # default: assumed\n" in text and "\nR_a = 4.0  # default: paper Table 1\n" in text
    assert "\nW = [20.0, 20.0, 5.0]\n" in text and "\nL = [0.1, 0.1]  # default\n" in text  # set: no mark
    f = tmp_path / "my.toml"
    f.write_text(text)
    assert load_scenario(f).set_keys == shown.set_keys  # the same as through base = ...
    # a value the user edits becomes theirs, the mark left in place or not; so does one set with --set
    f.write_text(text.replace("m_b = 30.0  # default: assumed", "m_b = 45.0  # default: assumed"))
    assert "parameters.m_b" in load_scenario(f).set_keys
    f.write_text(text)
    assert "parameters.r_w" in load_scenario(f, {"parameters.r_w": 0.17}).set_keys
    assert "mpc.L" not in load_scenario(f).set_keys
    # a file that marks a key it needs (the reference's type, here) keeps every key as set
    f.write_text(text.replace('type = "circle"', 'type = "circle"  # default'))
    assert "mpc.L" in load_scenario(f).set_keys


def test_the_report_of_a_shown_file_marks_the_assumptions(tmp_path):
    from sprayer_cosim.analysis.settings import assumptions_table, settings_table
    from sprayer_cosim.cosim.runner import simulate

    f = tmp_path / "my.toml"
    f.write_text(schema.show(load_scenario("circle-feasible", {"mpc.W": [20.0, 20.0, 5.0], "duration": 0.5})))
    meta = simulate(load_scenario(f)).meta
    table = assumptions_table({"mine": meta}).set_index("name")
    assert table.loc["r_w", "source"] == "assumed" and table.loc["m_b", "source"] == "assumed"
    assert table.loc["R_a", "source"] == "paper Table 1"
    settings = settings_table({"mine": meta}).iloc[0]
    assert settings["L (u_L, u_R)"] == "0.1, 0.1 (assumed)" and settings["W (x, y, alpha)"] == "20, 20, 5"


def test_marked_defaults_reads_the_lines_show_writes():
    text = (
        '# x: resolved\nname = "a"\nmode = "tracking"  # default\n[mpc]\nP = 10  # default\nW = [1.0, 2.0, 3.0]\n'
        '[inputs.F_d]\ntype = "constant"  # default\n[parameters]\nr_w = 0.17  # default: assumed\n'
        'description = "a # default that is a string"\n'
    )
    assert schema.marked_defaults(text) == {"mode", "mpc.P", "inputs.F_d.type", "parameters.r_w"}


@pytest.mark.parametrize(
    "key, unit",
    [("mpc.P", "steps"), ("mpc.u_max", ""), ("parameters.m_b", "kg"), ("reference.radius", "m"), ("duration", "s"),
     ("inputs.F_d.std", "N"), ("inputs.T_d.slope", "N m/s"), ("inputs.spray.time", "s"), ("measurement.noise.alpha",
     "rad"), ("measurement.noise.i_L", "A"), ("sim.h_int", "s"), ("nothing.here", "")],
)  # fmt: skip
def test_the_unit_of_a_setting(key, unit):
    assert schema.unit_of(key) == unit
