"""Spraying a field: the path through its rows, the valve, the rate control, the dose map and its metrics.

The dose map against closed forms (a straight pass at constant speed and flow puts the rate on the swath's
interior, and the map holds exactly the mass that left the tank), the valve logic on real runs (nothing leaves
the tank in the headland, in a safe stop or below the least speed), the built-in field done within ISO 16122-2's
evenness, and bad fields refused in one line.
"""

import json
import math

import numpy as np
import pandas as pd
import pytest

from sprayer_cosim.analysis.dose import dose_map, field_metrics, pattern, plan_of
from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.control.sprayer import target_flow
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.models.field import Field, FieldError, plan_field, waypoint_path
from sprayer_cosim.models.trajectories import reference

SMALL = {"field.rows": 2, "field.length": 5.0}  # a small field over the built-in one: two rows, one turn


@pytest.fixture(scope="module")
def small_run():
    sc = load_scenario("field", SMALL)
    return sc, simulate(sc)


def straight_pass(flow_kg_s: float, v: float, seconds: float = 10.0, dt: float = 0.01):
    """A made-up record: along x at constant v from x = -1, the tank draining at a constant flow."""
    t = np.arange(0.0, seconds + dt / 2, dt)
    return pd.DataFrame({"time": t, "x": -1.0 + v * t, "y": 0.0 * t, "alpha": 0.0 * t, "m_h": 5.0 - flow_kg_s * t})


@pytest.mark.parametrize("kind", ["uniform", "trapezoid", "gaussian"])
def test_the_patterns_sum_to_one_and_spread_as_stated(kind):
    o, w = pattern(kind, 0.6, 0.2, 0.0125)
    assert w.sum() == pytest.approx(1.0, rel=1e-12) and np.all(w >= 0)
    assert np.sum(w * o) == pytest.approx(0.0, abs=1e-12)  # symmetric
    half = {"uniform": 0.3, "trapezoid": 0.36, "gaussian": 0.9}[kind]
    assert np.max(np.abs(o)) == pytest.approx(half, abs=0.0125)
    if kind == "trapezoid":  # passes one swath apart sum to even: the ramps fill each other
        shifted = np.interp(o, o + 0.6, w, left=0, right=0) + np.interp(o, o - 0.6, w, left=0, right=0)
        np.testing.assert_allclose((w + shifted)[np.abs(o) <= 0.3], w.max(), rtol=0.02)  # to the sampling's 1.7 %


@pytest.mark.parametrize("kind", ["uniform", "trapezoid"])
def test_a_straight_pass_puts_the_rate_on_the_swaths_interior_and_the_map_holds_the_tanks_mass(kind):
    swath, v, rate = 0.5, 0.4, 150.0  # L/ha
    flow = rate / 10000.0 * swath * v  # L/s = kg/s for water
    df = straight_pass(flow, v)
    plan = plan_field(Field(rows=1, length=2.0, lead_in=0.0, run_out=0.0, origin=(0.0, 0.0)), v, 1.0, swath)
    m = dose_map(df, plan, {"pattern": kind, "swath": swath, "edge": 0.2, "rate": rate}, 1000.0)
    assert m.mass_kg == pytest.approx(flow * 10.0, rel=1e-12)  # everything that left the tank, on the grid
    X, Y = m.centres()
    interior = (X > -0.5) & (X < 2.5) & (np.abs(Y) < swath / 2 * (1 - 0.2) - m.cell)
    np.testing.assert_allclose(m.dose[interior], rate, rtol=1e-9)  # the rate, everywhere inside
    outside = np.abs(Y) > swath / 2 * 1.2 + m.cell
    assert not m.dose[outside].any()


