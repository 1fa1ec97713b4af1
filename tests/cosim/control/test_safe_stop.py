"""Where a robot meets the field: the fallback within the rate bound, a stop that brakes and stops spraying,
failures counted apart from held steps, noise inputs with streams of their own, and a lost robot said aloud."""

import dataclasses
import json

import numpy as np
import pytest

from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.brake import Brake, stopping
from sprayer_cosim.cosim.control.mpc import LTVMPC, held_increments
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.models.plant import body_velocity, initial_state
from sprayer_cosim.models.plant import simulate as simulate_plant
from sprayer_cosim.models.trajectories import reference

#: a weave: a line with a lateral sine, whose steady duty changes by up to 0.012 a step
WEAVE = {
    "reference.type": "harmonic",
    "reference.x": {"rate": 0.8},
    "reference.y": {"terms": [[0.5, 1.5, 0.0]]},
    "start.y": 0.5,
    "start.alpha": 0.0,
    "mpc.du_max": 0.01,
}


def failing_after(mpc: LTVMPC, good: int) -> None:
    """Every QP solve after the first ``good`` fails (as Clarabel reports a failure)."""
    calls = {"n": 0}
    real = mpc._solve_qp

    def solve_qp():
        calls["n"] += 1
        return real() if calls["n"] <= good else "solver_error (injected)"

    mpc._solve_qp = solve_qp


def steps(result):
    """The control instants' rows (where the controller was called)."""
    return result.timeseries.dropna(subset=["solve_time"])


def test_the_fallback_from_rest_ramps_within_du_max():
    sc = load_scenario("circle-feasible", {"mpc.du_max": 0.01})
    mpc = LTVMPC(sc.mpc, sc.parameters)
    failing_after(mpc, 0)  # the very first solve fails: no plan to fall back on
    meas = {"i_L": 0, "i_R": 0, "omega_L": 0, "omega_R": 0, "v": 0, "omega": 0, "x": 0, "y": 0, "alpha": 1.6, "m_h": 10}
    u = []
    for k in range(3):
        plan = mpc.solve(meas, reference(sc.reference, (k + np.arange(11)) * 0.1))
        assert not plan.ok and "applied previous plan shifted" in plan.status
        u.append(plan.u)
    np.testing.assert_allclose(np.abs(np.diff(np.vstack([[0, 0], u]), axis=0)), 0.01, rtol=1e-12)  # a ramp
    free = LTVMPC(load_scenario("circle-feasible").mpc, sc.parameters)  # no rate bound: the steady duty at once
    failing_after(free, 0)
    plan = free.solve(meas, reference(sc.reference, np.arange(11) * 0.1))
    _, u_ref = free.steady_states(np.full(11, 1.0), np.full(11, 1.0))
    np.testing.assert_allclose(plan.u, np.clip(u_ref[:, 0], -1, 1))


def test_the_held_moves_increments_are_not_bounded():
    delta0 = np.array([0.5, -0.5, 0.02, -0.03, 0.012, -0.012, 0.004, 0.0])
    out = held_increments(delta0, 2, 0.01)
    np.testing.assert_array_equal(out[:4], delta0[:4])  # the free moves' rows as they were
    np.testing.assert_array_equal(out[4:], [0.01, -0.01, 0.004, 0.0])  # the held ones within the bound
    assert delta0[4] == 0.012  # a copy


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["ltv-mpc", "ltv-mpc-c"])
def test_a_weave_with_a_rate_bound_is_solved_at_every_step(controller):
    """Before the fix every step's QP was infeasible (0.012 > 0.01 in the held tail) and the robot stopped."""
    r = simulate(load_scenario("circle-feasible", {**WEAVE, "controller": controller}))
    k = steps(r)
    assert r.meta["solver_failures"] == 0 and r.meta["safe_stop_time_s"] is None
    du = np.abs(np.diff(np.vstack([[0.0, 0.0], k[["u_L", "u_R"]].to_numpy()]), axis=0))
    assert du.max() <= 0.01 + 1e-6


