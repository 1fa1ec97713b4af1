"""The paper's tables beside ours: Table 2, Table 3, the disturbance figures, the time-domain figures.

Inputs are plain results (per scenario a time-series DataFrame with docs/design.md's
columns), so runs made by any tool can be compared. The paper's values live
in ``analysis/data/paper_values.csv`` with their table and place in the paper.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from importlib import resources

import numpy as np
import pandas as pd

from sprayer_cosim.analysis.metrics import (
    ERROR_UNITS,
    integral_indices,
    metric_units,
    position_error,
    position_summary,
    step_info,
)

#: the units of the signals the paper's tables name that are not tracking errors (the time-domain rows' speeds)
SIGNAL_UNITS = {**ERROR_UNITS, "v": "m/s", "omega": "rad/s"}


def unit_of(signal: str, metric: str) -> str:
    """A table row's unit: its metric's of its signal (IAE of e_v in m/s s = m, a rise time in s)."""
    return metric_units(SIGNAL_UNITS.get(signal, "")).get(metric, "") if signal in SIGNAL_UNITS else ""


TABLE_TITLES = {
    "table2": "Table 2: velocity tracking (velocity-step), integral indices of the velocity errors",
    "table3": "Table 3: circle tracking (circle, an assumed reading), integral indices of the pose errors",
    "disturbance": (
        "Section 5.1 / Fig. 14: circle with spraying and a 1 N force step at t = 2 s (circle-disturbed, an assumed "
        "reading)"
    ),
    "velocity_disturbance": (
        "Section 5.1 / Fig. 13: the velocity set-point with spraying and a 1 N force step at t = 2 s, "
        "the averages over e_v and e_omega (the force's sign assumed)"
    ),
    "timedomain": "Time-domain figures: rise (10-90 %), settling (2 %), peak time, overshoot",
}
SET_POINTS = {"v": 1.0, "omega": 1.0}  # velocity-step set-point (paper section 5)


def paper_values() -> pd.DataFrame:
    """The paper's published figures, one row per (table, scenario, signal, metric)."""
    with resources.files("sprayer_cosim.analysis.data").joinpath("paper_values.csv").open() as f:
        return pd.read_csv(f)


def our_value(runs: Mapping[str, pd.DataFrame], scenario: str, signal: str, metric: str) -> float:
    """Our figure for one row of the paper's tables, computed from the time series."""
    return our_figure(runs, scenario, signal, metric)[0]


def our_figure(runs: Mapping[str, pd.DataFrame], scenario: str, signal: str, metric: str) -> tuple[float, str]:
    """Our figure for one row of the paper's tables, and why it is undefined where it is (else "")."""
    df = runs.get(scenario)
    if df is None:
        return math.nan, f"no {scenario} run"
    t = df["time"].to_numpy()
    if signal.startswith("mean("):
        parts = signal[5:-1].split(";")
        return float(np.mean([our_value(runs, scenario, p, metric) for p in parts])), ""
    y = df[signal].to_numpy()
    if metric in ("IAE", "ISE", "ITSE", "ITAE"):
        return integral_indices(t, y)[metric], ""
    if metric == "max_abs":
        return float(np.max(np.abs(y))), ""
    if signal in SET_POINTS:
        info = step_info(t, y, final=SET_POINTS[signal], initial=0.0)
    else:
        info = step_info(t, y, final=0.0, angle=signal == "e_alpha")
    return float(getattr(info, metric)), info.notes.get(metric, "")


def comparison(runs: Mapping[str, pd.DataFrame], table: str | None = None) -> pd.DataFrame:
    """Every row of the paper's tables (or of one ``table``) with paper, ours, difference and ratio."""
    pv = paper_values()
    if table is not None:
        pv = pv[pv["table"] == table]
    rows = []
    for r in pv.itertuples(index=False):
        ours, why = our_figure(runs, r.scenario, r.signal, r.metric)
        rows.append(
            {
                "table": r.table,
                "scenario": r.scenario,
                "signal": r.signal,
                "metric": r.metric,
                "unit": unit_of(r.signal, r.metric),
                "paper": r.value,
                "ours": ours,
                "difference": ours - r.value,
                "ratio": ours / r.value if r.value else math.nan,
                "why n/a": why if math.isnan(ours) else "",
                "source": r.source,
            }
        )
    return pd.DataFrame(rows)


