"""models/plant.py against oracles of its own: the FMU's C model, closed forms and the definitions of the maps.

What mutation testing of models/plant.py found unchecked (benchmarks/mutation.py): at the default parameters
the robot is symmetric (L_L = L_R), so a term that mixes up left and right changes nothing; these tests use
an asymmetric robot with every coefficient distinct, and the C model of SprayerRobot.fmu (written apart,
in another language) as the oracle of the nonlinear right-hand side.
"""

import numpy as np
import pytest

from sprayer_cosim.cosim.sim.plant_fmu import OUTPUT_NAMES, FMUPlant
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import (
    MASS_STEP,
    STATE_NAMES,
    body_velocity,
    coefficients,
    disturbance_matrix,
    initial_state,
    linear_matrices,
    linear_model,
    mass_moved,
    rhs,
    rk4_amplification,
    rk4_step_limit,
    simulate,
    steady_state,
    steady_state_maps,
    velocity_output_matrix,
    wheel_speeds,
)

#: every coefficient distinct, left and right apart
ODD = Parameters().replace(L_L=0.21, L_R=0.32, K_r=3e-4, K_v=17.0, K_w=2.2, J_B=2.6, m_b=27.0, m_h0=6.0, R_z=0.3)
INPUTS = [(0.9, 0.4, 6.0, -0.8, 1.0), (-0.5, 0.7, -4.0, 1.5, 0.5), (1.3, -1.4, 0.0, 0.0, 2.0)]  # saturate too


@pytest.mark.parametrize("u", INPUTS, ids=["forward-left", "back-right", "saturated"])
def test_the_rhs_integrates_to_what_the_fmus_c_model_gives(u):
    """0.6 s from rest, both integrated finely: solve_ivp over rhs against the FMU's RK4 (h_int 0.1 ms)."""
    pose = {"x0": 0.4, "y0": -0.3, "alpha0": 0.7}
    t = np.round(np.arange(1, 7) * 0.1, 12)
    res = simulate(ODD, initial_state(ODD, 0.4, -0.3, 0.7), (0.0, 0.6), np.array(u), t_eval=t, rtol=1e-11, atol=1e-12)
    with FMUPlant() as fmu:
        fmu.initialize({**ODD.as_dict(), **pose, "h_int": 1e-4})
        fmu.set_inputs(list(u))
        got = []
        for k in range(6):
            fmu.do_step(0.1 * k, 0.1)
            got.append(fmu.outputs())
    got = np.array(got)
    S = res.y
    v, omega = body_velocity(ODD, S[2], S[3])
    want = {"i_L": S[0], "i_R": S[1], "omega_L": S[2], "omega_R": S[3], "x": S[4], "y": S[5], "alpha": S[6]}
    want |= {"m_h": S[7], "v": v, "omega": omega}
    for name, col in want.items():
        np.testing.assert_allclose(got[:, OUTPUT_NAMES.index(name)], col, rtol=1e-7, atol=1e-9, err_msg=name)


def test_the_coefficients_are_eqs_25_and_26():
    p, m_h = ODD, 4.0
    k = coefficients(p, m_h)
    m, g = p.m_b + m_h, p.r_G**2 / p.D
    want = {
        "a_l": p.K_r + p.K_v * g * p.L_R,
        "a_r": p.K_r + p.K_v * g * p.L_L,
        "b_l": p.J_m + m * g * p.L_R,
        "b_r": p.J_m + m * g * p.L_L,
        "c_l": p.K_r * p.L_L + p.K_w * g,
        "c_r": p.K_r * p.L_R + p.K_w * g,
        "d_l": p.J_m * p.L_L + p.J_B * g,
        "d_r": p.J_m * p.L_R + p.J_B * g,
    }
    assert {n: getattr(k, n) for n in want} == pytest.approx(want, rel=1e-15)
    assert k.S == pytest.approx(k.b_l * k.d_r + k.b_r * k.d_l, rel=1e-15)
    assert coefficients(p) == coefficients(p, p.m_h0)  # the default mass is the full tank


