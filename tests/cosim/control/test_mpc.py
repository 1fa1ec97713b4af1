"""The MPC against oracles (LQR, a fresh build) and in closed loop over the FMU."""

import control
import cvxpy as cp
import numpy as np
import pytest
from mpc_sparse import SparseMPC

from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.cosim.sim.runner import run_scenario, simulate
from sprayer_cosim.models.error_model import augmented, discrete_dynamics
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import body_velocity, steady_state
from sprayer_cosim.models.trajectories import reference, straight_line

P = Parameters()
BOUND_TOL = 0.03  # soft speed bounds: allowed excess of the recorded v, omega over 1.2 [m/s, rad/s]


def finite_horizon_lqr_gain(A, B, Q, R, N):
    """First-move gain of min sum_{i=1..N} z'Qz + sum_{i=0..N-1} u'Ru (backward Riccati, terminal Q)."""
    Pm = Q.copy()
    K = None
    for _ in range(N):
        K = np.linalg.solve(R + B.T @ Pm @ B, B.T @ Pm @ A)
        Pm = Q + A.T @ Pm @ (A - B @ K)
    return K


def _measurement(z, v_r, alpha_r, ref0):
    """A 'measurement' whose error state relative to the straight-line reference is z."""
    x_ref, _ = steady_state(P, v_r, 0.0)
    x_D = x_ref + z[:4]
    v, w = body_velocity(P, x_D[2], x_D[3])
    return {
        "i_L": x_D[0],
        "i_R": x_D[1],
        "omega_L": x_D[2],
        "omega_R": x_D[3],
        "v": v,
        "omega": w,
        "x": float(ref0.x) + z[6],
        "y": float(ref0.y) + z[7],
        "alpha": float(ref0.alpha) + z[8],
        "m_h": P.m_h0,
    }


@pytest.mark.parametrize("terminal", ["none", "lqr"])
def test_first_move_equals_lqr_when_constraints_inactive(terminal):
    """Eq. 27 alone is the finite-horizon LQR; with the LQR cost-to-go as terminal weight, the infinite one."""
    cfg = MPCConfig(P=10, m=10, v_max=50, omega_max=50, terminal=terminal)  # no move blocking, bounds far away
    mpc = LTVMPC(cfg, P, "tracking")
    v_r, a_r = 0.5, 0.3
    traj = straight_line(v_r, a_r)
    ref = reference(traj, np.arange(cfg.P + 1) * cfg.Ts)
    dyn = discrete_dynamics(P, cfg.Ts)
    A, B, C = augmented(dyn, v_r, a_r)
    Q = C.T @ np.diag(cfg.W) @ C
    R = np.diag(cfg.L)
    if terminal == "none":
        K = finite_horizon_lqr_gain(A, B, Q, R, cfg.P)
    else:
        K = control.dlqr(A, B, Q, R)[0]  # python-control's infinite-horizon LQR, an independent oracle
    rng = np.random.default_rng(0)
    for _ in range(3):
        pose = rng.normal(0, 0.005, 3)
        z = np.concatenate([np.zeros(4), np.zeros(2), pose])
        meas = _measurement(z, v_r, a_r, reference(traj, 0.0))
        z0 = mpc.error_state(meas, reference(traj, 0.0), steady_state(P, v_r, 0.0)[0])
        plan = mpc.solve(meas, ref)
        assert plan.status == "optimal"
        _, u_ref = steady_state(P, v_r, 0.0)
        np.testing.assert_allclose(plan.u - u_ref, -K @ z0, rtol=1e-5, atol=1e-7)


def test_problem_is_dpp_and_resolve_equals_fresh_build():
    sc = load_scenario("circle-feasible")
    traj = sc.reference
    cached = LTVMPC(sc.mpc, sc.parameters)
    meas = {
        "i_L": 0.3,
        "i_R": 0.5,
        "omega_L": 40.0,
        "omega_R": 60.0,
        "v": 0.34,
        "omega": 0.27,
        "x": 0.1,
        "y": 0.05,
        "alpha": 1.4,
        "m_h": 9.9,
    }
    assert cached.problem.is_dcp(dpp=True)
    for t in (0.0, 1.3):  # the second solve goes through the cached, already compiled problem
        ref = reference(traj, t + np.arange(sc.mpc.P + 1) * sc.mpc.Ts)
        got = cached.solve(meas, ref)
    fresh = LTVMPC(sc.mpc, sc.parameters).solve(meas, ref)
    np.testing.assert_allclose(got.sequence, fresh.sequence, rtol=1e-6, atol=1e-8)


MEAS = {"i_L": 0.3, "i_R": 0.5, "omega_L": 40.0, "omega_R": 60.0, "v": 0.34, "omega": 0.27, "x": 0.1, "y": 0.05}


