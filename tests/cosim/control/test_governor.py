"""Path following: the paper's circle and figure-eight followed as paths, their progress governed
(cosim.control.governor)."""

import numpy as np
import pytest

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.governor import ProgressGovernor
from sprayer_cosim.cosim.sim.review import FAIL, PASS, review
from sprayer_cosim.cosim.sim.runner import run_scenario
from sprayer_cosim.models.plant import steady_state_maps

FOLLOW = {"path.follow": True, "duration": 20.0}
TOL = 0.03  # the soft speed bounds: allowed excess of the recorded |v|, |omega| over 1.2


@pytest.fixture(scope="module")
def circle():
    return run_scenario("circle", FOLLOW).timeseries


def test_the_papers_circle_is_followed_as_a_path_at_the_fastest_feasible_speed(circle):
    df = circle
    late = df["time"] >= 10.0
    # measured: |e_lat| <= 2 mm from t = 10 s (time tracking: the robot ends 2 m behind, see below)
    assert df.loc[late, "e_lat"].abs().max() < 0.01
    assert df["v"].abs().max() < 1.2 + TOL and df["omega"].abs().max() < 1.2 + TOL
    # the governed reference always leans on one of its limits (margin 0.9 of v_max, omega_max, u_max)
    p = load_scenario("circle").parameters
    duty = np.abs(steady_state_maps(p).u_of_ref @ np.vstack([df["v_ref"], df["omega_ref"]])).max(axis=0)
    lean = np.maximum.reduce([df["v_ref"].abs() / 1.08, df["omega_ref"].abs() / 1.08, duty / 0.9])
    assert np.allclose(lean[late.to_numpy()], 1.0, atol=1e-6)
    assert df.loc[late, "v"].mean() == pytest.approx(df.loc[late, "v_ref"].mean(), rel=0.01)  # and the robot keeps up
    assert np.all(np.diff(df["path_s"]) >= 0)  # progress never goes back


def test_in_time_the_same_circle_runs_away_from_the_robot():
    df = run_scenario("circle", {"duration": 20.0}).timeseries
    e = np.hypot(df["e_x"], df["e_y"])[df["time"] >= 10.0]
    assert e.mean() > 1.0 and e.max() > 2.0  # measured: 1.39 m on average, 2.26 m at most (the reference laps it)


def test_the_papers_figure_eight_is_followed_within_a_few_centimetres():
    df = run_scenario("eight", FOLLOW).timeseries
    late = df["time"] >= 10.0
    assert df.loc[late, "e_lat"].abs().max() < 0.1  # measured: 5.5 cm at most from t = 10 s
    assert df["v"].abs().max() < 1.2 + TOL and df["omega"].abs().max() < 1.2 + TOL


def test_a_target_ground_speed_for_the_spray_dose():
    on_row = {"start.x": 1.0, "start.alpha": np.pi / 2}  # the robot starts on its row, facing along it
    df = run_scenario("circle", {**FOLLOW, **on_row, "path.speed": 0.5}).timeseries
    late = df["time"] >= 10.0
    assert df.loc[late, "v"].mean() == pytest.approx(0.5, abs=0.01)
    assert df.loc[late, "e_lat"].abs().max() < 0.02


def test_the_governed_speed_profile_respects_its_acceleration_and_starts_from_rest():
    sc = load_scenario("eight", {"path.follow": True, "path.accel": 0.4})
    gov = ProgressGovernor(sc.reference, sc.path, sc.mpc, sc.parameters, s_max=10.0)
    ref = gov.at(gov._s)
    speed = np.abs(ref.v)
    path_speed = speed / gov._sigma
    dl = 0.5 * (path_speed[1:] + path_speed[:-1]) * np.diff(gov._s)
    assert np.all(np.abs(np.diff(speed**2)) <= 2 * 0.4 * dl + 1e-9)
    assert speed[0] < 0.2 * speed.max() and np.all(gov._sigma <= 1.0)  # it starts slow, never faster than the path


def test_review_suggests_path_following_and_passes_the_governed_reference():
    (bounds,) = [c for c in review(load_scenario("circle")) if c.name == "reference within the bounds"]
    assert bounds.status == FAIL and "[path] follow = true" in bounds.detail
    (bounds,) = [c for c in review(load_scenario("circle", {"path.follow": True})) if c.name == bounds.name]
    assert bounds.status == PASS and bounds.detail.startswith("followed as a path")