def test_python_and_c_controllers_agree_on_the_weave():
    a = steps(simulate(load_scenario("circle-feasible", {**WEAVE, "duration": 3.0})))
    b = steps(simulate(load_scenario("circle-feasible", {**WEAVE, "duration": 3.0, "controller": "ltv-mpc-c"})))
    np.testing.assert_allclose(a[["u_L", "u_R"]], b[["u_L", "u_R"]], atol=1e-5)


def stopped_run(spray: float = 1.0, brake: bool = True, monkeypatch=None):
    sc = load_scenario("circle-feasible", {"duration": 6.0, "mpc.safe_stop_after": 3, "inputs.spray.value": spray})
    mpc = LTVMPC(sc.mpc, sc.parameters)
    failing_after(mpc, 30)  # solves 1-30 succeed; from t = 3.0 s every one fails
    if not brake:
        monkeypatch.setattr(Brake, "duties", lambda self, y: np.zeros(2))  # the old stop: duties 0, coasting
    return sc, simulate(sc, controller=mpc)


def test_failed_solves_fallback_steps_and_stopped_steps_are_counted_apart():
    _, r = stopped_run()
    m = r.meta
    assert (m["solver_failures"], m["fallback_steps"], m["safe_stop_steps"]) == (3, 2, 28)  # 2 + 1 + 27 held
    assert m["safe_stop_time_s"] == pytest.approx(3.2)
    row = json.loads(json.dumps(m))  # what run.json holds
    assert set(row["safe_stop"]) == {"time_s", "distance_m", "at_rest", "drift_m"}


def test_nothing_is_sprayed_on_the_fallback_or_after_a_stop():
    _, r = stopped_run(spray=1.0)
    ts = r.timeseries
    before, after = ts[ts.time < 3.0 - 1e-9], ts[ts.time >= 3.0 - 1e-9]
    assert (before["spray"] == 1.0).all() and (after["spray"] == 0.0).all()  # from the first failed solve on
    assert after["m_h"].iloc[0] - after["m_h"].iloc[-1] == pytest.approx(0.0, abs=1e-12)  # the tank holds
    assert before["m_h"].iloc[0] - before["m_h"].iloc[-1] > 0.01  # (it drained while spraying)


def test_a_stop_brakes_within_its_current_and_stops_shorter_than_coasting(monkeypatch):
    sc, braked = stopped_run()
    _, coasted = stopped_run(brake=False, monkeypatch=monkeypatch)
    stop, coast = braked.meta["safe_stop"], coasted.meta["safe_stop"]
    assert stop["at_rest"] and stop["distance_m"] < 0.6 * coast["distance_m"]
    assert stop["time_s"] < coast["time_s"]
    ts = braked.timeseries
    after = ts[ts.time >= braked.meta["safe_stop_time_s"] + 0.02]  # past the first few ms of the armature's lag
    assert after[["i_L", "i_R"]].abs().to_numpy().max() <= sc.mpc.safe_stop_current * 1.02
    rest = ts[ts.time >= braked.meta["safe_stop_time_s"] + stop["time_s"]]
    assert rest["v"].abs().max() < 0.01 and rest["omega"].abs().max() < 0.01  # and it stays at rest


def test_the_brake_stops_the_plant_model_at_the_next_instant_where_its_current_allows():
    """The brake's duties against the nonlinear plant (solve_ivp): from a slow roll one step brings it to rest."""
    p = load_scenario("circle-feasible").parameters
    s0 = initial_state(p)
    s0[2] = s0[3] = 5.0  # both shafts at 5 rad/s: a slow roll, within one step's braking at 50 A
    brake = Brake(p, 0.1, 50.0)
    u = brake.duties({"i_L": 0.0, "i_R": 0.0, "omega_L": 5.0, "omega_R": 5.0, "m_h": p.m_h0})
    res = simulate_plant(p, s0, (0.0, 0.1), np.array([*u, 0, 0, 0]), t_eval=[0.1], rtol=1e-10, atol=1e-12)
    assert np.abs(res.y[2:4, -1]).max() < 1e-9  # the motor model is linear: the plant stops exactly
    weak = Brake(p, 0.1, 0.5).duties({"i_L": 0.0, "i_R": 0.0, "omega_L": 20.0, "omega_R": 20.0, "m_h": p.m_h0})
    # a weaker bound: the current at once is at the bound, not beyond
    R = np.array([[p.R_a + p.R_z, p.R_z], [p.R_z, p.R_a + p.R_z]])
    np.testing.assert_allclose(np.linalg.solve(R, p.U_0 * weak - p.K_b * 20.0), [-0.5, -0.5])  # at its bound
    v, _ = body_velocity(p, res.y[2, -1], res.y[3, -1])
    assert abs(v) < 0.01


