"""Views of a batch (``cosim batch``): a metric against a swept setting, a metric's Monte Carlo distribution.

Works from the batch table alone (``runs.parquet``: one row per run, columns
``setting.<key>``, metrics, ``status``), so batches made elsewhere can be
viewed too. :func:`build_batch_report` writes ``report.md``/``report.html``.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from sprayer_cosim.analysis.document import ReportError, write_document  # noqa: E402
from sprayer_cosim.analysis.figures import figure_path, save  # noqa: E402

#: Metrics a batch report shows: (label, unit). The tail's length is read from the table (see :func:`metric_label`).
KEY_METRICS = {
    # a field's first (metrics.json's "field", analysis/dose.py): what a field engineer tunes with
    "rows_completed.field": ("rows completed", ""),
    "dose_cv.field": ("dose CV over the rows' bands", "%"),  # a fraction in the table: shown in % (PERCENT)
    "dose_mean_ratio.field": ("mean dose over its target", "1"),
    "mission_time_s.field": ("mission time", "s"),
    "energy_Wh.field": ("energy from the supply", "Wh"),
    "lateral_rms_m.field": ("lateral error in the rows, rms", "m"),
    "IAE.position": ("IAE of the position error", "m s"),
    "position_error_tail_mean": ("mean position error over the tail", "m"),
    "IAE.e_v": ("IAE of e_v", "m"),
    "IAE.e_omega": ("IAE of e_omega", "rad"),
    "max_abs_v": ("max |v|", "m/s"),
    "solve_time_median_s": ("controller time per step, median", "s"),
}
#: the metrics the table holds as fractions and the report shows in %
PERCENT = ("dose_cv.field",)
#: Metrics set by the machine's timing noise, not by the setting: drawn as points, never joined into a trend.
TIMING_METRICS = ("solve_time_median_s", "solve_time_p95_s", "wall_time_s")
TAIL_COLUMN = "position_error_tail_s"


def metric_label(table: pd.DataFrame, metric: str) -> str:
    """A metric's axis label with its unit; the tail's length as the runs' metrics give it."""
    label, unit = KEY_METRICS.get(metric, (metric, ""))
    if metric == "position_error_tail_mean":
        tails = table[TAIL_COLUMN].dropna().unique() if TAIL_COLUMN in table else []
        if len(tails) == 1:
            label = f"mean position error, last {float(tails[0]):g} s"
        else:  # runs of several lengths, or a table from before the column existed
            label = "mean position error over each run's tail (min(4 s, half the run))"
    return f"{label} [{unit}]" if unit else label


def _text(value) -> str:
    """A setting's value as one short label: ``[10, 10, 10]`` for a list, ``12`` for 12.0."""
    if isinstance(value, list | tuple | np.ndarray):
        return "[" + ", ".join(_text(v) for v in value) + "]"
    if isinstance(value, float | np.floating):
        return f"{float(value):g}"
    return str(value)


def plain_settings(table: pd.DataFrame) -> pd.DataFrame:
    """The table with each list-valued setting (``mpc.W = [10, 10, 10]``) as its text, so it can be grouped."""
    out = table.copy()
    for c in out.columns:
        if c.startswith("setting.") and out[c].map(lambda v: isinstance(v, list | tuple | np.ndarray)).any():
            out[c] = out[c].map(_text)
    return out


def settings_of(table: pd.DataFrame) -> list[str]:
    """The swept settings (``setting.<key>`` columns that take more than one value)."""
    table = plain_settings(table)
    return [c for c in table.columns if c.startswith("setting.") and table[c].nunique(dropna=False) > 1]


def _numeric(values: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values)


