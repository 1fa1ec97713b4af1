"""The paper's numbers checked against each other: where its own figures cannot all hold, with the arithmetic.

Each check reads the values from ``analysis/data/paper_values.csv`` (kept as the
paper prints them) and returns a sentence only when the check fails, so a
corrected transcription would silence it.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

#: the paper's |v| bound (section 4.1) and its circle's start: reference at (1, 0), robot at the origin (section 5)
V_BOUND = 1.2


def earliest_settling(band: float = 0.02, v_bound: float = V_BOUND) -> float:
    """When e_x of the paper's circle can first be inside its ``band`` [s], for any robot within |v| <= ``v_bound``.

    The reference's x is cos 2t from 1, the robot's x starts at 0 and moves
    at most ``v_bound`` t: e_x >= cos 2t - v_bound t. The bound first drops to
    ``band`` (the 2 % band of the change 1) at the root of cos 2t - v_bound t = band.
    """
    lo, hi = 0.0, math.pi / 4
    for _ in range(80):  # bisection: the bound falls monotonically on [0, pi/4]
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if math.cos(2 * mid) - v_bound * mid > band else (lo, mid)
    return 0.5 * (lo + hi)


def _value(pv: pd.DataFrame, table: str, signal: str, metric: str, scenario: str | None = None) -> float:
    rows = pv[(pv.table == table) & (pv.signal == signal) & (pv.metric == metric)]
    if scenario is not None:
        rows = rows[rows.scenario == scenario]
    return float(rows.value.iloc[0]) if len(rows) else float("nan")


def paper_inconsistencies(pv: pd.DataFrame) -> list[str]:
    """Sentences on the paper's values that contradict its other values, each with its arithmetic."""
    out = []
    # 1. Table 3: ITSE/ISE is a weighted mean time of the squared error; one row stands apart by 10x
    ratios = {s: _value(pv, "table3", s, "ITSE") / _value(pv, "table3", s, "ISE") for s in ("e_x", "e_y", "e_alpha")}
    odd = max(ratios, key=ratios.get)
    others = [r for s, r in ratios.items() if s != odd]
    if ratios[odd] > 5 * max(others):
        itse = _value(pv, "table3", odd, "ITSE")
        column = [_value(pv, "table3", s, "ITSE") for s in ("e_x", "e_y", "e_alpha")]
        average = _value(pv, "text", "mean(e_x;e_y;e_alpha)", "ITSE", "circle")
        printed, shifted = float(np.mean(column)), float(np.mean([c / 10 if c == itse else c for c in column]))
        arithmetic = (
            f" The paper's own average ITSE, {average:g}, is the mean of the column with the printed {itse:g} "
            f"({printed:.7f}; with {itse / 10:g} it would be {shifted:.7f}): the value was in the paper's arithmetic, "
            "not only a slip in print."
            if abs(average - printed) <= 1e-6
            else ""
        )
        out.append(
            f"**Table 3, ITSE of {odd} = {itse:g}.** ITSE/ISE, the squared error's mean time, is "
            f"{ratios[odd]:.2f} s for {odd} against {', '.join(f'{r:.2f} s' for r in others)} for the other errors of "
            f"the same run; {itse / 10:g} would give {ratios[odd] / 10:.2f} s: a decimal point out of place, it seems."
            f"{arithmetic} The tables keep the printed value."
        )
    # 2. errors that stay below 1 have e^2 <= |e|: their ISE cannot exceed their IAE
    for table, scenario in (("table2", "velocity-step"), ("table3", "circle"), ("disturbance", "circle-disturbed")):
        for signal in sorted(set(pv[(pv.table == table)].signal)):
            iae, ise = _value(pv, table, signal, "IAE", scenario), _value(pv, table, signal, "ISE", scenario)
            if ise > iae:
                peak = _value(pv, "text", signal, "max_abs", "circle")
                said = (
                    f" The paper puts the largest {signal} of its circle at {peak:g} (Fig. 10, before the "
                    "disturbance), so by its own account the error stays below 1"
                    if peak == peak
                    else " That holds where the error stays below 1, which the paper does not say of this run"
                )
                out.append(
                    f"**{scenario}, IAE of {signal} = {iae:g}** is below its own ISE = {ise:g}. Where |e| <= 1 "
                    f"(rad, m or m/s) at every instant, e^2 <= |e|, so ISE <= IAE.{said}: the two cannot both hold. "
                    "(Ours start elsewhere: our circle begins with e_alpha = pi/2 = 1.57 rad, and e_x = 1 m.)"
                )
    # 3. the text quotes two maxima for the same index
    table_itae, text_itae = _value(pv, "disturbance", "e_y", "ITAE"), _value(pv, "text", "e_y", "ITAE")
    if table_itae == table_itae and text_itae == text_itae and table_itae != text_itae:
        out.append(
            f"**Section 5.1, ITAE of e_y with the disturbance:** the text gives {table_itae:g} as the maximum ITAE "
            f"(along Y, with the disturbance), and two sentences later {text_itae:g} for the same biggest error."
        )
    # 4. a unit step from rest: the error is >= 0.1 until the 90 % point, so IAE >= 0.1 t_90 >= 0.1 t_rise
    for signal, error in (("v", "e_v"), ("omega", "e_omega")):
        rise = _value(pv, "timedomain", signal, "rise_time", "velocity-step")
        iae = _value(pv, "table2", error, "IAE")
        if iae < 0.1 * rise:
            out.append(
                f"**Table 2, IAE of {error} = {iae:g}.** From rest to the set-point 1, the error stays at or above "
                f"0.1 until the response reaches 90 %, which takes at least the 10-90 % rise time, {rise:g} s by the "
                f"paper: so IAE >= 0.1 x {rise:g} = {0.1 * rise:.5f}, above the quoted {iae:g}. Table 2 and the "
                "rise time cannot both hold."
            )
    # 5. Fig. 10 on the circle: within |v| <= 1.2 the robot cannot close e_x as fast as the quoted settling
    settle, bound = _value(pv, "timedomain", "e_x", "settling_time", "circle"), earliest_settling()
    if settle < bound:
        out.append(
            f"**Fig. 10, settling time of e_x = {settle:g} s.** The circle's reference starts at (1, 0) and the robot "
            f"at the origin; within the paper's own |v| <= {V_BOUND:g} m/s its x moves at most {V_BOUND:g} t, so "
            f"e_x >= cos 2t - {V_BOUND:g} t, which stays above the 2 % band (0.02) until t = {bound:.3f} s: no robot "
            "that holds the bound, however light, settles sooner. The 2 m/s the circle itself demands is a second, "
            "separate reason."
        )
    # 6. Fig. 9: a 10-90 % rise from rest to the set-point 1 starts with the error at 1
    for signal, error in (("v", "e_v"), ("omega", "e_omega")):
        peak = _value(pv, "text", error, "max_abs", "velocity-step")
        rise = _value(pv, "timedomain", signal, "rise_time", "velocity-step")
        if peak < 0.9 and rise == rise:
            out.append(
                f"**Fig. 9, maximum |{error}| = {peak:g}.** The paper's {signal} rises 10-90 % in {rise:g} s from "
                f"rest to the set-point 1 (Fig. 8), so {error} = 1 - {signal} is at least 0.9 until the 10 % point: "
                f"its maximum cannot be {peak:g}."
            )
    return out
