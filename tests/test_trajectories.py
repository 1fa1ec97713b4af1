import numpy as np
import pytest

from sprayer_cosim.models.trajectories import (
    TrajectoryError,
    feasible_circle,
    figure_eight,
    from_mapping,
    paper_circle,
    reference,
    straight_line,
    velocity_arc,
    wrap_angle,
    wrap_scalar,
)

TRAJECTORIES = {
    "paper-circle": paper_circle(),
    "feasible-circle": feasible_circle(),
    "eight": figure_eight(),
    "line": straight_line(0.8, 0.3, (1.0, -2.0)),
    "arc": velocity_arc(1.0, 1.0, (0.5, 0.2, 0.4)),
    "harmonic": from_mapping(
        {
            "type": "harmonic",
            "x": {"rate": 0.5, "terms": [[0.3, 1.5, 0.2]]},
            "y": {"offset": 1, "terms": [[0.7, 0.5, 1.0], [0.1, 3.0, 0.0]]},
        }
    ),
}


@pytest.mark.parametrize("traj", TRAJECTORIES.values(), ids=TRAJECTORIES.keys())
def test_derivatives_match_numerical_differentiation(traj):
    t = np.linspace(0.1, 9.9, 50)
    h = 1e-5
    for order, (f, df) in enumerate([(traj.position, traj.velocity), (traj.velocity, traj.acceleration)]):
        num = (np.array(f(t + h)) - np.array(f(t - h))) / (2 * h)
        np.testing.assert_allclose(np.array(df(t)), num, atol=1e-6, err_msg=f"order {order + 1}")


def test_paper_circle_needs_two_metres_per_second():
    r = reference(paper_circle(), np.linspace(0, 10, 101))
    np.testing.assert_allclose(r.v, 2.0)
    np.testing.assert_allclose(r.omega, 2.0)


@pytest.mark.parametrize("traj", TRAJECTORIES.values(), ids=TRAJECTORIES.keys())
def test_omega_is_derivative_of_heading(traj):
    t = np.linspace(0.2, 9.8, 40)
    h = 1e-6
    dalpha = wrap_angle(reference(traj, t + h).alpha - reference(traj, t - h).alpha) / (2 * h)
    np.testing.assert_allclose(reference(traj, t).omega, dalpha, atol=1e-5)


def test_velocity_arc_starts_at_pose_with_set_point():
    r = reference(velocity_arc(1.0, 1.0, (0.5, 0.2, 0.4)), 0.0)
    np.testing.assert_allclose([r.x, r.y, r.alpha, r.v, r.omega], [0.5, 0.2, 0.4, 1.0, 1.0], atol=1e-12)


def test_bad_reference_specs():
    with pytest.raises(TrajectoryError, match="reference.type"):
        from_mapping({"type": "spiral"})
    with pytest.raises(
        TrajectoryError, match=r"unknown key 'reference.radus' for a circle reference; did you mean 'radius'\?"
    ):
        from_mapping({"type": "circle", "radus": 1})
    with pytest.raises(TrajectoryError, match="reference.radius must be a finite number, got 'big'"):
        from_mapping({"type": "circle", "radius": "big"})
    with pytest.raises(TrajectoryError, match="reference.center must be a list of 2 finite numbers, got 5"):
        from_mapping({"type": "circle", "center": 5})
    with pytest.raises(TrajectoryError, match="reference.x.terms"):
        from_mapping({"type": "harmonic", "x": {"terms": [[1, 2]]}})


def test_wrap_angle_range():
    a = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.1, -4.0]))
    np.testing.assert_allclose(a, [np.pi, np.pi, np.pi, 0.1, -4.0 + 2 * np.pi])


def test_the_scalar_wrap_equals_the_array_one_bit_for_bit():
    a = np.concatenate([[np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.0], np.random.default_rng(1).uniform(-50, 50, 2000)])
    assert [wrap_scalar(x) for x in a] == wrap_angle(a).tolist()
