"""The ground beyond the paper: a slope and Coulomb rolling resistance, in the Python oracle and the C FMU alike.

Each against a closed form: a steady slope's force balance (the duties that hold a speed up a grade, from the
linear model's equilibrium under a constant force), steady Coulomb resistance (the same with C_rr m g), a robot
held still on a slope by no duty rolling back at the speed the balance gives, and the paper's plant unchanged
at the defaults (0), in FMI 2.0 and 3.0.
"""

import math

import numpy as np
import pytest

from sprayer_cosim.cosim.sim.plant_fmu import OUTPUT_NAMES, FMUPlant
from sprayer_cosim.models.parameters import GRAVITY, Parameters
from sprayer_cosim.models.plant import ground_force, initial_state, rhs, simulate, steady_state


def run_fmu(p: Parameters, u, seconds: float, fmi: int, alpha0: float = 0.0) -> np.ndarray:
    """The FMU's outputs every 0.1 s for ``seconds``, from rest, at constant inputs ``u``."""
    with FMUPlant(fmi_version=fmi) as fmu:
        fmu.initialize({**p.as_dict(), "x0": 0.0, "y0": 0.0, "alpha0": alpha0, "h_int": 1e-3})
        fmu.set_inputs(list(u))
        out = []
        for k in range(int(round(seconds / 0.1))):
            fmu.do_step(0.1 * k, 0.1)
            out.append(fmu.outputs())
    return np.array(out)


def col(out: np.ndarray, name: str) -> np.ndarray:
    return out[:, OUTPUT_NAMES.index(name)]


def test_the_ground_force_is_its_closed_form():
    p = Parameters().replace(grade_x=0.1, grade_y=-0.05, C_rr=0.08, m_h0=0.0)
    m = p.m_b
    s = 0.1 * math.cos(0.4) - 0.05 * math.sin(0.4)
    want = -m * GRAVITY * s / math.sqrt(1 + s * s) - 0.08 * m * GRAVITY / math.sqrt(1 + 0.1**2 + 0.05**2)
    assert ground_force(p, m, 5.0, 0.4) == pytest.approx(want, rel=1e-12)  # tanh(500) = 1
    assert ground_force(p, m, 0.0, 0.4) == pytest.approx(-m * GRAVITY * s / math.sqrt(1 + s * s), rel=1e-12)
    assert ground_force(Parameters(), m, 1.0, 0.4) == 0.0  # the defaults: no ground force at all


@pytest.mark.parametrize("fmi", [2, 3])
def test_the_defaults_leave_the_papers_plant_exactly_as_it_was(fmi):
    """With C_rr = grade_x = grade_y = 0 the C model computes the same numbers as without the ground terms."""
    u = (0.8, 0.6, 2.0, -0.5, 1.0)
    a = run_fmu(Parameters(), u, 2.0, fmi)
    p = Parameters()
    res = simulate(p, initial_state(p), (0.0, 2.0), np.array(u), t_eval=np.round(np.arange(1, 21) * 0.1, 12))
    np.testing.assert_allclose(col(a, "x"), res.y[4], rtol=1e-6, atol=1e-8)
    assert rhs(initial_state(p), np.array(u), p)[2] == rhs(initial_state(p), np.array(u), p.replace(C_rr=0.0))[2]


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize(
    "ground",
    [{"grade_x": 0.1}, {"C_rr": 0.1}, {"grade_x": -0.08, "C_rr": 0.05}],
    ids=["10 % up", "rolling resistance", "downhill and rolling"],
)
def test_the_duties_that_hold_a_speed_on_the_ground_hold_it(ground, fmi):
    """Steady force balance: hold v = 0.5 m/s straight ahead (alpha 0, along x) on the ground. The ground's force is
    constant there, so eq. 9's equilibrium under F_d = that force gives the duties; the FMU settles at 0.5 m/s."""
    p = Parameters().replace(**ground, A_pipe=0.0)  # no spray: a constant mass
    F = ground_force(p, p.m_b + p.m_h0, 0.5, 0.0)
    assert F < 0 or ground.get("grade_x", 0) < 0
    _, u = steady_state(p, 0.5, 0.0, F_d=F)
    out = run_fmu(p, (u[0], u[1], 0.0, 0.0, 0.0), 30.0, fmi)
    assert col(out, "v")[-1] == pytest.approx(0.5, abs=1e-6)
    flat = run_fmu(Parameters().replace(A_pipe=0.0), (u[0], u[1], 0.0, 0.0, 0.0), 30.0, fmi)
    assert abs(col(flat, "v")[-1] - 0.5) > 0.01  # the same duties on flat ground give another speed


