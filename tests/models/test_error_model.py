import numpy as np
import pytest

from sprayer_cosim.models.error_model import augmented, discrete_dynamics, zoh
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import linear_matrices
from sprayer_cosim.models.verify import format_table, standard_checks

P = Parameters()


@pytest.mark.parametrize("Ts", [0.01, 0.1, 0.5])
def test_zoh_equals_scipy_cont2discrete(Ts):
    from scipy.signal import cont2discrete

    A, B, C = linear_matrices(P)
    Ad, Bd = zoh(A, B, Ts)
    Ad_ref, Bd_ref, *_ = cont2discrete((A, B, C, np.zeros((2, 2))), Ts, method="zoh")
    np.testing.assert_allclose(Ad, Ad_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, Bd_ref, rtol=1e-12, atol=1e-14)


def test_augmented_blocks_and_vectorisation():
    dyn = discrete_dynamics(P, 0.1)
    v = np.array([1.0, 2.0])
    a = np.array([0.3, -1.0])
    A, B, C = augmented(dyn, v, a)
    assert A.shape == (2, 9, 9) and B.shape == (2, 9, 2) and C.shape == (3, 9)
    A1, _, _ = augmented(dyn, 2.0, -1.0)
    np.testing.assert_array_equal(A[1], A1)
    assert A1[6, 8] == pytest.approx(-2.0 * np.sin(-1.0) * 0.1)
    assert A1[7, 8] == pytest.approx(2.0 * np.cos(-1.0) * 0.1)
    np.testing.assert_array_equal(A1[4:6, 0:4], dyn.Cd)
    np.testing.assert_array_equal(B[0, 4:], 0)


def test_ranks_and_minimal_realisation():
    dyn_check, moving, stationary = standard_checks(P)
    assert (dyn_check.controllability_rank, dyn_check.observability_rank, dyn_check.minimal_states) == (4, 4, 4)
    assert (moving.controllability_rank, moving.minimal_states) == (9, 9)
    assert (stationary.controllability_rank, stationary.minimal_states, stationary.removed_states) == (8, 8, 1)
    assert "removed" in format_table([dyn_check, moving, stationary])


def test_bad_sample_time():
    with pytest.raises(ValueError, match="Ts must be positive"):
        discrete_dynamics(P, 0.0)


def test_the_discrete_dynamics_against_scipy_and_their_state_space():
    from scipy.signal import cont2discrete

    from sprayer_cosim.models.plant import disturbance_matrix

    Ts, m_h = 0.1, 4.0
    dyn = discrete_dynamics(P, Ts, m_h)  # at a tank mass of its own: the mass reaches the model
    A, B, C = linear_matrices(P, m_h)
    Ad, Bd, *_ = cont2discrete((A, B, C, np.zeros((2, 2))), Ts, method="zoh")
    _, Ed, *_ = cont2discrete((A, disturbance_matrix(P, m_h), C, np.zeros((2, 2))), Ts, method="zoh")
    np.testing.assert_allclose(dyn.Ad, Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(dyn.Bd, Bd, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(dyn.Ed, Ed, rtol=1e-12, atol=1e-14)
    assert dyn.Ts == Ts and np.array_equal(dyn.Cd, C)
    assert not np.allclose(discrete_dynamics(P, Ts).Ad, dyn.Ad)  # the default mass is another model
    ss = dyn.as_statespace()
    assert ss.dt == Ts
    for got, want in ((ss.A, dyn.Ad), (ss.B, dyn.Bd), (ss.C, dyn.Cd), (ss.D, np.zeros((2, 2)))):
        np.testing.assert_array_equal(got, want)


def test_the_kinematic_blocks_are_eq_21s():
    from sprayer_cosim.models.error_model import kinematic_blocks

    v, a, Ts = 0.7, 0.4, 0.1
    A_K, B_K = kinematic_blocks(v, a, Ts)
    want_A = np.array([[1, 0, -v * np.sin(a) * Ts], [0, 1, v * np.cos(a) * Ts], [0, 0, 1]])
    want_B = np.array([[np.cos(a) * Ts, 0], [np.sin(a) * Ts, 0], [0, Ts]])
    np.testing.assert_allclose(A_K, want_A, rtol=0, atol=1e-15)
    np.testing.assert_allclose(B_K, want_B, rtol=0, atol=1e-15)
    A2, B2 = kinematic_blocks(np.array([v, 2 * v]), np.array([a, -a]), Ts)  # per stage
    assert A2.shape == (2, 3, 3) and B2.shape == (2, 3, 2)
    np.testing.assert_allclose(A2[0], want_A, atol=1e-15)
    assert A2[1, 1, 2] == pytest.approx(2 * v * np.cos(-a) * Ts) and B2[1, 1, 0] == pytest.approx(np.sin(-a) * Ts)


def test_the_augmented_state_space_is_discrete_at_ts_and_at_its_own_mass():
    from scipy.signal import cont2discrete

    from sprayer_cosim.models.error_model import augmented_statespace, kinematic_blocks

    Ts, m_h, v, a = 0.1, 4.0, 0.6, 0.3
    ss = augmented_statespace(P, Ts, v, a, m_h)
    assert ss.isdtime(strict=True) and ss.dt == Ts  # sampled at Ts, not continuous nor of unspecified rate
    A, B, C = linear_matrices(P, m_h)
    Ad, Bd, *_ = cont2discrete((A, B, C, np.zeros((2, 2))), Ts, method="zoh")
    np.testing.assert_allclose(ss.A[:4, :4], Ad, rtol=1e-12, atol=1e-14)  # the tank mass reaches the model
    np.testing.assert_allclose(ss.B[:4], Bd, rtol=1e-12, atol=1e-14)
    A_K, B_K = kinematic_blocks(v, a, Ts)
    np.testing.assert_array_equal(ss.A[6:, 6:], A_K)
    np.testing.assert_array_equal(ss.A[6:, 4:6], B_K)
    np.testing.assert_array_equal(ss.C, np.hstack([np.zeros((3, 6)), np.eye(3)]))
    np.testing.assert_array_equal(ss.D, np.zeros((3, 2)))
