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
    assert info.overshoot_pct == 0.0 and math.isnan(info.peak_time)  # no overshoot: no peak (not the run's end)
    assert info.notes == {"peak_time": "no overshoot beyond 0.1 % of the change (0 %): the response does not peak"}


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
    reason = "the signal does not change"
    assert info.notes == {k: reason for k in ("rise_time", "settling_time", "peak_time", "overshoot_pct")}
    assert all(math.isnan(x) for x in (info.rise_time, info.settling_time, info.peak_time, info.overshoot_pct))
    # a spike inside the run counts in the scale too; exactly 1e-9 of it is still no change
    y = np.zeros_like(t)
    y[5000] = 1.0
    assert math.isnan(step_info(t, y, final=1e-9, initial=0.0).rise_time)
    # and a step of 1e-12 on a signal of that size is a step: the scale is the signal's, not 1
    info = step_info(t, 1e-12 * (1 - np.exp(-t)), final=1e-12, initial=0.0)
    assert info.rise_time == pytest.approx(math.log(9), rel=1e-3) and set(info.notes) == {"peak_time"}  # no overshoot


def test_signal_metrics_are_json_ready_with_their_reasons():
    import json

    t = np.linspace(0, 10, 1001)
    m = signal_metrics(t, np.zeros_like(t))  # an error that is zero throughout: no step figures
    assert m["rise_time"] is None and m["settling_time"] is None and m["peak_time"] is None
    assert m["overshoot_pct"] is None and m["IAE"] == 0.0 and m["max_abs"] == 0.0
    assert set(m["notes"]) == {"rise_time", "settling_time", "peak_time", "overshoot_pct"}
    assert json.loads(json.dumps(m, allow_nan=False)) == m  # no NaN left
    m = signal_metrics(t, np.exp(-t))  # a decay that never overshoots: no peak (its farthest point is the end)
    assert m["notes"] == {"peak_time": "no overshoot beyond 0.1 % of the change (0 %): the response does not peak"}
    assert m["peak_time"] is None and m["overshoot_pct"] == 0.0
    assert m["settling_time"] == pytest.approx(math.log(50), abs=0.01) and m["ITAE"] == pytest.approx(1.0, rel=1e-3)
    assert m["steady_state_error"] == pytest.approx(np.exp(-t[t >= 9.5]).mean()) and m["max_abs"] == 1.0
    assert list(m) == ["IAE", "ISE", "ITSE", "ITAE", "rise_time", "settling_time", "peak_time", "overshoot_pct",
                       "steady_state_error", "max_abs", "notes"]  # fmt: skip


def test_a_repeated_time_stamp_and_a_non_finite_value_are_refused_by_name():
    with pytest.raises(MetricError, match=r"^time vector must be strictly increasing$"):
        integral_indices([0.0, 1.0, 1.0, 2.0], [0.0, 0.0, 0.0, 0.0])  # equal stamps are not increasing
    with pytest.raises(MetricError, match=r"^time series holds non-finite values$"):
        integral_indices([0.0, 1.0], [0.0, np.inf])


def test_integer_signals_are_evaluated_as_floats():
    t = np.arange(3)
    e = np.array([10**10, 10**10, 10**10], dtype=np.int64)  # e^2 = 1e20 overflows int64
    m = integral_indices(t, e)
    assert m["ISE"] == pytest.approx(2e20) and m["ITSE"] == pytest.approx(2e20)
    assert signal_metrics(t, np.array([-128, 5, 0], dtype=np.int8))["max_abs"] == 128.0  # |-128| overflows int8


def test_the_first_crossing_interpolates_between_the_samples_that_straddle_it():
    from sprayer_cosim.analysis.metrics import _first_crossing

    t = np.array([0.0, 1.0, 3.0, 4.0])
    assert _first_crossing(t, np.array([0.0, 0.05, 0.45, 1.0]), 0.1) == pytest.approx(1.25)  # 1 + 0.05 / 0.4 x 2
    assert _first_crossing(t, np.array([0.0, 0.5, 0.6, 1.0]), 0.1) == pytest.approx(0.2)  # between the first two
    assert _first_crossing(t, np.array([0.2, 0.3, 0.6, 1.0]), 0.1) == 0.0  # beyond the level from the start
    assert _first_crossing(t, np.array([0.0, 0.1, 0.1, 0.5]), 0.1) == 1.0  # reached exactly at a sample, then held
    assert math.isnan(_first_crossing(t, np.array([0.0, 0.01, 0.02, 0.03]), 0.1))
    # through step_info: a rise on an uneven grid, from a value given as the initial one
    info = step_info(t, np.array([0.0, 0.05, 0.45, 1.0]), final=1.0, initial=0.0)
    t90 = 3.0 + (0.9 - 0.45) / 0.55 * 1.0
    assert info.rise_time == pytest.approx(t90 - 1.25)