def metric_vs_setting(
    table: pd.DataFrame,
    setting: str,
    metric: str,
    label: str | None = None,
    design: str = "grid",
    unit: str = "",
) -> plt.Figure:
    """A grid: one line per combination of the other swept settings. Monte Carlo: a scatter.

    A setting that is not a number (a list of weights, a string) is drawn on
    a categorical axis in the order its values first appear; a whole-number
    setting gets whole-number ticks. A timing metric is drawn as points.
    """
    table = plain_settings(table)
    ok = table[table["status"] == "ok"]
    others = [c for c in settings_of(ok) if c != setting]
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    numeric = _numeric(table[setting])
    order = {v: i for i, v in enumerate(dict.fromkeys(table[setting]))}

    def xs(values: pd.Series):
        return values if numeric else values.map(order)

    timing = metric in TIMING_METRICS
    if design == "grid":
        groups = ok.groupby(others, sort=True) if others else [((), ok)]
        for key, g in list(groups)[:12]:  # more lines than that are unreadable
            key = key if isinstance(key, tuple) else (key,)
            name = ", ".join(f"{c[8:]} = {_text(v)}" for c, v in zip(others, key, strict=True))
            g = g.sort_values(setting, key=None if numeric else lambda s: s.map(order))
            ax.plot(xs(g[setting]), g[metric], "o" if timing else "o-", label=name or None)
        if others:
            ax.legend(fontsize=8, title="other settings", title_fontsize=8)
    else:
        ax.plot(xs(ok[setting]), ok[metric], ".", alpha=0.7)
    if not numeric:
        ax.set_xticks(list(order.values()), list(order), rotation=15 if len(order) > 3 else 0)
    elif pd.api.types.is_integer_dtype(table[setting]):
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    name = setting[len("setting.") :]
    title = f"{label or metric} against {name}"
    if timing:
        title += "\n(the machine's timing noise: points, not a trend)"
    ax.set(xlabel=f"{name} [{unit}]" if unit else name, ylabel=label or metric, title=title)
    ax.grid(alpha=0.3)
    return fig


def distribution(table: pd.DataFrame, metric: str, label: str | None = None) -> tuple[plt.Figure, dict[str, float]]:
    """A histogram of ``metric`` over the finished runs, with its mean and 5/50/95 % quantiles."""
    values = table.loc[table["status"] == "ok", metric].dropna().to_numpy(float)
    stats = describe(values)
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    if len(values):
        ax.hist(values, bins=max(5, min(40, int(math.sqrt(len(values))) * 2)), color="C0", alpha=0.8)
        for q, ls in (("p5", ":"), ("p50", "-"), ("p95", ":")):
            ax.axvline(stats[q], color="k", ls=ls, lw=1)
    ax.set(
        xlabel=label or metric,
        ylabel="runs",
        title=f"{label or metric} over {len(values)} runs (lines: 5, 50, 95 %)",
    )
    return fig, stats


#: The metrics whose largest value is the worst case (errors and effort; not the machine's timing).
WORST_METRICS = (
    "IAE.position",
    "position_error_tail_mean",
    "IAE.e_v",
    "IAE.e_omega",
    "max_abs_v",
    "dose_cv.field",
    "lateral_rms_m.field",
)


def spread_figure(table: pd.DataFrame, metrics: list[str]) -> plt.Figure:
    """One violin per metric over the finished runs, each with its median, and its worst run marked and named."""
    ok = table[table["status"] == "ok"]
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics), 4.5), layout="constrained", squeeze=False)
    for ax, m in zip(axes[0], metrics, strict=True):
        values = ok[m].dropna().to_numpy(float)
        if len(values) > 1 and np.ptp(values) > 0:
            ax.violinplot(values, showmedians=True, showextrema=True)
        else:
            ax.plot([1] * len(values), values, "o", color="C0")
        if len(values):
            worst = ok.loc[ok[m].idxmax()]
            ax.plot([1], [worst[m]], "v", color="C3", ms=8)
            ax.annotate(f"worst: run {int(worst['index'])}", (1, worst[m]), xytext=(6, 0), textcoords="offset points",
                        fontsize=7, color="C3", va="center")  # fmt: skip
        ax.set(xticks=[], ylabel=metric_label(table, m), title=f"{len(values)} runs")
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("The spread over the Monte Carlo runs (median and extremes; the worst run marked)")
    return fig


