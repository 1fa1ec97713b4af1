"""analysis/tables.py on made-up runs whose figures have closed forms: every table's rows, columns and arithmetic.

The report's end-to-end tests (tests/cosim/batch/test_reproduce.py) read these tables from a full `cosim reproduce`;
here each function gets runs built for it, so that a wrong row, column or sign shows without a simulation.
"""

import math

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import trapezoid

from sprayer_cosim.analysis import tables
from sprayer_cosim.analysis.tables import (
    comparison,
    controller_comparison,
    counterfactual_comparison,
    estimation_comparison,
    lag_comparison,
    our_value,
    paper_values,
)

T = np.linspace(0.0, 10.0, 10001)


def run(scale: float = 1.0, **columns) -> pd.DataFrame:
    """A run: first-order velocity responses to the unit step, decaying pose errors, duties and solve times."""
    df = pd.DataFrame(
        {
            "time": T,
            "v": 1 - np.exp(-T / 0.5),
            "omega": 1 - np.exp(-T / 0.25),
            "e_v": -np.exp(-T / 0.5) * scale,
            "e_omega": -np.exp(-T / 0.25) * scale,
            "e_x": 0.3 * np.exp(-T) * scale,
            "e_y": 0.4 * np.exp(-T) * scale,
            "e_alpha": 0.1 * np.exp(-2 * T) * scale,
            "u_L": np.full_like(T, 0.5),
            "u_R": np.full_like(T, -0.25),
            "solve_time": np.where(np.arange(T.size) % 10 == 0, 1e-3 * (1 + (np.arange(T.size) / T.size) ** 2), np.nan),
        }
    )
    for k, v in columns.items():
        df[k] = v
    return df


def test_our_value_per_kind_of_row():
    runs = {"velocity-step": run(), "circle": run()}
    e_v = runs["velocity-step"]["e_v"].to_numpy()
    assert our_value(runs, "velocity-step", "e_v", "IAE") == pytest.approx(trapezoid(np.abs(e_v), T), rel=1e-12)
    assert our_value(runs, "velocity-step", "e_v", "ITSE") == pytest.approx(trapezoid(T * e_v**2, T), rel=1e-12)
    # the set-point signals rise from 0 to 1: tau ln 9 for a first-order response
    assert our_value(runs, "velocity-step", "v", "rise_time") == pytest.approx(0.5 * math.log(9), rel=1e-3)
    assert our_value(runs, "velocity-step", "omega", "settling_time") == pytest.approx(0.25 * math.log(50), abs=1e-3)
    # an error decays to 0 from its first value: e_x = 0.3 exp(-t) has the rise time ln 9
    assert our_value(runs, "circle", "e_x", "rise_time") == pytest.approx(math.log(9), rel=1e-3)
    # a decay that never overshoots has no peak, and the comparison says why
    assert math.isnan(our_value(runs, "circle", "e_x", "peak_time"))
    assert tables.our_figure(runs, "circle", "e_x", "peak_time")[1].startswith("no overshoot beyond 0.1 %")
    assert tables.our_figure(runs, "circle", "e_x", "IAE")[1] == "" and tables.our_figure({}, "circle", "e_x", "IAE")[
        1] == "no circle run"  # fmt: skip
    assert our_value(runs, "circle", "e_alpha", "max_abs") == pytest.approx(0.1)  # the largest |e| of the run
    mean = our_value(runs, "velocity-step", "mean(e_v;e_omega)", "IAE")
    assert mean == pytest.approx((0.5 + 0.25) / 2, rel=1e-4)  # the mean of the two IAEs: tau each
    assert math.isnan(our_value(runs, "velocity-disturbed", "e_v", "IAE"))  # no such run
    # the set-point signals are judged from 0 to their set-point 1, not from their first and last values
    moving = run(v=0.2 + 0.7 * (1 - np.exp(-T / 0.5)), e_x=0.05 + 0.3 * np.exp(-T))
    ours = {"velocity-step": moving, "circle": moving}
    assert math.isnan(our_value(ours, "velocity-step", "v", "rise_time"))  # 0.9 of the set-point never reached
    rolling = {"velocity-step": run(v=0.2 + 0.8 * (1 - np.exp(-T / 0.5)))}  # from 0.2: past 10 % at once
    assert our_value(rolling, "velocity-step", "v", "rise_time") == pytest.approx(0.5 * math.log(8), rel=1e-3)
    # an error is judged towards 0, not towards where it ends: 0.35 -> 0 passes 10 % at 0.035, never reached
    assert math.isnan(our_value(ours, "circle", "e_x", "rise_time"))
    assert our_value(runs, "circle", "e_x", "overshoot_pct") == 0.0


