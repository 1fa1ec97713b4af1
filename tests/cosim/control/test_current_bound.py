"""mpc.i_max: a soft bound on the motor currents, in the Python and the C controller alike."""

import numpy as np
import pytest

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.codegen import generate
from sprayer_cosim.cosim.control.mpc import LTVMPC, structure_key
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.models.trajectories import reference


def at_samples(result):
    """The control instants' rows (where the controller was called)."""
    return result.timeseries.dropna(subset=["solve_time"])


def peak_current(result) -> float:
    return float(at_samples(result)[["i_L", "i_R"]].abs().to_numpy().max())


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["ltv-mpc", "ltv-mpc-c"])
def test_the_current_bound_holds_on_a_launch_that_would_exceed_it(controller):
    free = simulate(load_scenario("velocity-step", {"controller": controller}))
    bounded = simulate(load_scenario("velocity-step", {"controller": controller, "mpc.i_max": 3.0}))
    assert peak_current(free) > 5.0  # the launch at full duty: about U_0 / (R_a + R_z)
    assert peak_current(bounded) <= 3.0 + 1e-6  # at the samples, within the slack's softness
    assert peak_current(bounded) >= 3.0 - 1e-3  # and active: the launch rides the bound
    assert bounded.meta["solver_failures"] == 0
    end = bounded.timeseries.iloc[-1]
    assert abs(end["v"] - 1.0) < 1e-3 and abs(end["omega"] - 1.0) < 1e-3  # the set-point is still reached
    # the launch is slower: the speed rises with the current the bound allows
    t_free = free.timeseries.query("v >= 0.9")["time"].iloc[0]
    t_bounded = bounded.timeseries.query("v >= 0.9")["time"].iloc[0]
    assert t_bounded > t_free + 0.1


def test_the_predicted_currents_are_the_models():
    """The bound's rows are the currents the model predicts: checked against A_D, B_D stepped by hand."""
    sc = load_scenario("velocity-step", {"mpc.i_max": 3.0})
    mpc = LTVMPC(sc.mpc, sc.parameters, mode="velocity")
    meas = {"i_L": 1.0, "i_R": -0.5, "omega_L": 20.0, "omega_R": 30.0, "v": 0, "omega": 0, "x": 0, "y": 0}
    meas |= {"alpha": 0.0, "m_h": 10.0}
    plan = mpc.solve(meas, reference(sc.reference, np.arange(sc.mpc.P + 1) * sc.mpc.Ts))
    assert plan.ok
    v = mpc.parameter_values
    Gi, hi = v[mpc.qp.G_i], v[mpc.qp.h_i]
    moves = plan.sequence[:, : sc.mpc.m] - mpc.last_stages.u_ref[:, : sc.mpc.m]
    w = np.linalg.solve(mpc.condenser.Rinv, moves.T.reshape(-1))
    predicted = (Gi @ w + hi).reshape(-1, 2)
    Ad, Bd = mpc.dyn.Ad, mpc.dyn.Bd
    x = np.array([1.0, -0.5, 20.0, 30.0])
    by_hand = []
    for i in range(sc.mpc.P):
        x = Ad @ x + Bd @ plan.sequence[:, i]
        by_hand.append(x[:2])
    np.testing.assert_allclose(predicted, by_hand, atol=1e-9)
    assert np.abs(predicted).max() <= 3.0 + 1e-6


def test_the_python_and_c_controllers_agree_under_the_bound():
    a = at_samples(simulate(load_scenario("circle-feasible", {"duration": 3.0, "mpc.i_max": 3.0})))
    b = at_samples(
        simulate(load_scenario("circle-feasible", {"duration": 3.0, "mpc.i_max": 3.0, "controller": "ltv-mpc-c"}))
    )
    assert a[["i_L", "i_R"]].abs().to_numpy().max() > 2.99  # the bound is active on this launch
    # two interior-point solvers, each to its own tolerance (Clarabel's and ipm.c's): 1.1e-6 measured
    np.testing.assert_allclose(a[["u_L", "u_R"]], b[["u_L", "u_R"]], atol=1e-5)


def test_no_bound_is_the_papers_problem():
    """At i_max = 0 the QP is the one without the option: the same structure, no current rows."""
    sc = load_scenario("circle")
    assert sc.mpc.i_max == 0.0
    assert structure_key(sc.mpc, "tracking")[-1] == 0.0
    h = generate(sc.mpc)["mpc_qp.h"]
    assert "MPC_QP_OFF_G_I" not in h and "#define MPC_QP_I_MAX 0.0" in h
    bounded = generate(load_scenario("circle", {"mpc.i_max": 3.0}).mpc)["mpc_qp.h"]
    rows = next(int(line.split()[-1]) for line in bounded.splitlines() if line.startswith("#define MPC_QP_ROWS "))
    assert rows == 80 + 6 * sc.mpc.P  # the bound's two sides and its slack's sign, per current and stage
