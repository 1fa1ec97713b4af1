"""The report's computed sentences: each one follows from the numbers printed beside it.

Nothing here states a figure that is not in its inputs, and every comparison
word ("lower", "higher", "better on both") is chosen by the numbers. The
tests parse these sentences back and check them against the tables.
"""

from __future__ import annotations

import math

import pandas as pd

#: The signals a controller comparison judges on, by scenario mode: (column, what it is)
COMPARED = {
    "velocity": [("IAE e_v [m]", "IAE(e_v)"), ("IAE e_omega [rad]", "IAE(e_omega)")],
    "tracking": [
        ("IAE position [m s]", "IAE(position)"),
        ("IAE e_alpha [rad s]", "IAE(e_alpha)"),
        ("effort [s]", "effort"),
    ],
}


#: two figures within this relative difference are called equal (neither controller is better on that signal)
TIE = 1e-3


def tie(a: float, b: float) -> bool:
    return abs(a - b) <= TIE * max(abs(a), abs(b))


def relative(a: float, b: float) -> str:
    """``a`` against ``b`` in words: 'lower by 31 %', 'higher by 2.1x', 'equal within 0.1 %'."""
    if not (math.isfinite(a) and math.isfinite(b)):
        return "not comparable"
    if tie(a, b):
        return f"equal within {100 * TIE:g} %"
    if a < b:
        return f"lower by {100 * (1 - a / b):.2g} %"
    return f"higher by {a / b:.2g}x" if a / b >= 2 else f"higher by {100 * (a / b - 1):.2g} %"


def controller_findings(table: pd.DataFrame) -> list[str]:
    """One sentence per (scenario, other controller): every compared signal, then a verdict, then the cost.

    ``table`` is :func:`analysis.tables.controller_comparison`'s: the MPC's row first in each scenario.
    """
    out = []
    for scenario, rows in table.groupby("scenario", sort=False):
        mpc, others = rows.iloc[0], rows.iloc[1:]
        signals = COMPARED["velocity" if mpc.get("mode") == "velocity" else "tracking"]
        for _, o in others.iterrows():
            parts, mpc_better, other_better = [], [], []
            for col, label in signals:
                a, b = float(mpc[col]), float(o[col])
                parts.append(f"{label} {a:.4g} (MPC) against {b:.4g} ({o['controller']}), the MPC's {relative(a, b)}")
                if not tie(a, b):
                    (mpc_better if a < b else other_better).append(label)
            if not other_better and not mpc_better:
                verdict = "the two are equal on every signal"
            elif not other_better:
                verdict = f"the MPC is better on {'both' if len(signals) == 2 else 'all'} of them" + (
                    "" if len(mpc_better) == len(signals) else f" but {len(signals) - len(mpc_better)}, a tie"
                )
            elif not mpc_better:
                verdict = f"{o['controller']} is better on {'both' if len(signals) == 2 else 'all'} of them"
            else:
                verdict = (
                    f"neither is better on every signal: the MPC on {', '.join(mpc_better)}, "
                    f"{o['controller']} on {', '.join(other_better)}"
                )
            t_mpc, t_o = float(mpc["controller median [ms]"]), float(o["controller median [ms]"])
            cost = (
                f"the MPC costs {t_mpc / t_o:.0f}x more time per step ({t_mpc:.2f} ms against {t_o:.3f} ms)"
                if t_o > 0
                else f"the MPC takes {t_mpc:.2f} ms per step"
            )
            out.append(f"**{scenario}**: {'; '.join(parts)}. So {verdict}; {cost}.")
    return out


def factor_counts(comparison: pd.DataFrame) -> dict[str, int]:
    """How many of the paper's values our figures meet within a factor of 2, and how many are 10x or more off."""
    r = comparison["ratio"].astype(float)
    r = r[r.notna() & (r > 0)]
    within2 = int(((r >= 0.5) & (r <= 2.0)).sum())
    off10 = int(((r >= 10) | (r <= 0.1)).sum())
    return {
        "compared": int(len(r)),
        "within_2x": within2,
        "off_10x": off10,
        "undefined": int(comparison["ratio"].isna().sum()),
    }