def test_controllers_of_one_structure_share_one_compiled_problem_and_solve_as_fresh_ones(monkeypatch):
    """The per-structure cache: other weights, mass and Ts reuse the compiled QP; a solve equals a fresh build's."""
    import dataclasses

    from sprayer_cosim.cosim.control import mpc as mpc_module
    from sprayer_cosim.cosim.control.mpc.problem import clear_cache

    sc = load_scenario("circle-feasible")
    meas = {**MEAS, "alpha": 1.4, "m_h": 9.9}
    ref = reference(sc.reference, 1.3 + np.arange(sc.mpc.P + 1) * sc.mpc.Ts)
    first = LTVMPC(sc.mpc, sc.parameters)
    first.solve(meas, ref)
    other_cfg = dataclasses.replace(sc.mpc, W=(20.0, 5.0, 3.0), L=(0.3, 0.05), Ts=0.08)
    other_params = Parameters.from_mapping({"m_b": 45.0, "r_w": 0.2})
    second = LTVMPC(other_cfg, other_params)
    assert mpc_module.structure_key(other_cfg, "tracking") == mpc_module.structure_key(sc.mpc, "tracking")
    got = second.solve(meas, reference(sc.reference, 1.3 + np.arange(sc.mpc.P + 1) * other_cfg.Ts))
    assert second.problem is first.problem and second.qp.compiled is first.qp.compiled
    assert second.solver is not first.solver and second.solver.fast  # shared data, a solver of its own
    clear_cache()  # an empty cache: built and compiled anew
    fresh_ctl = LTVMPC(other_cfg, other_params)
    fresh_ref = reference(sc.reference, 1.3 + np.arange(sc.mpc.P + 1) * other_cfg.Ts)
    fresh = fresh_ctl.solve(meas, fresh_ref)
    assert fresh_ctl.problem is not first.problem
    np.testing.assert_array_equal(got.sequence, fresh.sequence)  # bit for bit: the same data, a new solver
    bounded = LTVMPC(dataclasses.replace(sc.mpc, v_max=1.0), sc.parameters)  # a bound is part of the structure
    assert bounded.problem is not first.problem


def test_solver_failure_applies_previous_plan_shifted(monkeypatch):
    sc = load_scenario("circle-feasible")
    mpc = LTVMPC(sc.mpc, sc.parameters)
    meas = {"i_L": 0, "i_R": 0, "omega_L": 0, "omega_R": 0, "v": 0, "omega": 0, "x": 0, "y": 0, "alpha": 1.5, "m_h": 10}
    first = mpc.solve(meas, reference(sc.reference, np.arange(11) * 0.1))

    def fail(*a, **k):
        raise cp.error.SolverError("injected failure")

    monkeypatch.setattr(mpc.problem, "solve", fail)
    monkeypatch.setattr(mpc.solver, "solve", fail)  # the fast path (cosim.control.qp) fails the same way
    second = mpc.solve(meas, reference(sc.reference, 0.1 + np.arange(11) * 0.1))
    assert "applied previous plan shifted" in second.status
    np.testing.assert_allclose(second.u, np.clip(first.sequence[:, 1], -1, 1))


@pytest.fixture(scope="module")
def runs():
    return {name: run_scenario(name) for name in ("velocity-step", "circle-feasible", "circle", "eight")}


def test_velocity_step_settles_within_two_percent(runs):
    df = runs["velocity-step"].timeseries
    tail = df[df.time >= 5.0]
    assert np.all(np.abs(tail.v - 1.0) <= 0.02)
    assert np.all(np.abs(tail.omega - 1.0) <= 0.02)


def test_circle_feasible_converges(runs):
    df = runs["circle-feasible"].timeseries
    pos = np.hypot(df.e_x, df.e_y)
    assert pos.iloc[0] == pytest.approx(1.0)
    assert np.all(pos[df.time >= 6.0] < 0.05)
    assert pos.iloc[-1] < 0.01


@pytest.mark.parametrize("name", ["velocity-step", "circle-feasible", "circle", "eight"])
def test_duties_and_speed_bounds_hold(runs, name):
    r = runs[name]
    df = r.timeseries
    assert df[["u_L", "u_R"]].abs().to_numpy().max() <= 1.0
    assert df.v.abs().max() <= 1.2 + BOUND_TOL
    assert df.omega.abs().max() <= 1.2 + BOUND_TOL
    assert r.meta["solver_failures"] == 0
    assert set(df.solver_status.dropna().unique()) <= {"optimal", ""}


@pytest.mark.parametrize("name", ["circle", "eight"])
def test_paper_trajectories_beyond_bounds_run_and_record_it(runs, name):
    r = runs[name]
    df = r.timeseries
    assert df.time.iloc[-1] == pytest.approx(10.0)
    assert df.v_ref.max() > 1.9  # the paper asks for about 2 m/s ...
    assert r.meta["max_abs_v"] <= 1.2 + BOUND_TOL  # ... the bounds still hold ...
    assert r.meta["max_slack"] is not None  # ... and the run records how hard the soft bounds were pushed
    assert np.hypot(df.e_x, df.e_y).iloc[-200:].mean() > 0.1  # it cannot follow: honest, not hidden


def test_recorded_grid_is_finer_than_ts(runs):
    df = runs["circle-feasible"].timeseries
    np.testing.assert_allclose(np.diff(df.time), 0.01, atol=1e-12)
    control_rows = df.solve_time.notna()
    assert control_rows.sum() == 100
    assert df.loc[control_rows, "time"].iloc[1] == pytest.approx(0.1)


def test_disturbed_run_drains_tank_and_applies_force():
    r = run_scenario("circle-disturbed", duration=4.0)
    df = r.timeseries
    assert df.m_h.iloc[-1] == pytest.approx(10.0 - 0.05 * 4.0, abs=1e-9)
    assert df.loc[df.time < 2.0 - 1e-9, "F_d"].eq(0).all() and df.loc[df.time >= 2.0, "F_d"].eq(1).all()


