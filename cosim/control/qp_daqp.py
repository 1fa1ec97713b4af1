"""DAQP on a compiled QP's canonical data: dense, its one-variable rows as bounds, warm-started.

DAQP (Arnström, Bemporad and Axehill's dual active-set method; ``pip install
daqp``) solves ``min x'Hx/2 + f'x  s.t.  blower <= [x; A x] <= bupper`` on
dense data, the first n bounds on x itself. :class:`DAQPSolver` lays the
canonical form of :class:`cosim.control.qp.CompiledQP` (``A x <= b``, some
rows equalities) out that way: a row with one constant coefficient (the
slacks' ``S >= 0``) becomes a bound on its variable, the others the rows of
A; one :class:`Scatter` takes the parameter vector to all of it. One DAQP
workspace is kept per solver and updated in place, so each solve starts from
the previous one's active set.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse as sp

INF = 1e30  # DAQP's infinity (DAQP_INF)


@dataclasses.dataclass(frozen=True)
class Scatter:
    """An affine map of the parameter vector theta given entry by entry: out[tgt] += coef * theta[src].

    cvxpy's canonical data are such a map (each entry of q, A and b a sum of parameter entries times constants,
    the constant column of theta being 1); gathered and summed by ``np.bincount`` it costs a few microseconds,
    where scipy's sparse mat-vecs cost some ten each on data this small.
    """

    src: np.ndarray
    coef: np.ndarray
    tgt: np.ndarray
    size: int

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        return np.bincount(self.tgt, self.coef * theta[self.src], minlength=self.size)

    @classmethod
    def of(cls, parts, size: int, extra=()) -> Scatter:
        """The map of ``parts``, each (tensor, target, scale): the tensor's row r (an output as a row of theta's
        coefficients) goes to ``target[r]`` (-1: dropped) times ``scale[r]``; plus ``extra`` entries
        (src, coef, tgt)."""
        src, coef, tgt = [], [], []
        for tensor, target, scale in parts:
            t = tensor.tocoo()
            keep = target[t.row] >= 0
            src.append(t.col[keep])
            coef.append((t.data * scale[t.row])[keep])
            tgt.append(target[t.row][keep])
        for e in extra:
            src.append([e[0]])
            coef.append([e[1]])
            tgt.append([e[2]])
        ints = np.intp
        return cls(
            np.concatenate(src).astype(ints), np.concatenate(coef).astype(float), np.concatenate(tgt).astype(ints), size
        )


class DAQPSolver:
    """DAQP on the canonical data of a compiled QP, warm-started from its previous solve.

    Parameters
    ----------
    cm : cosim.control.qp.CanonicalMap
        The QP's canonical form ``min x'Px/2 + q'x  s.t.  A x + s = b`` (the first ``cm.zero_rows`` rows
        equalities, the others s >= 0) as maps of its parameter vector.
    H : ndarray
        P, dense and whole.
    """

    def __init__(self, cm, H: np.ndarray):
        import daqp

        self._daqp, self.H = daqp, H
        n, m, end, zero = cm.n, cm.rows, cm.A_nnz, cm.zero_rows
        A_map = sp.csr_array(cm.A_map)
        rows, cols = np.asarray(cm.A_indices), np.repeat(np.arange(n), np.diff(cm.A_indptr))  # of A's nonzeros
        entries = A_map[:end].tocoo()
        from_params = np.bincount(entries.row[entries.col != cm.const_col], minlength=end)
        value = -A_map[:end][:, [cm.const_col]].toarray().ravel()  # A's constant part, in Clarabel's sign
        # the bounds: rows past the equalities with one nonzero, constant; one upper and one lower per variable
        per_row = np.bincount(rows, minlength=m)
        bound, bounded = {}, set()  # row -> (variable, coefficient, upper); the (variable, upper) taken
        for e in range(end):
            i, j, a = int(rows[e]), int(cols[e]), float(value[e])
            if i >= zero and per_row[i] == 1 and from_params[e] == 0 and a != 0.0 and (j, a > 0) not in bounded:
                bound[i] = (j, a, a > 0)
                bounded.add((j, a > 0))
        general = np.array([i for i in range(m) if i not in bound], dtype=np.intp)
        g_of = np.full(m, -1, dtype=np.intp)
        g_of[general] = np.arange(len(general))
        mg = len(general)
        self.n, self.mg = n, mg
        oA, oU = n, n + mg * n
        oL = oU + n + mg
        self._cuts = (oA, oU, oL)
        # [q | A | bupper | blower]: q's rows; A's nonzeros of the general rows; b of a bound row over its
        # coefficient at its variable's bound, of a general row at its row's upper bound (an equality's at its
        # lower too); the rest of the bounds infinite
        b_rows = np.asarray(cm.b_rows)
        A_target = np.where(g_of[rows] >= 0, oA + g_of[rows] * n + cols, -1)
        b_target = np.array([(oU if bound[i][2] else oL) + bound[i][0] if i in bound else oU + n + g_of[i]
                             for i in b_rows], dtype=np.intp)  # fmt: skip
        b_scale = np.array([1.0 / bound[i][1] if i in bound else 1.0 for i in b_rows])
        eq_target = np.where(b_rows < zero, oL + n + g_of[b_rows], -1)
        extra = [(cm.const_col, INF, oU + j) for j in range(n) if (j, True) not in bounded]
        extra += [(cm.const_col, -INF, oL + j) for j in range(n) if (j, False) not in bounded]
        extra += [(cm.const_col, -INF, oL + n + g_of[i]) for i in general if i >= zero]
        parts = [
            (sp.csr_array(cm.q_map), np.arange(n), np.ones(n)),
            (A_map[:end], A_target, -np.ones(end)),  # Clarabel's A is cvxpy's negated
            (A_map[end:], b_target, b_scale),
            (A_map[end:], eq_target, np.ones(len(b_rows))),
        ]
        self._map = Scatter.of(parts, oL + n + mg, extra)
        self.sense = np.zeros(n + mg, dtype=np.intc)
        self.sense[n + g_of[np.arange(zero)]] = 5  # equalities: active and immutable
        # DAQP's proximal iterations only where P is singular (a zero cost weight); else the plain dual active set
        self.eps_prox = 0.0 if np.linalg.eigvalsh(H).min() > 1e-9 * max(1.0, abs(H).max()) else 1e-5
        self._model = None
        self.iterations = 0

    def fork(self) -> DAQPSolver:
        """A solver of its own (no warm start) over the same layout."""
        import copy

        twin = copy.copy(self)
        twin._model = None
        return twin

    def data(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(f, A, bupper, blower) of DAQP's form at the parameter vector ``theta``."""
        flat = self._map(theta)
        oA, oU, oL = self._cuts
        return flat[:oA], flat[oA:oU].reshape(self.mg, self.n), flat[oU:oL], flat[oL:]

    def solve(self, theta: np.ndarray) -> tuple[np.ndarray | None, str]:
        """The solution at ``theta`` and "" (or None and what failed), from the previous solve's active set."""
        f, A, bu, bl = self.data(theta)
        if self._model is None:
            self._model = self._daqp.Model()
            self._model.settings = {"eps_prox": self.eps_prox, "primal_tol": 1e-8}
            exitflag, _ = self._model.setup(self.H, f, A, bu, bl, self.sense)
        else:
            exitflag = self._model.update(f=f, A=A, bupper=bu, blower=bl)
        if exitflag < 0:
            self._model = None  # set up afresh next time
            return None, f"DAQP setup exit flag {exitflag}"
        x, _, exitflag, info = self._model.solve()
        self.iterations = int(info["iterations"])
        if exitflag < 1:
            self._model = None  # the next solve starts afresh, not from this one's active set
            return None, f"DAQP exit flag {exitflag}"
        return x, ""
