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

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from sprayer_cosim.analysis.document import write_document  # noqa: E402
from sprayer_cosim.analysis.figures import figure_path, save  # noqa: E402

#: Metrics a batch report shows, with their axis labels.
KEY_METRICS = {
    "IAE.position": "IAE of the position error [m s]",
    "position_error_tail_mean": "mean position error, last 4 s [m]",
    "IAE.e_v": "IAE of e_v [m]",
    "IAE.e_omega": "IAE of e_omega [rad]",
    "max_abs_v": "max |v| [m/s]",
    "solve_time_median_s": "controller time per step, median [s]",
}


def settings_of(table: pd.DataFrame) -> list[str]:
    """The swept settings (``setting.<key>`` columns that take more than one value)."""
    return [c for c in table.columns if c.startswith("setting.") and table[c].nunique(dropna=False) > 1]


def metric_vs_setting(
    table: pd.DataFrame, setting: str, metric: str, label: str | None = None, design: str = "grid"
) -> plt.Figure:
    """A grid: one line per combination of the other swept settings. Monte Carlo: a scatter."""
    ok = table[table["status"] == "ok"]
    others = [c for c in settings_of(ok) if c != setting]
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    if design == "grid":
        groups = ok.groupby(others, sort=True) if others else [((), ok)]
        for key, g in list(groups)[:12]:  # more lines than that are unreadable
            key = key if isinstance(key, tuple) else (key,)
            name = ", ".join(f"{c[8:]} = {v}" for c, v in zip(others, key, strict=True))
            ax.plot(g[setting], g[metric], "o-", label=name or None)
        if others:
            ax.legend(fontsize=8, title="other settings", title_fontsize=8)
    else:
        ax.plot(ok[setting], ok[metric], ".", alpha=0.7)
    ax.set(xlabel=setting[len("setting.") :], ylabel=label or metric, title=f"{label or metric} against {setting[8:]}")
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


def build_batch_report(directory: Path) -> dict[str, Path]:
    """``report.md`` and ``report.html`` for a batch directory (it holds ``runs.parquet``)."""
    directory = Path(directory)
    table = pd.read_parquet(directory / "runs.parquet")
    ident_file = directory / "sweep.json"
    ident = json.loads(ident_file.read_text()) if ident_file.exists() else {}
    fig_dir = directory / "figures"
    swept = settings_of(table)
    metrics = [m for m in KEY_METRICS if m in table and table[m].notna().any()]
    failed = table[table["status"] != "ok"]
    design = ident.get("design", "grid")
    sections = [
        (
            "The batch",
            2,
            [
                (
                    "ul",
                    [
                        f"**base scenario**: {ident.get('base', '?')}; fixed settings: {ident.get('set', {})}",
                        f"**design**: {design}, {len(table)} runs over the setting(s) "
                        f"{', '.join(s[8:] for s in swept)}; sweep seed {ident.get('seed', '?')}",
                        f"**finished**: {int((table['status'] == 'ok').sum())} ok, {len(failed)} failed; "
                        f"median wall time per run {table['wall_time_s'].median():.2f} s",
                    ],
                ),
            ],
        )
    ]
    if len(failed):
        sections.append(("Failed runs", 2, [("table", failed[["index", *swept, "error"]].head(50))]))
    ok = table[table["status"] == "ok"]
    stats = pd.DataFrame([{"metric": m, **describe(ok[m].dropna().to_numpy(float))} for m in metrics])
    sections.append(("Metrics over all finished runs", 2, [("table", stats)]))
    figures: list = []
    for m in metrics:
        if design == "montecarlo":
            fig, _ = distribution(table, m, KEY_METRICS[m])
            stem = _stem(f"dist-{m}")
            figures.append((f"distribution of {m}", save(fig, figure_path(fig_dir, stem), stem)))
        for s in swept:
            fig = metric_vs_setting(table, s, m, KEY_METRICS[m], design)
            stem = _stem(f"{m}-vs-{s[8:]}")
            figures.append((f"{m} against {s[8:]}", save(fig, figure_path(fig_dir, stem), stem)))
    sections.append(("Figures", 2, []))
    sections += [(name, 3, [("img", name, png)]) for name, png in figures]
    return write_document(directory, "report", f"Batch {ident.get('name', directory.name)}", sections)