def test_the_field_path_is_tangent_everywhere_and_turns_within_the_bound():
    plan = plan_field(Field(), 0.5, 1.08, 0.75)
    segs = plan.path.segments
    for a, b in zip(segs, segs[1:], strict=False):
        (p, h) = a.end()
        assert math.dist(p, b.start) < 1e-9 and abs(math.remainder(h - b.heading, 2 * math.pi)) < 1e-9
    r = reference(plan.path, np.linspace(0, plan.path.duration, 20001))
    assert np.abs(r.omega).max() <= 1.08 + 1e-9 and np.allclose(r.v, 0.5)
    rows = [s for s in segs if s.kind == "row"]
    assert [s.row for s in rows] == [1, 2, 3, 4, 5, 6] and [round(s.start[1], 9) for s in rows] == [
        round(0.75 * k, 9) for k in range(6)
    ]
    assert all(abs(math.remainder(s.heading - math.pi * (s.row - 1), 2 * math.pi)) < 1e-12 for s in rows)
    # the turn: a bulb below twice the radius (0.75 < 0.93 m), a U-turn above it, each needing its headland
    assert plan.turn == "bulb" and plan.headland_needed == pytest.approx(
        math.sqrt(4 * plan.radius**2 - (0.375 + plan.radius) ** 2) + plan.radius
    )
    wide = plan_field(Field(spacing=1.2), 0.5, 1.08, 0.75)
    assert wide.turn == "u-turn" and wide.headland_needed == pytest.approx(wide.radius)
    right = plan_field(Field(side="right"), 0.5, 1.08, 0.75)
    assert [s for s in right.path.segments if s.kind == "row"][1].start[1] == pytest.approx(-0.75)


def test_fields_and_waypoints_that_do_not_fit_are_refused_naming_what():
    with pytest.raises(FieldError, match=r"the bulb at radius 0.463 m needs 0.857 m of headland .* 0.5 m"):
        plan_field(Field(headland=0.5), 0.5, 1.08, 0.75)
    with pytest.raises(FieldError, match=r"the swath \(0.8 m, spray.swath\) is wider than the row spacing"):
        plan_field(Field(), 0.5, 1.08, 0.8)
    with pytest.raises(FieldError, match=r"waypoints 2 and 3 coincide"):
        waypoint_path([[0, 0], [1, 0], [1, 0]], 0.5, 0.4)
    path = waypoint_path([[0, 0], [4, 0], [4, 3]], 0.5, 0.4)  # a right angle rounded at 0.4 m
    assert path.length == pytest.approx(4 - 0.4 + 3 - 0.4 + 0.4 * math.pi / 2)


def test_the_small_field_is_done_evenly_and_the_valve_is_shut_off_the_rows(small_run):
    sc, r = small_run
    f = r.metrics["field"]
    assert f["rows_completed"] == 2 and f["mission_time_s"] is not None
    assert f["dose_cv"] < 0.15 and abs(f["dose_mean_ratio"] - 1) < 0.05  # 5 m rows: the row ends weigh more
    df = r.timeseries
    dm = -np.diff(df["m_h"].to_numpy())
    assert f["released_kg"] == pytest.approx(dm.sum(), rel=1e-12)
    # rate control: the commanded flow is rate x swath x v wherever the valve is open and the range allows
    on = df["spray_on"].to_numpy()
    np.testing.assert_allclose(df["flow_cmd"][on], target_flow(200.0, 0.75, df["v"][on]), rtol=1e-12)
    # nothing leaves the tank in the headland: 10 nozzle lags after the valve closes the tank holds still
    lag = int(round(10 * sc.spray.tau / sc.sim.record_step))
    closed = ~on
    settled = closed.copy()
    for k in range(1, lag + 1):
        settled[k:] &= closed[:-k]
    assert settled[:-1].any() and not dm[settled[:-1]].any()
    # below the least speed: the start from rest sprays nothing until the robot is up to spray.v_min
    slow = (df["v"].to_numpy() < sc.spray.v_min) & (df["time"].to_numpy() < 2.0)
    assert slow.any() and not on[slow].any()


@pytest.mark.slow
def test_the_built_in_field_is_done_within_iso_16122_2s_evenness_and_on_its_rows():
    """Measured (this machine): CV 6.5 %, lateral 4 mm rms, 6 of 6 rows; asserted with a margin."""
    r = simulate(load_scenario("field"))
    f = r.metrics["field"]
    assert f["rows_completed"] == 6 == f["rows"]
    assert f["dose_cv"] <= 0.08  # ISO 16122-2 asks a boom for 10 %
    assert f["lateral_rms_m"] <= 0.02  # the bound is 5 cm
    assert abs(f["dose_mean_ratio"] - 1) < 0.03 and f["off_target_kg"] < 0.02 * f["released_kg"]
    assert r.meta["solver_failures"] == 0 and f["mission_time_s"] < r.meta["simulated_time_s"]


