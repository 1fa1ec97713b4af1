"""The fast MPC path against its references: cvxpy's own solve, the sparse form, and the peers' tools."""

import dataclasses

import numpy as np
import pytest

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.models.trajectories import reference


def _duties(r):
    return r.timeseries[["u_L", "u_R"]].to_numpy()


def test_python_control_ocp_gives_our_first_move_on_the_same_lti_problem():
    # velocity mode is LTI: with the control horizon equal to the prediction horizon and no active
    # speed bound, python-control's OptimalControlProblem solves exactly our QP.
    pytest.importorskip("control")
    from sprayer_cosim.cosim.control.peers import PythonControlMPC

    sc = load_scenario("velocity-step")
    cfg = dataclasses.replace(sc.mpc, m=sc.mpc.P)
    ours, peer = LTVMPC(cfg, sc.parameters, "velocity"), PythonControlMPC(cfg, sc.parameters, "velocity")
    ref = reference(sc.reference, np.arange(cfg.P + 1) * cfg.Ts)
    meas = dict(x=0, y=0, alpha=0, v=0.5, omega=0.4, i_L=3.0, i_R=4.0, omega_L=20.0, omega_R=30.0, m_h=10.0)
    a, b = ours.solve(meas, ref), peer.solve(meas, ref)
    assert b.ok and a.ok
    assert a.u == pytest.approx(b.u, abs=2e-3)


@pytest.mark.slow
def test_do_mpc_and_ours_agree_where_the_problem_is_the_same():
    # velocity-step: the dynamics are linear, so do-mpc's nonlinear MPC (CasADi model, collocation, IPOPT)
    # and our LTV MPC (ZOH model, Clarabel) solve nearly the same problem; only do-mpc's lack of a
    # control horizon differs. Their closed loops on the FMU must agree.
    pytest.importorskip("do_mpc")
    from sprayer_cosim.cosim.control.peers import DoMPC

    sc = load_scenario("velocity-step", {"duration": 3.0})
    r = simulate(sc, controller=DoMPC(sc.mpc, sc.parameters, sc.mode))
    ours = simulate(sc).timeseries
    df = r.timeseries
    assert r.meta["controller"] == "do-mpc" and r.meta["solver_failures"] == 0
    assert np.abs(_duties(r)).max() <= 1.0
    assert np.abs(df["v"] - ours["v"]).max() < 0.02
    assert np.abs(df["omega"] - ours["omega"]).max() < 0.02
