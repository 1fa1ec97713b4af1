"""Performance metrics of docs/design.md section 5, on any recorded time series.

Integral indices use the trapezoidal rule on the recorded grid. Time-domain
figures follow MATLAB's ``stepinfo`` conventions: rise time 10-90 % of the
change, settling time into a 2 % band of the change for good, peak time at
the largest excursion from the initial value, overshoot beyond the final value
in per cent of the change. A figure that cannot be computed is NaN, and
:attr:`StepInfo.notes` says why; bad input raises :class:`MetricError`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


class MetricError(ValueError):
    """The time series cannot be evaluated (empty, non-monotonic, mismatched)."""


def _check(t, e) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    if t.ndim != 1 or e.shape != t.shape:
        raise MetricError(f"time has shape {t.shape} and signal {e.shape}; expected equal 1-D shapes")
    if t.size < 2:
        raise MetricError(f"a time series needs at least 2 samples, got {t.size}")
    if not np.all(np.diff(t) > 0):
        raise MetricError("time vector must be strictly increasing")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(e))):
        raise MetricError("time series holds non-finite values")
    return t, e


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def iae(t, e) -> float:
    """Integral of |e| dt."""
    t, e = _check(t, e)
    return _trapz(np.abs(e), t)


def ise(t, e) -> float:
    """Integral of e^2 dt."""
    t, e = _check(t, e)
    return _trapz(e**2, t)


def itse(t, e) -> float:
    """Integral of t e^2 dt."""
    t, e = _check(t, e)
    return _trapz(t * e**2, t)


def itae(t, e) -> float:
    """Integral of t |e| dt."""
    t, e = _check(t, e)
    return _trapz(t * np.abs(e), t)


def integral_indices(t, e) -> dict[str, float]:
    """IAE, ISE, ITSE and ITAE of the error ``e`` over ``t``."""
    return {"IAE": iae(t, e), "ISE": ise(t, e), "ITSE": itse(t, e), "ITAE": itae(t, e)}


def steady_state_value(t, y, fraction: float = 0.05) -> float:
    """Mean of the last ``fraction`` of the run (by time)."""
    t, y = _check(t, y)
    tail = t >= t[-1] - fraction * (t[-1] - t[0])
    return float(np.mean(y[tail]))


@dataclasses.dataclass(frozen=True)
class StepInfo:
    """Time-domain figures of a response from ``initial`` towards ``final``."""

    rise_time: float
    settling_time: float
    peak_time: float
    overshoot_pct: float
    steady_state: float
    initial: float
    final: float
    notes: dict[str, str] = dataclasses.field(default_factory=dict)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _first_crossing(t: np.ndarray, progress: np.ndarray, level: float) -> float:
    """First time ``progress`` (0 at start, 1 at the final value) reaches ``level``, interpolated."""
    idx = np.flatnonzero(progress >= level)
    if idx.size == 0:
        return math.nan
    k = idx[0]
    if k == 0:
        return float(t[0])
    p0, p1 = progress[k - 1], progress[k]
    return float(t[k - 1] + (level - p0) / (p1 - p0) * (t[k] - t[k - 1]))


#: A step smaller than this share of the signal's own swing is no step to time (the signal returns near its start).
STEP_OF_SWING = 0.05
#: An overshoot below this share of the step is none: a response that reaches its final value without peaking.
OVERSHOOT_TOL = 1e-3
TIME_DOMAIN = ("rise_time", "settling_time", "peak_time", "overshoot_pct")


def step_info(
    t, y, final: float | None = None, initial: float | None = None, band: float = 0.02, angle: bool = False
) -> StepInfo:
    """Rise (10-90 %), settling (``band``), peak time and overshoot of ``y``.

    ``final`` defaults to the mean of the last 5 % of the run and ``initial``
    to ``y[0]``. Works for rising and falling responses (an error decaying to 0).
    A figure the signal cannot carry is NaN with its reason in ``notes``:

    - an ``angle`` that wraps (jumps by more than pi between samples): no
      time-domain figure is computed across the wrap;
    - a change below ``STEP_OF_SWING`` of the signal's own largest excursion
      from its start (it swings and comes back): no step to time;
    - an overshoot below ``OVERSHOOT_TOL`` of the change counts as none (0 %),
      and then there is no peak; nor is there one at the run's last sample
      (the signal is still moving there).
    """
    t, y = _check(t, y)
    y0 = float(y[0]) if initial is None else float(initial)
    yf = steady_state_value(t, y) if final is None else float(final)
    ss = steady_state_value(t, y)
    delta = yf - y0
    notes: dict[str, str] = {}
    swing = float(np.max(np.abs(y - y0)))
    scale = max(np.max(np.abs(y)), abs(yf), abs(y0), 1e-300)
    reason = ""
    wraps = np.flatnonzero(np.abs(np.diff(y)) > math.pi) if angle else []
    if len(wraps):
        reason = f"the angle wraps (by 2 pi) at t = {t[wraps[0] + 1]:.3g} s: no figure across the wrap"
    elif swing <= 1e-9 * scale:
        reason = "the signal does not change"
    elif abs(delta) <= STEP_OF_SWING * swing:
        reason = (
            f"the signal ends near where it began ({y0:.3g} to {yf:.3g}) after a swing of {swing:.3g}: no step to time"
        )
    if reason:
        notes = dict.fromkeys(TIME_DOMAIN, reason)
        return StepInfo(math.nan, math.nan, math.nan, math.nan, ss, y0, yf, notes)
    progress = (y - y0) / delta
    t10 = _first_crossing(t, progress, 0.1)
    t90 = _first_crossing(t, progress, 0.9)
    rise = t90 - t10
    if math.isnan(rise):
        notes["rise_time"] = "the signal never reaches 90 % of its change"
    outside = np.abs(y - yf) > band * abs(delta)
    if outside[-1]:
        settling = math.nan
        notes["settling_time"] = f"the signal is outside the {100 * band:g} % band at the end of the run"
    else:
        idx = np.flatnonzero(outside)
        settling = float(t[0]) if idx.size == 0 else float(t[idx[-1] + 1])
        tail = t >= t[-1] - 0.05 * (t[-1] - t[0])
        if np.any(outside[tail]):
            settling = math.nan
            notes["settling_time"] = "the signal leaves the band within the last 5 % of the run: it does not settle"
    excess = float(np.max(progress) - 1.0)
    over = 100.0 * excess if excess > OVERSHOOT_TOL else 0.0
    k_peak = int(np.argmax(np.abs(y - y0)))
    peak = float(t[k_peak])
    if excess <= OVERSHOOT_TOL:
        peak = math.nan
        notes["peak_time"] = (
            f"no overshoot beyond {100 * OVERSHOOT_TOL:g} % of the change ({100 * max(excess, 0.0):.2g} %): "
            "the response does not peak"
        )
    elif k_peak == len(t) - 1:
        peak = math.nan
        notes["peak_time"] = "the largest excursion is at the run's last sample: the signal is still moving"
    return StepInfo(rise, settling, peak, over, ss, y0, yf, notes)


def signal_metrics(t, e, angle: bool = False) -> dict:
    """Every metric of docs/design.md section 5 for one error signal (JSON-ready; NaN as None).

    ``angle``: the signal is an angle (wrapped to (-pi, pi]): its time-domain figures are not computed across a wrap.
    """
    out: dict = dict(integral_indices(t, e))
    info = step_info(t, e, final=0.0, angle=angle)
    out.update(
        rise_time=info.rise_time,
        settling_time=info.settling_time,
        peak_time=info.peak_time,
        overshoot_pct=info.overshoot_pct,
        steady_state_error=info.steady_state,
        max_abs=float(np.max(np.abs(np.asarray(e, dtype=float)))),
    )
    if info.notes:
        out["notes"] = info.notes
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}


@dataclasses.dataclass(frozen=True)
class PositionError:
    """The distance to the reference point over a run: its IAE, its mean over the final stretch, its last value."""

    iae: float  # m s
    tail_mean: float  # m
    end: float  # m


def position_error(t, e_x, e_y, tail: float = 4.0) -> PositionError:
    """|(e_x, e_y)| summarised; ``tail`` is the final stretch [s] the mean is taken over."""
    t = np.asarray(t, float)
    pos = np.hypot(np.asarray(e_x, float), np.asarray(e_y, float))
    last = t >= t[-1] - tail
    return PositionError(iae(t, pos), float(pos[last].mean()), float(pos[-1]))


#: Units of the error signals of docs/design.md section 6.
ERROR_UNITS = {"e_x": "m", "e_y": "m", "e_alpha": "rad", "e_v": "m/s", "e_omega": "rad/s"}


def metric_units(unit: str) -> dict[str, str]:
    """The unit of each metric of :func:`signal_metrics` for a signal in ``unit`` (time in s)."""
    return {
        "IAE": f"{unit} s",
        "ISE": f"({unit})^2 s",
        "ITSE": f"({unit})^2 s^2",
        "ITAE": f"{unit} s^2",
        "rise_time": "s",
        "settling_time": "s",
        "peak_time": "s",
        "overshoot_pct": "%",
        "steady_state_error": unit,
        "max_abs": unit,
    }


POSITION_UNITS = {"IAE": "m s", "tail_mean": "m", "end": "m", "tail_s": "s"}


def position_summary(t, e_x, e_y) -> dict[str, float]:
    """The position-error summary of a run, over a final stretch of min(4 s, half the run)."""
    t = np.asarray(t, float)
    tail = min(4.0, float(t[-1] - t[0]) / 2)
    pos = position_error(t, e_x, e_y, tail=tail)
    return {"IAE": pos.iae, "tail_mean": pos.tail_mean, "end": pos.end, "tail_s": tail}


def run_metrics(t, errors) -> dict:
    """``metrics.json``: every metric of every error signal, the position summary, and their units.

    ``errors`` maps the names of :data:`ERROR_UNITS` to their time series.
    """
    out: dict = {name: signal_metrics(t, errors[name], angle=ERROR_UNITS[name] == "rad") for name in ERROR_UNITS}
    out["position"] = position_summary(t, errors["e_x"], errors["e_y"])
    out["units"] = {name: metric_units(u) for name, u in ERROR_UNITS.items()} | {"position": POSITION_UNITS}
    return out


def supply_summary(t, u_L, u_R, i_L, i_R, U_bat=None, SoC=None) -> dict:
    """What a run drew from its supply: the energy [Wh], the peak current, and the battery's end (where recorded).

    The drives draw I_bat = u_L i_L + u_R i_R (their PWM averaged, lossless)
    at the terminal voltage U_bat; the energy is the trapezoidal integral of
    U_bat I_bat over the run, a current fed back (braking) counted as
    returned to the pack. Without a U_bat column (a plant that has none) the
    energy is n/a.
    """
    t = np.asarray(t, float)
    i_bat = np.asarray(u_L, float) * np.asarray(i_L, float) + np.asarray(u_R, float) * np.asarray(i_R, float)
    out = {
        "max_abs_motor_current_A": float(np.max(np.abs(np.concatenate([np.asarray(i_L), np.asarray(i_R)])))),
        "max_supply_current_A": float(np.max(i_bat)),
        "energy_Wh": None,
        "U_bat_min_V": None,
        "SoC_end": None,
    }
    if U_bat is not None:
        out["energy_Wh"] = _trapz(np.asarray(U_bat, float) * i_bat, t) / 3600.0
        out["U_bat_min_V"] = float(np.min(U_bat))
    if SoC is not None:
        out["SoC_end"] = float(np.asarray(SoC)[-1])
    return out
