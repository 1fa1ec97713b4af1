"""The report of a results directory: it fits the runs it holds (Markdown and self-contained HTML).

:func:`build_report` works from a results directory alone (``DIR/<run>/`` as
written by ``cosim run`` or ``cosim reproduce``, plus the optional
``DIR/model_facts.json``), so ``cosim report DIR`` rebuilds it without
re-running anything, and it reports runs made by any tool.

- It opens with a summary computed from the numbers below it.
- The paper's comparison tables and its Figs. 8-14 appear only for the
  paper's scenarios that are among the runs; a directory of a user's own runs
  is titled and summarised for those runs.
- Each run's settings come from its own ``run.json``; "assumed" marks only
  values that no scenario set and that the paper does not give.
- Every run gets its own figure, named after its folder (see
  :mod:`analysis.figures`); figures render on up to two processes.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from sprayer_cosim.analysis import findings, paper_figures
from sprayer_cosim.analysis.document import Block, ReportError, Section, write_document, write_table  # noqa: F401
from sprayer_cosim.analysis.figures import figure_path, render_figures
from sprayer_cosim.analysis.files import unwritable_reason
from sprayer_cosim.analysis.metrics import position_summary
from sprayer_cosim.analysis.paper_figures import readings
from sprayer_cosim.analysis.settings import assumptions_table, settings_table, weights_note
from sprayer_cosim.analysis.sweep import build_batch_report, is_batch
from sprayer_cosim.analysis.tables import (
    BASELINE_NOTE,
    BASELINE_TITLE,
    COUNTERFACTUAL_NOTE,
    COUNTERFACTUAL_TITLE,
    COUNTERFACTUALS,
    ESTIMATION_NOTE,
    ESTIMATION_TITLE,
    LAG_NOTE,
    LAG_TITLE,
    TABLE_TITLES,
    VELOCITY_MODELS,
    comparison,
    controller_comparison,
    counterfactual_comparison,
    estimation_comparison,
    lag_comparison,
    paper_values,
)

PAPER_SCENARIOS = ("velocity-step", "circle", "eight", "velocity-disturbed", "circle-disturbed", "eight-disturbed")
#: the runs each of the paper's tables needs
TABLE_SCENARIOS = {
    "table2": ("velocity-step",),
    "table3": ("circle",),
    "disturbance": ("circle-disturbed",),
    "velocity_disturbance": ("velocity-disturbed",),
    "timedomain": ("velocity-step", "circle"),
}
NA_NOTE = (
    "In the tables, 'n/a' marks a figure that is undefined for our run, and the last column says why: a signal "
    "that ends near where it began (e_y on the circle swings out and comes back), an angle that wraps, a response "
    "that does not overshoot (no peak), a peak at the run's last sample, or one that never settles into its 2 % "
    "band before the end."
)
TABLE_COLUMNS = ["signal", "metric", "paper", "ours", "difference", "ratio", "why n/a"]
TITLE = "Reproduction of Mekonen, Salau et al. (2024): MPC of a pesticide-spraying robot"


PATH_TITLE = "Beyond the paper: the paper's circle and figure-eight followed as paths"
PATH_NOTE = (
    "In time, these references demand more than the bounds allow and run away from the robot. Followed as a path "
    "(`[path] follow = true`), the reference point moves along the same path at the rate its own demand allows "
    "(within 0.9 of the speed, turn-rate and duty bounds, its ground speed changing by at most 0.5 m/s^2, both "
    "**assumed**), and waits while the robot is far from it; the MPC is unchanged (cosim/governor.py says why "
    "this and not a contouring MPC). Same start; in time over the paper's 10 s, as a path over 20 s, to show it "
    "after it has come onto the path."
)


def counterfactual_demands(
    runs: dict[str, pd.DataFrame], metas: dict[str, dict], table: pd.DataFrame, facts: dict | None = None
) -> list[str]:
    """What each counterfactual demands of the robot, from its run: voltage and current, the inertia it assumes.

    ``table`` is :func:`counterfactual_comparison`'s, which holds each run's rise time; ``facts`` the
    model's (``model_facts.json``), for what Table 1's motors can do at all.
    """
    facts = facts or {}
    rises = table.set_index(["signal", "metric"]).loc[("v", "rise_time")]
    out = []
    for name in COUNTERFACTUALS:
        df, params = runs[name], metas.get(name, {}).get("scenario", {}).get("parameters", {})
        u0 = params.get("U_0", math.nan)
        peak = float(df[["u_L", "u_R"]].abs().max().max()) * u0
        current = float(df[["i_L", "i_R"]].abs().max().max()) if {"i_L", "i_R"} <= set(df) else math.nan
        rise = float(rises[name])
        line = (
            f"**{name}**: v rises (10-90 %) in {rise:.3f} s, applying up to {peak:.0f} V to the motors "
            f"(U_0 = {u0:g} V), with J_m = {params.get('J_m', math.nan):g} kg m^2 and a "
            f"{params.get('m_b', math.nan) + params.get('m_h0', math.nan):g} kg robot."
        )
        launch = facts.get("launch_current_A")
        if name == "paper-unbounded" and launch and math.isfinite(current):
            line += (
                f" Its motors draw up to {current:.0f} A, {current / launch:.0f} times the {launch:.1f} A that "
                f"Table 1's 24 V can drive through them at a launch: a drive no 24 V robot has."
            )
        alone = facts.get("jm_kgcm2_alone_full_voltage_rise_s")
        if name == "paper-jm-kgcm2" and alone:
            line += (
                f" The kg cm^2 reading alone is not enough: on our {facts.get('robot_mass_kg', 40):g} kg robot even "
                f"full voltage rises in {alone:.2f} s ({alone / 0.0723:.0f}x the paper's 0.0723 s); it takes the "
                "5 kg robot as well. Both readings are needed."
            )
        out.append(line)
    if facts.get("heaviest_for_paper_rise_kg"):
        out.append(
            f"**Whatever the gear and wheel.** Two of Table 1's motors give a launch of at most "
            f"a_max = K_b i / sqrt(2 J_m m) ({facts['best_acceleration_mps2']:.2f} m/s^2 for our "
            f"{facts['robot_mass_kg']:g} kg robot, at i = {facts['launch_current_A']:.1f} A; derived in "
            f"docs/reproduction.md). The paper's 0.0723 s rise of 0.8 m/s needs {facts['paper_rise_needs_mps2']:.1f} "
            f"m/s^2, so with Table 1's J_m no robot heavier than {facts['heaviest_for_paper_rise_kg']:.2f} kg can "
            "show it: the argument needs no assumed chassis."
        )
    return out


def path_finding(scenario: str, timed: pd.DataFrame, followed: pd.DataFrame) -> str:
    """One sentence on time tracking against path following, from the two runs' last 4 s."""
    tail_t = timed["time"] >= timed["time"].iloc[-1] - 4.0
    tail_p = followed["time"] >= followed["time"].iloc[-1] - 4.0
    lat = followed.loc[tail_p, "e_lat"].abs()
    dist = np.hypot(timed["e_x"], timed["e_y"])[tail_t]
    return (
        f"**{scenario}**: over the last 4 s, followed as a path the robot stays within {lat.max():.2g} m of the "
        f"path (mean {lat.mean():.2g} m) at a mean ground speed of {followed.loc[tail_p, 'v'].mean():.2f} m/s; "
        f"tracked in time it is {dist.mean():.2f} m from its reference point on average ({dist.max():.2f} m at most)."
    )


