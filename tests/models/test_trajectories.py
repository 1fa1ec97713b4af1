"""models/trajectories.py: each built-in reference against its closed form, its derivatives against finite
differences, and every key of every reference type against the function it sets (what mutation testing of the
module found unchecked: benchmarks/mutation.py).

The oracle is the formula on the page (numpy's cos and sin), not the Harmonic machinery.
"""

import math

import numpy as np
import pytest

from sprayer_cosim.models.trajectories import (
    REFERENCE_KEYS,
    Axis,
    Harmonic,
    TrajectoryError,
    circle,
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


T = np.linspace(0.0, 7.3, 41)


def _close(traj, x, y, dx, dy, ddx, ddy):
    """position, velocity and acceleration of ``traj`` on T equal the closed forms given (1e-12)."""
    for got, want in zip(
        (*traj.position(T), *traj.velocity(T), *traj.acceleration(T)), (x, y, dx, dy, ddx, ddy), strict=True
    ):
        np.testing.assert_allclose(got, np.broadcast_to(want, T.shape), rtol=1e-12, atol=1e-12)


def test_a_circle_is_its_closed_form():
    R, w, (cx, cy) = 1.7, -0.6, (0.4, -2.5)
    c, s = np.cos(w * T), np.sin(w * T)
    _close(circle(R, w, (cx, cy)), cx + R * c, cy + R * s, -R * w * s, R * w * c, -R * w**2 * c, -R * w**2 * s)
    r = reference(circle(R, w, (cx, cy)), T)
    np.testing.assert_allclose(r.v, abs(R * w), rtol=1e-12)
    np.testing.assert_allclose(r.omega, w, rtol=1e-12)  # the sign says which way round
    assert circle().x.terms == ((1.0, 2.0, 0.0),) and circle().name == "circle"  # the defaults: the paper's


def test_the_papers_circles():
    _close(paper_circle(), np.cos(2 * T), np.sin(2 * T), -2 * np.sin(2 * T), 2 * np.cos(2 * T), -4 * np.cos(2 * T),
           -4 * np.sin(2 * T))  # fmt: skip
    _close(feasible_circle(), np.cos(T), np.sin(T), -np.sin(T), np.cos(T), -np.cos(T), -np.sin(T))
    assert (paper_circle().name, feasible_circle().name) == ("paper circle", "feasible circle")


def test_the_figure_eight_is_its_closed_form():
    a, w = 1.3, 0.7
    x, y = a * np.cos(w * T), a * np.sin(2 * w * T)
    dx, dy = -a * w * np.sin(w * T), 2 * a * w * np.cos(2 * w * T)
    ddx, ddy = -a * w**2 * np.cos(w * T), -4 * a * w**2 * np.sin(2 * w * T)
    _close(figure_eight(a, w), x, y, dx, dy, ddx, ddy)
    _close(figure_eight(), np.cos(T), np.sin(2 * T), -np.sin(T), 2 * np.cos(2 * T), -np.cos(T), -4 * np.sin(2 * T))


def test_a_line_is_its_closed_form():
    v, h, (x0, y0) = 0.8, 2.2, (1.0, -3.0)
    _close(straight_line(v, h, (x0, y0)), x0 + v * math.cos(h) * T, y0 + v * math.sin(h) * T, v * math.cos(h),
           v * math.sin(h), 0.0, 0.0)  # fmt: skip
    r = reference(straight_line(v, h, (x0, y0)), T)
    np.testing.assert_allclose([r.v, r.alpha, r.omega], np.broadcast_to([[v], [h], [0.0]], (3, len(T))), atol=1e-12)
    _close(straight_line(), T, 0.0, 1.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("v, omega, start", [(1.0, 0.5, (0.3, -0.2, 0.9)), (0.6, -1.2, (-1.0, 2.0, -2.5))])
def test_a_velocity_arc_is_the_path_of_its_set_point(v, omega, start):
    """From the start pose, at constant (v, omega): x' = v cos(a0 + omega t), y' = v sin(a0 + omega t)."""
    x0, y0, a0 = start
    a = a0 + omega * T
    x = x0 + v / omega * (np.sin(a) - math.sin(a0))
    y = y0 - v / omega * (np.cos(a) - math.cos(a0))
    _close(velocity_arc(v, omega, start), x, y, v * np.cos(a), v * np.sin(a), -v * omega * np.sin(a),
           v * omega * np.cos(a))  # fmt: skip
    r = reference(velocity_arc(v, omega, start), T)
    np.testing.assert_allclose(r.v, v, rtol=1e-12)
    np.testing.assert_allclose(r.omega, omega, rtol=1e-12)
    np.testing.assert_allclose(wrap_angle(r.alpha - a), 0.0, atol=1e-12)


def test_a_velocity_arc_without_turning_is_a_line():
    arc = velocity_arc(0.9, 1e-13, (1.0, 2.0, 0.7))
    assert arc == straight_line(0.9, 0.7, (1.0, 2.0))
    assert velocity_arc(0.9, 1e-11, (1.0, 2.0, 0.7)) != arc  # a real turn, however slow, is an arc


def test_standing_still_has_zero_rate_not_nan():
    r = reference(Harmonic(Axis(1.0), Axis(2.0)), T)
    assert np.all(r.v == 0.0) and np.all(r.omega == 0.0) and np.all(np.isfinite(r.alpha))


def test_an_axis_sums_its_terms_and_their_derivatives():
    ax = Axis(0.5, -0.25, ((1.5, 2.0, 0.3), (-0.4, 0.7, -1.1)))
    want0 = 0.5 - 0.25 * T + 1.5 * np.cos(2.0 * T + 0.3) - 0.4 * np.cos(0.7 * T - 1.1)
    want1 = -0.25 - 1.5 * 2.0 * np.sin(2.0 * T + 0.3) + 0.4 * 0.7 * np.sin(0.7 * T - 1.1)
    want2 = -1.5 * 4.0 * np.cos(2.0 * T + 0.3) + 0.4 * 0.49 * np.cos(0.7 * T - 1.1)
    for order, want in enumerate((want0, want1, want2)):
        np.testing.assert_allclose(ax.value(T, order), want, rtol=1e-12, atol=1e-12)


# -- from_mapping: every key of every type sets what it says ------------------------------------------------------
CASES = {
    "circle": ({"radius": 2.5, "rate": -0.4, "center": [1.0, -1.0]}, circle(2.5, -0.4, (1.0, -1.0))),
    "eight": ({"a": 0.6, "rate": 1.7}, figure_eight(0.6, 1.7)),
    "line": ({"speed": 1.4, "heading": -0.8, "start": [2.0, 3.0]}, straight_line(1.4, -0.8, (2.0, 3.0))),
    "velocity": ({"v": 0.7, "omega": 0.3, "start": [0.1, 0.2, 0.3]}, velocity_arc(0.7, 0.3, (0.1, 0.2, 0.3))),
}


@pytest.mark.parametrize("kind", CASES)
def test_every_key_of_a_reference_type_sets_its_value(kind):
    keys, want = CASES[kind]
    got = from_mapping({"type": kind, **keys})
    assert (got.x, got.y) == (want.x, want.y)
    for key in keys:  # each key alone changes the trajectory from the type's defaults
        alone = from_mapping({"type": kind, key: keys[key]})
        default = from_mapping({"type": kind})
        assert (alone.x, alone.y) != (default.x, default.y), key


@pytest.mark.parametrize("kind", CASES)
def test_a_types_defaults_are_the_ones_its_table_states(kind):
    table = REFERENCE_KEYS[kind]
    stated = {k: list(d) if isinstance(d, tuple) else d for k, (_, d, _, _) in table.items()}
    a, b = from_mapping({"type": kind}), from_mapping({"type": kind, **stated})
    assert (a.x, a.y) == (b.x, b.y)


def test_a_harmonic_reference_takes_its_axes_as_written():
    got = from_mapping(
        {"type": "harmonic", "x": {"offset": 1.0, "rate": 0.5, "terms": [[0.3, 1.5, 0.2]]}, "y": {"offset": -2}}
    )
    assert got.x == Axis(1.0, 0.5, ((0.3, 1.5, 0.2),)) and got.y == Axis(-2.0, 0.0, ())
    assert from_mapping({"type": "harmonic"}) == Harmonic(Axis(), Axis())


def test_the_harmonic_key_says_cos_as_the_code_computes():
    assert "amp cos(freq t + phase)" in REFERENCE_KEYS["harmonic"]["x"][3]


@pytest.mark.parametrize(
    "spec, said",
    [
        ({"type": None}, "reference.type must be one of circle, eight, line, velocity, harmonic, got None"),
        ({"type": "circle", "radius": True}, "reference.radius must be a finite number, got True"),
        ({"type": "circle", "rate": math.nan}, "reference.rate must be a finite number, got nan"),
        ({"type": "line", "start": [1.0, 2.0, 3.0]}, "reference.start must be a list of 2 finite numbers"),
        ({"type": "velocity", "start": [0.0, math.inf, 0.0]}, "reference.start must be a list of 3 finite numbers"),
        ({"type": "velocity", "start": "origin"}, "reference.start must be a list of 3 finite numbers"),
        ({"type": "eight", "zzz": 1}, "unknown key 'reference.zzz' for an eight reference (known: a, rate)"),
        ({"type": "harmonic", "x": 3}, "reference.x must be a table (offset, rate, terms), got 3"),
        ({"type": "harmonic", "y": {"phase": 1}}, "reference.y has unknown key 'phase'"),
        ({"type": "harmonic", "x": {"terms": [[1, math.inf, 0]]}}, "reference.x.terms must hold finite numbers"),
        ({"type": "harmonic", "x": {"terms": [["a", 1, 0]]}}, "reference.x.terms must be a list of [amp, freq, phase]"),
        ({"type": "harmonic", "x": {"offset": math.nan}}, "reference.x.offset must be a finite number"),
        ({"type": "harmonic", "y": {"rate": "fast"}}, "reference.y.rate must be a finite number"),
    ],
)
def test_each_bad_reference_is_refused_with_its_reason(spec, said):
    with pytest.raises(TrajectoryError) as err:
        from_mapping(spec)
    assert said in str(err.value)


def test_an_axis_on_whole_seconds_and_by_default_its_position():
    ax = Axis(1.0, 0.5, ((1.0, 1.0, 0.0),))
    t = np.arange(4)  # integers: the rate must not be truncated to one
    np.testing.assert_allclose(ax.value(t, 1), 0.5 - np.sin(t), rtol=1e-15)
    np.testing.assert_array_equal(ax.value(T), ax.value(T, 0))  # the default order is the position


def test_the_built_in_references_are_named():
    names = [figure_eight().name, straight_line().name, velocity_arc(1.0, 1.0).name, circle().name]
    assert names == ["figure eight", "straight line", "velocity arc", "circle"]


def test_a_turn_rate_of_1e_12_already_makes_an_arc():
    assert velocity_arc(1.0, 1e-12).name == "velocity arc" and velocity_arc(1.0, 0.99e-12).name == "straight line"


def test_a_reference_without_a_type_is_refused_with_the_types():
    with pytest.raises(TrajectoryError, match="reference.type must be one of"):
        from_mapping({"radius": 1.0})


def test_standing_still_warns_of_nothing():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a division by zero or an invalid value would raise here
        r = reference(Harmonic(Axis(1.0), Axis(2.0)), T)
    assert np.all(r.omega == 0.0)