def test_stopping_time_and_distance_against_a_closed_form():
    t = np.linspace(0.0, 4.0, 4001)
    v = np.where(t < 1.0, 1.0, np.clip(1.0 - 0.5 * (t - 1.0), 0.0, None))  # 1 m/s, then -0.5 m/s^2 from t = 1
    s = stopping(t, v, np.zeros_like(t), 1.0)
    assert s["at_rest"] and s["time_s"] == pytest.approx(1.98, abs=2e-3)  # below 0.01 m/s at t = 2.98
    assert s["distance_m"] == pytest.approx(1.0 - 0.01**2, abs=1e-4)  # v^2 / 2a to 0.01 m/s
    moving = stopping(t, np.ones_like(t), np.zeros_like(t), 1.0)
    assert not moving["at_rest"] and moving["distance_m"] == pytest.approx(3.0) and moving["time_s"] == 3.0


def noisy(seed: int, **own):
    overrides = {"seed": seed}
    for name in ("F_d", "T_d"):
        overrides |= {f"inputs.{name}.type": "noise", f"inputs.{name}.std": 1.0}
    overrides |= {f"inputs.{k}.seed": v for k, v in own.items()}
    sc = load_scenario("circle-feasible", overrides)
    t = np.arange(2000) * 0.1
    return {name: np.array([sc.inputs[name](x) for x in t]) for name in ("F_d", "T_d")}


def test_two_noise_inputs_are_uncorrelated_and_the_seed_changes_both():
    a, b = noisy(0), noisy(1)
    assert abs(np.corrcoef(a["F_d"], a["T_d"])[0, 1]) < 0.1  # were identical (1.000) with a shared stream
    assert abs(np.corrcoef(a["F_d"], b["F_d"])[0, 1]) < 0.1 and abs(np.corrcoef(a["T_d"], b["T_d"])[0, 1]) < 0.1
    again = noisy(0)
    assert all(np.array_equal(a[k], again[k]) for k in a)  # repeatable
    pinned = noisy(5, T_d=3), noisy(9, T_d=3)  # an input's own seed pins its draws, whatever the scenario's
    assert np.array_equal(pinned[0]["T_d"], pinned[1]["T_d"]) and not np.array_equal(pinned[0]["F_d"], pinned[1]["F_d"])
    assert np.std(a["F_d"]) == pytest.approx(1.0, rel=0.05)


def test_a_run_that_loses_its_robot_fails_its_mission_in_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "circle", "--set", "reference.radius=0.1", "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "cosim run: circle: mission failed: the robot was lost: 0.761 m off its reference at the end, beyond "
        "sim.lost_m = 0.5 m since t = "
    ), err
    run = json.loads((out / "circle" / "run.json").read_text())
    assert run["mission"]["ok"] is False and len(run["mission"]["failed"]) == 1
    lost = run["lost"]
    assert lost["bound_m"] == 0.5 and lost["error_end_m"] == pytest.approx(0.761, abs=1e-3) and lost["since_s"] > 1
    assert main(["run", "circle-feasible", "--out", str(out)]) == 0  # converging from 1 m off: not lost
    assert capsys.readouterr().err == ""
    assert json.loads((out / "circle-feasible" / "run.json").read_text())["lost"] is None
    assert (
        main(["run", "circle", "--set", "reference.radius=0.1", "--set", "sim.lost_m=0", "--out", str(tmp_path / "o")])
        == 0
    )
    assert "warning" not in capsys.readouterr().err  # 0: never