def load_runs(directory: Path) -> tuple[dict[str, pd.DataFrame], dict[str, dict]]:
    """Every ``<run>/timeseries.parquet`` (and its run.json) below ``directory``, by folder name."""
    runs, metas = {}, {}
    for sub in sorted(Path(directory).iterdir()):
        ts = sub / "timeseries.parquet"
        if sub.name.startswith(".") or not ts.exists():
            continue
        runs[sub.name] = pd.read_parquet(ts)
        meta = sub / "run.json"
        metas[sub.name] = json.loads(meta.read_text()) if meta.exists() else {}
    if not runs:
        raise ReportError(f"no results (no <run>/timeseries.parquet) in {directory}")
    return runs, metas


def title_for(runs: dict) -> str:
    """The reproduction's title for a directory holding every paper scenario; else one naming the runs."""
    if all(n in runs for n in PAPER_SCENARIOS):
        return TITLE
    names = list(runs)
    shown = ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
    return f"Co-simulation report: {shown}"


def _mpc_settings(meta: dict) -> dict:
    return meta.get("scenario", {}).get("mpc", {})


def _summary(runs: dict[str, pd.DataFrame], metas: dict[str, dict]) -> pd.DataFrame:
    rows = []
    for name, df in runs.items():
        meta = metas.get(name, {})
        pos = position_summary(df["time"], df["e_x"], df["e_y"])
        st = df["solve_time"].dropna()
        rows.append(
            {
                "run": name,
                "controller": meta.get("controller", "?"),
                "max v_ref [m/s]": float(df["v_ref"].max()),
                "max |v| [m/s]": float(df["v"].abs().max()),
                "max |omega| [rad/s]": float(df["omega"].abs().max()),
                "max |duty|": float(df[["u_L", "u_R"]].abs().to_numpy().max()),
                "position error, mean of the tail [m]": pos["tail_mean"],
                "position error at end [m]": pos["end"],
                "solver failures": meta.get("solver_failures", math.nan),
                "controller median [ms]": 1e3 * float(st.median()) if len(st) else math.nan,
                "wall [s]": meta.get("wall_time_s", math.nan),
            }
        )
    return pd.DataFrame(rows)


