"""Measured outputs with noise, the Kalman filters, offset-free tracking, rate limits, terminal weight, review."""

import numpy as np
import pytest
from scipy.stats import chi2

from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
from sprayer_cosim.cosim.sim.review import FAIL, PASS, review
from sprayer_cosim.cosim.sim.runner import run_scenario, simulate

NOISY = {  # pose with 1 cm / 0.01 rad, encoders with 0.2 rad/s (the default measured set: pose + encoders)
    "measurement.noise.x": 0.01,
    "measurement.noise.y": 0.01,
    "measurement.noise.alpha": 0.01,
    "measurement.noise.omega_L": 0.2,
    "measurement.noise.omega_R": 0.2,
}


def _tail_position_error(df, seconds=4.0):
    pos = np.hypot(df["e_x"], df["e_y"]).to_numpy()
    tail = df["time"].to_numpy() >= df["time"].iloc[-1] - seconds
    return float(pos[tail].mean()), float(np.percentile(pos[tail], 95))


@pytest.mark.parametrize(
    "kind, mean_bound, p95_bound",
    # measured over seeds 0-4: ekf mean 3.3-7.0 mm, p95 9.5-17.5 mm; kf mean 41-47 mm, p95 79-91 mm
    [("ekf", 0.015, 0.03), ("kf", 0.08, 0.15)],
)
def test_noisy_pose_plus_encoders_still_converge_on_the_feasible_circle(kind, mean_bound, p95_bound):
    r = run_scenario("circle-feasible", {**NOISY, "estimator.type": kind, "seed": 3})
    mean, p95 = _tail_position_error(r.timeseries)
    assert mean < mean_bound and p95 < p95_bound, (mean, p95)
    df = r.timeseries.dropna(subset=["est_x"])
    for col in ("est_x", "var_x", "innov_x", "est_d_F", "var_d_F", "est_nees", "meas_x"):
        assert col in df and df[col].notna().all(), col
    assert set(r.meta["scenario"]["measurement"]["outputs"]) == {"x", "y", "alpha", "omega_L", "omega_R"}


@pytest.mark.slow
def test_ekf_is_consistent_nees_within_its_chi_square_band():
    """Monte Carlo NEES (Bar-Shalom): 20 runs with process noise the filter models (random force and torque
    on the chassis, held per step) and measurement noise; at each instant the run-average NEES of the 7 states
    should lie in its 95 % chi-square band."""
    M, n = 20, 7
    runs = []
    with FMUPlant() as plant:
        for seed in range(M):
            over = {
                **NOISY,
                "estimator.type": "ekf",
                "estimator.disturbance": False,
                "estimator.q_force": 2.0,
                "estimator.q_torque": 0.3,
                "estimator.q_pose": 1e-6,
                "seed": seed,
                "start.x": 1.0,
                "duration": 6.0,
                "inputs.F_d.type": "noise",
                "inputs.F_d.std": 2.0,
                "inputs.F_d.seed": seed + 100,
                "inputs.T_d.type": "noise",
                "inputs.T_d.std": 0.3,
                "inputs.T_d.seed": seed + 200,
            }
            df = simulate(load_scenario("circle-feasible", over), plant=plant).timeseries
            runs.append(df["est_nees"].dropna().to_numpy())
    avg = np.mean(runs, axis=0)[10:]  # after the first second
    lo, hi = chi2.ppf(0.025, n * M) / M, chi2.ppf(0.975, n * M) / M
    inside = np.mean((avg >= lo) & (avg <= hi))
    assert inside >= 0.9, inside  # measured: 1.0
    assert lo < avg.mean() < hi  # measured: 6.9 against the expected 7


def _loaded_straight(disturbance: bool, estimator: str = "ekf"):
    over = {
        "reference.v": 0.8,
        "reference.omega": 0.0,
        "inputs.F_d.value": -30.0,  # about a 4 degree slope for 40 kg
        "duration": 15.0,
        "estimator.type": estimator,
        "estimator.disturbance": disturbance,
        "measurement.noise.omega_L": 0.05,
        "measurement.noise.omega_R": 0.05,
        "seed": 1,
    }
    df = run_scenario("velocity-step", over).timeseries
    tail = df["time"] >= 12.0
    return float(np.mean(df["v_ref"][tail] - df["v"][tail]) / 0.8), df


