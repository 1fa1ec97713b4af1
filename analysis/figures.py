"""Figures of one run (matplotlib, PNG and SVG), readable without the code."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

BOUND = 1.2  # the paper's |v|, |omega| bound (section 5)


def scenario_figure(df: pd.DataFrame, title: str, bound: float = BOUND, u_max: float = 1.0) -> plt.Figure:
    """Six panels: XY path, velocities with bounds, pose errors, duties, tank mass, controller time."""
    fig, ax = plt.subplots(3, 2, figsize=(12, 11), layout="constrained")
    t = df["time"]
    a = ax[0, 0]
    a.plot(df["x_ref"], df["y_ref"], "k--", lw=1, label="reference")
    a.plot(df["x"], df["y"], "C0", lw=1.5, label="robot (FMU)")
    a.plot(df["x"].iloc[0], df["y"].iloc[0], "C0o", label="start")
    a.set(xlabel="x [m]", ylabel="y [m]", title="Path in the plane", aspect="equal")
    a.legend(loc="best", fontsize=8)
    a = ax[0, 1]
    a.plot(t, df["v"], "C0", label="v [m/s]")
    a.plot(t, df["v_ref"], "C0--", lw=1, label="v reference")
    a.plot(t, df["omega"], "C1", label="omega [rad/s]")
    a.plot(t, df["omega_ref"], "C1--", lw=1, label="omega reference")
    for s in (-1, 1):
        a.axhline(s * bound, color="r", lw=0.8, ls=":")
    a.text(t.iloc[-1], bound, f" bound {bound:g}", color="r", va="bottom", ha="right", fontsize=8)
    a.set(xlabel="time [s]", ylabel="speed [m/s] or [rad/s]", title="Linear and angular velocity")
    a.legend(loc="best", fontsize=8)
    a = ax[1, 0]
    a.plot(t, df["e_x"], label="e_x [m]")
    a.plot(t, df["e_y"], label="e_y [m]")
    a.plot(t, df["e_alpha"], label="e_alpha [rad]")
    a.axhline(0, color="k", lw=0.5)
    a.set(xlabel="time [s]", ylabel="error (reference - robot)", title="Pose errors")
    a.legend(loc="best", fontsize=8)
    a = ax[1, 1]
    a.step(t, df["u_L"], where="post", label="u_L")
    a.step(t, df["u_R"], where="post", label="u_R")
    for s in (-1, 1):
        a.axhline(s * u_max, color="r", lw=0.8, ls=":")
    a.set(xlabel="time [s]", ylabel="duty [1] (voltage / U_0)", title="Motor duties and their bounds", ylim=(-1.1, 1.1))
    a.legend(loc="best", fontsize=8)
    a = ax[2, 0]
    a.plot(t, df["m_h"], "C2")
    a.set(xlabel="time [s]", ylabel="herbicide mass [kg]", title="Tank contents")
    if "F_d" in df and np.any(df["F_d"] != 0):
        b = a.twinx()
        b.plot(t, df["F_d"], "C3", lw=1)
        b.set_ylabel("disturbance force F_d [N]", color="C3")
    a = ax[2, 1]
    st = df.dropna(subset=["solve_time"])
    a.plot(st["time"], 1e3 * st["solve_time"], ".", ms=3)
    a.set(xlabel="time [s]", ylabel="controller time [ms]", title="Controller time per control step")
    fig.suptitle(title)
    return fig


def save(fig: plt.Figure, stem: Path) -> list[Path]:
    """Write ``stem.png`` and ``stem.svg``; return both paths."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(".png"), stem.with_suffix(".svg")]
    fig.savefig(paths[0], dpi=110)
    fig.savefig(paths[1])
    plt.close(fig)
    return paths