def _paper_items(tables: dict, runs: dict, facts: dict) -> list[str]:
    items = []
    if tables:
        c = findings.factor_counts(pd.concat(tables.values(), ignore_index=True))
        items.append(
            f"Of the {c['compared']} published values compared, {c['within_2x']} lie within a factor of 2 of ours "
            f"and {c['off_10x']} are 10x or more off; {c['undefined']} more are undefined for our runs."
        )
    if "timedomain" in tables and facts:
        t = tables["timedomain"]
        row = t[(t.signal == "v") & (t.metric == "rise_time")].iloc[0]
        items.append(
            f"**Does not reproduce: the rise times.** The paper's v rises in {row.paper:g} s, "
            f"ours in {row.ours:.2f} s; "
            f"no controller bounded by |duty| <= 1 can beat the {facts['full_voltage_rise_time_s']:.2f} s "
            f"full-voltage rise of Table 1's motors."
        )
    tracked = [n for n in ("circle", "eight") if n in runs]
    if tracked:
        demand = max(float(runs[n]["v_ref"].max()) for n in tracked)
        ends = ", ".join(
            f"{position_summary(runs[n]['time'], runs[n]['e_x'], runs[n]['e_y'])['end']:.2f} m ({n})" for n in tracked
        )
        items.append(
            f"**Does not reproduce: the {' and the '.join(tracked)}.** They demand up to {demand:.2f} m/s against the "
            f"paper's own bound of 1.2; holding the bound, our robot falls behind the reference point: at the end it "
            f"is {ends} away."
        )
    if "circle-feasible" in runs:
        df = runs["circle-feasible"]
        end = position_summary(df["time"], df["e_x"], df["e_y"])["end"]
        items.append(
            f"**Reproduces in kind: tracking inside the bounds.** On a circle the bounds allow (circle-feasible), "
            f"the same MPC converges from 1 m off to {1e3 * end:.2g} mm at the end."
        )
    return items


def _run_items(summary: pd.DataFrame, metas: dict, skip: set[str]) -> list[str]:
    items = []
    for _, r in summary.iterrows():
        if r["run"] in skip:
            continue
        mpc = _mpc_settings(metas.get(r["run"], {}))
        v_max = mpc.get("v_max", 1.2)
        within = "within" if r["max |v| [m/s]"] <= v_max + 1e-3 else "beyond"
        meta = metas.get(r["run"], {})
        lost = meta.get("lost")
        stop = meta.get("safe_stop")
        items.append(
            f"**{r['run']}** ({r['controller']}): position error {r['position error, mean of the tail [m]']:.3g} m "
            f"on average over the tail of the run, {r['position error at end [m]']:.3g} m at the end; max |v| "
            f"{r['max |v| [m/s]']:.3g} m/s, {within} its bound {v_max:g}; "
            f"{int(r['solver failures']) if math.isfinite(r['solver failures']) else 'n/a'} solver failures."
            + (
                f" **It lost its robot**: beyond {lost['bound_m']:g} m (sim.lost_m) from t = {lost['since_s']:g} s "
                f"to the end."
                if lost
                else ""
            )
            + (
                f" **It stopped safely** at t = {meta['safe_stop_time_s']:g} s: "
                + (
                    f"at rest {stop['time_s']:.2g} s and {stop['distance_m']:.2g} m later."
                    if stop["at_rest"]
                    else f"still moving at the end, {stop['distance_m']:.2g} m later."
                )
                if stop
                else ""
            )
            + _supply_sentence(meta)
        )
    return items