def test_nothing_is_sprayed_after_a_safe_stop_mid_row():
    sc = load_scenario("field", {**SMALL, "mpc.safe_stop_after": 2})
    mpc = LTVMPC(sc.mpc, sc.model)
    calls = {"n": 0}
    real = mpc._solve_qp

    def failing():
        calls["n"] += 1
        return real() if calls["n"] <= 40 else "solver_error (injected)"

    mpc._solve_qp = failing
    r = simulate(sc, controller=mpc)
    df = r.timeseries
    stop = r.meta["safe_stop_time_s"]
    assert stop is not None and 2.0 < stop < 6.0  # mid-row 1
    later = df["time"].to_numpy()[1:] > stop + 10 * sc.spray.tau
    assert not np.diff(df["m_h"].to_numpy())[later].any()
    assert r.metrics["field"]["rows_completed"] == 0


def test_a_tank_that_runs_dry_leaves_the_rest_unsprayed():
    r = simulate(load_scenario("field", {**SMALL, "parameters.m_h0": 0.1}))
    f = r.metrics["field"]
    assert f["tank_dry"] and f["tank_left_kg"] == 0.0
    assert f["released_kg"] == pytest.approx(0.1, rel=1e-9)
    assert f["rows_completed"] < 2 and f["unsprayed_m2"] > 1.0


def test_a_flow_outside_the_nozzles_range_is_counted_and_under_doses():
    r = simulate(load_scenario("field", {**SMALL, "spray.flow_max": 0.3}))  # 200 L/ha at 0.5 m/s needs 0.45 L/min
    f = r.metrics["field"]
    assert f["clipped_steps"] > 1000 and f["dose_mean_ratio"] == pytest.approx(0.3 / 0.45, rel=0.05)
    assert f["under_dosed_m2"] > 0.5 * f["target_m2"]


def test_the_dose_map_is_rebuilt_from_the_run_files_alone(small_run, tmp_path):
    sc, r = small_run
    from sprayer_cosim.cosim.sim.results import write_run

    out = write_run(r, tmp_path)
    meta = json.loads((out / "run.json").read_text())
    df = pd.read_parquet(out / "timeseries.parquet")
    plan = plan_of(meta["scenario"])
    again = field_metrics(df, plan, meta["scenario"]["spray"], meta["scenario"]["parameters"]["rho"])
    assert again["dose_cv"] == pytest.approx(r.metrics["field"]["dose_cv"], rel=1e-12)
    assert json.loads((out / "metrics.json").read_text())["field"]["rows_completed"] == 2


@pytest.mark.parametrize(
    "sets, words",
    [
        (["field.headland=0.3"], "field: the bulb at radius 0.463 m needs 0.857 m of headland"),
        (["spray.swath=1.0"], "is wider than the row spacing (0.75 m, field.spacing)"),
        (["field.waypoints=[[0, 0], [0.3, 0], [0.3, 0.3]]", "field.rows=0"], "the corner at waypoint 2 (90 deg)"),
        (["spray.pattern='cone'"], "spray.pattern must be uniform, trapezoid or gaussian"),
    ],
)
def test_bad_fields_are_one_line_exit_2_and_write_nothing(sets, words, tmp_path, capsys):
    argv = ["run", "field", "--out", str(tmp_path / "out")]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_the_report_has_the_fields_section_map_and_tables(small_run, tmp_path):
    from sprayer_cosim.analysis.figures import png_title
    from sprayer_cosim.cosim.sim.results import write_run

    _, r = small_run
    write_run(r, tmp_path)
    assert main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    f = r.metrics["field"]
    assert f"## The field: {r.scenario.name}" in text
    assert f"sprayed 2 of 2 rows in {f['mission_time_s']:.0f} s" in text
    assert f"an area CV of {100 * f['dose_cv']:.1f} % over the rows' bands" in text
    png = tmp_path / "figures" / f"{r.scenario.name}.field.png"
    assert png.exists() and png_title(png) == f"{r.scenario.name}.field"
    rows = pd.read_csv(tmp_path / "tables" / f"{r.scenario.name}.rows.csv")
    assert list(rows["row"]) == [1, 2] and rows["completed"].all()
    targets = pd.read_csv(tmp_path / "tables" / f"{r.scenario.name}.field.csv")
    assert targets.set_index("metric").loc["rows completed", "verdict"] == "met"
