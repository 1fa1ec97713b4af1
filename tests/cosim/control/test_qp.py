"""cosim/control/qp.py: the compiled Clarabel path against cvxpy's own solve, its problem data and the sparse form."""

import numpy as np
import pytest
from mpc_sparse import SparseMPC

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.control.qp import CompiledQP
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.models.trajectories import reference


@pytest.mark.slow
@pytest.mark.parametrize("name", ["circle-feasible", "velocity-step", "circle-disturbed"])
def test_compiled_clarabel_path_equals_cvxpy_solve_and_the_sparse_form(name):
    sc = load_scenario(name, {"duration": 3.0})
    runs = {
        (form, fast): simulate(sc, controller=cls(sc.mpc, sc.parameters, sc.mode, fast_path=fast))
        for form, cls, fast in (("condensed", LTVMPC, True), ("condensed", LTVMPC, False), ("sparse", SparseMPC, False))
    }
    fast, cvx, sparse = (_duties(r) for r in runs.values())
    # the same QP data, the same solver and settings: only rounding differs (measured: at most 2.3e-9)
    assert np.abs(fast - cvx).max() < 1e-6
    # the same QP in another form (states as variables, a bound per stage), within the solver's tolerance
    # (measured: at most 3.1e-6 over 3 s)
    assert np.abs(fast - sparse).max() < 1e-4
    assert all(r.meta["solver_failures"] == 0 for r in runs.values())


def _duties(r):
    return r.timeseries[["u_L", "u_R"]].to_numpy()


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