def _supply_sentence(meta: dict) -> str:
    """The battery's part of a run's line, where the run modelled one (Q_bat or R_bat set; else the paper's ideal
    supply, of which nothing is said)."""
    params = {row["name"]: row["value"] for row in meta.get("parameter_table", [])}
    supply = meta.get("supply") or {}
    if not (params.get("Q_bat") or params.get("R_bat")) or supply.get("energy_Wh") is None:
        return ""
    return (
        f" Its battery gave {supply['energy_Wh']:.3g} Wh, its terminals sagging to {supply['U_bat_min_V']:.3g} V"
        f" (from {params.get('U_0', 24.0):g} V full), its charge {100 * supply['SoC_end']:.3g} % at the end;"
        f" the motors drew up to {supply['max_abs_motor_current_A']:.3g} A."
    )


#: What each of `cosim reproduce`'s variant runs (``<scenario>.<variant>``) changes in its scenario.
VARIANTS = {
    "kanayama-pi": "with the classical baseline (Kanayama + PI) instead of the MPC",
    "estimated": "measured with noise (pose and encoders) and estimated by an EKF with disturbance states",
    "path": "followed as a path (its progress governed) instead of in time",
    "current": "with the pose predicted from each step's own velocity (no eq. 21 lag)",
    "trapezoid": "with the pose predicted from the mean of each step's velocities (no eq. 21 lag)",
}


def _field_metrics(directory: Path, name: str) -> dict | None:
    """A field run's metrics (metrics.json's "field"), or None for a run that sprayed no field."""
    path = Path(directory) / name / "metrics.json"
    return json.loads(path.read_text()).get("field") if path.exists() else None


