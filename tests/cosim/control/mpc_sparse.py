"""The sparse form of the paper's MPC (eq. 27): states as variables, the dynamics as constraints, stage by stage.

The readable reference of :class:`cosim.control.mpc.LTVMPC`'s condensed form, kept as a test oracle: a test
holds the two equal. :class:`SparseMPC` is the controller with this form of its problem.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from sprayer_cosim.cosim.control.mpc import LTVMPC


def build(ctl) -> None:
    """The readable form: states are variables, the dynamics are constraints, stage by stage."""
    c = ctl.config
    P, m = c.P, c.m
    nz = ctl.n_z
    Z = cp.Variable((nz, P + 1), name="Z")
    U = cp.Variable((2, m), name="u_tilde")
    S = cp.Variable((2, P), name="slack")  # >= 0 as a constraint (an attribute would rename it)
    hold = ctl.hold
    Uh = U @ hold  # (2, P): u~ held after m

    ctl.p_z0 = cp.Parameter(nz, name="z0")
    ctl.p_Ad = cp.Parameter((4, 4), name="A_D")
    ctl.p_Bd = cp.Parameter((4, 2), name="B_D")
    ctl.p_dD = cp.Parameter((4, P), name="d_D")
    ctl.p_uref = cp.Parameter((2, P), name="u_ref")
    ctl.p_vref = cp.Parameter((2, P), name="y_ref")  # (v_r, omega_r) at stages 1..P
    Cd = ctl._Cd
    cons = [Z[:, 0] == ctl.p_z0]
    cons.append(Z[0:4, 1:] == ctl.p_Ad @ Z[0:4, :P] + ctl.p_Bd @ Uh + ctl.p_dD)
    if ctl.mode == "tracking":
        ctl.p_dV = cp.Parameter((2, P), name="d_V")
        ctl.p_ak = cp.Parameter((2, P), name="A_K")  # -v_r sin(a_r) Ts, v_r cos(a_r) Ts
        ctl.p_bk = cp.Parameter((2, P), name="B_K")  # cos(a_r) Ts, sin(a_r) Ts
        cons.append(Z[4:6, 1:] == Cd @ Z[0:4, :P] + ctl.p_dV)
        cons += [
            Z[6, 1:] == Z[6, :P] + cp.multiply(ctl.p_bk[0], Z[4, :P]) + cp.multiply(ctl.p_ak[0], Z[8, :P]),
            Z[7, 1:] == Z[7, :P] + cp.multiply(ctl.p_bk[1], Z[4, :P]) + cp.multiply(ctl.p_ak[1], Z[8, :P]),
            Z[8, 1:] == Z[8, :P] + c.Ts * Z[5, :P],
        ]
        Y = Z[6:9, 1:]
        V = Z[4:6, 1:]
    else:
        V = Cd @ Z[0:4, 1:]
        Y = V
    w = np.sqrt(ctl.output_weights())
    # soft speed bounds on the predicted (v, omega) = ref + error
    vmax = np.array([[c.v_max], [c.omega_max]])
    cons += [S >= 0, V + ctl.p_vref <= vmax + S, V + ctl.p_vref >= -vmax - S]
    cons += [Uh + ctl.p_uref <= c.u_max, Uh + ctl.p_uref >= -c.u_max]
    sqrtL = np.sqrt(np.asarray(c.L))
    cost = (
        cp.sum_squares(np.diag(w) @ Y)
        + cp.sum_squares(np.diag(sqrtL) @ Uh)
        + c.slack_weight * (cp.sum_squares(S) + cp.sum(S))
    )
    ctl.problem = cp.Problem(cp.Minimize(cost), cons)
    assert ctl.problem.is_dcp(dpp=True), "MPC problem must be DPP so that solves never re-canonicalise"
    ctl._U, ctl._S = U, S


def set_values(ctl, st) -> None:
    ctl._values[ctl.p_z0] = st.z0
    ctl._values[ctl.p_dD] = st.dD
    ctl._values[ctl.p_uref] = st.u_ref
    ctl._values[ctl.p_vref] = st.v_ref
    if ctl.mode == "tracking":
        ctl._values[ctl.p_dV] = st.dV
        ctl._values[ctl.p_ak] = st.ak
        ctl._values[ctl.p_bk] = st.bk


class SparseMPC(LTVMPC):
    """:class:`LTVMPC` over the sparse form: eq. 27 as the paper writes it (no terminal cost, increments or
    corridor), one problem per controller."""

    name = "LTVMPC-sparse"

    def __init__(self, config, params, mode="tracking", fast_path=True):
        if config.beyond_paper:
            raise ValueError(
                "the sparse form is eq. 27 as the paper writes it; mpc.terminal, du_weight and du_max need "
                "the condensed form"
            )
        super().__init__(config, params, mode, fast_path)

    def _build(self) -> None:
        from sprayer_cosim.cosim.control.mpc.condensing import Condenser

        self.condenser = Condenser(self.config, self.mode, self._Cd)  # the stage data only (LTVMPC.stages)
        self.hold = self.condenser.hold
        build(self)

    def _set_model(self, dyn) -> None:
        super()._set_model(dyn)
        self._values[self.p_Ad] = dyn.Ad
        self._values[self.p_Bd] = dyn.Bd

    def _pose(self, stages, ref) -> None:
        set_values(self, stages)

    def _moves(self):
        return self._value(self._U)

    def _slack(self) -> float:
        return float(np.max(self._value(self._S)))

    def _new_solver(self):
        from sprayer_cosim.cosim.control.qp import CompiledQP

        return CompiledQP(self.problem)