def test_where_the_reference_exceeds_the_bound_the_soft_bound_binds_and_its_slack_says_by_how_much(runs):
    """The paper's circle asks for 2 m/s: the planned speed sits on its 1.2 bound with a slack near zero, and
    the predicted excess the slacks absorb is what the run records (not a placeholder)."""
    r = runs["circle"]
    df = r.timeseries
    slack = df["slack"].dropna()
    assert r.meta["max_slack"] == pytest.approx(float(slack.max()))
    assert slack.max() < 0.05  # an exact penalty: the bound holds up to a small slack ...
    assert df["omega"].abs().max() == pytest.approx(1.2, abs=0.02)  # ... and binds: omega rides its bound
    assert df["omega_ref"].abs().max() > 1.9  # where the reference asks for 2 rad/s


def test_the_fast_path_is_in_use_and_nothing_is_recompiled(monkeypatch):
    """After the first solve, no solve goes through cvxpy: neither get_problem_data nor problem.solve is called."""
    import cvxpy as cp

    sc = load_scenario("circle-feasible")
    mpc = LTVMPC(sc.mpc, sc.parameters)
    meas = {**MEAS, "alpha": 1.4, "m_h": 9.9}
    mpc.solve(meas, reference(sc.reference, np.arange(11) * 0.1))
    assert mpc.solver.fast  # the compiled data matched cvxpy's on the first call: no fallback
    calls = {"get_problem_data": 0, "solve": 0}
    real_data, real_solve = cp.Problem.get_problem_data, cp.Problem.solve

    def counted_data(self, *a, **kw):
        calls["get_problem_data"] += 1
        return real_data(self, *a, **kw)

    def counted_solve(self, *a, **kw):
        calls["solve"] += 1
        return real_solve(self, *a, **kw)

    monkeypatch.setattr(cp.Problem, "get_problem_data", counted_data)
    monkeypatch.setattr(cp.Problem, "solve", counted_solve)
    for k in range(1, 20):
        assert mpc.solve(meas, reference(sc.reference, k * 0.1 + np.arange(11) * 0.1)).ok
    assert calls == {"get_problem_data": 0, "solve": 0}


def _failing_from(monkeypatch, mpc, k0: int):
    """From the controller's k0-th call on, every QP solve fails (as Clarabel reports a failure)."""
    calls = {"n": 0}
    real = mpc._solve_qp

    def solve_qp():
        calls["n"] += 1
        return real() if calls["n"] <= k0 else "solver_error (injected)"

    monkeypatch.setattr(mpc, "_solve_qp", solve_qp)


def test_a_safe_stop_after_n_failed_solves_in_a_row(monkeypatch):

    sc = load_scenario("circle-feasible", {"duration": 3.0, "mpc.safe_stop_after": 4})
    mpc = LTVMPC(sc.mpc, sc.parameters)
    _failing_from(monkeypatch, mpc, 10)  # solves 1-10 succeed, 11 on fail
    r = simulate(sc, controller=mpc)
    df = r.timeseries
    assert r.meta["safe_stop_time_s"] == pytest.approx(1.3)  # the 14th call, at t = 1.3 s, is the 4th failure
    status = df["solver_status"].dropna()
    status = status[status != ""]
    assert status.iloc[13].endswith("safe stop after 4 failed solves in a row")
    after = df["time"] >= 1.3 - 1e-9
    assert r.meta["safe_stop"]["at_rest"]  # braked to rest (tests/cosim/control/test_safe_stop.py: the brake itself)
    rest = df["time"] >= 1.3 + r.meta["safe_stop"]["time_s"]
    assert np.abs(df.loc[rest, "v"]).max() < 0.01  # and held there, the brake's duties dying out
    assert np.abs(df[["u_L", "u_R"]].iloc[-1].to_numpy()).max() < 1e-6
    assert (df.loc[~after & (df["time"] >= 1.0 + 1e-9), ["u_L", "u_R"]].abs().to_numpy() > 0).all()  # fallback
    assert abs(df["v"].iloc[-1]) < 0.5 * df.loc[df["time"] <= 1.3, "v"].abs().max()  # and the robot slows down


def test_with_safe_stop_off_the_fallback_goes_on(monkeypatch):

    sc = load_scenario("circle-feasible", {"duration": 2.0, "mpc.safe_stop_after": 0})
    mpc = LTVMPC(sc.mpc, sc.parameters)
    _failing_from(monkeypatch, mpc, 5)
    r = simulate(sc, controller=mpc)
    assert r.meta["safe_stop_time_s"] is None and r.meta["solver_failures"] == 15


