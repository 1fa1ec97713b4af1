import math
import re

import pytest

from sprayer_cosim.models.parameters import SPECS, ParameterError, Parameters, assumed_parameters


def test_every_design_row_present_with_unit_and_source():
    names = [s.name for s in SPECS]
    assert names[:8] == ["R_a", "L_a", "K_b", "R_z", "U_0", "J_m", "K_r", "P_G"]
    assert all(s.source == "paper Table 1" for s in SPECS[:8])
    assert {s.name for s in assumed_parameters()} == {
        "r_w",
        "m_b",
        "m_h0",
        "J_B",
        "L_L",
        "L_R",
        "K_v",
        "K_w",
        "rho",
        "A_pipe",
        "v_flow",
        "C_rr",
        "grade_x",
        "grade_y",
        "Q_bat",
        "R_bat",
        "ocv_drop",
        "SoC0",
        "mu",
        "s_0",
    }
    assert all(s.unit for s in SPECS)


def test_defaults_match_design_table():
    p = Parameters()
    assert (p.R_a, p.L_a, p.K_b, p.R_z, p.U_0, p.J_m, p.K_r, p.P_G) == (4, 0.024, 0.1, 0.4, 24, 0.0025, 5e-5, 25)
    assert p.r_G == pytest.approx(0.17 / 25)
    assert p.spray_rate == pytest.approx(0.05)


@pytest.mark.parametrize(
    "name, value, words",
    [
        ("m_b", -1.0, "m_b must be positive"),
        ("L_a", 0.0, "L_a must be positive"),
        ("r_w", -0.1, "r_w must be positive"),
        ("K_v", -2.0, "K_v must be non-negative"),
        ("J_B", math.nan, "J_B must be finite"),
        ("U_0", math.inf, "U_0 must be finite"),
        ("R_a", "four", "R_a must be a number"),
    ],
    ids=["negative-mass", "zero-inductance", "negative-wheel", "negative-friction", "nan", "inf", "string"],
)
def test_bad_values_are_refused_by_name(name, value, words):
    with pytest.raises(ParameterError, match=words):
        Parameters.from_mapping({name: value})


def test_unknown_parameter_is_refused():
    with pytest.raises(ParameterError, match="unknown parameter 'mass'"):
        Parameters.from_mapping({"mass": 3})


def test_toml_overrides(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[parameters]\nm_b = 42.0\nK_w = 2\n")
    p = Parameters.from_toml(f)
    assert p.m_b == 42.0 and p.K_w == 2.0 and p.R_a == 4.0
    with pytest.raises(ParameterError, match="does not exist"):
        Parameters.from_toml(tmp_path / "missing.toml")


def test_replace_keeps_other_values_and_validates():
    p = Parameters().replace(m_h0=3.0)
    assert p.m_h0 == 3.0 and p.m_b == 30.0
    with pytest.raises(ParameterError, match="m_h0"):
        p.replace(m_h0=-1)


def test_zero_is_a_valid_non_negative_value_and_replace_keeps_the_base():
    assert Parameters.from_mapping({"K_r": 0.0}).K_r == 0.0  # no rotor friction: allowed, unlike a negative one
    base = Parameters().replace(m_b=42.0)
    p = base.replace(m_h0=3.0)
    assert p.m_b == 42.0 and p.m_h0 == 3.0  # built on its own values, not the defaults


def test_as_dict_gives_every_parameter_by_name():
    p = Parameters().replace(m_b=42.0)
    d = p.as_dict()
    assert list(d) == [s.name for s in SPECS] and d["m_b"] == 42.0 and d["R_a"] == 4.0
    assert Parameters.from_mapping(d) == p


def test_toml_errors_are_one_line_and_the_table_can_be_absent_or_the_top_level(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[parameters\nm_b = 1\n")
    with pytest.raises(ParameterError, match=rf"^parameter file {re.escape(str(bad))} is not valid TOML: .+"):
        Parameters.from_toml(bad)
    f = tmp_path / "p.toml"
    f.write_text("[other]\nx = 1\n")
    assert Parameters.from_toml(f) == Parameters()  # no [parameters] table: the defaults
    f.write_text("m_b = 41.0\n")
    assert Parameters.from_toml(f, table=None).m_b == 41.0


def test_the_unknown_parameter_message_lists_the_known_names():
    with pytest.raises(ParameterError) as err:
        Parameters.from_mapping({"mass": 3})
    assert str(err.value) == "unknown parameter 'mass'; known: " + ", ".join(s.name for s in SPECS)