def test_comparison_has_every_paper_row_with_its_arithmetic():
    pv = paper_values()
    runs = {"velocity-step": run(), "circle": run(2.0)}
    c = comparison(runs)
    assert len(c) == len(pv) and list(c.columns) == [
        "table", "scenario", "signal", "metric", "unit", "paper", "ours", "difference", "ratio", "why n/a",
        "source"]  # fmt: skip
    assert (c["why n/a"] != "").equals(c.ours.isna())  # a reason exactly where ours is undefined
    units = dict(zip(zip(c.signal, c.metric, strict=True), c.unit, strict=True))
    assert units[("e_v", "IAE")] == "m/s s" and units[("e_alpha", "ISE")] == "(rad)^2 s"
    assert units[("v", "rise_time")] == "s" and units[("omega", "settling_time")] == "s"
    np.testing.assert_array_equal(c["paper"], pv["value"])
    assert list(c["source"]) == list(pv["source"])
    present = c.scenario.isin(runs)
    defined = c.metric != "peak_time"  # these made-up runs never overshoot: no peak
    assert c[present & defined].ours.notna().all() and c[~present].ours.isna().all()
    np.testing.assert_allclose(c.difference, c.ours - c.paper)
    np.testing.assert_allclose(c.ratio, c.ours / c.paper)
    row = c[(c.table == "table3") & (c.signal == "e_x") & (c.metric == "IAE")].iloc[0]
    assert row.ours == pytest.approx(0.6 * (1 - math.exp(-10)), rel=1e-6)  # 2 x 0.3 exp(-t)
    t2 = comparison(runs, "table2")
    assert set(t2.table) == {"table2"} and len(t2) == (pv.table == "table2").sum() == 8


def test_a_paper_value_of_zero_has_no_ratio(monkeypatch):
    pv = paper_values().iloc[:2].copy()
    pv.loc[pv.index[0], "value"] = 0.0
    monkeypatch.setattr(tables, "paper_values", lambda: pv)
    c = comparison({"velocity-step": run()})
    assert math.isnan(c.ratio.iloc[0]) and c.ratio.iloc[1] == pytest.approx(c.ours.iloc[1] / pv.value.iloc[1])
    assert c.difference.iloc[0] == c.ours.iloc[0]


def test_the_counterfactual_table_puts_each_run_beside_the_paper():
    runs = {"velocity-step": run(), "paper-unbounded": run(0.5)}
    c = counterfactual_comparison(runs)
    pv = paper_values()
    rows = pv[(pv.scenario == "velocity-step") & pv.table.isin(("table2", "timedomain"))]
    assert len(c) == len(rows) == 14 and list(c.columns) == ["signal", "metric", "paper", "ours", "paper-unbounded"]
    iae = c[(c.signal == "e_v") & (c.metric == "IAE")].iloc[0]
    assert iae.ours == pytest.approx(0.5, rel=1e-4) and iae["paper-unbounded"] == pytest.approx(0.25, rel=1e-4)
    assert iae.paper == 0.006463
    assert "paper-jm-kgcm2" not in c.columns  # a counterfactual not run has no column


def test_the_lag_table_is_relative_to_eq_21s_row():
    runs = {"circle-feasible": run(), "circle-feasible.trapezoid": run(0.5), "circle-feasible.current": run(2.0)}
    two = lag_comparison({k: v for k, v in runs.items() if k != "circle-feasible.current"})  # one missing: skipped
    assert list(two["velocity model"]) == ["lagged (eq. 21)", "trapezoid"]
    c = lag_comparison(runs)
    assert list(c["velocity model"]) == ["lagged (eq. 21)", "current", "trapezoid"]
    assert c["IAE position [m s]"].iloc[0] == pytest.approx(0.5 * (1 - math.exp(-10)), rel=1e-6)  # |e| = 0.5 exp(-t)
    np.testing.assert_allclose(c["against eq. 21"], [0.0, 1.0, -0.5], atol=1e-12)
    assert c["IAE e_v [m]"].iloc[2] == pytest.approx(0.25, rel=1e-4)
    assert c["IAE e_alpha [rad s]"].iloc[1] == pytest.approx(0.1, rel=1e-4)  # 2 x 0.1 exp(-2t)
    assert lag_comparison({"circle": run()}).empty