def test_the_linear_model_is_the_jacobian_of_the_rhs_on_an_asymmetric_robot():
    rng = np.random.default_rng(4)
    for m_h in (0.0, 3.0):
        s = np.concatenate([rng.normal(0, 2, 4), [0.3, -0.2, 0.5, m_h, 1.0, 0.0, 0.0]])
        u = np.array([0.2, -0.3, 0.0, 0.0, 0.0])
        eps = 1e-6
        A, B, C = linear_matrices(ODD, m_h)
        E = disturbance_matrix(ODD, m_h)
        J = np.column_stack([(rhs(s + eps * e, u, ODD) - rhs(s - eps * e, u, ODD))[:4] / (2 * eps) for e in np.eye(11)])
        np.testing.assert_allclose(A, J[:, :4], rtol=1e-7, atol=1e-7)
        Ju = np.column_stack([(rhs(s, u + eps * e, ODD) - rhs(s, u - eps * e, ODD))[:4] / (2 * eps) for e in np.eye(5)])
        np.testing.assert_allclose(B, Ju[:, :2], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(E, Ju[:, 2:4], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(C @ s[:4], body_velocity(ODD, s[2], s[3]), rtol=1e-14)
    sys = linear_model(ODD, 2.0)
    np.testing.assert_array_equal(sys.A, linear_matrices(ODD, 2.0)[0])
    assert sys.input_labels == ["u_L", "u_R"] and sys.output_labels == ["v", "omega"]
    assert sys.state_labels == list(STATE_NAMES[:4]) and not sys.D.any()


def test_the_body_velocity_and_wheel_speeds_invert_each_other():
    g = ODD.r_G / ODD.D
    assert body_velocity(ODD, 3.0, 5.0) == pytest.approx((g * (ODD.L_R * 3.0 + ODD.L_L * 5.0), g * 2.0), rel=1e-15)
    for v, omega in [(1.0, 0.0), (0.3, -1.2), (-0.7, 0.4)]:
        w_L, w_R = wheel_speeds(ODD, v, omega)
        assert body_velocity(ODD, w_L, w_R) == pytest.approx((v, omega), rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(velocity_output_matrix(ODD) @ [0, 0, 3.0, 5.0], body_velocity(ODD, 3.0, 5.0))


def test_the_steady_state_maps_are_the_steady_state_in_its_parts():
    maps = steady_state_maps(ODD, 2.0)
    for v, om, F, T in [(0.8, 0.3, 0.0, 0.0), (0.5, -0.6, 10.0, -1.0)]:
        x, u = steady_state(ODD, v, om, 2.0, F, T)
        np.testing.assert_allclose(maps.x_of_ref @ [v, om] + maps.x_of_d @ [F, T], x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(maps.u_of_ref @ [v, om] + maps.u_of_d @ [F, T], u, rtol=1e-12, atol=1e-12)
        s = np.concatenate([x, [0, 0, 0, 5.0, 1.0, 0, 0]])  # it holds: the shaft speeds and currents do not change
        np.testing.assert_allclose(rhs(s, np.array([*u, F, T, 0.0]), ODD)[:4], 0.0, atol=1e-9)


def test_rk4s_amplification_and_its_step_limit():
    assert rk4_amplification(0.0) == 1.0
    z = np.array([-1.0, -2.0 + 1.0j, 0.5j])
    np.testing.assert_allclose(rk4_amplification(z), np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24), rtol=1e-15)
    assert rk4_amplification(-2.785293563405282) == pytest.approx(1.0, abs=1e-12)  # the real axis' end
    lim = rk4_step_limit(ODD)
    poles = np.concatenate([np.linalg.eigvals(linear_matrices(ODD, m)[0]) for m in (0.0, ODD.m_h0)])
    assert np.all(rk4_amplification(lim.h_max * (1 - 1e-6) * poles) <= 1.0)
    assert np.any(rk4_amplification(lim.h_max * (1 + 1e-6) * poles) > 1.0)  # the largest such step
    assert abs(lim.pole) == pytest.approx(np.max(np.abs(poles)), rel=1e-12)


def test_the_model_is_re_derived_once_the_tank_has_moved_a_step():
    assert mass_moved(None, 3.0)
    assert not mass_moved(3.0, 3.0 + 0.99 * MASS_STEP) and not mass_moved(3.0, 3.0 - 0.99 * MASS_STEP)
    assert mass_moved(0.0, MASS_STEP) and mass_moved(3.0, 3.0 - 1.01 * MASS_STEP)  # the step itself moves it


def test_the_rhs_saturates_and_drains_as_the_fmu_does():
    s = initial_state(ODD, 1.0, 2.0, 0.3)
    assert list(s) == [0, 0, 0, 0, 1.0, 2.0, 0.3, ODD.m_h0, ODD.SoC0, 0, 0]
    over, at = rhs(s, np.array([3.0, -3.0, 0, 0, 5.0]), ODD), rhs(s, np.array([1.0, -1.0, 0, 0, 1.0]), ODD)
    np.testing.assert_array_equal(over, at)  # duties and spray saturate at their bounds
    assert at[7] == -ODD.spray_rate and rhs(s, np.array([0, 0, 0, 0, -1.0]), ODD)[7] == 0.0
    empty = s.copy()
    empty[7] = 0.0
    assert rhs(empty, np.array([0, 0, 0, 0, 1.0]), ODD)[7] == 0.0  # an empty tank drains no more
    const = simulate(ODD, s, (0.0, 0.3), np.array([0.5, 0.2, 0, 0, 1.0]), t_eval=[0.3])
    func = simulate(ODD, s, (0.0, 0.3), lambda t: np.array([0.5, 0.2, 0, 0, 1.0]), t_eval=[0.3])
    np.testing.assert_array_equal(const.y, func.y)


def test_the_step_limit_holds_for_the_empty_tank_where_a_light_robot_is_fastest():
    light = Parameters().replace(L_a=2.0, m_b=0.5, m_h0=30.0, J_m=1e-5, J_B=3.0, K_v=400.0, K_w=0.5)
    empty = np.linalg.eigvals(linear_matrices(light, 0.0)[0])
    full = np.linalg.eigvals(linear_matrices(light, light.m_h0)[0])
    assert np.max(np.abs(empty)) > 10 * np.max(np.abs(full))  # the empty tank sets the limit here
    lim = rk4_step_limit(light)
    assert lim.h_max == pytest.approx(2.785293563405282 / np.max(np.abs(empty)), rel=1e-6)  # a real pole


def test_the_linear_model_is_named_and_the_start_is_at_rest_at_the_origin():
    assert linear_model(ODD).name == "sprayer_dynamics"
    assert list(initial_state(ODD)) == [0, 0, 0, 0, 0, 0, 0, ODD.m_h0, ODD.SoC0, 0, 0]


def test_both_duties_saturate_on_both_sides_and_a_nearly_empty_tank_still_drains():
    s = initial_state(ODD)
    for u, at in [((-3.0, 3.0), (-1.0, 1.0)), ((3.0, -3.0), (1.0, -1.0))]:
        np.testing.assert_array_equal(rhs(s, np.array([*u, 0, 0, 0]), ODD), rhs(s, np.array([*at, 0, 0, 0]), ODD))
    low = s.copy()
    low[7] = 0.4
    assert rhs(low, np.array([0, 0, 0, 0, 1.0]), ODD)[7] == -ODD.spray_rate


def test_an_input_that_changes_in_time_is_read_at_each_time():
    s = initial_state(ODD)
    ramp = simulate(ODD, s, (0.0, 0.4), lambda t: np.array([1.25 * t, 0.0, 0, 0, 0]), t_eval=[0.4])
    held = simulate(ODD, s, (0.0, 0.4), np.array([0.5, 0.0, 0, 0, 0]), t_eval=[0.4])
    assert 0.0 < ramp.y[2, -1] < held.y[2, -1]  # the ramp reaches the held duty only at its end: slower
