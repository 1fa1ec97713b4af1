"""The scenario reference (cosim/config/schema.py, docs/scenarios.md, cosim show) against the code it documents."""

import dataclasses
import re
from pathlib import Path

import pytest

from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config import schema
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.config.settings import SIGNAL_KEYS, TOP_KEYS, Signal, TopLevel
from sprayer_cosim.cosim.config.spec import convert, specs
from sprayer_cosim.cosim.config.spraying import FieldConfig, SprayConfig
from sprayer_cosim.cosim.config.tables import EstimatorConfig, MPCConfig, PathConfig, PILConfig, SimConfig
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.models.parameters import SPECS, ParameterError

ROOT = Path(__file__).resolve().parents[3]


TABLES = {"": TopLevel, "mpc": MPCConfig, "sim": SimConfig, "estimator": EstimatorConfig, "path": PathConfig,
          "pil": PILConfig, "field": FieldConfig, "spray": SprayConfig}  # fmt: skip


def _fields(cls) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def test_every_setting_is_declared_once_and_documented_from_its_declaration():
    for table, cls in TABLES.items():
        assert set(specs(cls)) == _fields(cls), f"{cls.__name__}: a field without a setting() declaration"
        prefix = f"{table}." if table else ""
        rows = {r[0]: r for r in next(e for t, e in schema.rows() if t == (f"[{table}]" if table else "top level"))}
        for name, (field, spec) in specs(cls).items():  # the docs' row is the declaration
            key, type_text, unit, default, range_text, meaning = rows[prefix + name]
            assert (type_text, unit, range_text, meaning) == (spec.type_text, spec.unit, spec.range, spec.doc)
            assert default in (field.default, "")
            if spec.rule is not None and name != "name":  # the default is allowed (a name is always given)
                assert spec.rule.ok(field.default), f"{prefix}{name}'s default is outside its own rule"
    tables = {"reference", "start", "mpc", "sim", "inputs", "parameters", "measurement", "estimator", "plant", "path",
              "model", "field", "spray", "pil"}  # fmt: skip
    assert _fields(TopLevel) == TOP_KEYS - tables
    signal_keys = {row[0].rsplit(".", 1)[1] for row in Signal.KEYS}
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
        "regenerate: python -m sprayer_cosim.cosim.config.schema > docs/scenarios.md"
    )


@pytest.mark.parametrize("name", builtin_scenarios())
def test_show_prints_a_file_that_loads_as_the_same_scenario(name, tmp_path):
    for overrides in (
        {},
        {"mpc.W": [20.0, 20.0, 5.0], "parameters.m_b": 45.0, "inputs.F_d.type": "noise", "inputs.F_d.std": 0.5},
    ):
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


#: every declared rule's edges: (key, its rule, a value just outside it, one just inside)
EDGES = [
    (f"{table}.{name}" if table else name, spec, outside, inside)
    for table, cls in TABLES.items()
    for name, (_, spec) in specs(cls).items()
    if spec.rule is not None
    for outside, inside in spec.rule.edges()
]


@pytest.mark.parametrize("key, spec, outside, inside", EDGES, ids=[f"{k}={o}" for k, _, o, _ in EDGES])
def test_every_declared_rule_is_enforced_with_its_message(key, spec, outside, inside):
    """Just outside a setting's rule: refused with the rule's own message; just inside: not by the rule (another
    setting's may still refuse it: mpc.P = 1 is below the default mpc.m)."""
    base = (
        "velocity-step" if key == "mode" else "field" if key.split(".")[0] in ("field", "spray") else "circle-feasible"
    )
    rule, given = spec.rule, list(outside) if isinstance(outside, tuple) else outside
    shown = convert(key, spec.kind, given)  # as the message shows it (a whole number as an integer)
    shown = list(shown) if isinstance(shown, tuple) else shown
    with pytest.raises(ScenarioError, match=f"^{re.escape(f'{key} must be {rule.says}, got {shown!r}')}$"):
        load_scenario(base, {key: given})
    try:
        load_scenario(base, {key: list(inside) if isinstance(inside, tuple) else inside})
    except ScenarioError as exc:
        assert not str(exc).startswith(f"{key} must be {rule.says}"), exc


#: the ranges that span settings or tables (the rest are the declared rules, and the refusals of tables without
#: declarations are test_scenario_validation's): (key, just outside, just inside)
OUTSIDE = [
    ("mpc.P", 501, 500),
    ("mpc.m", 11, 10),
    ("sim.record_step", 0.03, 0.02),  # must divide Ts
    ("sim.h_int", 0.0141, 0.0139),
    ("duration", 1.05, 1.1),  # a whole number of Ts
]


@pytest.mark.parametrize("key, outside, inside", OUTSIDE, ids=[f"{k}={o}" for k, o, _ in OUTSIDE])
def test_every_documented_range_across_settings_is_enforced(key, outside, inside):
    with pytest.raises(ScenarioError):
        load_scenario("circle-feasible", {key: outside})
    load_scenario("circle-feasible", {key: inside})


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
    from sprayer_cosim.cosim.sim.runner import simulate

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
