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
import os
from pathlib import Path

import pandas as pd

from sprayer_cosim.analysis import findings, paper_figures
from sprayer_cosim.analysis.document import Block, ReportError, Section, write_document, write_table  # noqa: F401
from sprayer_cosim.analysis.figures import figure_path, render_figures
from sprayer_cosim.analysis.files import unwritable_reason
from sprayer_cosim.analysis.paper_figures import readings
from sprayer_cosim.analysis.sections import (
    PAPER_SCENARIOS,
    counterfactual_demands,
    derived_run,
    field_finding,
    field_item,
    field_tables,
    mission_items,
    mpc_settings,
    paper_items,
    path_finding,
    run_description,
    run_items,
    stored_field_metrics,
    summary_table,
)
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
TABLE_COLUMNS = ["signal", "metric", "unit", "paper", "ours", "difference", "ratio", "why n/a"]
TITLE = "Reproduction of Mekonen, Salau et al. (2024): MPC of a pesticide-spraying robot"


PATH_TITLE = "Beyond the paper: the paper's circle and figure-eight followed as paths"
PATH_NOTE = (
    "In time, these references demand more than the bounds allow and run away from the robot. Followed as a path "
    "(`[path] follow = true`), the reference point moves along the same path at the rate its own demand allows "
    "(within 0.9 of the speed, turn-rate and duty bounds, its ground speed changing by at most 0.5 m/s^2, both "
    "**assumed**), and waits while the robot is far from it; the MPC is unchanged (cosim/control/governor.py says why "
    "this and not a contouring MPC). Same start; in time over the paper's 10 s, as a path over 20 s, to show it "
    "after it has come onto the path."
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
        mpc = mpc_settings(meta)
        desc = run_description(name, meta)
        args = (df, name, desc, mpc.get("v_max", 1.2), mpc.get("omega_max", 1.2), mpc.get("u_max", 1.0))
        jobs.append(("run", args, figure_path(fig_dir, name), name, desc))

    tables = {}
    for key, needs in TABLE_SCENARIOS.items():
        if all(n in runs for n in needs):
            tables[key] = comparison(runs, key)
            write_table(tables_dir, key, tables[key], TABLE_TITLES[key], TABLE_COLUMNS)
    summary = summary_table(runs, metas)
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
    items = mission_items(metas) + (paper_items(tables, runs, facts) if present else [])
    if len(baseline):
        verdicts = findings.controller_findings(baseline)
        wins = sum("the MPC is better on" in v for v in verdicts)
        items.append(
            f"**Against the classical baseline**, the MPC is better on every compared signal in {wins} of "
            f"{len(verdicts)} scenarios (see its section for each signal)."
        )
    fields = {n: f for n in runs if (f := stored_field_metrics(directory, n)) is not None}
    skip = {n for n in runs if present and derived_run(n)}
    items += [field_item(n, f) for n, f in fields.items() if n not in skip]  # a field run: its field's figures
    items += run_items(summary, metas, skip=skip | set(fields))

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
        field = stored_field_metrics(directory, name)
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