@pytest.mark.parametrize("du_weight", [(0.0, 0.0), (0.5, 0.2)])
@pytest.mark.parametrize("v, omega", [(1.0, 0.5), (0.3, -1.1), (2.0, 0.0), (0.05, 2.0)])
def test_the_doubling_riccati_solution_is_scipys(v, omega, du_weight):
    """The terminal weight's Riccati solution by doubling (as in C) against scipy's QZ solver."""
    from scipy.linalg import solve_discrete_are

    from sprayer_cosim.cosim.control.mpc import dare_doubling

    sc = load_scenario("eight", {"mpc.terminal": "lqr", "mpc.du_weight": list(du_weight)})
    mpc = LTVMPC(sc.mpc, sc.parameters)
    A, B, S, R, Q, _ = mpc.terminal.tail_model(v, omega)
    P = dare_doubling(A, B, Q(0.3), R, S)
    oracle = solve_discrete_are(A, B, Q(0.3), R, s=S)
    np.testing.assert_allclose(P, oracle, rtol=0, atol=1e-10 * np.abs(oracle).max())
    assert dare_doubling(np.eye(2) * 2.0, np.zeros((2, 2)), np.eye(2), np.eye(2), np.zeros((2, 2))) is None  # none


@pytest.mark.parametrize("controller", ["ltv-mpc", "ltv-mpc-c", "kanayama-pi"])
def test_the_controller_keeps_its_model_while_the_plant_differs(controller, monkeypatch):
    """[model] is what the controller believes: a 45 kg plant under a controller built for 30 kg."""
    from sprayer_cosim.cosim.sim import runner

    sc = load_scenario("circle-feasible", {"parameters.m_b": 45.0, "model.m_b": 30.0, "controller": controller})
    assert (sc.parameters.m_b, sc.model.m_b) == (45.0, 30.0) and sc.model.K_v == sc.parameters.K_v
    built = runner.make_controller(sc)
    believed = getattr(built, "params", None) or getattr(built, "parameters", None)
    if believed is not None:
        assert believed.m_b == 30.0
    r = simulate(sc, controller=built)
    table = {row["name"]: row["value"] for row in r.meta["parameter_table"]}
    assert table["m_b"] == 45.0 and r.meta["scenario"]["model"] == {"m_b": 30.0}  # the plant ran at 45 kg
    same = simulate(load_scenario("circle-feasible", {"parameters.m_b": 45.0, "controller": controller}))
    assert not np.array_equal(r.timeseries["x"], same.timeseries["x"])  # a controller that knows differs


GRADES = [{"parameters.grade_x": 0.1}, {"parameters.grade_x": -0.1}, {"parameters.grade_y": 0.1}]


def _stopped_on(grade: dict, controller: str = "ltv-mpc", duration: float = 15.0):
    sc = load_scenario("circle-feasible", {"duration": duration, "mpc.safe_stop_after": 3, **grade})
    if controller == "ltv-mpc":
        mpc = LTVMPC(sc.mpc, sc.parameters)
        failing_after(mpc, 30)
        return sc, simulate(sc, controller=mpc)
    from sprayer_cosim.cosim.sim.mpc_c import CompiledMPC

    ctl = CompiledMPC(sc.mpc, sc.parameters, sc.mode, sc.reference)
    real, calls = ctl.solve, {"n": 0}

    def failing(meas, ref=None):  # the C controller's status 2 (numerical failure) from the 31st solve on
        calls["n"] += 1
        plan = real(meas, ref)
        if calls["n"] > 30:
            stop = calls["n"] > 32
            plan = dataclasses.replace(plan, ok=False, safe_stop=stop, status="numerical failure (injected)")
        return plan

    ctl.solve = failing
    return sc, simulate(sc, controller=ctl)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["ltv-mpc", "ltv-mpc-c"])
