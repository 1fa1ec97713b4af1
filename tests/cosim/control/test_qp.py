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


def _small_qp():
    """A DPP QP with each kind of row DAQPSolver lays out: an equality, one-variable rows with a constant
    coefficient (bounds, one with a parameter on its right, a second upper bound on one variable) and rows
    of several variables."""
    import cvxpy as cp

    x, s = cp.Variable(4, name="x"), cp.Variable(2, name="s")
    a, B, c, t = cp.Parameter(4, name="a"), cp.Parameter((2, 4), name="B"), cp.Parameter(2, name="c"), cp.Parameter()
    cons = [cp.sum(x) == t, s >= 0, x <= 1.5, -2 * x[0] <= 0.3, 3 * x[1] <= t, B @ x <= c + s]
    cost = cp.sum_squares(x - a) + 10 * cp.sum_squares(s) + cp.sum(s)
    return cp.Problem(cp.Minimize(cost), cons), (a, B, c, t), x


def test_daqp_on_the_canonical_data_solves_as_the_oracle_with_bounds_equalities_and_rows():
    """DAQPSolver (one-variable rows as bounds, the equality, the other rows) against Clarabel at 1e-12 on the same
    canonical data, at random parameter values (each bound active in some of them), from one warm-started solver."""
    pytest.importorskip("daqp")
    from sprayer_cosim.cosim.control.qp import ORACLE_SETTINGS

    problem, (a, B, c, t), x = _small_qp()
    compiled = CompiledQP(problem)
    daqp, oracle = compiled.with_backend("daqp"), compiled.with_settings(**ORACLE_SETTINGS)
    cm = compiled.canonical()
    assert cm.zero_rows >= 1 and daqp._daqp.mg < cm.rows  # the equalities stay rows, the bounds left A
    rng = np.random.default_rng(5)
    at_bound = set()
    for _ in range(60):
        values = {a: rng.normal(0, 1.5, 4), B: rng.normal(0, 1, (2, 4)), c: rng.normal(0, 0.5, 2)}
        values[t] = rng.uniform(-1, 3)
        assert oracle.solve(values, assign=False) == "optimal"
        assert daqp.solve(values, assign=False) == "optimal"
        want, got = oracle.value(x), daqp.value(x)
        np.testing.assert_allclose(got, want, atol=1e-7)
        at_bound |= {k for k, hit in enumerate([got.max() > 1.5 - 1e-9, got[0] < -0.15 + 1e-9]) if hit}
    assert at_bound == {0, 1}


def test_values_written_into_the_parameter_views_solve_as_the_same_values_passed():
    problem, (a, B, c, t), x = _small_qp()
    compiled = CompiledQP(problem)
    values = {a: np.array([0.5, -1.0, 2.0, 0.1]), B: np.arange(8.0).reshape(2, 4) / 7, c: np.array([0.2, -0.3]), t: 1.2}
    passed, written = compiled.fork(), compiled.fork()
    views = written.parameter_views()
    for p, v in values.items():
        views[p][...] = v
    assert passed.solve(values) == written.solve(views) == "optimal"
    assert np.array_equal(passed.value(x), written.value(x))
    assert np.array_equal(written.data(views)[0], passed.data(values)[0])


def test_daqp_says_an_infeasible_qp_failed_and_solves_the_next_one_afresh():
    pytest.importorskip("daqp")
    problem, (a, B, c, t), x = _small_qp()
    daqp = CompiledQP(problem).with_backend("daqp")
    values = {a: np.zeros(4), B: np.zeros((2, 4)), c: np.ones(2), t: 1.0}
    assert daqp.solve(values) == "optimal"
    assert daqp.solve({**values, t: 100.0}).startswith("solver_error (DAQP exit flag")  # sum(x) = 100, x <= 1.5
    assert daqp._x is None and daqp._daqp._model is None
    assert daqp.solve(values) == "optimal"
    np.testing.assert_allclose(daqp.value(x), [0.25, 0.25, 0.25, 0.25], atol=1e-9)  # min |x|^2 with sum(x) = 1