@pytest.mark.parametrize("fmi", [2, 3])
def test_on_a_slope_with_no_duty_the_robot_rolls_back_at_the_balance_speed(fmi):
    """Duties 0 on a 10 % grade: the motors brake on their back-EMF, and the steady speed is where that braking
    holds the weight's pull: eq. 9's equilibrium under F_d = -m g s / sqrt(1 + s^2) at u = 0, solved here."""
    p = Parameters().replace(grade_x=0.1, A_pipe=0.0)
    F = -(p.m_b + p.m_h0) * GRAVITY * 0.1 / math.sqrt(1.01)
    _, u_at = steady_state(p, 1.0, 0.0, F_d=F)  # the duties are affine in v: u(v) = u(0) + v (u(1) - u(0))
    _, u_0 = steady_state(p, 0.0, 0.0, F_d=F)
    v_balance = -u_0[0] / (u_at[0] - u_0[0])
    out = run_fmu(p, (0.0, 0.0, 0.0, 0.0, 0.0), 40.0, fmi)
    assert v_balance < 0 and col(out, "v")[-1] == pytest.approx(v_balance, rel=1e-5)
    assert col(out, "x")[-1] < 0  # it rolled downhill, backwards
    across = run_fmu(Parameters().replace(grade_y=0.1, A_pipe=0.0), (0.0, 0.0, 0.0, 0.0, 0.0), 5.0, fmi)
    assert np.abs(col(across, "v")).max() < 1e-12  # a slope across the heading pulls nothing along it


def _oracle_with_work(p: Parameters, u, seconds: float, alpha0: float = 0.0):
    """The oracle (solve_ivp, DOP853 at rtol 1e-12) with two more states: the surface path int v dt and the work
    done against gravity int m g s v / sqrt(1 + s^2) dt (the mass constant: no spray)."""
    from scipy.integrate import solve_ivp

    mass = p.m_b + p.m_h0

    def f(t, z):
        ds = rhs(z[:11], np.array(u, float), p)
        v = z[9] if p.mu > 0 else (p.r_G * (p.L_R * z[2] + p.L_L * z[3]) / (p.L_L + p.L_R))
        s = p.grade_x * math.cos(z[6]) + p.grade_y * math.sin(z[6])
        return [*ds, v, mass * GRAVITY * s / math.sqrt(1 + s * s) * v]

    z0 = [*initial_state(p, alpha0=alpha0), 0.0, 0.0]
    res = solve_ivp(f, (0.0, seconds), z0, method="DOP853", rtol=1e-12, atol=1e-12)
    return res.y[:, -1], mass


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("grade", [(0.2, 0.0), (-0.15, 0.1)], ids=["20 % up", "down and across"])
def test_on_a_grade_the_map_advances_at_the_horizontal_speed_and_the_slopes_work_is_the_potential_energy(grade, fmi):
    """x and y are horizontal and v runs along the surface: x advances v / sqrt(1 + s^2) (straight up 20 % for
    10 s it ran 1.98 % too far, 0.083 m), and the work against gravity equals m g dz with z = grade . (x, y)
    (it was 6.5 J off in 336 J). In the oracle to 1e-9 J, and the FMU's end pose gives the same dz."""
    p = Parameters().replace(grade_x=grade[0], grade_y=grade[1], A_pipe=0.0)
    u = (0.8, 0.8, 0.0, 0.0, 0.0)  # straight: the heading stays alpha0
    end, mass = _oracle_with_work(p, u, 10.0)
    s = grade[0]
    assert end[4] == pytest.approx(end[11] / math.sqrt(1 + s * s), rel=1e-10)  # the horizontal share of the path
    dz = grade[0] * end[4] + grade[1] * end[5]
    assert mass * GRAVITY * dz == pytest.approx(end[12], abs=1e-9)  # the slope's work closes
    assert abs(end[12]) > 10.0  # (and is not nothing: 336 J up 20 %)
    out = run_fmu(p, u, 10.0, fmi)
    fmu_dz = grade[0] * col(out, "x")[-1] + grade[1] * col(out, "y")[-1]
    assert mass * GRAVITY * fmu_dz == pytest.approx(end[12], abs=1e-9)  # measured 6.5e-13 and 1.8e-12 J


def test_a_turn_about_the_surfaces_normal_turns_the_maps_heading_by_the_planes_metric():
    """dalpha/dt = omega (1 + s^2) / sqrt(1 + g^2): across the slope (s = 0) the map's heading turns slower than
    omega, up it faster; and a whole turn about the normal is a whole turn on the map (int omega dt = 2 pi)."""
    from scipy.integrate import solve_ivp

    gx, gy = 0.3, -0.2
    p = Parameters().replace(grade_x=gx, grade_y=gy, A_pipe=0.0)
    g = math.hypot(gx, gy)
    state = initial_state(p)
    state[2], state[3] = -10.0, 10.0  # spinning in place
    for alpha, want in ((math.atan2(gx, -gy), 1 / math.sqrt(1 + g * g)), (math.atan2(gy, gx), math.sqrt(1 + g * g))):
        state[6] = alpha
        ds = rhs(state, np.zeros(5), p)
        omega = p.r_G * (state[3] - state[2]) / (p.L_L + p.L_R)
        assert ds[6] / omega == pytest.approx(want, rel=1e-12)
    u = (-0.6, 0.6, 0.0, 0.0, 0.0)

    def f(t, z):
        return [*rhs(z[:11], np.array(u), p), p.r_G * (z[3] - z[2]) / (p.L_L + p.L_R)]

    def whole_turn(t, z):
        return z[6] - 2 * math.pi

    whole_turn.terminal = True
    res = solve_ivp(f, (0.0, 60.0), [*initial_state(p), 0.0], rtol=1e-12, atol=1e-12, events=whole_turn)
    assert res.t_events[0].size == 1 and res.y_events[0][0][11] == pytest.approx(2 * math.pi, rel=1e-9)