def worst_cases(table: pd.DataFrame, metrics: list[str]) -> pd.DataFrame:
    """Per metric: the finished run with its largest value, that value, the median, and the run's settings."""
    ok = plain_settings(table[table["status"] == "ok"])
    settings = [c for c in ok.columns if c.startswith("setting.")]
    rows = []
    for m in metrics:
        if not ok[m].notna().any():
            continue
        worst = ok.loc[ok[m].idxmax()]
        rows.append(
            {
                "metric": m,
                "unit": KEY_METRICS.get(m, ("", ""))[1],
                "worst run": int(worst["index"]),
                "worst": float(worst[m]),
                "median": float(ok[m].median()),
                "its settings": ", ".join(f"{c[8:]} = {_text(worst[c])}" for c in settings),
            }
        )
    return pd.DataFrame(rows)


def describe(values: np.ndarray) -> dict[str, float]:
    if not len(values):
        return {k: math.nan for k in ("runs", "mean", "std", "min", "p5", "p50", "p95", "max")}
    q = np.percentile(values, [5, 50, 95])
    return {
        "runs": float(len(values)),
        "mean": float(values.mean()),
        "std": float(values.std(ddof=1)) if len(values) > 1 else math.nan,
        "min": float(values.min()),
        "p5": float(q[0]),
        "p50": float(q[1]),
        "p95": float(q[2]),
        "max": float(values.max()),
    }