def test_disturbance_states_make_the_mpc_offset_free_under_a_constant_load():
    with_d, df = _loaded_straight(True)
    without_d, _ = _loaded_straight(False)
    assert abs(with_d) < 0.01  # measured 0.007 %
    assert without_d > 0.03  # measured 5.8 %: the load drags the robot below its set-point
    assert df["est_d_F"].dropna().iloc[-1] == pytest.approx(-30.0, abs=1.5)  # the load was identified


def test_measurement_delay_is_handled_and_the_loop_still_converges():
    r = run_scenario("circle-feasible", {**NOISY, "estimator.type": "ekf", "measurement.delay": 2, "seed": 1})
    mean, _ = _tail_position_error(r.timeseries)
    assert mean < 0.02  # measured 0.005 m with two steps (0.2 s) of delay


@pytest.mark.parametrize(
    "override, message",
    [
        ({"estimator.type": "ukf"}, "estimator.type must be 'none', 'kf' or 'ekf'"),
        ({"estimator.q_force": -1.0}, "estimator.q_force must be a positive number"),
        ({"measurement.outputs": ["x", "speed"]}, "measurement.outputs must be a non-empty list"),
        ({"mpc.terminal": "infinite"}, "mpc.terminal must be 'lqr' or 'none'"),
        ({"mpc.du_max": -0.1}, "mpc.du_max must be >= 0"),
        ({"inputs.F_d.type": "noise", "inputs.F_d.std": -1.0}, "a noise needs std >= 0"),
    ],
)
def test_bad_estimation_settings_are_refused(override, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario("circle-feasible", override)


def test_unobservable_measurement_set_is_reported_by_review():
    sc = load_scenario("circle-feasible", {"estimator.type": "ekf", "measurement.outputs": ["omega_L", "omega_R"]})
    checks = {c.name: c for c in review(sc)}
    assert checks["observable from the measured outputs"].status == FAIL  # encoders alone cannot give the pose


@pytest.mark.slow
def test_review_fails_the_papers_circle_on_its_demanded_speed_and_passes_the_feasible_one(capsys):
    checks = {c.name: c for c in review(load_scenario("circle"))}
    bad = checks["reference within the bounds"]
    assert bad.status == FAIL and "2.00 m/s > v_max = 1.2" in bad.detail
    assert main(["review", "circle"]) == 1
    assert main(["review", "circle-feasible", "--set", "estimator.type=ekf"]) == 0
    out = capsys.readouterr().out
    assert "FAIL  reference within the bounds" in out and "PASS  observable from the measured outputs" in out
    good = review(load_scenario("circle-feasible", {"estimator.type": "ekf"}))
    assert all(c.status == PASS for c in good), [c for c in good if c.status != PASS]


def test_a_delay_of_two_steps_shows_the_controller_the_outputs_of_two_steps_before():
    """With zero noise, what the controller saw at step k is the FMU's output at step k - 2 (exactly)."""
    r = run_scenario("circle-feasible", {"measurement.delay": 2, "duration": 2.0})
    df = r.timeseries
    n_sub = int(round(0.1 / 0.01))
    control = df.index[df["meas_x"].notna()]
    assert len(control) == 20
    for row in control[2:]:
        assert df.loc[row, "meas_x"] == df.loc[row - 2 * n_sub, "x"]
        assert df.loc[row, "meas_omega_L"] == df.loc[row - 2 * n_sub, "omega_L"]
    assert df.loc[control[0], "meas_x"] == df.loc[0, "x"] == df.loc[control[1], "meas_x"]  # the first output, held


def _estimator(disturbance: bool):
    from sprayer_cosim.cosim.sim.runner import make_estimator

    sc = load_scenario("circle-feasible", {"estimator.type": "ekf", "estimator.disturbance": disturbance})
    est = make_estimator(sc)
    est._relinearise(9.3)
    return est


def _substep_loop(est, s, u):
    """The estimator's model written out sub-step by sub-step (the form the module's docstring states)."""
    xD = s[:4].copy()
    x, y, a = s[4], s[5], s[6]
    d = s[7:9] if est.nd else np.zeros(2)
    v0, w0 = est.Cd @ xD
    drive = est.Bd @ np.clip(u, -1.0, 1.0) + est.Ed @ d
    h = est.Ts / est.cfg.n_sub
    for _ in range(est.cfg.n_sub):
        xD = est.Ad @ xD + drive
        v1, w1 = est.Cd @ xD
        a1 = a + 0.5 * h * (w0 + w1)
        x += 0.5 * h * (v0 + v1) * np.cos(0.5 * (a + a1))
        y += 0.5 * h * (v0 + v1) * np.sin(0.5 * (a + a1))
        a, v0, w0 = a1, v1, w1
    return np.concatenate([xD, [x, y, a], s[7:]])


@pytest.mark.parametrize("disturbance", [True, False])
def test_the_estimators_model_equals_the_substep_loop_and_its_jacobian_the_finite_differences(disturbance):
    est = _estimator(disturbance)
    rng = np.random.default_rng(4)
    for _ in range(20):
        s = np.concatenate([rng.normal(0, 3, 4) * [1, 1, 20, 20], rng.normal(0, 2, 3), rng.normal(0, 20, est.nd)])
        u = rng.uniform(-0.9, 0.9, 2)  # inside the saturation, where f is smooth
        np.testing.assert_allclose(est.f(s, u), _substep_loop(est, s, u), rtol=1e-12, atol=1e-12)
        J, J_fd = est.jacobian(s, u), est.jacobian_fd(s, u)
        assert J.shape == (est.n, est.n)
        np.testing.assert_allclose(J, J_fd, rtol=1e-6, atol=1e-8)


def _nis_tail(df, skip: int = 10) -> np.ndarray:
    return df["est_nis"].dropna().to_numpy()[skip:]


@pytest.mark.slow
def test_the_ekf_with_disturbance_states_has_consistent_innovations():
    """NIS, the innovations normalised by their predicted covariance, is chi-square with len(y) = 5 dof."""
    means = []
    for seed in range(3):
        sc = load_scenario("circle-feasible", {**NOISY, "estimator.type": "ekf", "seed": seed, "duration": 20.0})
        means.append(_nis_tail(run_scenario(sc).timeseries).mean())
    # measured 4.27-4.64 over seeds 0-2 (190 steps each; the 95 % band of the mean for a consistent filter is
    # 5 +- 0.45): a shade conservative, from the assumed process noise
    assert all(3.5 < m < 6.0 for m in means), means


@pytest.mark.slow
def test_disturbance_states_absorb_a_plant_that_differs_from_the_model(monkeypatch):
    """The model (MPC and EKF) with m_b = 40 kg and K_v = 30 N s/m, the FMU with 30 kg and 20 N s/m."""
    from sprayer_cosim.cosim.sim import runner

    over = {**NOISY, "estimator.type": "ekf", "duration": 20.0}
    real = runner.make_estimator
    results = {}
    for disturbance in (True, False):
        truth = load_scenario("circle-feasible", {**over, "estimator.disturbance": disturbance})
        model = load_scenario(
            "circle-feasible",
            {**over, "estimator.disturbance": disturbance, "parameters.m_b": 40.0, "parameters.K_v": 30.0},
        )
        monkeypatch.setattr(runner, "make_estimator", lambda sc, model=model: real(model))
        results[disturbance] = simulate(truth, controller=LTVMPC(model.mpc, model.parameters, model.mode)).timeseries
    on, off = results[True], results[False]
    late = on["time"] >= 10.0
    assert 3.5 < _nis_tail(on).mean() < 6.0  # measured 4.48: still consistent
    assert _nis_tail(off).mean() > 50.0  # measured 373: without them the filter is wrong, and its innovations say so
    # the force disturbance takes up the resistance the model has too much of: (30 - 20) N s/m x 1 m/s = 10 N
    assert on.loc[late, "est_d_F"].mean() == pytest.approx(10.0, rel=0.05)
    assert abs(on.loc[late, "e_v"].mean()) < 0.005 < abs(off.loc[late, "e_v"].mean())  # offset-free, and not
    pos = {k: np.hypot(df["e_x"], df["e_y"])[late].mean() for k, df in results.items()}
    assert pos[True] < 0.005 and pos[False] > 3 * pos[True]  # measured 2.1 mm against 34 mm
