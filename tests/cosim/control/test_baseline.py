"""The classical baseline: Kanayama's tracking law over wheel-speed PI loops, on the same FMU and loop."""

import numpy as np
import pytest

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.baseline import KanayamaGains, KanayamaPI
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.cosim.sim.runner import run_scenario
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import steady_state, wheel_speeds
from sprayer_cosim.models.trajectories import circle, paper_circle, reference


def _pos(df):
    return np.hypot(df["e_x"], df["e_y"]).to_numpy()


def test_on_the_reference_the_law_returns_the_reference_and_the_steady_state_duty():
    p = Parameters()
    ctrl = KanayamaPI(MPCConfig(), p)
    ref = reference(circle(radius=1.0, rate=1.0), np.array([0.7, 0.8]))
    x_ss, u_ss = steady_state(p, float(ref.v[0]), float(ref.omega[0]))
    meas = {"x": ref.x[0], "y": ref.y[0], "alpha": ref.alpha[0], "omega_L": x_ss[2], "omega_R": x_ss[3]}
    assert ctrl.commands(meas, ref) == pytest.approx((ref.v[0], ref.omega[0]), abs=1e-12)
    plan = ctrl.solve(meas, ref)
    assert plan.u == pytest.approx(u_ss, abs=1e-12)  # no error: feed-forward only, integrators untouched
    assert np.all(ctrl._integral == 0)


def test_commands_are_clipped_to_the_speed_bounds():
    ctrl = KanayamaPI(MPCConfig(v_max=0.5, omega_max=0.3), Parameters())
    ref = reference(paper_circle(), np.array([0.0, 0.1]))  # 2 m/s, 2 rad/s
    meas = {"x": -3.0, "y": 0.0, "alpha": 0.0}
    assert ctrl.commands(meas, ref) == (0.5, pytest.approx(0.3))


def test_baseline_converges_on_the_feasible_circle_and_holds_the_duty_bounds():
    r = run_scenario("circle-feasible", {"controller": "kanayama-pi", "duration": 20.0})
    df = r.timeseries
    pos, t = _pos(df), df["time"].to_numpy()
    assert r.meta["controller"] == "kanayama-pi"
    assert pos[t >= 16].max() < 5e-3  # measured 1e-4
    assert pos[t <= 10][-1] < 0.05  # measured 0.013 at 10 s; the MPC gets there by 6 s
    assert np.abs(df[["u_L", "u_R"]].to_numpy()).max() <= 1.0 + 1e-12


def test_wheel_pi_integral_action_removes_the_offset_under_a_constant_load():
    # velocity mode: the PI loops track (v_ref, omega_ref) directly; a -10 N drag needs integral action.
    # (0.8 m/s, 0.3 rad/s) keeps both duties below 1 under the drag once up to speed.
    over = {"controller": "kanayama-pi", "duration": 15.0, "inputs.F_d.value": -10.0}
    over |= {"reference.v": 0.8, "reference.omega": 0.3}
    sc = load_scenario("velocity-step", over)
    df = run_scenario(sc).timeseries
    tail = df["time"] >= 13.0
    assert np.abs(df[["u_L", "u_R"]][tail].to_numpy()).max() < 0.9
    assert np.abs(df["e_v"][tail]).max() < 2e-3
    assert np.abs(df["e_omega"][tail]).max() < 2e-3
    w = wheel_speeds(sc.parameters, 0.8, 0.3)
    assert df["omega_R"].iloc[-1] == pytest.approx(w[1], rel=5e-3)
    # the feed-forward alone (no drag in its model) would leave an offset: the integrators did the work
    _, u_ff = steady_state(sc.parameters, 0.8, 0.3, df["m_h"].iloc[-1])
    assert abs(df["u_R"].iloc[-1] - u_ff[1]) > 0.02


def test_bad_gains_are_refused_with_the_gain_named():
    with pytest.raises(ScenarioError, match="baseline.K_y must be a positive number"):
        KanayamaPI(MPCConfig(), Parameters(), gains=KanayamaGains(K_y=-1.0))


def test_unknown_controller_is_refused():
    with pytest.raises(ScenarioError, match="controller must be one of ltv-mpc, kanayama-pi"):
        load_scenario("circle", {"controller": "pid"})