def _stem(name: str) -> str:
    """A file stem without dots (``Path.with_suffix`` would cut at the first one)."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name)


def is_batch(directory: Path) -> bool:
    """A ``cosim batch`` folder: its table, its rows, or its design is there."""
    directory = Path(directory)
    return any((directory / name).exists() for name in ("runs.parquet", "sweep.json", "rows"))


def load_batch_table(directory: Path, ident: dict) -> tuple[pd.DataFrame, str]:
    """The batch table, and a note where it is unfinished.

    A finished batch has ``runs.parquet``. An interrupted or running one has
    only its rows (``rows/<index>.json``, one per finished run): the table is
    built from those, and the note says how many of the design's runs they are.
    """
    directory = Path(directory)
    if (directory / "runs.parquet").exists():
        return pd.read_parquet(directory / "runs.parquet"), ""
    rows = []
    for f in sorted((directory / "rows").glob("*.json")):
        try:
            rows.append(json.loads(f.read_text()))
        except (OSError, ValueError):
            continue  # a foreign or unreadable file is not a finished run
    planned = len(ident.get("samples", [])) or "?"
    if not rows:
        raise ReportError(
            f"{directory} is a batch folder with no finished run yet (0 of {planned} runs in rows/); "
            f"run `cosim batch SWEEP --out {directory}` to run it, then report it"
        )
    table = pd.DataFrame(sorted(rows, key=lambda r: r["index"]))
    settings = [c for c in table.columns if c.startswith("setting.")]
    first = [c for c in ("index", *settings) if c in table]
    table = table[first + [c for c in table.columns if c not in first]]
    note = (
        f"This batch is unfinished (interrupted, or still running): {len(rows)} of {planned} runs have finished, "
        f"and this report shows those (from rows/; runs.parquet is written when the batch ends). "
        f"Re-run the same `cosim batch` command to resume it."
    )
    return table, note


def _wall_text(table: pd.DataFrame) -> str:
    """The median wall time of a run, each worker's first run left out: it includes the worker's start-up."""
    if "worker" not in table or table["worker"].isna().all():
        return f"median wall time per run {table['wall_time_s'].median():.2f} s"
    later = table.sort_values("index").groupby("worker").cumcount() > 0
    if not later.any():
        return f"median wall time per run {table['wall_time_s'].median():.2f} s (each its worker's first)"
    return (
        f"median wall time per run {table.loc[later, 'wall_time_s'].median():.2f} s (each worker's first run, which "
        f"includes its start-up, left out: those took {table.loc[~later, 'wall_time_s'].median():.2f} s)"
    )


def _fixed_text(fixed: dict) -> str:
    return ", ".join(f"{k} = {_text(v)}" for k, v in fixed.items()) or "none"


def build_batch_report(directory: Path) -> dict[str, Path]:
    """``report.md`` and ``report.html`` for a batch directory (``runs.parquet``, or the rows of an unfinished one)."""
    directory = Path(directory)
    ident_file = directory / "sweep.json"
    ident = json.loads(ident_file.read_text()) if ident_file.exists() else {}
    table, unfinished = load_batch_table(directory, ident)
    table = table.assign(**{m: 100 * table[m] for m in PERCENT if m in table})
    units = ident.get("units", {})
    fig_dir = directory / "figures"
    swept = settings_of(table)
    metrics = [m for m in KEY_METRICS if m in table and table[m].notna().any()]
    failed = table[table["status"] != "ok"]
    design = ident.get("design", "grid")
    missed = table[(table["status"] == "ok") & (table.get("mission", "ok") != "ok")] if "mission" in table else []
    about = [
        f"**base scenario**: {ident.get('base', '?')}; fixed settings: {_fixed_text(ident.get('set', {}))}",
        f"**design**: {design}, {len(table)} runs over the setting(s) "
        f"{', '.join(s[8:] for s in swept)}; sweep seed {ident.get('seed', '?')}",
        f"**finished**: {int((table['status'] == 'ok').sum())} ok, {len(failed)} failed; "
        + (f"**{len(missed)} failed their mission**; " if len(missed) else "")
        + _wall_text(table),
    ]
    blocks: list = [("p", unfinished)] if unfinished else []
    sections = [("The batch", 2, [*blocks, ("ul", about)])]
    if len(missed):
        rows = plain_settings(missed)[["index", *swept, "mission"]].head(50)
        sections.append(("Runs that failed their mission", 2, [("table", rows)]))
    if len(failed):
        sections.append(("Failed runs", 2, [("table", plain_settings(failed)[["index", *swept, "error"]].head(50))]))
    ok = table[table["status"] == "ok"]
    stats = pd.DataFrame(
        [{"metric": m, "unit": KEY_METRICS[m][1], **describe(ok[m].dropna().to_numpy(float))} for m in metrics]
    )
    sections.append(("Metrics over all finished runs", 2, [("table", stats)]))
    figures: list = []
    spread = [m for m in WORST_METRICS if m in metrics]
    if design == "montecarlo" and spread and len(ok):
        worst = worst_cases(table, spread)
        stem = "spread"
        png = save(spread_figure(table, spread), figure_path(fig_dir, stem), stem)
        text = (
            "Each metric's spread over the runs, and the run where it is worst, with the settings that run drew "
            "(the controller keeps its nominal model: what it does not model, it meets as it comes)."
        )
        sections.append(("Robustness: the spread and the worst case", 2, [("p", text), ("table", worst)]))
        figures.append(("the spread over the runs", png))
    for m in metrics:
        label = metric_label(table, m)
        if design == "montecarlo":
            fig, _ = distribution(table, m, label)
            stem = _stem(f"dist-{m}")
            figures.append((f"distribution of {m}", save(fig, figure_path(fig_dir, stem), stem)))
        for s in swept:
            fig = metric_vs_setting(table, s, m, label, design, units.get(s[8:], ""))
            stem = _stem(f"{m}-vs-{s[8:]}")
            figures.append((f"{m} against {s[8:]}", save(fig, figure_path(fig_dir, stem), stem)))
    sections.append(("Figures", 2, []))
    sections += [(name, 3, [("img", name, png)]) for name, png in figures]
    return write_document(directory, "report", f"Batch {ident.get('name', directory.name)}", sections)