def test_the_settling_time_is_the_sample_after_the_last_one_outside_the_band():
    t = np.linspace(0, 10, 1001)
    info = step_info(t, 1 - np.exp(-t), final=1.0, initial=0.0)
    assert info.settling_time == pytest.approx(t[np.flatnonzero(np.exp(-t) > 0.02)[-1] + 1])  # 3.92, past ln 50
    assert info.settling_time == pytest.approx(3.92)
    # a sample exactly on the band's edge is inside it
    y = np.array([0.0, 0.5, 0.75, 0.75, 0.75])
    assert step_info(np.arange(5.0), y, final=1.0, initial=0.0, band=0.25).settling_time == 2.0


@pytest.mark.parametrize(
    ("at", "settled"),
    [(195, None), (194, 195.0), (190, 191.0)],
    ids=["on-the-tail-edge", "just-before-it", "well-before-it"],
)
def test_the_last_twentieth_of_a_run_not_starting_at_zero(at, settled):
    t = np.arange(100.0, 201.0)  # the last 5 % are t >= 195
    y = np.ones_like(t)
    y[0] = 0.0
    y[t == at] = 0.5  # one excursion out of the band
    info = step_info(t, y, final=1.0, initial=0.0)
    if settled is None:
        assert math.isnan(info.settling_time)
        assert info.notes["settling_time"] == (
            "the signal leaves the band within the last 5 % of the run: it does not settle")  # fmt: skip
    else:
        assert info.settling_time == settled and "settling_time" not in info.notes


def test_the_notes_say_which_end_is_outside_the_band():
    t = np.arange(10.0)
    y = np.array([0.0, 1, 1, 1, 1, 1, 1, 1, 1, 0.5])  # outside at the very end
    assert step_info(t, y, final=1.0, initial=0.0).notes["settling_time"] == (
        "the signal is outside the 2 % band at the end of the run")  # fmt: skip
    t = np.arange(100.0)
    y = np.ones_like(t)
    y[0], y[-2] = 0.0, 0.5  # outside one sample before the end: back in, but within the last 5 %
    assert "within the last 5 %" in step_info(t, y, final=1.0, initial=0.0).notes["settling_time"]
    y = 0.5 * np.minimum(t, 5.0) / 5.0  # half way
    assert step_info(t, y, final=1.0, initial=0.0).notes["rise_time"] == "the signal never reaches 90 % of its change"


def test_no_change_still_gives_the_steady_state_the_initial_and_the_final_values():
    t = np.linspace(0, 1, 11)
    info = step_info(t, np.full(11, 2.0))
    assert (info.steady_state, info.initial, info.final) == (2.0, 2.0, 2.0)
    info = step_info(t, np.full(11, 2.0), final=3.0 + 1e-12, initial=3.0)
    assert info.steady_state == 2.0 and info.initial == 3.0 and info.final == 3.0 + 1e-12
    d = info.as_dict()
    assert d["steady_state"] == 2.0 and d["initial"] == 3.0 and set(d["notes"]) == {
        "rise_time", "settling_time", "peak_time", "overshoot_pct"}  # fmt: skip


def test_the_steady_state_is_the_mean_over_the_last_fraction_of_the_runs_own_span():
    from sprayer_cosim.analysis.metrics import steady_state_value

    t = np.arange(100.0, 201.0)
    y = t.copy()
    assert steady_state_value(t, y) == pytest.approx(np.mean(np.arange(195.0, 201.0)))  # t >= 195
    assert steady_state_value(t, y, fraction=0.2) == pytest.approx(np.mean(np.arange(180.0, 201.0)))


def test_the_position_tail_defaults_to_four_seconds_and_includes_its_first_sample():
    from sprayer_cosim.analysis.metrics import position_error, position_summary

    t = np.arange(0.0, 11.0)
    e_x = np.where(t == 6.0, 7.0, 1.0)  # the tail's first sample, t = 10 - 4
    pos = position_error(t, e_x, np.zeros_like(t))
    assert pos.tail_mean == pytest.approx((7.0 + 4 * 1.0) / 5)
    assert position_error(t, e_x, np.zeros_like(t), tail=3.0).tail_mean == 1.0
    # a short run that does not start at 0: the tail is half its span, 2 s of t = 10..14
    t = np.arange(10.0, 14.5, 0.5)
    e_x = np.where(t >= 12.0, 1.0, 3.0)
    s = position_summary(t, e_x, np.zeros_like(t))
    assert s["tail_s"] == 2.0 and s["tail_mean"] == 1.0