COUNTERFACTUALS = ("paper-unbounded", "paper-jm-kgcm2")
COUNTERFACTUAL_TITLE = "Counterfactuals: which reading of the paper reproduces its velocity step"
COUNTERFACTUAL_NOTE = (
    "**Counterfactuals, not the robot.** Table 1's motors cannot give the paper's sub-0.1 s rise times at 24 V "
    "(see 'Rise times' above). Two readings of the paper do: paper-unbounded drops the duty bound (the paper's "
    "abstract and section 4.1 claim constraints on the motors' supply voltage, and section 5 that the inputs 'fall "
    "within the bounds', but the only bounds it gives are on v and omega); since the FMU saturates the duty at 1, "
    "its supply U_0 is raised to 320 V, about 13 "
    "times Table 1's 24 V, with L = 1e-4 (**assumed**: a duty nearly free). paper-jm-kgcm2 reads Table 1's rotor "
    "inertia 0.0025 as kg cm^2 (2.5e-7 kg m^2) on a 5 kg robot (our assumed chassis scaled to 5 kg, **assumed**). "
    "Table 2's and the time-domain rows of the velocity step, the paper's beside ours and each counterfactual's:"
)


def counterfactual_comparison(runs: Mapping[str, pd.DataFrame], names=COUNTERFACTUALS) -> pd.DataFrame:
    """Table 2's and the velocity step's time-domain rows: the paper, our velocity-step, and each counterfactual run."""
    pv = paper_values()
    rows = pv[(pv.scenario == "velocity-step") & pv.table.isin(("table2", "timedomain"))]
    out = []
    for r in rows.itertuples(index=False):
        row = {"signal": r.signal, "metric": r.metric, "paper": r.value}
        for name in ("velocity-step", *names):
            if name in runs:
                label = "ours" if name == "velocity-step" else name
                row[label] = our_value({"velocity-step": runs[name]}, "velocity-step", r.signal, r.metric)
        out.append(row)
    return pd.DataFrame(out)


LAG_TITLE = "Beyond the paper: eq. 21's one-step velocity lag against lag-free pose predictions (circle-feasible)"
LAG_NOTE = (
    "Eq. 21 makes the velocity block at step k+1 the velocity at k, so the MPC's pose prediction uses each step's "
    "velocity one step late. That is kept for the paper's scenarios. `mpc.velocity_model` offers the step's own "
    "velocity (`current`, Euler) or the mean of its two ends (`trapezoid`); the same QP otherwise."
)
VELOCITY_MODELS = {"circle-feasible": "lagged (eq. 21)", "circle-feasible.current": "current",
                   "circle-feasible.trapezoid": "trapezoid"}  # fmt: skip


