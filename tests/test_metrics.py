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


@pytest.mark.parametrize("tau", [0.4, 1.5])
def test_a_falling_response_has_the_rising_ones_figures(tau):
    """From 3 down to 1: y = 1 + 2 exp(-t / tau); the band is 2 % of the change, |y - 1| <= 0.04."""
    t = np.linspace(0, 20 * tau, 200001)
    info = step_info(t, 1 + 2 * np.exp(-t / tau), final=1.0)
    assert info.initial == 3.0 and info.final == 1.0
    assert info.rise_time == pytest.approx(tau * math.log(9), rel=1e-4)
    assert info.settling_time == pytest.approx(tau * math.log(50), rel=1e-4)
    assert info.overshoot_pct == 0.0 and info.peak_time == pytest.approx(t[-1])  # farthest from the start: the end


def test_the_defaults_take_the_first_sample_and_the_last_twentieth():
    t = np.linspace(0, 30, 30001)
    info = step_info(t, 5 + 2 * (1 - np.exp(-t)))  # no final, no initial given
    assert info.initial == 5.0 and info.final == pytest.approx(7.0, abs=1e-9)
    assert info.steady_state == info.final  # the mean of the last 5 % of the run
    assert info.rise_time == pytest.approx(math.log(9), rel=1e-4)


def test_an_error_that_undershoots_zero_has_its_overshoot_from_the_closed_form():
    t = np.linspace(0, 20, 20001)
    info = step_info(t, np.exp(-0.5 * t) * np.cos(2 * t), final=0.0)  # from 1 to 0, through zero
    t_min = (math.pi - math.atan(0.25)) / 2
    assert info.overshoot_pct == pytest.approx(100 * math.exp(-0.5 * t_min) * math.cos(math.atan(0.25)), abs=1e-4)


def test_a_signal_inside_its_band_from_the_start_is_settled_at_once():
    t = np.linspace(0, 5, 501)
    info = step_info(t, 1 - 0.01 * np.exp(-t), final=1.0, initial=0.0)
    assert info.settling_time == 0.0


def test_the_band_left_near_the_end_and_the_90_percent_never_reached_are_said():
    t = np.linspace(0, 10, 10001)
    y = 1 - np.exp(-t) + 0.1 * ((t > 9.6) & (t < 9.8))  # leaves the band within the last 5 % of the run, and returns
    info = step_info(t, y, final=1.0, initial=0.0)
    assert math.isnan(info.settling_time) and "within the last 5 %" in info.notes["settling_time"]
    info = step_info(t, 0.5 * (1 - np.exp(-t)), final=1.0, initial=0.0)  # reaches only half way
    assert math.isnan(info.rise_time) and "never reaches 90 %" in info.notes["rise_time"]
    assert math.isnan(info.settling_time) and "outside the 2 % band" in info.notes["settling_time"]


def test_run_metrics_carry_every_signal_the_position_summary_and_their_units():
    from sprayer_cosim.analysis.metrics import ERROR_UNITS, POSITION_UNITS, run_metrics

    t = np.linspace(0.0, 10.0, 10001)
    errors = {name: (k + 1) * np.exp(-t) for k, name in enumerate(ERROR_UNITS)}
    errors["e_x"], errors["e_y"] = 3.0 * np.exp(-t), 4.0 * np.exp(-t)  # |e| = 5 exp(-t)
    m = run_metrics(t, errors)
    assert set(m) == set(ERROR_UNITS) | {"position", "units"}
    for name in ERROR_UNITS:
        assert m[name] == signal_metrics(t, errors[name])  # each signal's own metrics
    assert m["e_v"]["IAE"] == pytest.approx(4.0 * (1 - math.exp(-10.0)), rel=1e-6)
    assert m["e_v"]["max_abs"] == 4.0
    assert m["e_v"]["steady_state_error"] == pytest.approx(4.0 * np.exp(-t[t >= 9.5]).mean())  # the last 5 %
    pos = m["position"]
    assert pos["IAE"] == pytest.approx(5.0 * (1 - math.exp(-10.0)), rel=1e-5)
    assert pos["tail_s"] == 4.0 and pos["end"] == pytest.approx(5.0 * math.exp(-10.0))
    assert pos["tail_mean"] == pytest.approx(5.0 * (math.exp(-6.0) - math.exp(-10.0)) / 4.0, rel=5e-3)
    assert m["units"]["position"] == POSITION_UNITS == {"IAE": "m s", "tail_mean": "m", "end": "m", "tail_s": "s"}
    assert m["units"]["e_x"] == {
        "IAE": "m s", "ISE": "(m)^2 s", "ITSE": "(m)^2 s^2", "ITAE": "m s^2", "rise_time": "s",
        "settling_time": "s", "peak_time": "s", "overshoot_pct": "%", "steady_state_error": "m", "max_abs": "m",
    }  # fmt: skip
    assert m["units"]["e_alpha"]["IAE"] == "rad s" and m["units"]["e_v"]["ISE"] == "(m/s)^2 s"


