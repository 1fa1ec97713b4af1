"""Metrics against closed forms and their edge cases."""

import math

import numpy as np
import pytest

from sprayer_cosim.analysis.metrics import MetricError, integral_indices, signal_metrics, step_info

T = np.linspace(0.0, 40.0, 400001)


def test_integral_indices_of_exp_decay_match_closed_forms():
    m = integral_indices(T, np.exp(-T))
    assert m["IAE"] == pytest.approx(1.0, rel=1e-6)
    assert m["ISE"] == pytest.approx(0.5, rel=1e-6)
    assert m["ITAE"] == pytest.approx(1.0, rel=1e-6)
    assert m["ITSE"] == pytest.approx(0.25, rel=1e-6)


@pytest.mark.parametrize("tau", [0.3, 1.0, 2.5])
def test_first_order_step_rise_and_settling(tau):
    t = np.linspace(0, 20 * tau, 200001)
    info = step_info(t, 1 - np.exp(-t / tau), final=1.0)
    assert info.rise_time == pytest.approx(tau * math.log(9), rel=1e-4)
    assert info.settling_time == pytest.approx(tau * math.log(50), rel=1e-4)
    assert info.overshoot_pct == 0.0


def test_decaying_error_and_overshoot():
    t = np.linspace(0, 20, 20001)
    y = 1 - np.exp(-0.5 * t) * np.cos(2 * t)  # underdamped: overshoots 1
    info = step_info(t, y, final=1.0)
    t_peak = (math.pi - math.atan(0.25)) / 2  # y' = 0: tan(2t) = -1/4
    overshoot = 100 * math.exp(-0.5 * t_peak) * math.cos(math.atan(0.25))  # the closed form: 47.03 %
    assert info.overshoot_pct == pytest.approx(overshoot, abs=1e-4) and round(overshoot, 2) == 47.03
    assert info.peak_time == pytest.approx(t_peak, abs=1e-3)  # the sampled peak, on a 1 ms grid
    e = signal_metrics(t, np.exp(-t))  # an error decaying from 1 to 0
    assert e["rise_time"] == pytest.approx(math.log(9), rel=1e-3)


def test_never_settling_signal_is_nan_with_reason():
    t = np.linspace(0, 10, 1001)
    info = step_info(t, 1 - np.exp(-t) + 0.2 * np.sin(5 * t), final=1.0, initial=0.0)
    assert math.isnan(info.settling_time)
    assert "band" in info.notes["settling_time"]


def test_constant_signal_has_no_step_figures():
    t = np.linspace(0, 1, 11)
    info = step_info(t, np.full(11, 2.0))
    assert math.isnan(info.rise_time) and "does not change" in info.notes["rise_time"]
    assert integral_indices(t, np.zeros(11))["IAE"] == 0.0


@pytest.mark.parametrize(
    "t, e, words",
    [
        ([], [], "at least 2 samples"),
        ([0, 2, 1], [0, 0, 0], "strictly increasing"),
        ([0, 1], [0, 1, 2], "equal 1-D shapes"),
        ([0, 1], [0, np.nan], "non-finite"),
    ],
    ids=["empty", "non-monotonic", "shape", "nan"],
)
def test_bad_time_series_raise(t, e, words):
    with pytest.raises(MetricError, match=words):
        integral_indices(t, e)


def test_position_error_summary_against_closed_forms():
    from sprayer_cosim.analysis.metrics import position_error

    t = np.linspace(0.0, 10.0, 1001)
    pe = position_error(t, 3.0 * np.exp(-t), 4.0 * np.exp(-t), tail=4.0)  # |e| = 5 exp(-t)
    assert pe.iae == pytest.approx(5.0 * (1.0 - np.exp(-10.0)), rel=1e-5)
    assert pe.end == pytest.approx(5.0 * np.exp(-10.0))
    tail_mean = 5.0 * (np.exp(-6.0) - np.exp(-10.0)) / 4.0
    # the mean of 401 samples against the integral mean: 0.27 % apart
    assert pe.tail_mean == pytest.approx(tail_mean, rel=5e-3)
