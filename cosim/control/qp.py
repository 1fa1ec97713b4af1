"""A cvxpy problem compiled once and re-solved by Clarabel directly: the MPC's fast path.

cvxpy canonicalises a DPP problem once; every ``problem.solve`` then still
maps the parameter values into the canonical data in Python, re-formats the
cones, builds a new Clarabel solver and unpacks the solution through the
reduction chain: about 1 ms of overhead per call for a QP whose solve takes
0.3-0.5 ms. :class:`CompiledQP` keeps the problem exactly as written in cvxpy
and does only the arithmetic per call:

1. ``problem.get_problem_data(CLARABEL)`` once; its ``param_prob`` holds the
   canonical data as a linear map of the parameter vector (cvxpy's
   ``ReducedMat``: values = ``reduced_mat @ [params; 1]`` on a fixed CSC
   pattern);
2. per call: the parameter vector from the ``cp.Parameter`` values (or
   written straight into it, :meth:`CompiledQP.parameter_views`), one
   gather-and-sum for ``q``, ``A``'s values and ``b``
   (:class:`~cosim.control.qp_daqp.Scatter`), ``clarabel.DefaultSolver.update``
   (same sparsity, no re-allocation) and ``solve``; or, with
   ``mpc.solver = "daqp"``, DAQP on the same data (:mod:`cosim.control.qp_daqp`);
3. the variables' values read from the solution by their columns.

This uses cvxpy's canonical program objects, which are not a documented
API, so the compiled data are checked against ``get_problem_data`` on the
first call and the class falls back to ``problem.solve`` if they ever differ.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
from collections.abc import Mapping

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

from sprayer_cosim.cosim.control.qp_daqp import DAQPSolver, Scatter

log = logging.getLogger(__name__)

#: Clarabel's statuses in cvxpy's words (as cvxpy's own Clarabel interface maps them).
STATUS = {
    "Solved": cp.OPTIMAL,
    "AlmostSolved": cp.OPTIMAL_INACCURATE,
    "PrimalInfeasible": cp.INFEASIBLE,
    "AlmostPrimalInfeasible": cp.INFEASIBLE_INACCURATE,
    "DualInfeasible": cp.UNBOUNDED,
    "AlmostDualInfeasible": cp.UNBOUNDED_INACCURATE,
}

#: Clarabel's settings on every solve (both paths): its defaults except
#:
#: - ``iterative_refinement_enable = False``: each of the ~13 interior-point
#:   iterations refines its KKT solve up to 10 times against the 1e-8 static
#:   regularisation; on this QP (30 variables, 80 rows) that is a third of the
#:   solve time, and the solution moves within the solver's tolerance (the
#:   applied duties by at most 1e-5 over whole closed loops of the built-in
#:   scenarios, measured by ``python benchmarks/qp_settings.py``);
#: - ``max_threads = 1``: a QP this small gains nothing from threads, and a
#:   batch already runs one controller per core.
SETTINGS = {"iterative_refinement_enable": False, "max_threads": 1}

#: Clarabel as an oracle for other solvers (the C controller's, in tests and benchmarks/c_step.py): tolerances of
#: 1e-12 and its iterative refinement on, on top of :data:`SETTINGS`
ORACLE_SETTINGS = {
    "tol_gap_abs": 1e-12,
    "tol_gap_rel": 1e-12,
    "tol_feas": 1e-12,
    "tol_ktratio": 1e-10,
    "max_iter": 200,
    "iterative_refinement_enable": True,
}


def clarabel_settings(**overrides) -> clarabel.DefaultSettings:
    """Clarabel's settings of every solve here (:data:`SETTINGS`, quiet), with ``overrides`` on top."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for key, value in {**SETTINGS, **overrides}.items():
        setattr(settings, key, value)
    return settings


