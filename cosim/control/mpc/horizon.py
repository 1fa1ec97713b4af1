"""The prediction model over the horizon, per tank mass: the moves' sensitivities, and the step's affine part.

:class:`Horizon` holds what depends on the model alone (the powers of A_D,
the predictions' sensitivities to the moves) and the step's data that are
affine in its inputs s = (the reference speeds over the horizon, the measured
state, the disturbance, 1): the steady states, the drifts, the dynamic
block's errors, the velocity and heading errors at u = 0, the duty bounds.
:meth:`Horizon.outputs` writes those stage by stage, for a batch of inputs;
evaluated once per model on the unit vectors it gives one matrix, so that a
step takes one matrix-vector product for all of them (:class:`Stages`).
"""

from __future__ import annotations

import math

import numpy as np

from sprayer_cosim.cosim.config.settings import Mode
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc.problem import error_size, output_weights
from sprayer_cosim.models.error_model import DiscreteDynamics
from sprayer_cosim.models.plant import SteadyStateMaps

#: the outputs every step uses (:meth:`Horizon.outputs`); the others are computed when asked for
STEP_OUTPUTS = ("z0", "u_ref", "hi", "lo", "h_v", "g", "k", "fa", "zP", "h_i")


class Horizon:
    """The model of one controller over its horizon, at one tank mass.

    Parameters
    ----------
    config : MPCConfig
    mode : {"tracking", "velocity"}
    Cd : ndarray
        The velocity output matrix of the dynamic block (C_D).
    dyn : DiscreteDynamics
        The dynamic block at this mass.
    ss : SteadyStateMaps
        The equilibrium's maps at the same mass (the steady states of the reference and the disturbance).
    Hflat : ndarray
        (2P, 2m): the stages' moves from the m moves, u~(i) = u~(min(i, m - 1)).
    """

    def __init__(self, config: MPCConfig, mode: Mode, Cd, dyn: DiscreteDynamics, ss: SteadyStateMaps, Hflat):
        self.config, self.mode, self.Cd, self.ss = config, mode, Cd, ss
        c = config
        P = c.P
        self.n_z = error_size(mode)
        Ad, Bd = dyn.Ad, dyn.Bd
        self._drift_of_ref = Ad @ ss.x_of_ref + Bd @ ss.u_of_ref  # x_ref(i+1) is subtracted per stage
        self._drift_of_d = Ad @ ss.x_of_d + Bd @ ss.u_of_d + dyn.Ed - ss.x_of_d
        Apow = np.empty((P + 1, 4, 4))
        Apow[0] = np.eye(4)
        for i in range(P):
            Apow[i + 1] = Ad @ Apow[i]
        # x_D(i) = A^i x0 + sum_{j<i} A^(i-1-j) (B u~(j) + d_D(j))
        lag = np.arange(P + 1)[:, None] - 1 - np.arange(P)[None, :]  # i - 1 - j
        T = np.where((lag >= 0)[:, :, None, None], Apow[np.maximum(lag, 0)], 0.0)
        Mstage = np.einsum("ijab,bc->ijac", T, Bd)  # (P+1, P, 4, 2): d x_D(i) / d u~(j)
        self._Apow_flat = Apow.reshape(4 * (P + 1), 4)
        self._T_flat = T.transpose(0, 2, 1, 3).reshape(4 * (P + 1), 4 * P)  # acting on d_D stacked by stage
        #: (P + 1, 4, 2m): d x_D(i) / d u, per move (not per stage)
        self.Mx = Mstage.transpose(0, 2, 1, 3).reshape(P + 1, 4, 2 * P) @ Hflat
        self.Gi = self.Mx[1:, 0:2].reshape(2 * P, -1)  # the currents at stages 1..P (for mpc.i_max)
        Vx = np.einsum("ab,ibk->iak", Cd, self.Mx)  # (P+1, 2, 2m): C_D x_D(i)
        Vs = np.zeros_like(Vx)
        Vs[1:] = Vx[:P]
        self.Vs = Vs  # the velocity of stage i in eq. 21's lagged model: the stage before's
        #: the velocity each step's pose update uses (eq. 21: the step before's)
        self.Vuse = {"lagged": Vs[:P], "current": Vx[:P], "trapezoid": 0.5 * (Vx[:P] + Vx[1:])}[c.velocity_model]
        self.As = np.zeros((P + 1, Vx.shape[2]))  # heading error per move: Ts sum_{k<i} of the omega used
        self.As[1:] = c.Ts * np.cumsum(self.Vuse[:, 1], axis=0)
        #: the speeds the bounds see at stages 1..P, per move (the outputs themselves in velocity mode)
        lagged = mode == "tracking" and c.velocity_model == "lagged"
        self.Gv = (Vs[1:] if lagged else Vx[1:]).reshape(2 * P, -1)
        n_s = 2 * (P + 1) + self.n_z + 3
        names = [k for k in STEP_OUTPUTS if k != "h_i" or c.i_max > 0]
        self.layout, self.L, self.layout_more, self.L_more = _linear_map(self.outputs, n_s, names)

    def outputs(self, S: np.ndarray) -> dict[str, np.ndarray]:
        """Everything of a solve that is affine in its inputs, written stage by stage, for a batch of inputs.

        ``S`` (n_s, B) stacks per column the reference speeds (v_r(0..P), omega_r(0..P)), the measured state
        now (x_D; in tracking mode also v, omega and the pose errors e_x, e_y, e_alpha), the disturbance
        (F_d, T_d), and 1. Returns arrays whose last axis is the batch:

        - ``z0`` (n_z) the error state now: x_D - x_ref(0) (and v - v_r(0), omega - omega_r(0), the pose errors);
        - ``u_ref`` (P, 2) the steady-state duties, ``hi`` and ``lo`` (P, 2) the bounds of the moves at each
          stage, u_max - u_ref and -u_max - u_ref; ``v_ref`` and ``i_ref`` (2, P) the reference speeds and the
          steady currents at stages 1..P, ``dD`` (4, P) and ``dV`` (2, P) the drifts of the moving steady state;
        - ``xa`` (P + 1, 4) the dynamic block's error x_D(i) - x_ref(i) at u = 0, ``vb`` (P, 2) the velocity
          errors the speed bounds see at stages 1..P (at u = 0), ``h_v`` = vb + v_ref stage-major, ``h_i``
          (P, 2) the currents at stages 1..P at u = 0;
        - velocity mode: ``g`` (2m), the linear cost F'f of the speeds' rows;
        - tracking mode: ``k`` (2P + 2) the velocity error each pose update uses, the heading errors at stages
          0..P-1, and e(0)'s (x, y) (see :meth:`Condenser.positions`), ``ha`` (P) the heading errors at
          stages 1..P and ``fa`` those weighted, the heading rows' f;
        - ``zP`` the error state at stage P at u = 0 but its positions (for the terminal cost).
        """
        c = self.config
        P, Ts = c.P, c.Ts
        ss = self.ss
        B = S.shape[1]
        r = S[: 2 * (P + 1)].reshape(2, P + 1, B)
        y = S[2 * (P + 1) : 2 * (P + 1) + self.n_z]
        d = S[2 * (P + 1) + self.n_z : -1]
        one = S[-1]
        x_ref = ss.x_of_ref @ r.transpose(1, 0, 2) + ss.x_of_d @ d  # (P+1, 4, B)
        u_ref = ss.u_of_ref @ r.transpose(1, 0, 2) + ss.u_of_d @ d  # (P+1, 2, B)
        z0 = y.copy()
        z0[0:4] -= x_ref[0]
        if self.mode == "tracking":
            z0[4:6] -= r[:, 0]
        # the drift of the moving steady state, A_D x_ref(i) + B_D u_ref(i) + E_D d - x_ref(i+1)
        rs = r.transpose(1, 0, 2)  # (P+1, 2, B): stage-major
        dD = self._drift_of_ref @ rs[:P] - x_ref[1:] + self._drift_of_d @ d  # (P, 4, B)
        # x_D(i) - x_ref(i) = A^i z(0) + sum_{j<i} A^(i-1-j) d_D(j), stages 0..P
        xa = (self._Apow_flat @ z0[0:4] + self._T_flat @ dD.reshape(4 * P, B)).reshape(P + 1, 4, B)
        v_ref = r[:, 1:]
        u_stages = u_ref[:P]
        out = {"z0": z0, "u_ref": u_stages, "hi": c.u_max * one - u_stages, "lo": -c.u_max * one - u_stages}
        out.update(v_ref=v_ref, i_ref=x_ref[1:, 0:2].transpose(1, 0, 2), dD=dD.transpose(1, 0, 2))
        out.update(dV=r[:, :P] - r[:, 1:], xa=xa)
        out["h_i"] = x_ref[1:, 0:2] + xa[1:, 0:2]  # the currents at stages 1..P, at u = 0
        if self.mode == "velocity":
            vb = self.Cd @ xa[1:]  # (P, 2): C_D (x_D - x_ref) at stages 1..P
            W = np.tile(output_weights(c, self.mode), P)  # the speeds' weights, stage by stage
            out["g"] = self.Gv.T @ (W[:, None] * vb.reshape(2 * P, B))
            out["zP"] = xa[P]
        else:
            # velocity errors at stages 0..P: vel(0) = measured, vel(i) = C_D x_D(i-1) + d_V(i-1) (eq. 21)
            if c.velocity_model == "lagged":
                va = np.empty((P + 1, 2, B))
                va[0] = z0[4:6]
                va[1:] = self.Cd @ xa[:P] + (rs[:P] - rs[1:])
                vuse = va[:P]
            else:  # the velocity at the stage itself: C_D (x_D - x_D,ref) (the steady state holds the reference's)
                va = self.Cd @ xa
                vuse = va[:P] if c.velocity_model == "current" else 0.5 * (va[:P] + va[1:])
            vb = va[1:]
            # heading error: alpha(i) = alpha(0) + Ts sum_{k<i} vel_omega(k)
            aa = np.empty((P + 1, B))
            aa[0] = z0[8]
            aa[1:] = z0[8] + Ts * np.cumsum(vuse[:, 1], axis=0)
            out["k"] = np.concatenate([vuse[:, 0], aa[:P], z0[6:8]])
            out["ha"] = aa[1:]
            out["fa"] = np.sqrt(output_weights(c, self.mode)[2]) * aa[1:]
            zP = np.zeros((9, B))
            zP[0:4], zP[4:6], zP[8] = xa[P], va[P], aa[P]
            out["zP"] = zP
        out["vb"] = vb
        out["h_v"] = vb + v_ref.transpose(1, 0, 2)
        return out

    def stages(self, v_r, omega_r, alpha, y, d: tuple[float, float]) -> Stages:
        """The step's :class:`Stages`: reference speeds ``v_r``, ``omega_r`` and headings ``alpha`` at stages
        0..P, the measured state ``y`` (see :meth:`outputs`), the disturbance ``d`` (F_d, T_d)."""
        P = self.config.P
        s = np.empty(self.L.shape[1])
        s[: P + 1] = v_r
        s[P + 1 : 2 * P + 2] = omega_r
        s[2 * P + 2 :] = (*y, *d, 1.0)
        coef = None
        if self.mode == "tracking":  # the pose block's rotations per stage (Ts is in Condenser._tril2)
            a = np.asarray(alpha, float)[:P]
            coef = np.empty((2, 2 * P + 2))  # [cos | -v sin | 1] and [sin | v cos | 1]
            c = np.cos(a, out=coef[0, :P])
            sn = np.sin(a, out=coef[1, :P])
            np.multiply(sn, -s[:P], out=coef[0, P : 2 * P])
            np.multiply(c, s[:P], out=coef[1, P : 2 * P])
            coef[:, 2 * P :] = 1.0
        return Stages(self, s, self.L.dot(s), coef)

    def measured(self, z0: np.ndarray, v_r0: float, omega_r0: float, d: tuple[float, float]) -> np.ndarray:
        """The measured state of :meth:`stages` whose error state is ``z0`` (the reference now at v_r0, omega_r0)."""
        ss = self.ss
        y = np.array(z0, float)
        y[0:4] += ss.x_of_ref @ (v_r0, omega_r0) + ss.x_of_d @ d
        if self.mode == "tracking":
            y[4:6] += (v_r0, omega_r0)
        return y