def test_cosim_run_says_a_safe_stop_and_exits_1(monkeypatch, tmp_path, capsys):
    from sprayer_cosim.cosim.control import mpc as mpc_module

    real = mpc_module.LTVMPC._solve_qp
    count = {"n": 0}

    def failing(self):
        count["n"] += 1
        return real(self) if count["n"] <= 3 else "solver_error (injected)"

    monkeypatch.setattr(mpc_module.LTVMPC, "_solve_qp", failing)
    sets = ["--set", "duration=2", "--set", "mpc.safe_stop_after=2"]
    assert main(["run", "circle-feasible", *sets, "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        "cosim run: circle-feasible: mission failed: a safe stop at t = 0.4 s after 2 failed solves in a row, at rest "
    )
    assert err[0].endswith(" m)") and "s later (drift after it " in err[0]
    assert (tmp_path / "circle-feasible" / "run.json").exists()  # the run's data are kept: they show the stop


def test_run_scenario_refuses_overrides_it_could_not_apply():
    from sprayer_cosim.cosim.sim.runner import run_scenario

    sc = load_scenario("circle-feasible", {"duration": 0.5})
    with pytest.raises(TypeError, match="not with a Scenario"):
        run_scenario(sc, {"mpc.P": 12})
    with pytest.raises(TypeError, match="not with a Scenario"):
        run_scenario(sc, mpc__P=12)
    assert len(run_scenario(sc).timeseries) == 51


def _world_tail_riccati(mpc, v_r, alpha_r, omega_r, steps=1500):
    """The oracle of the terminal weight: the Riccati recursion backward over the tail in the world frame.

    The tail's model at each stage is eq. 21 at that stage's heading alpha_r + k omega_r Ts (no frame, no
    rotation); with du_weight the previous move is a state. From zero far out, backward to the tail's
    first stage; minus the stage cost that the horizon already counts.
    """
    c = mpc.config
    L, du = np.diag(c.L), np.diag(c.du_weight)
    A0, B0, C = augmented(mpc.dyn, v_r, alpha_r)
    Q9 = C.T @ np.diag(c.W) @ C
    aug = bool(np.any(du))
    n = 11 if aug else 9

    def model(k):
        A, B, _ = augmented(mpc.dyn, v_r, alpha_r + k * omega_r * c.Ts)
        if aug:
            A = np.block([[A, np.zeros((9, 2))], [np.zeros((2, 11))]])
            B = np.vstack([B, np.eye(2)])
        return A, B

    Q = np.zeros((n, n))
    Q[:9, :9] = Q9
    S = np.zeros((n, 2))
    R = L
    if aug:
        Q[9:, 9:] = du
        S[9:] = -du
        R = L + du
    Pm = np.zeros((n, n))
    for k in range(steps, -1, -1):  # in Joseph's form, which keeps P symmetric and positive semi-definite
        A, B = model(k)
        K = np.linalg.solve(R + B.T @ Pm @ B, B.T @ Pm @ A + S.T)
        Acl = A - B @ K
        Pm = Q + Acl.T @ Pm @ Acl + K.T @ R @ K - S @ K - K.T @ S.T
        Pm = 0.5 * (Pm + Pm.T)
    Pm[:9, :9] -= Q9
    return 0.5 * (Pm + Pm.T)


@pytest.mark.parametrize(
    "W, omega_r, du_weight",
    [
        ((10.0, 10.0, 10.0), 0.7, (0.0, 0.0)),  # a turning reference: the frame turns
        ((10.0, 1.0, 10.0), 0.0, (0.0, 0.0)),  # W_x != W_y on a line
        ((10.0, 1.0, 10.0), 0.7, (0.0, 0.0)),  # W_x != W_y on a turn: the periodic recursion
        ((10.0, 10.0, 10.0), 0.5, (0.2, 0.3)),  # weights on the increments: the previous move is a state
    ],
    ids=["turn", "unequal-line", "unequal-turn", "du-weight"],
)
@pytest.mark.slow
def test_the_terminal_weight_is_the_tails_exact_lqr_cost_to_go(W, omega_r, du_weight):
    cfg = MPCConfig(W=W, du_weight=du_weight, terminal="lqr")
    mpc = LTVMPC(cfg, P, "tracking")
    for alpha_r in (0.3, 2.2):
        got = mpc.terminal_weight(0.8, alpha_r, omega_r)
        want = _world_tail_riccati(mpc, 0.8, alpha_r, omega_r)
        assert got.shape == want.shape
        assert np.linalg.norm(got - want) <= 1e-8 * np.linalg.norm(want)
        Lf = mpc.terminal_factor(0.8, alpha_r, omega_r)
        np.testing.assert_allclose(Lf.T @ Lf, want, rtol=0, atol=1e-8 * np.abs(want).max())


@pytest.mark.parametrize("terminal", ["none", "lqr"])
def test_a_random_full_state_on_a_circle_gets_the_time_varying_lqr_first_move(terminal):
    """The condensed QP against the Riccati recursion over each stage's own A_i, B_i (bounds far away).

    On a circle (v_r, omega_r) are constant, so the drifts vanish and the optimal first move is -K_0 z0 for
    every z0: all nine columns of K_0, not only the pose ones. With the LQR terminal weight the recursion
    starts from Q + that weight at stage P.
    """
    cfg = MPCConfig(P=10, m=10, v_max=50, omega_max=50, u_max=1.0, W=(10.0, 4.0, 6.0), terminal=terminal)
    mpc = LTVMPC(cfg, P, "tracking")
    traj = load_scenario("circle-feasible").reference
    t0 = 1.7
    ref = reference(traj, t0 + np.arange(cfg.P + 1) * cfg.Ts)
    v_r, w_r = float(ref.v[0]), float(ref.omega[0])
    x_ref, u_ref = mpc.steady_states(np.array([v_r]), np.array([w_r]))
    Q = augmented(mpc.dyn, v_r, 0.0)[2]
    Q = Q.T @ np.diag(cfg.W) @ Q
    R = np.diag(cfg.L)
    Pm = Q.copy()
    if terminal == "lqr":
        Pm = Pm + mpc.terminal_weight(float(ref.v[cfg.P]), float(ref.alpha[cfg.P]), float(ref.omega[cfg.P]))
    for i in range(cfg.P - 1, -1, -1):
        A, B, _ = augmented(mpc.dyn, float(ref.v[i]), float(ref.alpha[i]))
        K = np.linalg.solve(R + B.T @ Pm @ B, B.T @ Pm @ A)
        Pm = (Q if i else 0 * Q) + A.T @ Pm @ (A - B @ K)
    rng = np.random.default_rng(7)
    for _ in range(4):
        z0 = rng.normal(0, 1, 9) * [0.02, 0.02, 0.3, 0.3, 0.005, 0.005, 0.002, 0.002, 0.002]
        x_D = x_ref[:, 0] + z0[:4]
        meas = dict(i_L=x_D[0], i_R=x_D[1], omega_L=x_D[2], omega_R=x_D[3], m_h=P.m_h0)
        meas.update(v=v_r + z0[4], omega=w_r + z0[5], x=float(ref.x[0]) + z0[6], y=float(ref.y[0]) + z0[7])
        meas["alpha"] = float(ref.alpha[0]) + z0[8]
        plan = mpc.solve(meas, ref)
        assert plan.ok
        np.testing.assert_allclose(plan.u - u_ref[:, 0], -K @ z0, rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize("velocity_model", ["lagged", "current", "trapezoid"])
def test_the_condensed_prediction_equals_the_model_stepped_stage_by_stage(velocity_model):
    """Y = G_y u + h_y against eq. 9 and the pose update written out as a loop, for each velocity rule."""
    cfg = MPCConfig(velocity_model=velocity_model, terminal="none")
    mpc = LTVMPC(cfg, P, "tracking")
    traj = load_scenario("circle-feasible").reference
    ref = reference(traj, 0.6 + np.arange(cfg.P + 1) * cfg.Ts)
    rng = np.random.default_rng(3)
    z0 = rng.normal(0, 1, 9) * [0.5, 0.5, 5.0, 5.0, 0.1, 0.1, 0.05, 0.05, 0.05]
    x_ref, u_ref = mpc.steady_states(ref.v, ref.omega)
    x_D = x_ref[:, 0] + z0[:4]
    meas = dict(i_L=x_D[0], i_R=x_D[1], omega_L=x_D[2], omega_R=x_D[3], m_h=P.m_h0)
    meas.update(v=float(ref.v[0]) + z0[4], omega=float(ref.omega[0]) + z0[5])
    meas.update(x=float(ref.x[0]) + z0[6], y=float(ref.y[0]) + z0[7], alpha=float(ref.alpha[0]) + z0[8])
    mpc.solve(meas, ref)  # sets the stages of this reference
    moves = rng.normal(0, 0.05, 2 * cfg.m)
    Gy, hy, _, _ = mpc.condenser.prediction(mpc.last_stages)
    dyn, Cd, Ts = mpc.dyn, mpc._Cd, cfg.Ts
    xt = z0[:4].copy()  # x_D - x_D,ref, stage by stage
    vel_prev = z0[4:6].copy()
    e = z0[6:9].copy()
    want = []
    for i in range(cfg.P):
        u = moves[2 * min(i, cfg.m - 1) : 2 * min(i, cfg.m - 1) + 2]
        dD = dyn.Ad @ x_ref[:, i] + dyn.Bd @ u_ref[:, i] - x_ref[:, i + 1]
        x_next = dyn.Ad @ xt + dyn.Bd @ u + dD
        vel_now, vel_next = Cd @ xt, Cd @ x_next
        used = {"lagged": vel_prev, "current": vel_now, "trapezoid": 0.5 * (vel_now + vel_next)}[velocity_model]
        a = float(ref.alpha[i])
        e = e + np.array(
            [Ts * np.cos(a) * used[0] - float(ref.v[i]) * np.sin(a) * Ts * e[2],
             Ts * np.sin(a) * used[0] + float(ref.v[i]) * np.cos(a) * Ts * e[2],
             Ts * used[1]]
        )  # fmt: skip
        vel_prev = Cd @ xt + np.array([ref.v[i] - ref.v[i + 1], ref.omega[i] - ref.omega[i + 1]])
        xt = x_next
        want.append(e)
    np.testing.assert_allclose(Gy @ moves + hy, np.concatenate(want), rtol=1e-10, atol=1e-12)


@pytest.mark.slow
def test_without_the_velocity_lag_the_feasible_circle_is_tracked_better():
    iae = {
        vm: run_scenario("circle-feasible", {"mpc.velocity_model": vm}).metrics["position"]["IAE"]
        for vm in ("lagged", "current", "trapezoid")
    }
    # measured 2.505, 2.382 and 2.324 m s
    assert iae["trapezoid"] < iae["current"] < 0.97 * iae["lagged"]


def test_the_lag_free_models_refuse_what_belongs_to_eq_21():

    with pytest.raises(ScenarioError, match="cost-to-go of eq. 21's lagged model"):
        load_scenario("circle-feasible", {"mpc.velocity_model": "current", "mpc.terminal": "lqr"})
    with pytest.raises(ValueError, match="sparse form is eq. 27"):
        SparseMPC(MPCConfig(velocity_model="trapezoid", terminal="none"), P)


def _eq27_by_stage(mpc, st, ref, last_u):
    """Eq. 27 and its options written out over the stages, the states as variables: the oracle of the condensed QP.

    Built from the model (A_D, B_D, C_D), the stage data and the settings alone, with none of the condensed form's
    matrices: the error state stepped stage by stage, every bound per stage (no held-move shortcut), the increments
    from the duties themselves. Returns the planned duties (2, P).
    """
    c = mpc.config
    P, m, Ts = c.P, c.m, c.Ts
    Ad, Bd, Cd = mpc.dyn.Ad, mpc.dyn.Bd, mpc._Cd
    U = cp.Variable((2, m))
    moves = [U[:, min(i, m - 1)] for i in range(P)]
    duty = [moves[i] + st.u_ref[:, i] for i in range(P)]
    X = cp.Variable((4, P + 1))  # x_D - x_D,ref per stage
    cons = [X[:, 0] == st.z0[:4]]
    cons += [X[:, i + 1] == Ad @ X[:, i] + Bd @ moves[i] + st.dD[:, i] for i in range(P)]
    vel = [Cd @ X[:, i] for i in range(P + 1)]  # the velocity errors at each stage (lag-free)
    cost = 0
    S = cp.Variable((2, P), nonneg=True)
    vmax = np.array([c.v_max, c.omega_max])
    if mpc.mode == "velocity":
        bounded = [vel[i] + st.v_ref[:, i - 1] for i in range(1, P + 1)]
        cost += sum(cp.sum_squares(cp.multiply(np.sqrt(c.W[:2]), vel[i])) for i in range(1, P + 1))
    else:
        lagged = [st.z0[4:6]] + [Cd @ X[:, i] + st.dV[:, i] for i in range(P)]  # eq. 21: vel(i+1) = C_D x(i) + d_V(i)
        used = {
            "lagged": lagged[:P],
            "current": vel[:P],
            "trapezoid": [0.5 * (vel[i] + vel[i + 1]) for i in range(P)],
        }[c.velocity_model]
        E = cp.Variable((3, P + 1))  # the pose errors per stage
        cons.append(E[:, 0] == st.z0[6:9])
        for i in range(P):
            a, v_r = float(ref.alpha[i]), float(ref.v[i])
            cons += [
                E[0, i + 1] == E[0, i] + Ts * np.cos(a) * used[i][0] - v_r * np.sin(a) * Ts * E[2, i],
                E[1, i + 1] == E[1, i] + Ts * np.sin(a) * used[i][0] + v_r * np.cos(a) * Ts * E[2, i],
                E[2, i + 1] == E[2, i] + Ts * used[i][1],
            ]
        speeds = lagged if c.velocity_model == "lagged" else vel
        bounded = [speeds[i] + st.v_ref[:, i - 1] for i in range(1, P + 1)]
        cost += sum(cp.sum_squares(cp.multiply(np.sqrt(c.W), E[:, i])) for i in range(1, P + 1))
        if c.corridor > 0:
            Sn = cp.Variable(P, nonneg=True)
            for i in range(1, P + 1):
                a = float(ref.alpha[i])
                lateral = -np.sin(a) * E[0, i] + np.cos(a) * E[1, i]
                cons += [lateral <= c.corridor + Sn[i - 1], lateral >= -c.corridor - Sn[i - 1]]
            cost += c.corridor_weight * (cp.sum_squares(Sn) + cp.sum(Sn))
    for i in range(P):
        cons += [bounded[i] <= vmax + S[:, i], bounded[i] >= -vmax - S[:, i]]
        cons += [cp.abs(duty[i]) <= c.u_max]
        cost += cp.sum_squares(cp.multiply(np.sqrt(c.L), moves[i]))
    cost += c.slack_weight * (cp.sum_squares(S) + cp.sum(S))
    if c.terminal == "lqr":  # the tail's cost-to-go on the state at stage P (and the move held into it)
        Lf = mpc.terminal_factor(float(ref.v[P]), float(ref.alpha[P]), float(ref.omega[P]))
        state = [X[:, P]] if mpc.mode == "velocity" else [X[:, P], lagged[P], E[:, P]]
        tail = state + ([moves[P - 1]] if any(c.du_weight) else [])
        cost += cp.sum_squares(Lf @ cp.hstack(tail))
    increments = [duty[0] - last_u] + [duty[i] - duty[i - 1] for i in range(1, P)]
    cost += sum(cp.sum_squares(cp.multiply(np.sqrt(c.du_weight), d)) for d in increments)
    if c.du_max > 0:
        if c.du_bound == "soft":
            Sd = cp.Variable((2, P), nonneg=True)
            cons += [cp.abs(increments[i]) <= c.du_max + Sd[:, i] for i in range(P)]
            cost += c.slack_weight * (cp.sum_squares(Sd) + cp.sum(Sd))
        else:
            cons += [cp.abs(d) <= c.du_max for d in increments]
    problem = cp.Problem(cp.Minimize(cost), cons)
    problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11)
    assert problem.status == "optimal"
    return np.column_stack([d.value for d in duty])


ORACLE_CASES = {  # settings, mode, how far off the pose starts [m, rad], the reference and the time on it
    "paper, duties at their bound": ({}, "tracking", 0.3, "circle-feasible", 0.9),
    "held move's bounds on the eight": ({}, "tracking", 0.5, "eight", 2.2),
    "held move's bounds as the eight turns": ({}, "tracking", 0.5, "eight", 0.75),  # the stage before sets no bound
    "speeds beyond their bound": ({"v_max": 0.6, "omega_max": 0.4}, "tracking", 0.05, "circle-feasible", 0.9),
    "increment weights": ({"du_weight": (3.0, 1.0)}, "tracking", 0.3, "circle-feasible", 0.9),
    "hard increment bound": ({"du_max": 0.15}, "tracking", 0.05, "circle-feasible", 0.9),
    "soft increment bound": (
        {"du_max": 0.05, "du_bound": "soft", "slack_weight": 0.5}, "tracking", 0.3, "circle-feasible", 0.9),
    "lateral corridor": ({"corridor": 0.02, "corridor_weight": 30.0}, "tracking", 0.3, "circle-feasible", 0.9),
    "current velocity": ({"velocity_model": "current", "v_max": 0.7}, "tracking", 0.3, "circle-feasible", 0.9),
    "trapezoid velocity": ({"velocity_model": "trapezoid", "omega_max": 0.5}, "tracking", 0.3, "eight", 1.1),
    "terminal weight": ({"terminal": "lqr"}, "tracking", 0.05, "circle-feasible", 2.0),
    "terminal and increment weights": (
        {"terminal": "lqr", "du_weight": (2.0, 0.5)}, "tracking", 0.05, "circle-feasible", 0.9),
    "velocity mode": ({"W": (10.0, 5.0), "v_max": 0.5, "du_weight": (0.5, 0.5), "terminal": "lqr"}, "velocity", 0.3,
                      "velocity-step", 0),
}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("case", ORACLE_CASES, ids=list(ORACLE_CASES))
def test_the_condensed_qp_solves_eq_27_written_out_stage_by_stage(case):
    """Every option of the condensed QP against the same problem posed over the states, with its bounds binding.

    The measured state is off the reference (and, per case, the speeds or increments are pushed against their
    bounds), so that the bound each case names is active in the solution, not just present.
    """
    settings, mode, off, name, t0 = ORACLE_CASES[case]
    cfg = MPCConfig(**{"P": 12, "m": 4, "terminal": "none", **settings})
    mpc = LTVMPC(cfg, P, mode)
    traj = load_scenario(name).reference
    ref = reference(traj, t0 + np.arange(cfg.P + 1) * cfg.Ts)
    x_ref, _ = mpc.steady_states(ref.v, ref.omega)
    rng = np.random.default_rng(11)
    last_u = np.array([0.35, -0.2])
    for _ in range(2):
        z = rng.normal(0, 1, 9) * [0.3, 0.3, 3.0, 3.0, 0.05, 0.05, off, off, off]
        x_D = x_ref[:, 0] + z[:4]
        meas = dict(i_L=x_D[0], i_R=x_D[1], omega_L=x_D[2], omega_R=x_D[3], m_h=P.m_h0)
        meas.update(v=float(ref.v[0]) + z[4], omega=float(ref.omega[0]) + z[5])
        meas.update(x=float(ref.x[0]) + z[6], y=float(ref.y[0]) + z[7], alpha=float(ref.alpha[0]) + z[8])
        mpc._last_u = last_u.copy()  # the duty applied before: the first increment starts from it
        plan = mpc.solve(meas, ref)
        assert plan.ok, plan.status
        want = _eq27_by_stage(mpc, mpc.last_stages, ref, last_u)
        # the controller solves at Clarabel's 1e-8 gaps: with several bounds active its duties are within 1e-5
        np.testing.assert_allclose(plan.sequence, want, atol=2e-5)
        assert np.array_equal(
            np.tril(mpc.condenser.R, -1), np.zeros_like(mpc.condenser.R)
        )  # R'R = H with R upper triangular
        assert plan.slack_max >= -1e-9  # a slack is never negative, whichever bounds the case adds
        # the case's bound is active: the solution sits on it (or its slack is used)
        if case == "paper, duties at their bound":
            assert np.isclose(np.abs(want).max(), cfg.u_max, atol=1e-6)
        if case == "held move's bounds on the eight":  # the held move, on its stages' tightest bound
            assert np.isclose(np.abs(want[:, cfg.m :]).max(), cfg.u_max, atol=1e-6)
        steps = np.abs(np.diff(np.column_stack([last_u, want]), axis=1)).max()
        if case == "hard increment bound":
            assert np.isclose(steps, cfg.du_max, atol=1e-6)
        elif case == "soft increment bound":
            assert steps > cfg.du_max + 1e-3  # its slack is used
        elif case in ("speeds beyond their bound", "current velocity", "velocity mode"):
            assert plan.slack_max > 1e-4


def test_controllers_of_other_structures_and_modes_in_one_process_each_get_their_own_problem():
    """The compiled-problem cache is keyed by structure and mode: a corridor belongs to tracking only, P sizes it."""
    traj = load_scenario("circle-feasible").reference
    x_ref = None
    for cfg, mode in (
        (MPCConfig(P=10, m=3, corridor=0.05, terminal="none"), "tracking"),
        (MPCConfig(P=10, m=3, corridor=0.05, terminal="none"), "velocity"),  # the corridor is not a velocity bound
        (MPCConfig(P=12, m=3, corridor=0.05, terminal="none"), "tracking"),
    ):
        mpc = LTVMPC(cfg, P, mode)
        ref = reference(traj, np.arange(cfg.P + 1) * cfg.Ts)
        x_ref, _ = mpc.steady_states(ref.v, ref.omega)
        meas = dict(i_L=x_ref[0, 0], i_R=x_ref[1, 0], omega_L=x_ref[2, 0], omega_R=x_ref[3, 0], m_h=P.m_h0)
        meas.update(v=float(ref.v[0]), omega=float(ref.omega[0]), x=float(ref.x[0]) + 0.1, y=float(ref.y[0]))
        meas["alpha"] = float(ref.alpha[0])
        plan = mpc.solve(meas, ref)
        assert plan.ok and plan.sequence.shape == (2, cfg.P), (cfg.P, mode, plan.status)


def test_the_c_map_of_a_structure_with_increment_bounds_carries_their_parameters():
    from sprayer_cosim.cosim.control.codegen import generate

    header = generate(MPCConfig(du_max=0.1, du_bound="soft"))["mpc_qp.h"]
    assert "#define MPC_QP_OFF_D_W " in header and "#define MPC_QP_OFF_DELTA0 " in header
    assert "#define MPC_QP_DU_SOFT 1" in header and "#define MPC_QP_DU_MAX 0.1" in header


@pytest.mark.slow
@pytest.mark.parametrize("bound", ["hard", "soft"])
def test_duty_rate_limits_hold_in_the_recorded_duties(bound):
    r = run_scenario("circle-feasible", {"mpc.du_max": 0.05, "mpc.du_bound": bound})
    u = r.timeseries[["u_L", "u_R"]].to_numpy()[::10]  # one row per control step
    du = np.abs(np.diff(np.vstack([[0.0, 0.0], u]), axis=0))
    assert du.max() <= 0.05 + 1e-6
    assert r.meta["solver_failures"] == 0
    free = run_scenario("circle-feasible").timeseries[["u_L", "u_R"]].to_numpy()[::10]
    assert np.abs(np.diff(free, axis=0)).max() > 0.3  # without the limit the duties jump (measured 0.50)


def test_du_weight_smooths_the_duties():
    def increments(over):
        u = run_scenario("circle-feasible", over).timeseries[["u_L", "u_R"]].to_numpy()[::10]
        return np.sum(np.diff(np.vstack([[0.0, 0.0], u]), axis=0) ** 2)  # from rest, as the weight counts them

    assert increments({"mpc.du_weight": [5.0, 5.0]}) < 0.6 * increments({})  # measured ratio 0.43


def test_lqr_terminal_weight_gives_the_infinite_horizon_lqr_in_velocity_mode():
    p = Parameters()
    cfg = MPCConfig(P=10, m=10, terminal="lqr")
    mpc = LTVMPC(cfg, p, "velocity")
    ref = reference(load_scenario("velocity-step").reference, np.arange(cfg.P + 1) * cfg.Ts)
    x_ref, u_ref = steady_state(p, 1.0, 1.0)
    dyn = mpc.dyn
    K = control.dlqr(dyn.Ad, dyn.Bd, dyn.Cd.T @ np.diag(cfg.W[:2]) @ dyn.Cd, np.diag(cfg.L))[0]
    z0 = np.array([0.05, -0.03, 0.4, -0.2])
    x = x_ref + z0
    meas = dict(i_L=x[0], i_R=x[1], omega_L=x[2], omega_R=x[3], x=0, y=0, alpha=0, v=0, omega=0, m_h=p.m_h0)
    plan = mpc.solve(meas, ref)
    np.testing.assert_allclose(plan.u - u_ref, -K @ z0, rtol=1e-5, atol=1e-7)


def test_sparse_form_refuses_what_only_the_condensed_form_has():
    with pytest.raises(ValueError, match="sparse form is eq. 27"):
        SparseMPC(MPCConfig(terminal="lqr"), Parameters())


def test_a_soft_corridor_on_the_lateral_error_keeps_the_robot_nearer_its_row():
    """Under a random yaw torque, starting on the row: the corridor's slack pulls the lateral error in."""
    from sprayer_cosim.cosim.control.governor import lateral_error
    from sprayer_cosim.models.trajectories import ReferencePoint

    on_row = {"start.x": 1.0, "start.alpha": np.pi / 2}
    gusts = {"inputs.T_d.type": "noise", "inputs.T_d.std": 3.0, "inputs.T_d.period": 0.5, "inputs.T_d.seed": 3}
    lat = {}
    for corridor in (0.0, 0.05):
        df = run_scenario("circle-feasible", {**on_row, **gusts, "mpc.corridor": corridor}).timeseries
        ref = ReferencePoint(*(df[f"{k}_ref"].to_numpy() for k in ("x", "y", "alpha", "v", "omega")))
        lat[corridor] = np.abs(lateral_error(ref, df["x"].to_numpy(), df["y"].to_numpy()))
    # measured: max 0.759 -> 0.609 m, mean 0.245 -> 0.198 m
    assert lat[0.05].max() < 0.9 * lat[0.0].max() and lat[0.05].mean() < 0.9 * lat[0.0].mean()


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in builtin_scenarios() if load_scenario(n).controller == "ltv-mpc"])
def test_daqps_duties_are_the_oracles_on_every_built_in_scenario(name):
    """mpc.solver = "daqp" in the loop (its warm-started dual active set on the same canonical data), and Clarabel
    at 1e-12 on each of its measurements: the applied duties within 1e-7 (measured: at most 9.5e-9,
    field-waypoints; Clarabel at its defaults is up to 6.3e-5 off, its own tolerance)."""
    pytest.importorskip("daqp")
    import dataclasses

    from sprayer_cosim.cosim.control.qp import ORACLE_SETTINGS

    sc = load_scenario(name)
    daqp = LTVMPC(dataclasses.replace(sc.mpc, solver="daqp"), sc.model, sc.mode)
    oracle = LTVMPC(sc.mpc, sc.model, sc.mode)
    oracle.solver = oracle._new_solver().with_settings(**ORACLE_SETTINGS)
    du = []

    class Shadowed(LTVMPC):
        def solve(self, meas, ref):
            plan = daqp.solve(meas, ref)
            du.append(float(np.abs(plan.u - oracle.solve(meas, ref).u).max()))
            return plan

    r = simulate(sc, controller=Shadowed(sc.mpc, sc.model, sc.mode))
    assert r.meta["solver_failures"] == 0 and len(du) == r.timeseries["solve_time"].notna().sum() and max(du) < 1e-7


def test_the_c_controller_refuses_another_python_solver():
    with pytest.raises(ScenarioError, match="mpc.solver = .daqp. .the C controller has its own QP solver, a dual"):
        load_scenario("circle-feasible", {"controller": "ltv-mpc-c", "mpc.solver": "daqp"})