@dataclasses.dataclass(frozen=True)
class CanonicalMap:
    """A DPP problem's canonical form ``min x'Px/2 + q'x  s.t.  A x + s = b, s in cones`` as maps of its parameters.

    With ``theta`` the parameter vector (each parameter's values, column-major, at ``parameters[name][0]``, and 1
    at ``const_col``): q = ``q_map`` theta; A's values on its fixed CSC pattern (``A_indptr``, ``A_indices``),
    then b's on rows ``b_rows``, are ``A_map`` theta. ``variables`` gives each variable's first column of x. The
    first ``zero_rows`` rows are equalities (s = 0), the others s >= 0.
    """

    n: int
    rows: int
    zero_rows: int
    n_param: int
    const_col: int
    A_nnz: int
    q_map: sp.csr_array
    A_map: sp.csr_array
    A_indptr: np.ndarray
    A_indices: np.ndarray
    b_rows: np.ndarray
    P: sp.csc_array
    parameters: dict[str, tuple[int, int]]
    variables: dict[str, int]
    cones: tuple[str, ...]


class CompiledQP:
    """``problem`` (DPP, every parameter set) solved by Clarabel without cvxpy's per-call overhead.

    After :meth:`solve`, ``var.value`` is set for every variable of the
    problem, as ``problem.solve`` would.
    """

    def __init__(self, problem: cp.Problem):
        if not problem.is_dcp(dpp=True):
            raise ValueError("CompiledQP needs a DPP problem")
        self.problem = problem
        self.fast = True
        self._solver: clarabel.DefaultSolver | None = None
        self.iterations = 0
        data, _, _ = problem.get_problem_data(cp.CLARABEL)
        fpp = data["param_prob"]
        self._n = fpp.x.size
        self._params = [(p, fpp.param_id_to_col[p.id], p.size) for p in problem.parameters()]
        self._n_param = fpp.total_param_size
        self._const_col = fpp.param_id_to_col[-1] if -1 in fpp.param_id_to_col else self._n_param
        self._q_tensor = sp.csr_array(fpp.q)
        fpp.reduced_A.cache(False)
        self._A_tensor = sp.csr_array(fpp.reduced_A.reduced_mat)
        indices, indptr, shape = fpp.reduced_A.problem_data_index
        n = self._n
        end = indptr[n]  # the last CSC column of M is the offset b
        self._A_indices, self._A_indptr = indices[:end], indptr[: n + 1]
        self._A_shape = (shape[0], n)
        self._A_end = end
        self._b_rows = indices[end:]
        self._m = shape[0]
        self._P = sp.triu(data["P"]).tocsc() if "P" in data else sp.csc_array((n, n))
        if fpp.reduced_P is not None and fpp.reduced_P.matrix_data is not None:
            fpp.reduced_P.cache(False)
            if not self._constant(fpp.reduced_P.reduced_mat):
                self.fast = False  # a parameter-dependent Hessian: not handled here
        self._cones = dims_to_solver_cones(data["dims"])
        missing = [v.name() for v in problem.variables() if v.id not in fpp.var_id_to_col]
        if missing:  # e.g. a variable with attributes, which cvxpy replaces by a new one
            raise ValueError(f"CompiledQP cannot map variable(s) {', '.join(missing)}; declare bounds as constraints")
        self._vars = [(v, fpp.var_id_to_col[v.id], v.size, v.shape) for v in problem.variables()]
        self._columns = {v.id: (col, size, shape) for v, col, size, shape in self._vars}
        self._x: np.ndarray | None = None
        self._vec = np.zeros(self._n_param + 1)
        self._views: dict[cp.Parameter, np.ndarray] | None = None
        self._zero_rows = sum(k.dim for k in self._cones if type(k).__name__ == "ZeroConeT")
        # Clarabel's data as one map of the parameter vector: [q | A's values on its pattern | b]
        parts = [
            (self._q_tensor[:n], np.arange(n), np.ones(n)),
            (self._A_tensor[:end], n + np.arange(end), -np.ones(end)),  # Clarabel's A is cvxpy's negated
            (self._A_tensor[end:], n + end + self._b_rows, np.ones(len(self._b_rows))),
        ]
        self._map = Scatter.of(parts, n + end + self._m)
        self._daqp: DAQPSolver | None = None
        self._daqp_layout: list[DAQPSolver | None] = [None]  # shared by forks: DAQP's layout, built once
        self._settings = clarabel_settings()
        self._checked = False
        self._verified = [False]  # shared by forks: the compiled data matched cvxpy's once (the map is the same)

    def canonical(self) -> CanonicalMap:
        """The compiled problem's canonical data as public arrays (what :mod:`cosim.control.codegen` writes to C)."""
        n = self._n
        return CanonicalMap(
            n=n,
            rows=self._m,
            zero_rows=self._zero_rows,
            n_param=self._n_param,
            const_col=self._const_col,
            A_nnz=self._A_end,
            q_map=sp.csr_array(self._q_tensor[:n]),
            A_map=sp.csr_array(self._A_tensor),
            A_indptr=np.asarray(self._A_indptr),
            A_indices=np.asarray(self._A_indices),
            b_rows=np.asarray(self._b_rows),
            P=sp.csc_array(self._P),
            parameters={p.name(): (col, size) for p, col, size in self._params},
            variables={v.name(): col for v, col, _size, _shape in self._vars},
            cones=tuple(type(k).__name__ for k in self._cones),
        )

    def with_backend(self, backend: str) -> CompiledQP:
        """A fork that solves with ``backend``: ``"clarabel"`` (the default), or ``"daqp"``, DAQP's dual active-set
        method on the same canonical data (:class:`~cosim.control.qp_daqp.DAQPSolver`: dense, the slacks' rows
        as bounds, warm-started from the fork's previous solve)."""
        if backend not in ("clarabel", "daqp"):
            raise ValueError(f"unknown QP backend {backend!r}")
        twin = self.fork()
        twin._daqp = None
        if backend == "daqp":
            if self._daqp_layout[0] is None:
                try:
                    self._daqp_layout[0] = DAQPSolver(self.canonical(), self.hessian())
                except ImportError:
                    raise ImportError("mpc.solver = 'daqp' needs the daqp package: pip install daqp") from None
            twin._daqp = self._daqp_layout[0].fork()
        return twin

    @property
    def backend(self) -> str:
        """The QP solver of this fork: ``"clarabel"`` or ``"daqp"`` (:meth:`with_backend`)."""
        return "clarabel" if self._daqp is None else "daqp"

    def hessian(self) -> np.ndarray:
        """P, dense and whole (the canonical data hold its upper triangle)."""
        P = self._P.toarray()
        return np.ascontiguousarray(P + np.triu(P, 1).T)

    def with_settings(self, **settings) -> CompiledQP:
        """A fork whose Clarabel solver takes ``settings`` on top of :data:`SETTINGS` (its own settings object:
        a plain fork shares its parent's), e.g. :data:`ORACLE_SETTINGS`."""
        twin = self.fork()
        twin._settings = clarabel_settings(**settings)
        return twin

    def fork(self) -> CompiledQP:
        """A solver of its own over the same compiled data (cheap: the canonicalisation is shared).

        Clarabel keeps what it computed from its first data (its equilibration)
        across ``update`` calls, so a controller that reused another's solver
        would differ from a freshly built one within the solver's tolerance. A
        fork starts from no solver, so it solves bit for bit as a fresh build.
        """
        twin = copy.copy(self)
        twin._solver = None
        twin._daqp = None if self._daqp is None else self._daqp.fork()
        twin._x = None
        twin._vec = np.zeros_like(self._vec)
        twin._views = None
        return twin

    def _constant(self, tensor) -> bool:
        """True when only the constant column of a parameter tensor has entries."""
        t = sp.csc_array(tensor)
        return t[:, [c for c in range(t.shape[1]) if c != self._const_col]].nnz == 0

    def parameter_views(self) -> dict[cp.Parameter, np.ndarray]:
        """Each parameter's columns of the parameter vector, shaped as the parameter (column-major views).

        Write a solve's values into them and pass this dict to :meth:`solve`: nothing is copied then.
        """
        if self._views is None:
            vec = self._vec
            self._views = {p: vec[col : col + size].reshape(p.shape, order="F") for p, col, size in self._params}
            vec[self._const_col] = 1.0
        return self._views

    def _param_vec(self, values: Mapping[cp.Parameter, np.ndarray] | None) -> np.ndarray:
        """The parameter vector theta: each parameter's values column-major at its columns, 1 at the constant's."""
        views = self.parameter_views()
        if values is not views:
            for p, view in views.items():
                view[...] = p.value if values is None or p not in values else values[p]
        return self._vec

    def _raw(self, values) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, the values of A on its fixed pattern, and b: what ``clarabel.DefaultSolver.update`` takes."""
        return self._split(self._map(self._param_vec(values)))

    def _split(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, A's values, b) of Clarabel's layout."""
        n, end = self._n, self._A_end
        return flat[:n], flat[n : n + end], flat[n + end :]

    def data(self, values=None) -> tuple[np.ndarray, sp.csc_array, np.ndarray]:
        """(q, A, b) of Clarabel's ``min x'Px/2 + q'x  s.t.  A x + s = b, s in cones``.

        ``values`` maps parameters to values; parameters not in it use their ``.value``.
        """
        q, A_data, b = self._raw(values)
        return q, self._matrix(A_data), b

    def _matrix(self, A_data: np.ndarray) -> sp.csc_array:
        """A from its values on the fixed pattern."""
        return sp.csc_array((A_data, self._A_indices, self._A_indptr), shape=self._A_shape)

    def _check(self, q, A, b) -> bool:
        data, _, _ = self.problem.get_problem_data(cp.CLARABEL)
        ok = (
            np.allclose(q, data["c"], rtol=0, atol=1e-12)
            and np.allclose(b, data["b"], rtol=0, atol=1e-12)
            and abs(A - sp.csc_array(data["A"])).max() <= 1e-12
        )
        if not ok:
            log.warning("compiled QP data differ from cvxpy's; falling back to problem.solve")
        return ok

    def solve(self, values: Mapping[cp.Parameter, np.ndarray] | None = None, assign: bool = True) -> str:
        """Solve at ``values`` (else the parameters' own values); return the status in cvxpy's words.

        Passing the values here skips cvxpy's per-assignment validation, which
        costs more than the arithmetic; they are checked for finiteness instead.
        With ``assign=False`` the variables' ``.value`` are left alone (cvxpy
        validates each assignment); read the solution with :meth:`value`.
        """
        if not self.fast or not self._verified[0]:
            for p, value in (values or {}).items():
                p.value = value  # validated by cvxpy; needed by problem.solve and the first check
        self._x = None
        if not self.fast:
            self.problem.solve(solver=cp.CLARABEL, **SETTINGS)
            return str(self.problem.status)
        vec = self._param_vec(values)
        if not np.isfinite(vec).all():
            raise ValueError("non-finite parameter value in the QP data")
        if not self._checked:
            self._checked = True
            if not self._verified[0]:
                q, A_data, b = self._split(self._map(vec))
                self.fast = self._check(q, self._matrix(A_data), b)
                if not self.fast:
                    return self.solve(values, assign)
                self._verified[0] = True
        if self._daqp is not None:
            self._x, failed = self._daqp.solve(vec)
            self.iterations = self._daqp.iterations
            if failed:
                return f"solver_error ({failed})"
            self._assign(assign)
            return cp.OPTIMAL
        q, A_data, b = self._split(self._map(vec))
        if self._solver is None or not self._solver.is_data_update_allowed():
            self._solver = clarabel.DefaultSolver(self._P, q, self._matrix(A_data), b, self._cones, self._settings)
        else:
            self._solver.update(q=q, A=A_data, b=b)
        sol = self._solver.solve()
        status = STATUS.get(str(sol.status), f"solver_error ({sol.status})")
        self.iterations = sol.iterations
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            self._x = np.asarray(sol.x)
            self._assign(assign)
        return status

    def _assign(self, assign: bool) -> None:
        """Set the variables' ``.value`` from the solution (as ``problem.solve`` would), if ``assign``."""
        if assign:
            for v, col, size, shape in self._vars:
                v.value = self._x[col : col + size].reshape(shape, order="F")

    def value(self, var: cp.Variable) -> np.ndarray | None:
        """``var``'s value in the last solution (its ``.value`` when the last solve went through cvxpy)."""
        if self._x is None:
            return var.value
        col, size, shape = self._columns[var.id]
        x = self._x[col : col + size]
        return x if len(shape) == 1 else x.reshape(shape, order="F")
