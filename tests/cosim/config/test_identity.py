"""cosim/config/identity.py: a run's identity is what makes the run, not where its file was or who set what."""

from sprayer_cosim.cosim.config.identity import content_hash, run_identity, scenario_content
from sprayer_cosim.cosim.config.scenario import load_scenario


def test_the_same_run_from_a_built_in_or_a_file_elsewhere_has_one_identity(tmp_path):
    built_in = load_scenario("circle-feasible", {"mpc.P": 12}).as_dict()
    f = tmp_path / "mine.toml"
    f.write_text('name = "circle-feasible"\nbase = "circle-feasible"\n[mpc]\nP = 12\n')
    from_file = load_scenario(f).as_dict()
    assert from_file["source"] != built_in["source"]  # (where it came from differs)
    assert run_identity(from_file, "{guid}") == run_identity(built_in, "{guid}")
    assert scenario_content(from_file) == scenario_content(built_in)


def test_any_setting_the_plant_or_the_version_changes_the_identity():
    base = load_scenario("circle-feasible").as_dict()
    ident = run_identity(base, "{guid}")
    assert run_identity(load_scenario("circle-feasible", {"mpc.P": 12}).as_dict(), "{guid}") != ident
    assert run_identity(load_scenario("circle-feasible", {"parameters.m_b": 31.0}).as_dict(), "{guid}") != ident
    assert run_identity(base, "{another-plant}") != ident


def test_a_content_hash_does_not_depend_on_key_order():
    assert content_hash({"a": 1, "b": [1.0, 2.0]}) == content_hash({"b": [1.0, 2.0], "a": 1})
    assert content_hash({"a": 1}) != content_hash({"a": 2})
