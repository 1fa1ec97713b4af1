"""analysis/settings.py on made-up run.json records: what each run used, and what is assumed only where nobody set it.

The report's end-to-end tests read these tables from real runs; here each rule gets records built for it (a run
that sets its weights, one that does not, the baseline, a parameter set by some runs and not others).
"""

import math

import pandas as pd

from sprayer_cosim.analysis.settings import assumptions_table, settings_table, weights_note


def meta(controller="LTVMPC", set_keys=(), **scenario):
    sc = {
        "mode": "tracking",
        "duration": 10.0,
        "reference": {"type": "circle", "radius": 1.0, "rate": 2.0},
        "mpc": {"P": 10, "m": 3, "Ts": 0.05, "W": [10, 10, 10], "L": [0.1, 0.1], "v_max": 1.2, "omega_max": 1.2,
                "u_max": 1.0, "terminal": "lqr"},
        "parameters": {"m_b": 30.0, "R_a": 4.0},
        "set_keys": list(set_keys),
    }  # fmt: skip
    sc.update(scenario)
    return {"controller": controller, "scenario": sc}


def test_a_runs_settings_row_with_its_weights_marked_assumed_only_where_unset():
    metas = {
        "a": meta(set_keys=["mpc.W", "parameters.m_b"], parameters={"m_b": 45.0, "R_a": 4.0}),
        "b": meta(),
        "a.kanayama-pi": meta("kanayama-pi"),
    }
    t = settings_table(metas)
    assert list(t.run) == ["a", "b", "a.kanayama-pi"]
    a, b, pi = (t.iloc[k] for k in range(3))
    assert a["controller"] == "LTVMPC" and a["mode"] == "tracking" and a["duration [s]"] == 10.0
    assert a["reference"] == "circle (radius = 1.0, rate = 2.0)"
    assert (a["P"], a["m"], a["Ts [s]"]) == (10, 3, 0.05)
    assert a["W (x, y, alpha)"] == "10, 10, 10" and a["L (u_L, u_R)"] == "0.1, 0.1 (assumed)"
    assert b["W (x, y, alpha)"] == "10, 10, 10 (assumed)"
    assert a["bounds |v|, |omega|, |u|"] == "1.2, 1.2, 1"
    assert a["terminal"] == "lqr" and pi["terminal"] == "not used"
    assert a["QP solver"] == "clarabel" and pi["QP solver"] == "not used"
    assert pi["W (x, y, alpha)"] == pi["L (u_L, u_R)"] == "not used"
    assert a["parameters the run set"] == "m_b = 45" and b["parameters the run set"] == "none"


def test_a_record_missing_its_fields_gives_placeholders_not_an_error():
    t = settings_table({"x": {}})
    row = t.iloc[0]
    assert row["controller"] == "?" and row["mode"] == "?" and math.isnan(row["duration [s]"])
    assert row["reference"] == "?" and row["P"] == "" and row["m"] == "" and math.isnan(row["Ts [s]"])
    assert row["bounds |v|, |omega|, |u|"] == "nan, nan, nan" and row["terminal"] == ""
    assert row["W (x, y, alpha)"] == " (assumed)"
    assert settings_table({"y": meta(reference={"type": "eight"})}).iloc[0]["reference"] == "eight"


def test_the_weights_note_names_who_set_what():
    metas = {"a": meta(), "b": meta(set_keys=["mpc.W"]), "b.kanayama-pi": meta("kanayama-pi")}
    note = weights_note(metas)
    assert note == (
        "The MPC weights W = diag(10, 10, 10) and L = diag(0.1, 0.1) of run a are **assumed**: the paper gives "
        "none, and the run did not set them. Run b sets its own weights (below). The baseline's gains are "
        "**assumed** (benchmarks/tune_baseline.py chose them)."
    )
    two = weights_note({"a": meta(set_keys=["mpc.W"]), "b": meta(set_keys=["mpc.W"])})
    assert two == "Runs a, b set their own weights (below)."
    many = weights_note({f"r{k}": meta() for k in range(5)})
    assert "of 5 runs are **assumed**" in many
    four = weights_note({f"r{k}": meta() for k in range(4)})
    assert "of runs r0, r1, r2, r3 are **assumed**" in four
    assert weights_note({"p": meta("kanayama-pi")}) == (
        "The baseline's gains are **assumed** (benchmarks/tune_baseline.py chose them)."
    )
    assert weights_note({}) == "No run uses an MPC."


