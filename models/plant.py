"""The plant: DC motors, chassis and kinematics (docs/design.md section 2).

State order (11 states), shared with the FMU::

    s = [i_L, i_R, omega_L, omega_R, x, y, alpha, m_h, SoC, v_c, omega_c]

The last three are beyond the paper: the battery's state of charge, and the
chassis' own speeds, which part from the wheels' when they slip (``mu > 0``).
Rolling without slip (``mu = 0``, the default) they follow the wheels'.

Inputs: duties ``u_L, u_R`` (saturated to [-1, 1]), disturbance force ``F_d``
[N] along the heading, yaw torque ``T_d`` [N m], spray valve ``spray`` in [0, 1].

The first four states with ``F_d = T_d = 0`` and fixed mass are the linear
model of the paper's eq. 9 (:func:`linear_model`), with the paper's typos
corrected as docs/design.md lists.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from sprayer_cosim.models.parameters import GRAVITY, V_COULOMB, V_SLIP, Parameters

if TYPE_CHECKING:
    import control

STATE_NAMES = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha", "m_h", "SoC", "v_c", "omega_c")
INPUT_NAMES = ("u_L", "u_R", "F_d", "T_d", "spray")
N_STATES = len(STATE_NAMES)


@dataclasses.dataclass(frozen=True)
class Coefficients:
    """The lumped coefficients of eqs. 25-26 at one total mass."""

    a_l: float
    a_r: float
    b_l: float
    b_r: float
    c_l: float
    c_r: float
    d_l: float
    d_r: float

    @property
    def S(self) -> float:
        return self.b_l * self.d_r + self.b_r * self.d_l


def coefficients(p: Parameters, m_h: float | None = None) -> Coefficients:
    """Coefficients a, b, c, d of eqs. 25-26 for herbicide mass ``m_h`` [kg] (default ``p.m_h0``)."""
    m_h = p.m_h0 if m_h is None else float(m_h)
    m = p.m_b + m_h
    rG2_D = p.r_G**2 / p.D
    return Coefficients(
        a_l=p.K_r + p.K_v * rG2_D * p.L_R,
        a_r=p.K_r + p.K_v * rG2_D * p.L_L,
        b_l=p.J_m + m * rG2_D * p.L_R,
        b_r=p.J_m + m * rG2_D * p.L_L,
        c_l=p.K_r * p.L_L + p.K_w * rG2_D,
        c_r=p.K_r * p.L_R + p.K_w * rG2_D,
        d_l=p.J_m * p.L_L + p.J_B * rG2_D,
        d_r=p.J_m * p.L_R + p.J_B * rG2_D,
    )


def linear_matrices(p: Parameters, m_h: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (4x4), B (4x2), C (2x4) of eq. 9, corrected; states [i_L, i_R, omega_L, omega_R]."""
    k = coefficients(p, m_h)
    S, Kb, La = k.S, p.K_b, p.L_a
    A = np.array(
        [
            [-(p.R_a + p.R_z) / La, -p.R_z / La, -Kb / La, 0.0],
            [-p.R_z / La, -(p.R_a + p.R_z) / La, 0.0, -Kb / La],
            [
                Kb * (k.d_r + k.b_r * p.L_L) / S,
                Kb * (k.d_r - k.b_r * p.L_R) / S,
                -(k.d_r * k.a_l + k.b_r * k.c_l) / S,
                -(k.d_r * k.a_r - k.b_r * k.c_r) / S,
            ],
            [
                Kb * (k.d_l - k.b_l * p.L_L) / S,
                Kb * (k.d_l + k.b_l * p.L_R) / S,
                -(k.d_l * k.a_l - k.b_l * k.c_l) / S,
                -(k.d_l * k.a_r + k.b_l * k.c_r) / S,
            ],
        ]
    )
    B = np.array([[p.U_0 / La, 0.0], [0.0, p.U_0 / La], [0.0, 0.0], [0.0, 0.0]])
    C = velocity_output_matrix(p)
    return A, B, C


def disturbance_matrix(p: Parameters, m_h: float | None = None) -> np.ndarray:
    """E (4x2): how [F_d, T_d] enter the 4-state model, x' = A x + B u + E [F_d, T_d]."""
    k = coefficients(p, m_h)
    g = p.r_G / k.S
    return np.array([[0.0, 0.0], [0.0, 0.0], [k.d_r * g, -k.b_r * g], [k.d_l * g, k.b_l * g]])