def lag_comparison(runs: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """The feasible circle under each velocity model: the integral indices of the position and velocity errors."""
    rows = []
    for name, label in VELOCITY_MODELS.items():
        if name not in runs:
            continue
        df = runs[name]
        t = df["time"].to_numpy()
        rows.append(
            {
                "velocity model": label,
                "IAE position [m s]": position_summary(t, df["e_x"], df["e_y"])["IAE"],
                "IAE e_v [m]": integral_indices(t, df["e_v"].to_numpy())["IAE"],
                "IAE e_alpha [rad s]": integral_indices(t, df["e_alpha"].to_numpy())["IAE"],
            }
        )
    out = pd.DataFrame(rows)
    if len(out):
        out["against eq. 21"] = out["IAE position [m s]"] / out["IAE position [m s]"].iloc[0] - 1.0
    return out


BASELINE_TITLE = "Beyond the paper: the MPC against a classical baseline (Kanayama tracking law over wheel-speed PI)"
BASELINE_NOTE = (
    "The paper says its MPC beats PID-type controllers but shows no comparison. Here both drive the same FMU "
    "through the same master loop on the same scenarios, with the same duty saturation; the baseline clips its "
    "speed commands to the same bounds but, unlike the MPC, cannot plan ahead for them. Its gains are "
    "**assumed** (chosen by the grid search in benchmarks/tune_baseline.py on circle-feasible). Bound excess "
    "is how far the recorded |v| or |omega| went beyond the 1.2 bound; controller time is the wall time of "
    "one controller call; effort is the integral of |u_L| + |u_R| over the run. In velocity-step the baseline "
    "has no outer loop: its wheel PI loops track (v_ref, omega_ref) directly, and the comparison is on e_v and "
    "e_omega; on the tracking scenarios it is on position, heading and effort."
)


def controller_comparison(
    runs: Mapping[str, pd.DataFrame], metas: Mapping[str, dict], suffixes: tuple[str, ...] | None = None
) -> pd.DataFrame:
    """Each scenario that has runs ``<scenario>.<suffix>`` beside ``<scenario>`` (the MPC): one row per run.

    ``suffixes`` limits the other runs to those (default: every one).
    """
    rows = []
    for name in sorted(k for k in runs if "." not in k):
        others = sorted(
            k for k in runs if k.startswith(name + ".") and (suffixes is None or k[len(name) + 1 :] in suffixes)
        )
        for run in [name, *others] if others else []:
            df, meta = runs[run], metas.get(run, {})
            mpc = meta.get("scenario", {}).get("mpc", {})
            t = df["time"].to_numpy()
            st = df["solve_time"].dropna().to_numpy()
            pos = position_error(t, df["e_x"], df["e_y"])
            effort = np.abs(df["u_L"].to_numpy()) + np.abs(df["u_R"].to_numpy())
            rows.append(
                {
                    "scenario": name,
                    "mode": meta.get("scenario", {}).get("mode", "tracking"),
                    "controller": meta.get("controller", run[len(name) + 1 :] or "?"),
                    "IAE position [m s]": pos.iae,
                    "IAE e_alpha [rad s]": integral_indices(t, df["e_alpha"].to_numpy())["IAE"],
                    "IAE e_v [m]": integral_indices(t, df["e_v"].to_numpy())["IAE"],
                    "IAE e_omega [rad]": integral_indices(t, df["e_omega"].to_numpy())["IAE"],
                    "effort [s]": integral_indices(t, effort)["IAE"],
                    "position error at end [m]": pos.end,
                    "v bound excess [m/s]": max(0.0, float(df["v"].abs().max()) - mpc.get("v_max", 1.2)),
                    "omega bound excess [rad/s]": max(0.0, float(df["omega"].abs().max()) - mpc.get("omega_max", 1.2)),
                    "controller median [ms]": 1e3 * float(np.median(st)) if len(st) else math.nan,
                    "controller p95 [ms]": 1e3 * float(np.percentile(st, 95)) if len(st) else math.nan,
                }
            )
    return pd.DataFrame(rows)


ESTIMATION_TITLE = "Beyond the paper: full-state MPC against the estimated, offset-free MPC (circle-disturbed)"
ESTIMATION_NOTE = (
    "The paper's MPC reads the true state. The second column runs the same MPC on what a robot can measure: the "
    "pose with noise (1 cm, 0.01 rad) and the two wheel encoders (0.2 rad/s), through an extended Kalman filter with "
    "integrating disturbance states on the chassis force and yaw torque, whose estimate also sets the offset-free "
    "steady-state target. The noise levels are **assumed**. Same rows and metrics as the disturbance table above."
)


def estimation_comparison(runs: Mapping[str, pd.DataFrame], full: str, estimated: str) -> pd.DataFrame:
    """The disturbance table's rows for the full-state run and the estimated run side by side."""
    a = comparison({"circle-disturbed": runs[full]}, "disturbance")
    b = comparison({"circle-disturbed": runs[estimated]}, "disturbance")
    out = a[["signal", "metric", "paper"]].copy()
    out["full-state MPC"] = a["ours"]
    out["estimated, offset-free MPC"] = b["ours"].to_numpy()
    out["ratio"] = out["estimated, offset-free MPC"] / out["full-state MPC"]
    tail = {k: position_error(runs[k]["time"], runs[k]["e_x"], runs[k]["e_y"]).tail_mean for k in (full, estimated)}
    extra = {
        "signal": "position error",
        "metric": "mean, last 4 s [m]",
        "paper": math.nan,
        "full-state MPC": tail[full],
        "estimated, offset-free MPC": tail[estimated],
    }
    extra["ratio"] = extra["estimated, offset-free MPC"] / extra["full-state MPC"]
    return pd.concat([out, pd.DataFrame([extra])], ignore_index=True)
