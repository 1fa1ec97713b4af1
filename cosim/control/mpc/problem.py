"""The condensed QP of eq. 27 as one cvxpy problem, built once per structure and process.

The problem is DPP: its parameters (:class:`CondensedProblem`) carry
everything that changes from solve to solve (the weights, the model, the
reference), and its structure (:func:`structure_key`) everything written into
it as constants. :mod:`cosim.control.codegen` derives the C controller's QP
from this same definition.
"""

from __future__ import annotations

import dataclasses
import threading

import cvxpy as cp
import numpy as np

from sprayer_cosim.cosim.config.settings import Mode
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.qp import CompiledQP

OK_STATUSES = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


def structure_key(config: MPCConfig, mode: Mode) -> tuple:
    """What the condensed cvxpy problem is made of: two configs with one key share one compiled problem.

    The horizons and mode size it; the speed, duty and increment bounds, the
    bound kind and the slack weight are written into it as constants. The
    weights W, L and du_weight, Ts, the terminal weight, the plant parameters
    and the reference are parameter values, set before every solve.
    """
    c = config
    corridor = (c.corridor, c.corridor_weight) if mode == "tracking" and c.corridor > 0 else None
    return (mode, c.P, c.m, c.v_max, c.omega_max, c.u_max, c.slack_weight, c.du_max, c.du_bound, corridor, c.i_max)


@dataclasses.dataclass
class CondensedProblem:
    """One condensed problem: its variables, its parameters, the cvxpy problem and, once solved, its compiled form.

    The parameters, in the names the C controller's generated map uses
    (:data:`cosim.control.codegen.PARAMETERS`): ``q_w`` the linear cost,
    ``R_inv`` the moves' map of w, ``G_w`` and ``h_v`` the speeds, ``u_lo`` and
    ``u_hi`` the duty bounds; with ``mpc.du_max`` the increments (``D_w``,
    ``delta0``), with ``mpc.corridor`` the lateral errors (``G_n``, ``h_n``), with
    ``mpc.i_max`` the currents (``G_i``, ``h_i``).
    """

    problem: cp.Problem
    w: cp.Variable
    S: cp.Variable
    q_w: cp.Parameter
    R_inv: cp.Parameter
    G_w: cp.Parameter
    h_v: cp.Parameter
    u_lo: cp.Parameter
    u_hi: cp.Parameter
    D_w: cp.Parameter | None = None
    delta0: cp.Parameter | None = None
    G_n: cp.Parameter | None = None
    h_n: cp.Parameter | None = None
    G_i: cp.Parameter | None = None
    h_i: cp.Parameter | None = None
    compiled: CompiledQP | None = None

    def parameters(self) -> list[cp.Parameter]:
        """The problem's parameters (those of its options included)."""
        return [v for f in dataclasses.fields(self) if isinstance(v := getattr(self, f.name), cp.Parameter)]

    def solver(self) -> CompiledQP:
        """A Clarabel solver of its own over the problem's compiled form (compiled once, on the first call)."""
        if self.compiled is None:
            self.compiled = CompiledQP(self.problem)
        return self.compiled.fork()


