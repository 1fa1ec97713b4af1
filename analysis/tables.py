"""The paper's tables beside ours: Table 2, Table 3, the disturbance figures, the time-domain figures.

Inputs are plain results (per scenario a time-series DataFrame with DESIGN.md's
columns), so runs made by any tool can be compared. The paper's values live
in ``analysis/data/paper_values.csv`` with their table and place in the paper.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from importlib import resources

import numpy as np
import pandas as pd

from analysis.metrics import integral_indices, step_info

TABLE_TITLES = {
    "table2": "Table 2: velocity tracking (velocity-step), integral indices of the velocity errors",
    "table3": "Table 3: circle tracking (circle), integral indices of the pose errors",
    "disturbance": "Section 5.1 / Fig. 14: circle with spraying and a 1 N force step at t = 2 s",
    "timedomain": "Time-domain figures: rise (10-90 %), settling (2 %), peak time, overshoot",
}
SET_POINTS = {"v": 1.0, "omega": 1.0}  # velocity-step set-point (paper section 5)


def paper_values() -> pd.DataFrame:
    """The paper's published figures, one row per (table, scenario, signal, metric)."""
    with resources.files("analysis.data").joinpath("paper_values.csv").open() as f:
        return pd.read_csv(f)


def our_value(runs: Mapping[str, pd.DataFrame], scenario: str, signal: str, metric: str) -> float:
    """Our figure for one row of the paper's tables, computed from the time series."""
    df = runs.get(scenario)
    if df is None:
        return math.nan
    t = df["time"].to_numpy()
    if signal.startswith("mean("):
        parts = signal[5:-1].split(";")
        return float(np.mean([our_value(runs, scenario, p, metric) for p in parts]))
    y = df[signal].to_numpy()
    if metric in ("IAE", "ISE", "ITSE", "ITAE"):
        return integral_indices(t, y)[metric]
    if signal in SET_POINTS:
        info = step_info(t, y, final=SET_POINTS[signal], initial=0.0)
    else:
        info = step_info(t, y, final=0.0)
    return float(getattr(info, metric))


def comparison(runs: Mapping[str, pd.DataFrame], table: str | None = None) -> pd.DataFrame:
    """Every row of the paper's tables (or of one ``table``) with paper, ours, difference and ratio."""
    pv = paper_values()
    if table is not None:
        pv = pv[pv["table"] == table]
    rows = []
    for r in pv.itertuples(index=False):
        ours = our_value(runs, r.scenario, r.signal, r.metric)
        rows.append(
            {
                "table": r.table,
                "scenario": r.scenario,
                "signal": r.signal,
                "metric": r.metric,
                "paper": r.value,
                "ours": ours,
                "difference": ours - r.value,
                "ratio": ours / r.value if r.value else math.nan,
                "source": r.source,
            }
        )
    return pd.DataFrame(rows)


def to_markdown(df: pd.DataFrame, columns: list[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table (no extra dependency)."""
    columns = columns or list(df.columns)
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join(" --- " for _ in columns) + "|"]
    for _, row in df[columns].iterrows():
        lines.append("| " + " | ".join(_fmt(row[c]) for c in columns) + " |")
    return "\n".join(lines)


def _fmt(v) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        return f"{v:.4g}"
    return str(v)