def velocity_output_matrix(p: Parameters) -> np.ndarray:
    """C (2x4): [v, omega_B] from the motor-shaft speeds (eqs. 7-8)."""
    g = p.r_G / p.D
    return np.array([[0.0, 0.0, g * p.L_R, g * p.L_L], [0.0, 0.0, -g, g]])


def linear_model(p: Parameters | None = None, m_h: float | None = None) -> control.StateSpace:
    """The 4-state dynamic model of eq. 9 as a continuous ``control.StateSpace``.

    Inputs ``[u_L, u_R]`` (duty), outputs ``[v, omega_B]`` [m/s, rad/s].
    """
    import control  # here, not at the top: validating a scenario need not load it (0.6 s)

    p = p or Parameters()
    A, B, C = linear_matrices(p, m_h)
    return control.ss(
        A,
        B,
        C,
        np.zeros((2, 2)),
        inputs=["u_L", "u_R"],
        outputs=["v", "omega"],
        states=list(STATE_NAMES[:4]),
        name="sprayer_dynamics",
    )


def rk4_amplification(z: np.ndarray) -> np.ndarray:
    """|R(z)| of the classical RK4 method on y' = lambda y, with z = h lambda (stable where <= 1)."""
    z = np.asarray(z, dtype=complex)
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


@dataclasses.dataclass(frozen=True)
class StepLimit:
    """The largest fixed RK4 step [s] that is stable on the plant, and the pole [1/s] that sets it."""

    h_max: float
    pole: complex


def rk4_step_limit(p: Parameters) -> StepLimit:
    """The largest ``h_int`` at which the FMU's fixed-step RK4 is stable on the linearised plant.

    The poles of eq. 9 (empty and full tank; the pose and tank states add
    poles at 0, on the boundary for any step) must all have ``|R(h lambda)| <= 1``;
    the fastest, near -(R_a + 2 R_z) / L_a = -200 1/s, sets the limit at about
    2.785 / 200 = 14 ms. Found by bisection to a relative 1e-9.
    """
    poles = np.concatenate([np.linalg.eigvals(linear_matrices(p, m_h)[0]) for m_h in (0.0, p.m_h0)])
    if p.mu > 0:  # slipping wheels: the traction's stiffness, greatest at rest (as the FMU's stability.c takes it)
        s0, u0, d = initial_state(p), np.zeros(5), 1e-6
        J = np.column_stack([(rhs(s0 + d * e, u0, p) - rhs(s0 - d * e, u0, p)) / (2 * d) for e in np.eye(len(s0))])
        poles = np.concatenate([poles, np.linalg.eigvals(J)])
    poles = poles[np.abs(poles) > 0]
    fastest = poles[np.argmax(np.abs(poles))]
    lo, hi = 0.0, 4.0 / float(np.max(np.abs(poles)))  # RK4's real stability interval ends at -2.785
    while hi - lo > 1e-9 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if np.all(rk4_amplification(mid * poles) <= 1.0) else (lo, mid)
    return StepLimit(lo, complex(fastest))


def wheel_speeds(p: Parameters, v: float, omega: float) -> tuple[float, float]:
    """Motor-shaft speeds (omega_L, omega_R) [rad/s] that give body speeds (v, omega) (inverse of eqs. 7-8)."""
    # L_R wL + L_L wR = v D / rG ;  wR - wL = omega D / rG
    a = v * p.D / p.r_G
    b = omega * p.D / p.r_G
    w_L = (a - p.L_L * b) / p.D
    return w_L, w_L + b