def test_the_controller_table_one_row_per_run_of_each_scenario_with_others():
    v_fast = np.full_like(T, 1.5)
    runs = {
        "circle": run(v=np.full_like(T, 1.1)),
        "circle.kanayama-pi": run(2.0, v=v_fast),
        "circle.other": run(3.0),
        "lonely": run(),  # no other runs: no rows
    }
    metas = {"circle": {"controller": "LTVMPC", "scenario": {"mode": "velocity", "mpc": {"v_max": 1.0}}}}
    c = controller_comparison(runs, metas)
    assert list(c.columns) == [
        "scenario", "mode", "controller", "IAE position [m s]", "IAE e_alpha [rad s]", "IAE e_v [m]",
        "IAE e_omega [rad]", "effort [s]", "position error at end [m]", "v bound excess [m/s]",
        "omega bound excess [rad/s]", "controller median [ms]", "controller p95 [ms]",
    ]  # fmt: skip
    assert list(c.scenario) == ["circle"] * 3
    assert list(c.controller) == ["LTVMPC", "kanayama-pi", "other"]  # the suffix, where no run.json names it
    assert list(c["mode"]) == ["velocity", "tracking", "tracking"]  # tracking where no run.json says
    assert c["IAE e_alpha [rad s]"].iloc[0] == pytest.approx(0.05, rel=1e-4)  # 0.1 exp(-2t)
    assert c["IAE e_v [m]"].iloc[1] == pytest.approx(2 * 0.5, rel=1e-4) and c["IAE e_omega [rad]"].iloc[2] == (
        pytest.approx(3 * 0.25, rel=1e-4))  # fmt: skip
    assert c["IAE position [m s]"].tolist() == pytest.approx([0.5 * k * (1 - math.exp(-10)) for k in (1, 2, 3)])
    assert c["effort [s]"].iloc[0] == pytest.approx(0.75 * 10)  # |0.5| + |-0.25| over 10 s
    assert c["position error at end [m]"].iloc[1] == pytest.approx(1.0 * math.exp(-10))
    # the bound excess: the MPC's run (1.1 m/s) against its own v_max 1.0; the others against 1.2
    assert c["v bound excess [m/s]"].tolist() == pytest.approx([0.1, 0.3, 0.0])
    assert c["omega bound excess [rad/s]"].tolist() == [0.0, 0.0, 0.0]
    spun = controller_comparison(
        {"a": run(omega=np.full_like(T, 1.0)), "a.b": run(omega=np.full_like(T, 1.3))},
        {"a": {"scenario": {"mpc": {"omega_max": 0.8}}}},
    )
    assert spun["omega bound excess [rad/s]"].tolist() == pytest.approx([0.2, 0.1])
    nested = controller_comparison({"a": run(), "a.b": run(), "a.b.c": run()}, {})
    assert list(nested.scenario) == ["a"] * 3  # a run's name with a dot is never a scenario of its own
    st = runs["circle"]["solve_time"].dropna()
    assert c["controller median [ms]"].iloc[0] == pytest.approx(1e3 * st.median())
    assert c["controller p95 [ms]"].iloc[0] == pytest.approx(1e3 * np.percentile(st, 95))
    only = controller_comparison(runs, metas, suffixes=("other",))
    assert list(only.controller) == ["LTVMPC", "other"]
    no_times = controller_comparison({"a": run(), "a.b": run(solve_time=np.nan)}, {})
    assert math.isnan(no_times["controller median [ms]"].iloc[1]) and list(no_times.controller) == ["?", "b"]


def test_the_estimation_table_sets_the_two_runs_side_by_side_with_their_tails():
    runs = {"full": run(), "est": run(2.0)}
    c = estimation_comparison(runs, "full", "est")
    pv = paper_values()
    n = (pv.table == "disturbance").sum()
    assert len(c) == n + 1
    assert list(c.columns) == ["signal", "metric", "paper", "full-state MPC", "estimated, offset-free MPC", "ratio"]
    np.testing.assert_allclose(c.ratio.iloc[:n], 2.0 ** np.where(c.metric.iloc[:n].isin(["ISE", "ITSE"]), 2, 1))
    assert list(c.index) == list(range(n + 1))
    tail = c.iloc[-1]
    assert tail.signal == "position error" and tail.metric == "mean, last 4 s [m]" and math.isnan(tail.paper)
    want = 0.5 * np.exp(-T[T >= 6.0]).mean()
    assert tail["full-state MPC"] == pytest.approx(want) and tail.ratio == pytest.approx(2.0)
