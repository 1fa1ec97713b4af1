import numpy as np
import pytest

from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import (
    body_velocity,
    initial_state,
    linear_matrices,
    linear_model,
    rhs,
    simulate,
    steady_state,
)

P = Parameters()


def finite_difference_jacobian(f, x0, eps=1e-6):
    cols = []
    for k in range(len(x0)):
        dx = np.zeros_like(x0)
        dx[k] = eps
        cols.append((f(x0 + dx) - f(x0 - dx)) / (2 * eps))
    return np.array(cols).T


@pytest.mark.parametrize("m_h", [0.0, 5.0, 10.0], ids=["empty", "half", "full"])
def test_A_and_B_equal_finite_difference_linearisation_at_rest(m_h):
    p = P.replace(m_h0=m_h)
    s0 = initial_state(p)
    A, B, _ = linear_matrices(p)
    fx = lambda x: rhs(np.concatenate([x, s0[4:]]), np.zeros(5), p)[:4]  # noqa: E731
    fu = lambda u: rhs(s0, np.concatenate([u, [0, 0, 0]]), p)[:4]  # noqa: E731
    np.testing.assert_allclose(finite_difference_jacobian(fx, s0[:4].copy()), A, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(finite_difference_jacobian(fu, np.zeros(2)), B, rtol=1e-7, atol=1e-9)


def test_poles_are_those_design_reports():
    poles = np.sort(linear_model(P).poles().real)
    np.testing.assert_allclose(poles, [-199.4, -166.0, -0.8637, -0.7602], rtol=2e-3)


def test_dc_gain_equals_long_nonlinear_simulation():
    u = np.array([0.4, 0.7, 0.0, 0.0, 0.0])
    res = simulate(P, initial_state(P), (0.0, 40.0), u, t_eval=[40.0])
    v, w = body_velocity(P, res.y[2, -1], res.y[3, -1])
    expected = linear_model(P).dcgain() @ u[:2]
    np.testing.assert_allclose([v, w], expected, rtol=1e-8)


def test_steady_state_holds_the_set_point():
    x_ref, u_ref = steady_state(P, 1.0, 1.0)
    A, B, C = linear_matrices(P)
    np.testing.assert_allclose(A @ x_ref + B @ u_ref, 0, atol=1e-9)
    np.testing.assert_allclose(C @ x_ref, [1.0, 1.0], rtol=1e-12)
    assert np.all(np.abs(u_ref) < 1)  # (1 m/s, 1 rad/s) is reachable with the assumed chassis


def test_full_voltage_straight_speed_just_above_bound():
    _, u_ref = steady_state(P, 1.31, 0.0)
    assert 0.99 < u_ref[0] < 1.01  # docs/design.md: about 1.31 m/s at full voltage


def test_duties_saturate_and_tank_never_negative():
    s = initial_state(P.replace(m_h0=0.0))
    d1 = rhs(s, np.array([5.0, -5.0, 0, 0, 1.0]), P)
    d2 = rhs(s, np.array([1.0, -1.0, 0, 0, 1.0]), P)
    np.testing.assert_array_equal(d1, d2)
    assert d1[7] == 0.0  # empty tank does not drain further
    full = rhs(initial_state(P), np.array([0, 0, 0, 0, 1.0]), P)
    assert full[7] == pytest.approx(-0.05)


def test_disturbance_force_accelerates_forward():
    d = rhs(initial_state(P), np.array([0, 0, 10.0, 0, 0]), P)
    assert d[2] > 0 and d[3] > 0 and d[2] == pytest.approx(d[3])
    d = rhs(initial_state(P), np.array([0, 0, 0, 1.0, 0]), P)
    assert d[2] < 0 < d[3]  # positive yaw torque turns the chassis left (omega_R > omega_L)


def test_disturbance_matrix_and_loaded_steady_state_match_the_nonlinear_rhs():
    from sprayer_cosim.models.plant import disturbance_matrix, rhs, steady_state

    p = Parameters()
    F_d, T_d = -30.0, 1.5
    x, u = steady_state(p, 0.8, 0.2, None, F_d, T_d)
    s = np.array([*x, 0.0, 0.0, 0.3, p.m_h0, 1.0, 0.0, 0.0])
    ds = rhs(s, np.array([*u, F_d, T_d, 0.0]), p)
    np.testing.assert_allclose(ds[:4], 0.0, atol=1e-9)  # an equilibrium of the full plant under the load
    A, B, _ = linear_matrices(p)
    E = disturbance_matrix(p)
    d0 = rhs(s, np.array([*u, 0.0, 0.0, 0.0]), p)[:4]
    np.testing.assert_allclose(ds[:4] - d0, E @ [F_d, T_d], rtol=1e-12, atol=1e-9)


def test_the_best_launch_over_every_gear_is_the_closed_form():
    """a(r) = 2 K_b i r / (m r^2 + 2 J_m) maximised numerically over the effective radius r, against the closed form
    K_b i / sqrt(2 J_m m)."""
    from scipy.optimize import minimize_scalar

    from sprayer_cosim.models.plant import best_acceleration, heaviest_for_rise, launch_current

    p = Parameters()
    i = launch_current(p)
    assert i == pytest.approx(p.U_0 / (p.R_a + 2 * p.R_z)) and i == pytest.approx(5.0)
    for m in (0.4, 5.0, 40.0):

        def minus_a(r, m=m):
            return -2 * p.K_b * i * r / (m * r**2 + 2 * p.J_m)

        res = minimize_scalar(minus_a, bounds=(1e-6, 1.0), method="bounded", options={"xatol": 1e-12})
        assert best_acceleration(p, m) == pytest.approx(-res.fun, rel=1e-8)
    assert best_acceleration(p, 40.0) == pytest.approx(1.118, abs=1e-3)
    m = heaviest_for_rise(p, 0.0723)
    assert m == pytest.approx(0.408, abs=1e-3)
    assert best_acceleration(p, m) == pytest.approx(0.8 / 0.0723, rel=1e-12)  # exactly the rise's mean acceleration
    assert heaviest_for_rise(p, 0.0723, current=2 * i) == pytest.approx(4 * m)  # the square of the current