def row(name, value, source, unit="kg", note=""):
    return {"name": name, "value": value, "unit": unit, "source": source, "note": note}


def test_the_assumptions_table_says_assumed_only_where_no_run_set_the_value():
    metas = {
        "a": {"parameter_table": [row("m_b", 30.0, "assumed", note="a guess"), row("R_a", 4.0, "paper", "Ohm")]},
        "b": {"parameter_table": [row("m_b", 45.0, "set by the scenario"), row("R_a", 4.0, "paper", "Ohm")]},
        "c": {"parameter_table": [row("m_b", 50.0, "set by the scenario"), row("R_a", 4.0, "paper", "Ohm")]},
    }
    t = assumptions_table(metas)
    assert list(t.columns) == ["name", "value", "unit", "source", "note"] and list(t.name) == ["m_b", "R_a"]
    m_b, r_a = t.iloc[0], t.iloc[1]
    assert m_b.value == "30 to 50 (by run; see Settings)" and m_b.unit == "kg"
    assert m_b.source == "assumed in run a; set by the scenario in runs b, c" and m_b.note == "a guess"
    assert r_a.value == "4" and r_a.source == "paper" and r_a.unit == "Ohm" and r_a.note == ""
    # every run set it: no default is left, nor its note
    t = assumptions_table({k: metas[k] for k in ("b", "c")})
    assert t.iloc[0].source == "set by the scenario (runs b, c)" and t.iloc[0].note == ""
    # nobody set it: its own source and note
    t = assumptions_table({"a": metas["a"]})
    assert t.iloc[0].source == "assumed" and t.iloc[0].note == "a guess" and t.iloc[0].value == "30"
    empty = assumptions_table({})
    assert isinstance(empty, pd.DataFrame) and empty.empty and list(empty.columns) == list(t.columns)


def test_what_a_record_leaves_out_reads_as_unknown_or_empty():
    t = settings_table({"x": meta(reference={"radius": 2.0})})
    assert t.iloc[0]["reference"] == "? (radius = 2.0)"
    two = settings_table({"y": meta(set_keys=["parameters.m_b", "parameters.R_a"])})
    assert two.iloc[0]["parameters the run set"] == "R_a = 4, m_b = 30"
    for bare in ({"a": {"controller": "LTVMPC", "scenario": {}}}, {"a": {"controller": "LTVMPC"}}):
        assert weights_note(bare).startswith("The MPC weights W = diag() and L = diag() of run a are **assumed**")
    rows = assumptions_table({"a": {"parameter_table": [{"name": "k", "value": 1.0, "source": "paper"}]}})
    assert rows.iloc[0].unit == "" and rows.iloc[0].note == ""
    mixed = {
        "a": {"parameter_table": [{"name": "k", "value": 1.0, "source": "assumed"}]},
        "b": {"parameter_table": [{"name": "k", "value": 2.0, "source": "set by the scenario"}]},
        "c": {},
    }
    row = assumptions_table(mixed).iloc[0]
    assert row.note == "" and row.source == "assumed in run a; set by the scenario in run b"


def test_the_qp_solver_is_the_python_mpcs_setting_or_the_c_controllers_own():
    mpc = {"P": 10, "m": 5, "solver": "daqp"}
    t = settings_table(
        {"p": meta(mpc=mpc), "c": meta("LTVMPC-C", mpc={**mpc, "solver": "clarabel"}), "d": meta("do-mpc")}
    )
    assert list(t["QP solver"]) == ["daqp", "C: dual active set", "its own"]
