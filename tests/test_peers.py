"""The fast MPC path against its references: cvxpy's own solve, the sparse form, and the peers' tools."""

import dataclasses

import numpy as np
import pytest

from sprayer_cosim.cosim.mpc import LTVMPC
from sprayer_cosim.cosim.qp import CompiledQP
from sprayer_cosim.cosim.runner import simulate
from sprayer_cosim.cosim.scenario import load_scenario
from sprayer_cosim.models.trajectories import reference


def _duties(r):
    return r.timeseries[["u_L", "u_R"]].to_numpy()


@pytest.mark.parametrize("name", ["circle-feasible", "velocity-step", "circle-disturbed"])
def test_compiled_clarabel_path_equals_cvxpy_solve_and_the_sparse_form(name):
    sc = load_scenario(name, {"duration": 3.0})
    runs = {
        (form, fast): simulate(sc, controller=LTVMPC(sc.mpc, sc.parameters, sc.mode, formulation=form, fast_path=fast))
        for form, fast in (("condensed", True), ("condensed", False), ("sparse", False))
    }
    fast, cvx, sparse = (_duties(r) for r in runs.values())
    # the same QP data, the same solver and settings: only rounding differs (measured: at most 2.3e-9)
    assert np.abs(fast - cvx).max() < 1e-6
    # the same QP in another form (states as variables, a bound per stage), within the solver's tolerance
    # (measured: at most 3.1e-6 over 3 s)
    assert np.abs(fast - sparse).max() < 1e-4
    assert all(r.meta["solver_failures"] == 0 for r in runs.values())


def test_compiled_data_equal_cvxpy_problem_data():
    sc = load_scenario("circle-feasible")
    ctl = LTVMPC(sc.mpc, sc.parameters, sc.mode)
    meas = dict(x=0.1, y=-0.2, alpha=1.0, v=0.3, omega=0.2, i_L=1.0, i_R=2.0, omega_L=10.0, omega_R=12.0, m_h=9.0)
    ctl.solve(meas, reference(sc.reference, np.arange(sc.mpc.P + 1) * sc.mpc.Ts))
    for p, v in ctl._values.items():
        p.value = v
    qp = CompiledQP(ctl.problem)
    q, A, b = qp.data()
    data, _, _ = ctl.problem.get_problem_data("CLARABEL")
    assert np.array_equal(q, data["c"]) and np.allclose(b, data["b"], atol=1e-14)
    assert abs(A - data["A"]).max() < 1e-14


def test_compiled_qp_refuses_a_variable_it_cannot_map():
    import cvxpy as cp

    x = cp.Variable(2, nonneg=True)
    a = cp.Parameter(2, value=np.ones(2))
    with pytest.raises(ValueError, match="declare bounds as constraints"):
        CompiledQP(cp.Problem(cp.Minimize(cp.sum_squares(x - a))))


def test_python_control_ocp_gives_our_first_move_on_the_same_lti_problem():
    # velocity mode is LTI: with the control horizon equal to the prediction horizon and no active
    # speed bound, python-control's OptimalControlProblem solves exactly our QP.
    pytest.importorskip("control")
    from sprayer_cosim.cosim.peers import PythonControlMPC

    sc = load_scenario("velocity-step")
    cfg = dataclasses.replace(sc.mpc, m=sc.mpc.P)
    ours, peer = LTVMPC(cfg, sc.parameters, "velocity"), PythonControlMPC(cfg, sc.parameters, "velocity")
    ref = reference(sc.reference, np.arange(cfg.P + 1) * cfg.Ts)
    meas = dict(x=0, y=0, alpha=0, v=0.5, omega=0.4, i_L=3.0, i_R=4.0, omega_L=20.0, omega_R=30.0, m_h=10.0)
    a, b = ours.solve(meas, ref), peer.solve(meas, ref)
    assert b.ok and a.ok
    assert a.u == pytest.approx(b.u, abs=2e-3)


def test_do_mpc_and_ours_agree_where_the_problem_is_the_same():
    # velocity-step: the dynamics are linear, so do-mpc's nonlinear MPC (CasADi model, collocation, IPOPT)
    # and our LTV MPC (ZOH model, Clarabel) solve nearly the same problem; only do-mpc's lack of a
    # control horizon differs. Their closed loops on the FMU must agree.
    pytest.importorskip("do_mpc")
    from sprayer_cosim.cosim.peers import DoMPC

    sc = load_scenario("velocity-step", {"duration": 3.0})
    r = simulate(sc, controller=DoMPC(sc.mpc, sc.parameters, sc.mode))
    ours = simulate(sc).timeseries
    df = r.timeseries
    assert r.meta["controller"] == "do-mpc" and r.meta["solver_failures"] == 0
    assert np.abs(_duties(r)).max() <= 1.0
    assert np.abs(df["v"] - ours["v"]).max() < 0.02
    assert np.abs(df["omega"] - ours["omega"]).max() < 0.02