def test_the_position_summary_of_a_short_run_takes_half_of_it_as_its_tail():
    from sprayer_cosim.analysis.metrics import position_summary

    t = np.linspace(0.0, 2.0, 2001)
    s = position_summary(t, np.ones_like(t), np.zeros_like(t))
    assert s["tail_s"] == 1.0 and s["tail_mean"] == 1.0 and s["end"] == 1.0 and s["IAE"] == pytest.approx(2.0)


def test_no_change_is_judged_against_the_signals_own_scale():
    t = np.linspace(0, 10, 10001)
    # a change of 1e-4 on a signal at 1e6: below 1e-9 of its scale, so no change
    info = step_info(t, 1e6 + 1e-4 * (1 - np.exp(-t)), final=1e6 + 1e-4, initial=1e6)
    reason = "the signal does not change (final value equals initial value)"
    assert info.notes == {k: reason for k in ("rise_time", "settling_time", "peak_time", "overshoot_pct")}
    assert all(math.isnan(x) for x in (info.rise_time, info.settling_time, info.peak_time, info.overshoot_pct))
    # a spike inside the run counts in the scale too; exactly 1e-9 of it is still no change
    y = np.zeros_like(t)
    y[5000] = 1.0
    assert math.isnan(step_info(t, y, final=1e-9, initial=0.0).rise_time)
    # and a step of 1e-12 on a signal of that size is a step: the scale is the signal's, not 1
    info = step_info(t, 1e-12 * (1 - np.exp(-t)), final=1e-12, initial=0.0)
    assert info.rise_time == pytest.approx(math.log(9), rel=1e-3) and not info.notes


def test_signal_metrics_are_json_ready_with_their_reasons():
    import json

    t = np.linspace(0, 10, 1001)
    m = signal_metrics(t, np.zeros_like(t))  # an error that is zero throughout: no step figures
    assert m["rise_time"] is None and m["settling_time"] is None and m["peak_time"] is None
    assert m["overshoot_pct"] is None and m["IAE"] == 0.0 and m["max_abs"] == 0.0
    assert set(m["notes"]) == {"rise_time", "settling_time", "peak_time", "overshoot_pct"}
    assert json.loads(json.dumps(m, allow_nan=False)) == m  # no NaN left
    m = signal_metrics(t, np.exp(-t))
    assert "notes" not in m and m["peak_time"] == 10.0 and m["overshoot_pct"] == 0.0
    assert m["settling_time"] == pytest.approx(math.log(50), abs=0.01) and m["ITAE"] == pytest.approx(1.0, rel=1e-3)
    assert m["steady_state_error"] == pytest.approx(np.exp(-t[t >= 9.5]).mean()) and m["max_abs"] == 1.0
    assert list(m) == ["IAE", "ISE", "ITSE", "ITAE", "rise_time", "settling_time", "peak_time", "overshoot_pct",
                       "steady_state_error", "max_abs"]  # fmt: skip