def steady_state(
    p: Parameters, v_r: float, omega_r: float, m_h: float | None = None, F_d: float = 0.0, T_d: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """The equilibrium (x_D,ref, u_D,ref) of eq. 9 that holds (v_r, omega_r), under constant F_d, T_d.

    Returns
    -------
    x_ref : ndarray, shape (4,)
        [i_L, i_R, omega_L, omega_R] in A and rad/s.
    u_ref : ndarray, shape (2,)
        Duties [u_L, u_R] (may exceed 1 if the speed is out of reach).
    """
    A, B, _ = linear_matrices(p, m_h)
    E = disturbance_matrix(p, m_h)
    w = np.array(wheel_speeds(p, v_r, omega_r))
    i = -np.linalg.solve(A[2:4, 0:2], A[2:4, 2:4] @ w + E[2:4] @ np.array([F_d, T_d]))
    x = np.concatenate([i, w])
    u = -np.linalg.solve(B[0:2, :], A[0:2, :] @ x)
    return x, u


#: A linear model is re-derived once the tank mass has moved this far [kg] since the last time (0.1 % of the
#: robot's 40 kg; at the default spray rate of 0.05 kg/s that is once a second). The MPC, the baseline, the
#: peers and the estimator all use it.
MASS_STEP = 0.05


def mass_moved(last: float | None, m_h: float) -> bool:
    """True when a model linearised at tank mass ``last`` (None: never) should be re-derived for ``m_h``."""
    return last is None or abs(m_h - last) >= MASS_STEP


@dataclasses.dataclass(frozen=True)
class SteadyStateMaps:
    """The equilibrium of eq. 9 is linear in (v_r, omega_r) and in (F_d, T_d): its four column pairs.

    ``x_of_ref @ [v, omega] + x_of_d @ [F_d, T_d]`` are the steady currents and
    shaft speeds, ``u_of_ref @ ... + u_of_d @ ...`` the duties that hold them.
    """

    x_of_ref: np.ndarray  # (4, 2)
    u_of_ref: np.ndarray  # (2, 2)
    x_of_d: np.ndarray  # (4, 2)
    u_of_d: np.ndarray  # (2, 2)


def steady_state_maps(p: Parameters, m_h: float | None = None) -> SteadyStateMaps:
    """:func:`steady_state` as linear maps, for tank mass ``m_h``: its equations solved once for the four unit
    inputs (v_r, omega_r, F_d, T_d), the model built once."""
    A, B, _ = linear_matrices(p, m_h)
    E = disturbance_matrix(p, m_h)
    # the columns: (v_r, omega_r) = (1, 0), (0, 1), then (F_d, T_d) = (1, 0), (0, 1) at rest
    w = np.zeros((2, 4))
    w[:, 0], w[:, 1] = wheel_speeds(p, 1.0, 0.0), wheel_speeds(p, 0.0, 1.0)
    d = np.zeros((2, 4))
    d[:, 2:] = np.eye(2)
    x = np.vstack([-np.linalg.solve(A[2:4, 0:2], A[2:4, 2:4] @ w + E[2:4] @ d), w])
    u = -np.linalg.solve(B[0:2, :], A[0:2, :] @ x)
    return SteadyStateMaps(x[:, :2], u[:, :2], x[:, 2:], u[:, 2:])


def body_velocity(p: Parameters, omega_L, omega_R):
    """(v, omega_B) from motor-shaft speeds, eqs. 7-8 (works on arrays)."""
    g = p.r_G / p.D
    return g * (p.L_R * omega_L + p.L_L * omega_R), g * (omega_R - omega_L)


def rhs(s: np.ndarray, u: np.ndarray, p: Parameters) -> np.ndarray:
    """Nonlinear right-hand side ds/dt of the 11-state plant.

    Parameters
    ----------
    s : ndarray, shape (11,)
        State, see :data:`STATE_NAMES`.
    u : ndarray, shape (5,)
        Inputs [u_L, u_R, F_d, T_d, spray]; duties and spray are saturated here.
    p : Parameters
    """
    i_L, i_R, w_L, w_R, _x, _y, alpha, m_h, soc, v_c, omega_c = s
    u_L = min(max(u[0], -1.0), 1.0)
    u_R = min(max(u[1], -1.0), 1.0)
    F_d, T_d = u[2], u[3]
    spray = min(max(u[4], 0.0), 1.0)
    mass = p.m_b + max(m_h, 0.0)
    i_sum = i_L + i_R
    i_bat = u_L * i_L + u_R * i_R
    U = supply_voltage(p, soc, i_bat)
    di_L = (U * u_L - p.R_a * i_L - p.R_z * i_sum - p.K_b * w_L) / p.L_a
    di_R = (U * u_R - p.R_a * i_R - p.R_z * i_sum - p.K_b * w_R) / p.L_a
    dsoc = -i_bat / (3600.0 * p.Q_bat) if p.Q_bat > 0.0 and soc > 0.0 else 0.0
    dm = -p.spray_rate * spray if m_h > 0.0 else 0.0
    if p.mu > 0.0:  # the wheels slip: the chassis has speeds of its own, driven by the traction forces
        F = F_d + ground_force(p, mass, v_c, alpha)
        F_L, F_R = traction(p, mass, w_L, w_R, v_c, omega_c)
        dw_L = (p.K_b * i_L - p.K_r * w_L - p.r_G * F_L) / p.J_m
        dw_R = (p.K_b * i_R - p.K_r * w_R - p.r_G * F_R) / p.J_m
        dv = (F_L + F_R - p.K_v * v_c + F) / mass
        domega = (p.L_R * F_R - p.L_L * F_L - p.K_w * omega_c + T_d) / p.J_B
        v, omega = v_c, omega_c
    else:  # rolling: the paper's eqs. 25-26, the chassis' speeds those of the wheels (eqs. 7-8)
        k = coefficients(p, max(m_h, 0.0))
        v, omega = body_velocity(p, w_L, w_R)
        F = F_d + ground_force(p, mass, v, alpha)
        r1 = p.K_b * i_sum - k.a_l * w_L - k.a_r * w_R + p.r_G * F
        r2 = p.K_b * (p.L_L * i_L - p.L_R * i_R) - k.c_l * w_L + k.c_r * w_R - p.r_G * T_d
        dw_L = (k.d_r * r1 + k.b_r * r2) / k.S
        dw_R = (k.d_l * r1 - k.b_l * r2) / k.S
        dv, domega = body_velocity(p, dw_L, dw_R)
    ground, turn = surface_to_plane(p, alpha)
    h = v * ground  # the horizontal speed, and the heading's rate in the plane, on a grade (1, 1 on flat ground)
    return np.array([di_L, di_R, dw_L, dw_R, h * np.cos(alpha), h * np.sin(alpha), omega * turn, dm, dsoc, dv, domega])


def surface_to_plane(p: Parameters, alpha: float) -> tuple[float, float]:
    """How the robot's motion on the grade appears in the horizontal (x, y, alpha) of the map: the factors on
    the surface speed v and on the yaw rate omega (about the surface's normal).

    On the plane z = grade_x x + grade_y y a horizontal step dl along the heading alpha climbs s dl
    (s = grade_x cos(alpha) + grade_y sin(alpha)), a surface path of dl sqrt(1 + s^2): the horizontal speed is
    v / sqrt(1 + s^2). A turn by d(theta) about the normal turns the horizontal heading by
    d(theta) (1 + s^2) / sqrt(1 + g^2), g^2 = grade_x^2 + grade_y^2 (the plane's metric I + g g^T, whose
    determinant is 1 + g^2, on the direction (cos alpha, sin alpha)). Both exactly 1 on flat ground.
    """
    s = p.grade_x * math.cos(alpha) + p.grade_y * math.sin(alpha)
    return 1.0 / math.sqrt(1.0 + s * s), (1.0 + s * s) / math.sqrt(1.0 + p.grade_x**2 + p.grade_y**2)


def open_circuit_voltage(p: Parameters, soc: float) -> float:
    """The battery's open-circuit voltage at state of charge ``soc`` [V] (assumed curve, ``ocv_drop`` deep).

    U_oc = U_0 (1 - ocv_drop ((1 - SoC) + (1 - SoC)^8) / 2): nearly linear
    over most of the charge, with the knee of a real pack near empty; U_0 when
    full. At SoC = 0 the pack's protection cuts the supply (0 V).
    """
    if soc <= 0.0:
        return 0.0
    d = 1.0 - min(soc, 1.0)
    return p.U_0 * (1.0 - p.ocv_drop * 0.5 * (d + d**8))


def supply_voltage(p: Parameters, soc: float, i_bat: float) -> float:
    """The voltage at the battery's terminals [V]: the open-circuit voltage less R_bat times the current drawn."""
    return open_circuit_voltage(p, soc) - p.R_bat * i_bat


def traction(p: Parameters, mass: float, w_L: float, w_R: float, v_c: float, omega_c: float) -> tuple[float, float]:
    """The ground's traction force on each wheel [N], forward, from its longitudinal slip (``mu > 0``).

    Each wheel's contact point moves at v_c - L_L omega_c (left) and
    v_c + L_R omega_c (right); its rim at r_G omega_j. The slip
    s = (r_G omega_j - v_j) / max(|r_G omega_j|, |v_j|, V_SLIP) and the
    traction F = mu N_j sign(s) (1 - exp(-|s| / s_0)), Janosi and Hanamoto's
    curve, with the weight shared by the wheels as they stand (N_L = N L_R /
    D, N_R = N L_L / D; assumed: no load transfer).
    """
    normal = mass * GRAVITY / math.sqrt(1.0 + p.grade_x**2 + p.grade_y**2)
    out = []
    for w, v_j, share in ((w_L, v_c - p.L_L * omega_c, p.L_R), (w_R, v_c + p.L_R * omega_c, p.L_L)):
        s = slip(p, w, v_j)
        out.append(math.copysign(p.mu * normal * share / p.D * (1.0 - math.exp(-abs(s) / p.s_0)), s))
    return out[0], out[1]


def slip(p: Parameters, w: float, v_j: float) -> float:
    """A wheel's longitudinal slip: (rim speed - ground speed) / max(|rim|, |ground|, V_SLIP)."""
    rim = p.r_G * w
    return (rim - v_j) / max(abs(rim), abs(v_j), V_SLIP)


def steady_slip(p: Parameters, force: float, normal: float) -> float:
    """The slip at which a wheel carrying ``normal`` [N] transmits ``force`` [N] (the traction curve inverted)."""
    return math.copysign(p.s_0 * math.log(1.0 - abs(force) / (p.mu * normal)), force)


def ground_force(p: Parameters, mass: float, v: float, alpha: float) -> float:
    """The ground's force along the heading [N]: the slope's share of the weight, and Coulomb rolling resistance.

    On the plane z = grade_x x + grade_y y the heading alpha climbs at
    s = grade_x cos(alpha) + grade_y sin(alpha), so gravity pulls back with
    m g s / sqrt(1 + s^2); the ground carries m g / sqrt(1 + grade_x^2 +
    grade_y^2), and rolling resistance C_rr times that opposes the motion,
    smoothly through v = 0 (tanh(v / V_COULOMB)). All 0 at the defaults: the
    paper's plant. (The model has no lateral dynamics: the slope across the
    heading only loads the wheels, which it does not model.)
    """
    s = p.grade_x * math.cos(alpha) + p.grade_y * math.sin(alpha)
    normal = mass * GRAVITY / math.sqrt(1.0 + p.grade_x**2 + p.grade_y**2)
    return -mass * GRAVITY * s / math.sqrt(1.0 + s * s) - p.C_rr * normal * math.tanh(v / V_COULOMB)


def initial_state(p: Parameters, x0: float = 0.0, y0: float = 0.0, alpha0: float = 0.0) -> np.ndarray:
    """The FMU's start state: at rest at pose (x0, y0, alpha0), tank at ``m_h0``, charge at ``SoC0``."""
    return np.array([0.0, 0.0, 0.0, 0.0, x0, y0, alpha0, p.m_h0, p.SoC0, 0.0, 0.0])


def simulate(
    p: Parameters,
    s0: np.ndarray,
    t_span: tuple[float, float],
    inputs: Callable[[float], np.ndarray] | np.ndarray,
    t_eval: np.ndarray | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
):
    """Integrate the nonlinear plant with ``solve_ivp`` (the FMU's oracle).

    ``inputs`` is a constant vector of 5 inputs or a function of time returning one.
    Returns the ``solve_ivp`` result (``.t``, ``.y`` with shape (11, n)).
    """
    from scipy.integrate import solve_ivp

    if callable(inputs):
        fun = lambda t, s: rhs(s, inputs(t), p)  # noqa: E731
    else:
        u = np.asarray(inputs, dtype=float)
        fun = lambda t, s: rhs(s, u, p)  # noqa: E731
    return solve_ivp(fun, t_span, np.asarray(s0, float), method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)


def launch_current(p: Parameters) -> float:
    """Each motor's current at a launch from rest at full voltage [A]: both shafts still, no back-EMF.

    Both armatures share the source resistance R_z, so U_0 = (R_a + 2 R_z) i.
    """
    return p.U_0 / (p.R_a + 2.0 * p.R_z)


def best_acceleration(p: Parameters, mass: float, current: float | None = None) -> float:
    """The largest launch acceleration of a ``mass`` [kg] on two such motors, over every gear and wheel [m/s^2].

    With an effective radius r = r_w / P_G, two motors of torque K_b i give a
    force 2 K_b i / r, and each rotor's inertia J_m weighs J_m / r^2 at the
    chassis: a(r) = 2 K_b i r / (m r^2 + 2 J_m). Its maximum, at
    r = sqrt(2 J_m / m), is K_b i / sqrt(2 J_m m): no choice of gear or wheel
    does better (chassis friction and the wheels' own inertia only lower it).
    """
    i = launch_current(p) if current is None else current
    return p.K_b * i / (2.0 * p.J_m * mass) ** 0.5


def heaviest_for_rise(p: Parameters, rise_time: float, change: float = 1.0, current: float | None = None) -> float:
    """The heaviest robot [kg] whose speed can rise 10-90 % of ``change`` [m/s] in ``rise_time`` [s], any gear.

    The rise needs a mean acceleration of 0.8 ``change`` / ``rise_time``, and
    no gear gives more than :func:`best_acceleration`: m <= (K_b i t_r / (0.8 dv))^2 / (2 J_m).
    """
    i = launch_current(p) if current is None else current
    return (p.K_b * i * rise_time / (0.8 * change)) ** 2 / (2.0 * p.J_m)