class Stages:
    """The per-stage data of one solve (i = 0..P-1), shared by both formulations.

    Built by :meth:`Horizon.stages` from the step's inputs ``s``: the affine outputs (:meth:`Horizon.outputs`;
    those every step uses are views of one vector, the others computed when asked for) and the reference's
    rotations per stage.
    """

    def __init__(self, horizon: Horizon, s: np.ndarray, lin: np.ndarray, coef: np.ndarray | None):
        self._horizon, self._s, self._lin = horizon, s, lin
        self._more: np.ndarray | None = None
        self.coef = coef  # (2, 2P + 2): [bk | ak | 1 1] / Ts (tracking mode), see Condenser.positions

    def out(self, name: str) -> np.ndarray:
        """One affine output (:meth:`Horizon.outputs`)."""
        h = self._horizon
        if name in h.layout:
            sl, shape = h.layout[name]
            return self._lin[sl].reshape(shape)
        if self._more is None:
            self._more = h.L_more.dot(self._s)
        sl, shape = h.layout_more[name]
        return self._more[sl].reshape(shape)

    @property
    def z0(self) -> np.ndarray:
        """(n_z,) error state now."""
        return self.out("z0")

    @property
    def dD(self) -> np.ndarray:
        """(4, P) drift of the moving steady state."""
        return self.out("dD")

    @property
    def dV(self) -> np.ndarray:
        """(2, P) drift of the velocity reference."""
        return self.out("dV")

    @property
    def bk(self) -> np.ndarray:
        """(2, P) pose block: cos(a_r) Ts, sin(a_r) Ts."""
        c = self._horizon.config
        return self.coef[:, : c.P] * c.Ts

    @property
    def ak(self) -> np.ndarray:
        """(2, P) pose block: -v_r sin(a_r) Ts, v_r cos(a_r) Ts."""
        c = self._horizon.config
        return self.coef[:, c.P : 2 * c.P] * c.Ts

    @property
    def u_ref(self) -> np.ndarray:
        """(2, P) steady-state duties."""
        return self.out("u_ref").T

    @property
    def v_ref(self) -> np.ndarray:
        """(2, P) (v_r, omega_r) at stages 1..P."""
        return self.out("v_ref")

    @property
    def i_ref(self) -> np.ndarray:
        """(2, P) the steady-state currents at stages 1..P (for mpc.i_max)."""
        return self.out("i_ref")


def _linear_map(outputs, n_in: int, names) -> tuple[dict, np.ndarray, dict, np.ndarray]:
    """The matrix of the linear function ``outputs`` (a batch of inputs (n_in, B) -> named arrays (..., B)),
    evaluated on the unit vectors, split in two: the outputs in ``names``, then the others. Each part as
    ({name: (its rows, its shape)}, its matrix)."""
    named = outputs(np.eye(n_in))
    parts = []
    for keep in (True, False):
        layout, blocks, row = {}, [], 0
        for name, value in named.items():
            if (name in names) != keep:
                continue
            shape = value.shape[:-1]
            size = math.prod(shape)
            layout[name] = (slice(row, row + size), shape)
            blocks.append(value.reshape(size, n_in))
            row += size
        parts += [layout, np.ascontiguousarray(np.vstack(blocks))]
    return tuple(parts)