@pytest.mark.parametrize("grade", GRADES, ids=["up-10", "down-10", "across-10"])
def test_a_safe_stop_holds_on_a_grade_of_either_sign(grade, controller):
    """The brake's integral action (its estimate of the ground's pull from each step's unexplained speed change)
    holds the robot where it came to rest: before it, the 10 % downhill was never at rest (1.75 m in 14.6 s) and
    the uphill rolled back 0.33 m after its 'at rest'."""
    sc, r = _stopped_on(grade, controller)
    stop = r.meta["safe_stop"]
    assert stop["at_rest"] and stop["drift_m"] < 0.01  # measured 0.12-0.22 mm
    ts = r.timeseries
    rest = ts[ts.time >= r.meta["safe_stop_time_s"] + stop["time_s"]]
    assert rest["v"].abs().max() < 0.01
    after = ts[ts.time >= r.meta["safe_stop_time_s"] + 0.02]
    assert after[["i_L", "i_R"]].abs().to_numpy().max() <= sc.mpc.safe_stop_current * 1.02
    # it holds with the current the closed form says, the heading's share of the grade
    from sprayer_cosim.cosim.control.brake import holding_current

    last = ts.iloc[-1]
    p = sc.parameters
    s = p.grade_x * np.cos(last.alpha) + p.grade_y * np.sin(last.alpha)
    along = dataclasses.replace(p, grade_x=s, grade_y=0.0)
    held = (abs(last.i_L) + abs(last.i_R)) / 2
    assert held == pytest.approx(holding_current(along, last.m_h), rel=0.02)


def test_the_holding_current_is_the_plants_own_at_rest():
    """The closed form against the plant (solve_ivp): the shafts held at rest on 10 % by that current stay."""
    from sprayer_cosim.cosim.control.brake import holding_current
    from sprayer_cosim.models.plant import rhs

    for grade in (0.1, -0.25):
        p = dataclasses.replace(load_scenario("circle-feasible").parameters, grade_x=grade)
        i = holding_current(p) * np.sign(grade)
        s0 = initial_state(p)  # at rest, heading along x: up the grade
        s0[0] = s0[1] = i
        ds = rhs(s0, np.array([0.0, 0.0, 0.0, 0.0, 0.0]), p)
        assert np.abs(ds[2:4]).max() < 1e-9  # the shafts do not accelerate


def test_a_grade_beyond_the_stops_current_is_said_before_the_run_and_the_run_says_it_rolled():
    from sprayer_cosim.cosim.sim.review import plausibility_warnings

    steep = {"parameters.grade_x": 0.2, "mpc.safe_stop_current": 2.0}
    sc = load_scenario("circle-feasible", {"mpc.safe_stop_after": 3, **steep})
    (line,) = [w for w in plausibility_warnings(sc) if "safe stop" in w]
    assert "a motor needs 2.62 A" in line and "mpc.safe_stop_current = 2 A" in line
    assert not [w for w in plausibility_warnings(load_scenario("circle-feasible", GRADES[0])) if "safe stop" in w]
    _, r = _stopped_on(steep, duration=10.0)
    assert not r.meta["safe_stop"]["at_rest"]


def test_at_rest_means_for_the_rest_of_the_run_and_the_drift_after_it_is_measured():
    t = np.linspace(0.0, 4.0, 401)
    v = np.where(t < 2.0, 0.0, 0.05)  # at rest, then rolls away at 5 cm/s
    away = stopping(t, v, np.zeros_like(t), 1.0, x=np.cumsum(v) * 0.01, y=np.zeros_like(t))
    assert not away["at_rest"]  # before: at rest after 0 s
    creep = np.full_like(t, 0.004)  # a creep under the threshold: at rest, and its drift measured
    held = stopping(t, creep, np.zeros_like(t), 1.0, x=0.004 * t, y=np.zeros_like(t))
    assert held["at_rest"] and held["time_s"] == 0.0 and held["drift_m"] == pytest.approx(0.004 * 3.0)
