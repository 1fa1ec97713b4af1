"""The paper's numbers checked against each other: where its own figures cannot all hold, with the arithmetic.

Each check reads the values from ``analysis/data/paper_values.csv`` (kept as the
paper prints them) and returns a sentence only when the check fails, so a
corrected transcription would silence it.
"""

from __future__ import annotations

import pandas as pd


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
        out.append(
            f"**Table 3, ITSE of {odd} = {itse:g}.** ITSE/ISE, the squared error's mean time, is "
            f"{ratios[odd]:.2f} s for {odd} against {', '.join(f'{r:.2f} s' for r in others)} for the other errors of "
            f"the same run; {itse / 10:g} would give {ratios[odd] / 10:.2f} s. Likely a misplaced decimal point; "
            "the tables keep the printed value."
        )
    # 2. |e| < 1 rad means e^2 <= |e|: ISE cannot exceed IAE
    for table, scenario in (("table2", "velocity-step"), ("table3", "circle"), ("disturbance", "circle-disturbed")):
        for signal in sorted(set(pv[(pv.table == table)].signal)):
            iae, ise = _value(pv, table, signal, "IAE", scenario), _value(pv, table, signal, "ISE", scenario)
            if ise > iae:
                out.append(
                    f"**{scenario}, IAE of {signal} = {iae:g}** is below its own ISE = {ise:g}. For errors below 1 "
                    "(rad, m or m/s), e^2 <= |e| at every instant, so ISE <= IAE: the two cannot both hold."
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
    return out
