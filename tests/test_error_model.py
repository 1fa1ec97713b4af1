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