def field_tables(field: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The field's metrics beside their targets, and a row per crop row."""
    rate = field["target_l_ha"]
    area = field["target_m2"]

    def verdict(ok: bool) -> str:
        return "met" if ok else "**missed**"

    f = field
    share = 100 * f["off_target_kg"] / max(f["released_kg"], 1e-12)
    nan = float("nan")
    t = [
        ("mean dose [L/ha]", f["dose_mean_l_ha"], f"{rate:g}", verdict(abs(f["dose_mean_ratio"] - 1) <= 0.05)),
        ("dose CV over the rows' bands [%]", 100 * f["dose_cv"], "<= 10 (ISO 16122-2)", verdict(f["dose_cv"] <= 0.1)),
        (
            "under-dosed (< 80 %) [m^2]",
            f["under_dosed_m2"],
            f"0 of {area:.3g}",
            f"{100 * f['under_dosed_m2'] / area:.2g} %",
        ),
        (
            "over-dosed (> 120 %) [m^2]",
            f["over_dosed_m2"],
            f"0 of {area:.3g}",
            f"{100 * f['over_dosed_m2'] / area:.2g} %",
        ),
        ("sprayed off target [kg]", f["off_target_kg"], "0", f"{share:.2g} % of what was sprayed"),
        ("rows completed", f["rows_completed"], f"{f['rows']}", verdict(f["rows_completed"] == f["rows"])),
        ("lateral error in the rows, rms [m]", f["lateral_rms_m"], "<= 0.05", verdict(f["lateral_rms_m"] <= 0.05)),
        ("lateral error in the rows, max [m]", f["lateral_max_m"], "", ""),
        ("mission time [s]", nan if f["mission_time_s"] is None else f["mission_time_s"], "", ""),
        ("energy from the supply [Wh]", f.get("energy_Wh") or nan, "", ""),
        ("tank left [kg]", f["tank_left_kg"], "> 0", verdict(not f["tank_dry"])),
        ("steps with the flow outside the nozzle's range", f["clipped_steps"], "0", verdict(f["clipped_steps"] == 0)),
    ]
    targets = pd.DataFrame(t, columns=["metric", "value", "target", "verdict"])
    rows = pd.DataFrame(field["per_row"]).rename(
        columns={
            "lateral_rms_m": "lateral rms [m]",
            "lateral_max_m": "lateral max [m]",
            "dose_mean_l_ha": "dose on its centreline [L/ha]",
            "dose_cv": "its CV",
        }
    )
    return targets, rows


def field_finding(name: str, field: dict) -> str:
    """One paragraph: what the field run did, in the engineer's terms."""
    done = f"{field['rows_completed']} of {field['rows']} rows"
    time = f"in {field['mission_time_s']:.0f} s" if field["mission_time_s"] is not None else "without finishing"
    dry = (
        f" **The tank ran dry**: {field['unsprayed_m2']:.3g} m^2 of the rows were left unsprayed (below half the rate)."
        if field["tank_dry"]
        else ""
    )
    spans = field.get("clipped_times_s") or []
    if field["clipped_steps"]:
        where = ", ".join(f"{a:.1f}-{b:.1f} s" for a, b in spans)
        dry += (
            f" **The flow left the nozzle's range** on {field['clipped_steps']} recording steps (from t = {where}"
            f"{', ...' if len(spans) == 5 else ''}; the column spray_clipped has every one): the dose deviated there."
        )
    return (
        f"**{name}** sprayed {done} {time}: a mean dose of {field['dose_mean_l_ha']:.1f} L/ha against "
        f"{field['target_l_ha']:g}, a CV of {100 * field['dose_cv']:.1f} % over the rows' bands (ISO 16122-2 asks "
        f"a boom for 10 %), {field['under_dosed_m2']:.2g} m^2 under-dosed and {field['over_dosed_m2']:.2g} m^2 "
        f"over-dosed of {field['target_m2']:.3g} m^2; {field['off_target_kg']:.2g} kg went off target. Turns: "
        f"{field['turn_reason']}. The dose map's cells are {100 * field['cell_m']:g} cm.{dry}"
    )


def run_description(name: str, meta: dict) -> str:
    """A run's figure title: its scenario's description, or what a variant run (``circle.path``) changes.

    A variant keeps its scenario's name and description in run.json; the
    description names the paper's figures of the scenario itself, which the
    variant is not.
    """
    scenario = meta.get("scenario", {})
    base = scenario.get("name", name)
    if name == base or not name.startswith(f"{base}."):
        return scenario.get("description", "")
    suffix = name[len(base) + 1 :]
    return f"the {base} scenario, {VARIANTS.get(suffix, f'its variant {suffix!r}')}"


def _derived(name: str) -> bool:
    """A run of ``cosim reproduce`` that belongs to a paper scenario (``circle.kanayama-pi``) or circle-feasible."""
    base = name.split(".")[0]
    return base in (*PAPER_SCENARIOS, "circle-feasible")


def build_report(directory: str | Path, workers: int | None = None) -> dict[str, Path]:
    """Write tables, figures, ``report.md`` and a self-contained ``report.html`` into ``directory``."""
    directory = Path(directory)
    why = unwritable_reason(directory)
    if why:  # before any figure is drawn
        raise ReportError(f"cannot write the report into {directory}: {why}")
    if is_batch(directory):  # a `cosim batch` directory, finished or not
        return build_batch_report(directory)
    runs, metas = load_runs(directory)
    facts_file = directory / "model_facts.json"
    facts = json.loads(facts_file.read_text()) if facts_file.exists() else {}
    tables_dir, fig_dir = directory / "tables", directory / "figures"
    tables_dir.mkdir(exist_ok=True)
    jobs = []  # (kind, args, path, title, description): rendered together at the end
    for name, df in runs.items():
        meta = metas.get(name, {})
        mpc = _mpc_settings(meta)
        desc = run_description(name, meta)
        args = (df, name, desc, mpc.get("v_max", 1.2), mpc.get("omega_max", 1.2), mpc.get("u_max", 1.0))
        jobs.append(("run", args, figure_path(fig_dir, name), name, desc))

    tables = {}
    for key, needs in TABLE_SCENARIOS.items():
        if all(n in runs for n in needs):
            tables[key] = comparison(runs, key)
            write_table(tables_dir, key, tables[key], TABLE_TITLES[key], TABLE_COLUMNS)
    summary = _summary(runs, metas)
    write_table(tables_dir, "summary", summary, "Runs")
    settings = settings_table(metas)
    write_table(tables_dir, "settings", settings, "Settings of each run")
    baseline = controller_comparison(runs, metas, suffixes=("kanayama-pi",))
    if len(baseline):
        write_table(tables_dir, "baseline", baseline, BASELINE_TITLE)
    estimation = None
    if "circle-disturbed" in runs and "circle-disturbed.estimated" in runs:
        estimation = estimation_comparison(runs, "circle-disturbed", "circle-disturbed.estimated")
        write_table(tables_dir, "estimation", estimation, ESTIMATION_TITLE)
    lag = lag_comparison(runs) if all(n in runs for n in VELOCITY_MODELS) else None
    if lag is not None:
        write_table(tables_dir, "velocity_lag", lag, LAG_TITLE)
    counterfactual = None
    if all(n in runs for n in COUNTERFACTUALS):
        counterfactual = counterfactual_comparison(runs)
        write_table(tables_dir, "counterfactuals", counterfactual, COUNTERFACTUAL_TITLE)

    pv = paper_values()
    paper_blocks: list[Block] = []
    for number in paper_figures.available(runs):
        caption, names = paper_figures.PAPER_FIGURES[number]
        stem = f"paper-fig{number}"
        jobs.append(
            ("paper", (number, {n: runs[n] for n in names}, caption), figure_path(fig_dir, stem), stem, caption)
        )
        note = paper_figures.differs(number, runs, pv)
        paper_blocks.append(("img", stem, figure_path(fig_dir, stem), f"Paper's Fig. {number}: {caption}. {note}"))
    comparison_blocks: list[Block] = []
    for scenario, rows in baseline.groupby("scenario", sort=False) if len(baseline) else []:
        labels = {f"{scenario}": "MPC", f"{scenario}.kanayama-pi": "kanayama-pi"}
        stem = f"{scenario}.mpc-vs-kanayama-pi"
        args = ({lab: runs[r] for r, lab in labels.items() if r in runs}, scenario, rows.iloc[0]["mode"])
        jobs.append(("controllers", args, figure_path(fig_dir, stem), stem, f"{scenario}: MPC against kanayama-pi"))
        comparison_blocks.append(("img", stem, figure_path(fig_dir, stem), f"{scenario}: the MPC and the baseline"))

    present = [n for n in PAPER_SCENARIOS if n in runs]
    items = _paper_items(tables, runs, facts) if present else []
    if len(baseline):
        verdicts = findings.controller_findings(baseline)
        wins = sum("the MPC is better on" in v for v in verdicts)
        items.append(
            f"**Against the classical baseline**, the MPC is better on every compared signal in {wins} of "
            f"{len(verdicts)} scenarios (see its section for each signal)."
        )
    items += _run_items(summary, metas, skip={n for n in runs if present and _derived(n)})

    sections: list[Section] = [("Summary", 2, [("summary", items)])]
    sections.append(
        (
            "Runs",
            2,
            [
                (
                    "p",
                    "Plant: SprayerRobot.fmu (FMI co-simulation, our C source), driven by the master through FMPy. "
                    "Every figure below was computed from the saved time series in this directory; the tail is "
                    "the last 4 s of a run (half a shorter run).",
                ),
                ("table", summary),
            ],
        )
    )
    sections.append(("Settings of each run", 2, [("p", weights_note(metas)), ("table", settings)]))
    if present:
        from sprayer_cosim.analysis.consistency import paper_inconsistencies
        from sprayer_cosim.analysis.gaps import gaps

        reading = (
            "The paper does not say, for every table and figure, which run it shows. Which of ours each is compared "
            "with is our reading; where the paper does not state it, it is marked assumed:"
        )
        sections.append(("Which run is which: our reading of the paper", 2, [("p", reading), ("ul", readings())]))
        sections.append(
            ("Where and why our figures differ from the paper's", 2, [("ul", gaps(facts, runs)), ("p", NA_NOTE)])
        )
        contradictions = paper_inconsistencies(pv)
        if contradictions:
            intro = (
                "Some of the paper's figures cannot all hold, by its own numbers (each with the arithmetic). The "
                "tables below keep every value as printed."
            )
            sections.append(("The paper's numbers against each other", 2, [("p", intro), ("ul", contradictions)]))
        sections += [(TABLE_TITLES[key], 2, [("table", t[TABLE_COLUMNS])]) for key, t in tables.items()]
    if paper_blocks:
        sections.append(("The paper's figures, one for one", 2, paper_blocks))
    if counterfactual is not None:
        demand = counterfactual_demands(runs, metas, counterfactual, facts)
        sections.append(
            (COUNTERFACTUAL_TITLE, 2, [("p", COUNTERFACTUAL_NOTE), ("table", counterfactual), ("ul", demand)])
        )
    if len(baseline):
        blocks = [("p", BASELINE_NOTE), ("ul", findings.controller_findings(baseline)), ("table", baseline)]
        sections.append((BASELINE_TITLE, 2, blocks + comparison_blocks))
    path_blocks: list[Block] = []
    for scenario in ("circle", "eight"):
        if scenario in runs and f"{scenario}.path" in runs and "e_lat" in runs[f"{scenario}.path"]:
            timed, followed = runs[scenario], runs[f"{scenario}.path"]
            stem = f"{scenario}.time-vs-path"
            jobs.append(("path", (timed, followed, scenario), figure_path(fig_dir, stem), stem, stem))
            path_blocks.append(("p", path_finding(scenario, timed, followed)))
            path_blocks.append(("img", stem, figure_path(fig_dir, stem), f"{scenario}: in time and as a path"))
    if estimation is not None:
        r = estimation["ratio"].dropna()
        finding = (
            f"Over these rows the estimated, offset-free MPC's figures are {r.min():.3f} to {r.max():.3f} times the "
            f"full-state MPC's: on this circle the errors are set by its infeasible speed demand (see above), which "
            f"neither controller can meet, so measuring instead of knowing the state costs little here. The "
            f"disturbance states pay off under a persistent load (`python benchmarks/estimation.py` measures it)."
        )
        sections.append((ESTIMATION_TITLE, 2, [("p", ESTIMATION_NOTE), ("p", finding), ("table", estimation)]))
    if path_blocks:
        sections.append((PATH_TITLE, 2, [("p", PATH_NOTE), *path_blocks]))
    if lag is not None:
        best = lag.iloc[lag["IAE position [m s]"].idxmin()]
        finding = (
            f"Without the lag the position IAE is {100 * -best['against eq. 21']:.1f} % lower "
            f"({best['velocity model']}: {best['IAE position [m s]']:.3f} m s, "
            f"eq. 21: {lag['IAE position [m s]'].iloc[0]:.3f} m s)."
        )
        sections.append((LAG_TITLE, 2, [("p", LAG_NOTE), ("p", finding), ("table", lag)]))
    for name in runs:
        field = _field_metrics(directory, name)
        if field is not None:
            stem = f"{name}.field"
            jobs.append(("field", (runs[name], metas[name]["scenario"], name), figure_path(fig_dir, stem), stem, stem))
            targets, rows = field_tables(field)
            write_table(tables_dir, f"{name}.field", targets, f"{name}: the field's metrics against their targets")
            write_table(tables_dir, f"{name}.rows", rows, f"{name}: each row")
            blocks: list[Block] = [("p", field_finding(name, field)), ("img", stem, figure_path(fig_dir, stem))]
            blocks += [("table", targets), ("table", rows)]
            sections.append((f"The field: {name}", 2, blocks))
    sections.append(("Assumptions", 2, [("table", assumptions_table(metas))]))
    sections.append(("Figures of every run", 2, []))
    sections += [(name, 3, [("img", name, figure_path(fig_dir, name))]) for name in runs]
    any_meta = next((m for m in metas.values() if m), {})
    machine = {
        "machine": any_meta.get("machine"),
        "versions": any_meta.get("versions"),
        "wall_time_s": {n: m.get("wall_time_s") for n, m in metas.items()},
    }
    sections.append(("Machine and versions", 2, [("pre", json.dumps(machine, indent=2))]))
    render_figures(jobs, workers if workers is not None else min(2, os.cpu_count() or 1))
    paths = write_document(directory, "report", title_for(runs), sections)
    return {**paths, "tables": tables_dir}
