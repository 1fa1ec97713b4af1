"""The report's sections' parts: the summary table, the findings' sentences, the field's tables and the runs'
descriptions, each computed from the runs' own results (:func:`analysis.report.build_report` puts them together)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from sprayer_cosim.analysis import findings
from sprayer_cosim.analysis.document import Block, ReportError, Section, write_document, write_table  # noqa: F401
from sprayer_cosim.analysis.metrics import position_summary
from sprayer_cosim.analysis.tables import (
    COUNTERFACTUALS,
)

#: the paper's own scenarios (the report's tables and figures are theirs)
PAPER_SCENARIOS = ("velocity-step", "circle", "eight", "velocity-disturbed", "circle-disturbed", "eight-disturbed")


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


def mpc_settings(meta: dict) -> dict:
    return meta.get("scenario", {}).get("mpc", {})


def summary_table(runs: dict[str, pd.DataFrame], metas: dict[str, dict]) -> pd.DataFrame:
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


def paper_items(tables: dict, runs: dict, facts: dict) -> list[str]:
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


def field_item(name: str, field: dict) -> str:
    """A field run's line of the summary: rows, dose, CV, mission time and energy (its tracking error, against
    the governed reference, says little)."""
    when = f"in {field['mission_time_s']:.0f} s" if field["mission_time_s"] is not None else "without finishing"
    energy = f", {field['energy_Wh']:.3g} Wh from the supply" if field.get("energy_Wh") is not None else ""
    return (
        f"**{name}** (a field): {field['rows_completed']} of {field['rows']} rows {when}; a mean dose of "
        f"{field['dose_mean_l_ha']:.1f} L/ha against {field['target_l_ha']:g}, an area CV of "
        f"{100 * field['dose_cv']:.1f} % over the rows' bands; lateral error in the rows "
        f"{100 * field['lateral_rms_m']:.2g} cm rms{energy}."
    )


def mission_items(metas: dict) -> list[str]:
    """The summary's first lines: every run that failed its mission, and what failed (cosim/sim/outcome.py); more
    than two in one line, each with its first failure."""
    failed = {n: m["mission"]["failed"] for n, m in metas.items() if m.get("mission") and not m["mission"]["ok"]}
    if len(failed) > 2:
        each = "; ".join(f"{n} ({why[0]})" for n, why in failed.items())
        return [f"**{len(failed)} runs failed their mission**: {each}."]
    return [f"**{name}: mission failed**: {'; '.join(why)}." for name, why in failed.items()]


def run_items(summary: pd.DataFrame, metas: dict, skip: set[str]) -> list[str]:
    items = []
    for _, r in summary.iterrows():
        if r["run"] in skip:
            continue
        mpc = mpc_settings(metas.get(r["run"], {}))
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
                    f"at rest {stop['time_s']:.2g} s and {stop['distance_m']:.2g} m later"
                    + (f", and {stop['drift_m']:.2g} m of drift after." if stop.get("drift_m") is not None else ".")
                    if stop["at_rest"]
                    else f"still moving at the end, {stop['distance_m']:.2g} m later."
                )
                if stop
                else ""
            )
            + supply_sentence(meta)
            + pil_sentence(meta)
        )
    return items


def pil_sentence(meta: dict) -> str:
    """The processor's part of a run's line, where its controller ran on one (processor-in-the-loop)."""
    pil = meta.get("pil")
    if not pil:
        return ""
    out = f" Its controller ran on the {pil['target']} target (processor-in-the-loop)"
    handed = pil.get("interior_point_handovers")
    handed = f"; {handed} of its QPs went from the active set to the interior point" if handed else ""
    if pil.get("instructions_max") is None:
        if pil.get("step_seconds_median") is not None:  # a target with a clock: its own time for a step
            out += (
                f": a step took {1e6 * pil['step_seconds_median']:.0f} us by its clock (median; p95 "
                f"{1e6 * pil['step_seconds_p95']:.0f} us)"
            )
        return out + handed + "."
    out += (
        f": a step took {pil['instructions_median'] / 1e6:.2f} million instructions (median), "
        f"{pil['instructions_max'] / 1e6:.2f} million at worst, the stack reaching {pil['stack_high_water_bytes']:.0f} "
        "bytes"
    )
    budget = pil.get("budget")
    if budget:
        out += (
            f"; the worst step is {100 * budget['worst_share_of_Ts']:.2g} % of Ts on {budget['board']} at one "
            "instruction a cycle (an estimate: the processor may issue two a cycle, and memory waits cost cycles "
            "the emulator does not count)"
        )
    return out + handed + "."


def supply_sentence(meta: dict) -> str:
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


def stored_field_metrics(directory: Path, name: str) -> dict | None:
    """A field run's metrics (metrics.json's "field"), or None for a run that sprayed no field."""
    path = Path(directory) / name / "metrics.json"
    return json.loads(path.read_text()).get("field") if path.exists() else None


def field_tables(field: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The field's metrics beside their targets, and a row per crop row."""
    rate = field["target_l_ha"]
    area = field["target_m2"]

    def verdict(ok: bool) -> str:
        return "met" if ok else "MISSED"  # a table cell is plain text

    f = field
    share = 100 * f["off_target_kg"] / max(f["released_kg"], 1e-12)
    nan = float("nan")
    t = [
        ("mean dose [L/ha]", f["dose_mean_l_ha"], f"{rate:g}", verdict(abs(f["dose_mean_ratio"] - 1) <= 0.05)),
        (
            "area CV of the dose over the rows' bands [%]",
            100 * f["dose_cv"],
            "<= 10 (assumed: ISO 16122-2's bound is for the transverse CV below)",
            verdict(f["dose_cv"] <= 0.1),
        ),
        (
            "transverse CV across the passes, 10 cm bins (ISO 16122-2's manner) [%]",
            nan if f.get("transverse_cv") is None else 100 * f["transverse_cv"],
            "<= 10 (ISO 16122-2)",
            "n/a (no parallel rows)" if f.get("transverse_cv") is None else verdict(f["transverse_cv"] <= 0.1),
        ),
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
    rows = pd.DataFrame(field["per_row"])
    if "dose_cv" in rows:
        rows["dose_cv"] = 100 * rows["dose_cv"]  # one CV unit in the report: %
    rows = rows.rename(
        columns={
            "lateral_rms_m": "lateral rms [m]",
            "lateral_max_m": "lateral max [m]",
            "dose_mean_l_ha": "dose on its centreline [L/ha]",
            "dose_cv": "its CV [%]",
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
        f"{field['target_l_ha']:g}, an area CV of {100 * field['dose_cv']:.1f} % over the rows' bands (not ISO "
        f"16122-2's 10 %, a boom's transverse CV on a patternator), {field['under_dosed_m2']:.2g} m^2 under-dosed and "
        f"{field['over_dosed_m2']:.2g} m^2 over-dosed of {field['target_m2']:.3g} m^2; {field['off_target_kg']:.2g} kg "
        f"went off target. Turns: {field['turn_reason']}. The figures are taken at points "
        f"{100 * field.get('lattice_m', 0.05):g} cm apart laid along each pass, each step's mass spread over the "
        f"ground it swept (the map's cells are 5 cm).{dry}"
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


def derived_run(name: str) -> bool:
    """A run of ``cosim reproduce`` that belongs to a paper scenario (``circle.kanayama-pi``) or circle-feasible."""
    base = name.split(".")[0]
    return base in (*PAPER_SCENARIOS, "circle-feasible")