def condensed_problem(c: MPCConfig, mode: Mode = "tracking") -> CondensedProblem:
    """Eq. 27 over the whitened moves w = R u (R' R the Hessian of the moves), so the Hessian is constant.

    The moves u = R^-1 w. In w the tracking cost ||R u||^2 + q'u is
    ||w||^2 + (R^-T q)'w: cvxpy then needs no auxiliary variable for the
    quadratic term (it would add one per move and as many equality rows),
    and the Hessian is the identity. The duty bounds |u~(i) + u_ref(i)| <=
    u_max of the stages that hold the last move are one bound on that move,
    the tightest (``u_lo``, ``u_hi``): the same feasible set in fewer rows.
    """
    P, m = c.P, c.m
    w = cp.Variable(2 * m, name="w")  # R u~, u~ = [u~(0); u~(1); ...], each (u_L, u_R)
    S = cp.Variable(2 * P, name="slack")  # per stage (v, omega), >= 0 by a constraint
    q_w = cp.Parameter(2 * m, name="q_w")
    R_inv = cp.Parameter((2 * m, 2 * m), name="R_inv")
    G_w = cp.Parameter((2 * P, 2 * m), name="G_w")  # G_v R^-1
    h_v = cp.Parameter(2 * P, name="h_v")  # V at u = 0, plus the reference speeds
    u_lo = cp.Parameter(2 * m, name="u_lo")
    u_hi = cp.Parameter(2 * m, name="u_hi")
    V = G_w @ w + h_v
    u = R_inv @ w
    vmax = np.tile([c.v_max, c.omega_max], P)
    cons = [S >= 0, V <= vmax + S, V >= -vmax - S, u <= u_hi, u >= u_lo]
    cost = cp.sum_squares(w) + q_w @ w + c.slack_weight * (cp.sum_squares(S) + cp.sum(S))
    extra: dict[str, cp.Parameter] = {}
    # duty increments: delta = D u + delta0 (delta0: the increments of u_ref, the first from the last duty)
    if c.du_max > 0:
        extra["D_w"] = cp.Parameter((2 * P, 2 * m), name="D_w")  # D R^-1
        extra["delta0"] = cp.Parameter(2 * P, name="delta0")
        dU = extra["D_w"] @ w + extra["delta0"]
        if c.du_bound == "soft":
            S_du = cp.Variable(2 * P, name="slack_du")
            cons += [S_du >= 0, dU <= c.du_max + S_du, dU >= -c.du_max - S_du]
            cost = cost + c.slack_weight * (cp.sum_squares(S_du) + cp.sum(S_du))
        else:
            cons += [dU <= c.du_max, dU >= -c.du_max]
    if c.corridor > 0 and mode == "tracking":  # |lateral error(i)| <= corridor + slack, i = 1..P
        extra["G_n"] = cp.Parameter((P, 2 * m), name="G_n")  # the lateral errors' map of w
        extra["h_n"] = cp.Parameter(P, name="h_n")
        S_n = cp.Variable(P, name="slack_lateral")
        lateral = extra["G_n"] @ w + extra["h_n"]
        cons += [S_n >= 0, lateral <= c.corridor + S_n, lateral >= -c.corridor - S_n]
        cost = cost + c.corridor_weight * (cp.sum_squares(S_n) + cp.sum(S_n))
    if c.i_max > 0:  # |i_L(i)|, |i_R(i)| <= i_max + slack, i = 1..P: the motor currents, states of the model
        extra["G_i"] = cp.Parameter((2 * P, 2 * m), name="G_i")  # the currents' map of w
        extra["h_i"] = cp.Parameter(2 * P, name="h_i")  # the currents at w = 0
        S_i = cp.Variable(2 * P, name="slack_i")
        current = extra["G_i"] @ w + extra["h_i"]
        cons += [S_i >= 0, current <= c.i_max + S_i, current >= -c.i_max - S_i]
        cost = cost + c.slack_weight * (cp.sum_squares(S_i) + cp.sum(S_i))
    problem = cp.Problem(cp.Minimize(cost), cons)
    assert problem.is_dcp(dpp=True), "MPC problem must be DPP so that solves never re-canonicalise"
    return CondensedProblem(problem, w, S, q_w, R_inv, G_w, h_v, u_lo, u_hi, **extra)


_CACHE = threading.local()  # per thread: a compiled problem's parameter values are set, then solved


def shared_problem(c: MPCConfig, mode: Mode) -> CondensedProblem:
    """The thread's one :class:`CondensedProblem` of ``c``'s structure (:func:`structure_key`), built on first use.

    A process so reuses one compiled problem for every controller of the same
    structure (a sweep's runs) instead of canonicalising it again (about 26 ms).
    """
    if not hasattr(_CACHE, "problems"):
        _CACHE.problems = {}
    key = structure_key(c, mode)
    if key not in _CACHE.problems:
        _CACHE.problems[key] = condensed_problem(c, mode)
    return _CACHE.problems[key]


def error_size(mode: Mode) -> int:
    """n_z, the error state's size: x_D, v, omega and the pose errors in tracking mode (9), x_D alone (4) else."""
    return 9 if mode == "tracking" else 4


def output_weights(config: MPCConfig, mode: Mode) -> np.ndarray:
    """The diagonal of W for the weighted outputs: (e_x, e_y, e_alpha) in tracking mode, (e_v, e_omega) else."""
    W = config.W  # validated: 3 weights in tracking mode; 2 or 3 (the first two used) in velocity mode
    return np.asarray(W[:3] if mode == "tracking" else W[:2], float)


def clear_cache() -> None:
    """Forget this thread's built problems (the next controller builds and compiles its problem anew)."""
    _CACHE.__dict__.pop("problems", None)