def test_small_integer_types_are_evaluated_as_floats_not_in_their_own_type():
    from sprayer_cosim.analysis.metrics import position_error, position_summary, steady_state_value

    t = np.arange(-100, 101, 10, dtype=np.int8)  # t[-1] - t[0] = 200 overflows int8
    y = np.arange(t.size, dtype=np.int8)
    tf = t.astype(float)
    assert steady_state_value(t, y) == steady_state_value(tf, y.astype(float)) == 19.5  # the last 10 of 200: t >= 90
    assert position_summary(t, y, y)["tail_s"] == 4.0
    e_x, e_y = np.full(t.size, 100, dtype=np.int8), np.ones(t.size, dtype=np.int8)  # int8's hypot is float16's
    assert position_error(tf, e_x, e_y).end == pytest.approx(math.hypot(100, 1), rel=1e-12)


def test_a_wrapping_angle_gets_no_time_domain_figure_across_the_wrap():
    """The circle's e_alpha wraps from -pi to pi on its way: a 10-90 % crossing there would be an artefact."""
    t = np.linspace(0.0, 4.0, 401)
    unwrapped = 1.5 - 1.0 * t  # from 1.5 rad down through -pi at t = 4.64... wraps once here at -pi
    angle = (unwrapped + 2.5 + np.pi) % (2 * np.pi) - np.pi
    info = step_info(t, angle, final=0.0, angle=True)
    jump = t[1 + np.flatnonzero(np.abs(np.diff(angle)) > np.pi)[0]]
    assert all(math.isnan(getattr(info, k)) for k in ("rise_time", "settling_time", "peak_time", "overshoot_pct"))
    assert info.notes["rise_time"] == f"the angle wraps (by 2 pi) at t = {jump:.3g} s: no figure across the wrap"
    assert not math.isnan(step_info(t, angle, final=0.0).rise_time)  # the same numbers as a non-angle: computed
    smooth = step_info(t, 1.5 * np.exp(-t), final=0.0, angle=True)  # an angle that does not wrap: computed
    assert smooth.rise_time == pytest.approx(math.log(9), rel=1e-2)


def test_a_signal_that_swings_and_returns_has_no_step_to_time():
    t = np.linspace(0.0, 10.0, 1001)
    y = 0.695 * np.sin(np.pi * t / 10.0) ** 2  # 0 out to 0.695 and back to 0, as the circle's e_y
    info = step_info(t, y, final=0.0)
    reason = "the signal ends near where it began (0 to 0) after a swing of 0.695: no step to time"
    assert info.notes == dict.fromkeys(("rise_time", "settling_time", "peak_time", "overshoot_pct"), reason)
    # a change just above 5 % of the swing is a step again
    step = step_info(t, y + 0.036 * t / 10.0, final=0.036, initial=0.0)
    assert "rise_time" not in step.notes or "no step" not in step.notes["rise_time"]


def test_an_overshoot_below_the_tolerance_is_none_and_a_peak_at_the_end_is_no_peak():
    t = np.linspace(0.0, 6.0, 601)
    tiny = 1.0 - np.exp(-3 * t) + 6e-11 * np.exp(-((t - 5.69) ** 2) / 0.01)  # omega's 6e-11 "overshoot"
    info = step_info(t, tiny, final=1.0, initial=0.0)
    assert info.overshoot_pct == 0.0 and math.isnan(info.peak_time)
    assert info.notes["peak_time"].startswith("no overshoot beyond 0.1 % of the change")
    rising = 1.2 * (1.0 - np.exp(-t / 4.0))  # still rising at the end, past its "final" 0.5: the peak is the end
    late = step_info(t, rising, final=0.5, initial=0.0)
    assert math.isnan(late.peak_time) and late.overshoot_pct > 0
    assert late.notes["peak_time"] == "the largest excursion is at the run's last sample: the signal is still moving"
    real = step_info(t, 1.0 - np.exp(-2 * t) * np.cos(3 * t), final=1.0, initial=0.0)  # a real overshoot
    t_peak = (math.pi - math.atan(2 / 3)) / 3  # d/dt of e^(-2t) cos 3t is zero where tan 3t = -2/3
    assert real.peak_time == pytest.approx(t_peak, abs=0.01) and "peak_time" not in real.notes
