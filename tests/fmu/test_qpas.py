"""The C controller's QP solvers (fmu/c/mpc/qpas.c, the dual active set; ipm.c, the interior point) on the
QPs the Python MPC poses, along closed loops and over the certificate's region off the reference: the active
set's answer checked for optimality by scipy (feasible, and the cost's gradient a nonnegative combination of the
active rows: NNLS), and against Clarabel at tolerances of 1e-12 on the same canonical data.

The C library is built here as a shared object with a shim that solves one parameter vector (cvxpy's, the
layout both controllers fill); the QPs come from the Python MPC's own steps.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import clarabel
import numpy as np
import pytest
from scipy.optimize import nnls

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.control.protocol import ControllerBase
from sprayer_cosim.cosim.control.qp import ORACLE_SETTINGS, clarabel_settings
from sprayer_cosim.cosim.sim.certificate import sample_region
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.fmu.spec import C_DIR
from sprayer_cosim.models.trajectories import ReferencePoint, reference

SHIM = r"""
#include <string.h>
#include "mpc.h"
static IPMWork w;
static int ready;
int shim_solve(const double *param, double *x, int ipm_only, int *method, int *iterations) {
    int r;
    if (!ready) { ipm_setup(&w); ready = 1; }
    r = ipm_only ? ipm_solve(&w, param) : qp_solve(&w, param);
    memcpy(x, w.x, sizeof w.x);
    *method = w.method;
    *iterations = w.iterations;
    return r;
}
int shim_active_set(const double *param) { /* the active set alone on the loaded data */
    if (!ready) { ipm_setup(&w); ready = 1; }
    ipm_solve(&w, param);
    return qpas_solve(&w);
}
int shim_n(void) { return MPC_QP_N; }
"""


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    if not shutil.which("gcc"):
        pytest.skip("gcc not installed")
    tmp = tmp_path_factory.mktemp("qpas")
    (tmp / "shim.c").write_text(SHIM)
    mpc = C_DIR / "mpc"
    sources = [mpc / f for f in ("ipm.c", "qpas.c", "mpc_qp.c")]
    out = tmp / "libqp.so"
    cmd = ["gcc", "-std=c99", "-O2", "-Wall", "-Werror", "-shared", "-fPIC", f"-I{mpc}", str(tmp / "shim.c")]
    subprocess.run([*cmd, *map(str, sources), "-o", str(out), "-lm"], check=True)
    so = ctypes.CDLL(str(out))
    dbl = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    so.shim_solve.argtypes = [dbl, dbl, ctypes.c_int, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
    so.shim_active_set.argtypes = [dbl]
    return so


def c_solve(lib, param: np.ndarray, ipm_only: bool = False):
    x = np.zeros(lib.shim_n())
    method, its = ctypes.c_int(), ctypes.c_int()
    status = lib.shim_solve(np.ascontiguousarray(param), x, int(ipm_only), ctypes.byref(method), ctypes.byref(its))
    return status, x, method.value, its.value


class Recorder(ControllerBase):
    """The Python MPC in the loop, keeping each step's parameter vector and canonical data."""

    name = "LTVMPC"

    def __init__(self, sc):
        self.mpc = LTVMPC(sc.mpc, sc.model, sc.mode)
        self.qps = []

    def solve(self, meas, ref):
        plan = self.mpc.solve(meas, ref)
        solver = self.mpc.solver
        values = self.mpc.parameter_values
        self.qps.append((solver._param_vec(values).copy(), *solver.data(values)))
        return plan


def exact(P, q, A, b) -> np.ndarray:
    settings = clarabel_settings(**ORACLE_SETTINGS)
    sol = clarabel.DefaultSolver(P, q, A, b, [clarabel.NonnegativeConeT(A.shape[0])], settings).solve()
    assert str(sol.status) == "Solved"
    return np.asarray(sol.x)


@pytest.fixture(scope="module")
def qps():
    """The QPs of closed loops of the infeasible circle and the eight (many rows active) and circle-feasible (few),
    5 s each, and of 150 samples of the certificate's region around the circle (speeds beyond the soft bounds:
    the slacks at work)."""
    out = []
    for name in ("circle", "eight", "circle-feasible"):
        sc = load_scenario(name, {"duration": 5.0})
        rec = Recorder(sc)
        simulate(sc, controller=rec)
        out += [(name, param, rec.mpc.solver._P, q, A, b) for param, q, A, b in rec.qps]
    sc = load_scenario("circle")
    rec = Recorder(sc)
    steps = np.arange(sc.mpc.P + 1) * sc.mpc.Ts
    for meas in sample_region(sc, 150, seed=5):
        ref = reference(sc.reference, meas["k"] * sc.mpc.Ts + steps)
        rec.solve(meas, ReferencePoint(*(np.asarray(getattr(ref, f)) for f in ("x", "y", "alpha", "v", "omega"))))
    out += [("region", param, rec.mpc.solver._P, q, A, b) for param, q, A, b in rec.qps]
    return out


def optimality(P, q, A, b, x) -> tuple[float, float]:
    """x's largest row violation, and the KKT residual: min ||Px + q + A_act' lam||, lam >= 0, over the rows
    within 1e-9 of their bound (scipy's NNLS), relative to ||Px + q||."""
    Pf = P.toarray()
    Pf = Pf + np.triu(Pf, 1).T
    g = Pf @ x + q
    act = np.flatnonzero(A @ x - b > -1e-9)
    _, res = nnls(A.toarray()[act].T, -g) if act.size else (None, np.linalg.norm(g))
    return float((A @ x - b).max()), float(res / max(1.0, np.linalg.norm(g)))


def test_the_active_set_solves_every_qp_to_optimality_and_the_interior_point_to_its_tolerance(lib, qps):
    worst_as = worst_ipm = worst_kkt = 0.0
    slack_used = 0
    for _name, param, P, q, A, b in qps:
        want = exact(P, q, A, b)
        status, x, method, its = c_solve(lib, param)
        assert status == 0 and method == 0, "the active set answered"  # it never handed over on these
        assert its <= 50
        violation, kkt = optimality(P, q, A, b, x)
        assert violation < 1e-9
        worst_kkt = max(worst_kkt, kkt)
        worst_as = max(worst_as, np.abs(x - want).max())
        status, y, method, _ = c_solve(lib, param, ipm_only=True)
        assert status == 0 and method == 1
        worst_ipm = max(worst_ipm, np.abs(y - want).max())
        slack_used += x[10:].max() > 1e-6
    assert slack_used > 20  # the region's QPs do use their slacks: the soft rows were exercised
    assert worst_kkt < 1e-9  # measured 0 to rounding: a KKT point
    # against Clarabel at 1e-12: 2.6e-6 on one QP of the eight, where a row lies 8.5e-7 from its bound in
    # Clarabel's answer (an interior point) and on it in the active set's, which the check above finds optimal
    assert worst_as < 1e-5
    assert worst_ipm < 2e-3  # measured 7.7e-4 (a sample of the region: slacks of 0.1 priced at 1e4)


def test_the_active_set_hands_an_infeasible_qp_to_the_interior_point(lib, qps):
    _name, param, *_ = qps[0]
    bad = param.copy()
    bad[330:340] = -0.5  # u_hi (cvxpy's columns 330..339): the moves' upper bounds below their lower (u_lo)
    bad[340:350] = 0.5
    assert lib.shim_active_set(bad) == 1  # unsolved: the rows the active set holds forbid the violated one
    status, _, method, _ = c_solve(lib, bad)
    assert method == 1 and status != 0  # the interior point tried it too, and failed: the fallback applies
