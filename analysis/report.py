"""The reproduction report: tables against the paper, figures, assumptions, gaps (Markdown and HTML).

:func:`build_report` works from a results directory alone (``DIR/<scenario>/``
as DESIGN.md section 6 lays out, plus the optional ``DIR/model_facts.json``
that ``cosim reproduce`` writes), so ``cosim report DIR`` rebuilds it without
re-running anything.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from sprayer_cosim.analysis.figures import save, scenario_figure
from sprayer_cosim.analysis.files import atomic_write_text
from sprayer_cosim.analysis.metrics import position_error
from sprayer_cosim.analysis.tables import (
    BASELINE_NOTE,
    BASELINE_TITLE,
    ESTIMATION_NOTE,
    ESTIMATION_TITLE,
    TABLE_TITLES,
    comparison,
    controller_comparison,
    estimation_comparison,
    to_markdown,
)

NA_NOTE = (
    "In the tables, 'n/a' marks a figure that is undefined for our run: a signal that starts at its final value "
    "(e_y starts at 0 on the circle), or one that never settles into its 2 % band before the end."
)
TABLE_COLUMNS = ["signal", "metric", "paper", "ours", "difference", "ratio"]


class ReportError(ValueError):
    """The directory holds no results to report on."""


def load_runs(directory: Path) -> tuple[dict[str, pd.DataFrame], dict[str, dict]]:
    """Every ``<scenario>/timeseries.parquet`` (and its run.json) below ``directory``."""
    runs, metas = {}, {}
    for sub in sorted(Path(directory).iterdir()):
        ts = sub / "timeseries.parquet"
        if sub.name.startswith(".") or not ts.exists():
            continue
        runs[sub.name] = pd.read_parquet(ts)
        meta = sub / "run.json"
        metas[sub.name] = json.loads(meta.read_text()) if meta.exists() else {}
    if not runs:
        raise ReportError(f"no results (no <scenario>/timeseries.parquet) in {directory}")
    return runs, metas


def _summary(runs: dict[str, pd.DataFrame], metas: dict[str, dict]) -> pd.DataFrame:
    rows = []
    for name, df in runs.items():
        meta = metas.get(name, {})
        pos = position_error(df["time"], df["e_x"], df["e_y"])
        st = df["solve_time"].dropna()
        rows.append(
            {
                "scenario": name,
                "controller": meta.get("controller", "?"),
                "max v_ref [m/s]": float(df["v_ref"].max()),
                "max |v| [m/s]": float(df["v"].abs().max()),
                "max |omega| [rad/s]": float(df["omega"].abs().max()),
                "max |duty|": float(df[["u_L", "u_R"]].abs().to_numpy().max()),
                "position error, mean last 4 s [m]": pos.tail_mean,
                "position error at end [m]": pos.end,
                "controller median [ms]": 1e3 * float(st.median()) if len(st) else math.nan,
                "wall [s]": meta.get("wall_time_s", math.nan),
            }
        )
    return pd.DataFrame(rows)


def _gaps(facts: dict, runs: dict[str, pd.DataFrame]) -> list[str]:
    out = []
    if facts:
        out.append(
            f"**Rise times.** The paper reports a 10-90 % rise time of 0.0723 s for v. From rest at full voltage "
            f"(both duties 1), Table 1's motors with our assumed chassis take "
            f"{facts['full_voltage_rise_time_s']:.2f} s to go from 0.1 to 0.9 m/s and need "
            f"{facts['full_voltage_time_to_1mps_s']:.2f} s to reach 1 m/s: the rotor inertia "
            f"J_m = 0.0025 kg m^2 seen through the gear ratio 25 dominates "
            f"(mechanical poles {facts['mechanical_poles']}). No controller bounded by |duty| <= 1 can rise faster, "
            f"so the paper's sub-0.1 s rise times are not reachable with its own motor data."
        )
        out.append(
            f"**Speed bounds.** The paper's circle x = cos 2t, y = sin 2t asks for v = {facts['circle_v_demand']:.2f} "
            f"m/s and omega = {facts['circle_omega_demand']:.2f} rad/s, "
            f"beyond its own bounds |v|, |omega| <= {facts['bound']:g}; "
            f"the figure-eight peaks at {facts['eight_v_peak']:.2f} m/s. The robot's full-voltage straight speed "
            f"is {facts['top_speed_mps']:.2f} m/s. Our MPC holds the bounds, so on these references it falls behind "
            f"and the pose errors (Table 3) are orders of magnitude above the paper's."
        )
    if "circle-feasible" in runs:
        df = runs["circle-feasible"]
        pos = np.hypot(df["e_x"], df["e_y"])
        out.append(
            f"**A feasible circle.** On x = cos t, y = sin t (1 m/s, inside the bounds), starting 1 m off, the same "
            f"controller converges: position error {pos[df['time'] >= 6].max():.3f} m max from t = 6 s, "
            f"{pos.iloc[-1]:.4f} m at the end."
        )
    out.append(
        "**Integral indices.** The paper's indices for velocity tracking are of order 0.005; with a start at rest "
        "and a 1 m/s step, the IAE of e_v cannot be below about the area under the fastest possible response, "
        "which the rise time above puts near 1 m. Our larger values follow from the physics, not from tuning."
    )
    return out


def _baseline_findings(table: pd.DataFrame) -> list[str]:
    """One computed sentence per scenario: position IAE and controller time, MPC against each other controller."""
    out = []
    for scenario, rows in table.groupby("scenario", sort=False):
        mpc, others = rows.iloc[0], rows.iloc[1:]
        for _, o in others.iterrows():
            col = "IAE e_v [m]" if scenario == "velocity-step" else "IAE position [m s]"
            t_mpc, t_o = mpc["controller median [ms]"], o["controller median [ms]"]
            out.append(
                f"**{scenario}**: {col} {mpc[col]:.3g} (MPC) against {o[col]:.3g} ({o['controller']}), "
                f"ratio {o[col] / mpc[col]:.2f}; the MPC costs {t_mpc / t_o:.0f}x more time per step "
                f"({t_mpc:.2f} ms against {t_o:.3f} ms)."
            )
    return out


def _html_table(df: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = []
    for _, row in df.iterrows():
        cells = []
        for c in df.columns:
            v = row[c]
            text = "n/a" if isinstance(v, float) and math.isnan(v) else (f"{v:.4g}" if isinstance(v, float) else v)
            cells.append(f"<td>{html.escape(str(text))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _md_inline(text: str) -> str:
    """The little Markdown the report's prose uses: **bold** and `code`."""
    parts = html.escape(text).split("**")
    text = "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))
    parts = text.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


# -- one section model, rendered twice (Markdown and self-contained HTML) --------------------------
# A block is ("p", text), ("ul", [text, ...]), ("table", DataFrame), ("img", name, png_path) or ("pre", text);
# text may use **bold**.
Block = tuple
Section = tuple[str, int, list[Block]]  # (title, heading level, blocks)


def render_markdown(title: str, sections: list[Section], directory: Path) -> str:
    md = [f"# {title}", ""]
    for heading, level, blocks in sections:
        md += ["#" * level + f" {heading}", ""]
        for kind, *body in blocks:
            if kind == "p":
                md += [body[0], ""]
            elif kind == "ul":
                md += [f"- {item}" for item in body[0]] + [""]
            elif kind == "table":
                md += [to_markdown(body[0]), ""]
            elif kind == "img":
                md += [f"![{body[0]}]({Path(body[1]).relative_to(directory).as_posix()})", ""]
            elif kind == "pre":
                md += ["```", body[0], "```", ""]
    return "\n".join(md) + "\n"


def render_html(title: str, sections: list[Section]) -> str:
    h = [
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;margin:1em 0;font-size:90%}td,th{border:1px solid #aaa;padding:2px 6px}"
        "img{max-width:100%}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    for heading, level, blocks in sections:
        h.append(f"<h{level}>{html.escape(heading)}</h{level}>")
        for kind, *body in blocks:
            if kind == "p":
                h.append(f"<p>{_md_inline(body[0])}</p>")
            elif kind == "ul":
                h.append("<ul>" + "".join(f"<li>{_md_inline(item)}</li>" for item in body[0]) + "</ul>")
            elif kind == "table":
                h.append(_html_table(body[0]))
            elif kind == "img":
                data = base64.b64encode(Path(body[1]).read_bytes()).decode()
                h.append(f"<img alt='{html.escape(body[0])}' src='data:image/png;base64,{data}'>")
            elif kind == "pre":
                h.append(f"<pre>{html.escape(body[0])}</pre>")
    h.append("</body></html>")
    return "\n".join(h) + "\n"


def write_document(directory: Path, stem: str, title: str, sections: list[Section]) -> dict[str, Path]:
    """``directory/<stem>.md`` and a self-contained ``directory/<stem>.html`` from one section list."""
    paths = {"md": directory / f"{stem}.md", "html": directory / f"{stem}.html"}
    atomic_write_text(paths["md"], render_markdown(title, sections, directory))
    atomic_write_text(paths["html"], render_html(title, sections))
    return paths


def _write_table(tables_dir: Path, key: str, df: pd.DataFrame, title: str, columns: list[str] | None = None) -> None:
    atomic_write_text(tables_dir / f"{key}.csv", df.to_csv(index=False))
    atomic_write_text(tables_dir / f"{key}.md", f"## {title}\n\n" + to_markdown(df, columns) + "\n")


TITLE = "Reproduction of Mekonen, Salau et al. (2024): MPC of a pesticide-spraying robot"
ASSUMED_WEIGHTS = (
    "Values the paper does not give are **assumed** (marked below); the MPC weights W = diag(10, 10, 10), "
    "L = 0.1 I and the baseline's gains are assumed too."
)


def build_report(directory: str | Path) -> dict[str, Path]:
    """Write tables, figures, ``report.md`` and a self-contained ``report.html`` into ``directory``."""
    directory = Path(directory)
    if (directory / "runs.parquet").exists():  # a `cosim batch` directory
        from sprayer_cosim.analysis.sweep import build_batch_report

        return build_batch_report(directory)
    runs, metas = load_runs(directory)
    facts_file = directory / "model_facts.json"
    facts = json.loads(facts_file.read_text()) if facts_file.exists() else {}
    tables_dir = directory / "tables"
    fig_dir = directory / "figures"
    tables_dir.mkdir(exist_ok=True)
    tables = {}
    for key in TABLE_TITLES:
        tables[key] = comparison(runs, key)
        _write_table(tables_dir, key, tables[key], TABLE_TITLES[key], TABLE_COLUMNS)
    summary = _summary(runs, metas)
    _write_table(tables_dir, "summary", summary, "Runs")
    baseline = controller_comparison(runs, metas, suffixes=("kanayama-pi",))
    estimation = None
    if "circle-disturbed" in runs and "circle-disturbed.estimated" in runs:
        estimation = estimation_comparison(runs, "circle-disturbed", "circle-disturbed.estimated")
        _write_table(tables_dir, "estimation", estimation, ESTIMATION_TITLE)
    if len(baseline):
        _write_table(tables_dir, "baseline", baseline, BASELINE_TITLE)
    figures = {}
    for name, df in runs.items():
        desc = metas.get(name, {}).get("scenario", {}).get("description", "")
        figures[name] = save(scenario_figure(df, f"{name}: {desc}"), fig_dir / name)[0]
    any_meta = next((m for m in metas.values() if m), {})
    params = any_meta.get("parameter_table", [])

    sections: list[Section] = [
        (
            "Runs",
            2,
            [
                (
                    "p",
                    "Plant: SprayerRobot.fmu (FMI 2.0 co-simulation, our C source); controller: LTV MPC in "
                    "cvxpy/Clarabel; master: FMPy. Every figure below was computed from the saved time series "
                    "in this directory.",
                ),
                ("table", summary),
            ],
        ),
        ("Where and why our figures differ from the paper's", 2, [("ul", _gaps(facts, runs)), ("p", NA_NOTE)]),
    ]
    sections += [(title, 2, [("table", tables[key][TABLE_COLUMNS])]) for key, title in TABLE_TITLES.items()]
    if len(baseline):
        sections.append(
            (BASELINE_TITLE, 2, [("p", BASELINE_NOTE), ("ul", _baseline_findings(baseline)), ("table", baseline)])
        )
    if estimation is not None:
        r = estimation["ratio"].dropna()
        finding = (
            f"Over these rows the estimated, offset-free MPC's figures are {r.min():.3f} to {r.max():.3f} times the "
            f"full-state MPC's: on this circle the errors are set by its infeasible speed demand (see above), which "
            f"neither controller can meet, so measuring instead of knowing the state costs little here. The "
            f"disturbance states pay off under a persistent load (`python benchmarks/estimation.py` measures it)."
        )
        sections.append((ESTIMATION_TITLE, 2, [("p", ESTIMATION_NOTE), ("p", finding), ("table", estimation)]))
    assumptions: list[Block] = [("p", ASSUMED_WEIGHTS)]
    if params:
        assumptions.append(("table", pd.DataFrame(params)[["name", "value", "unit", "source", "note"]]))
    sections.append(("Assumptions", 2, assumptions))
    sections.append(("Figures", 2, []))
    sections += [(name, 3, [("img", name, png)]) for name, png in figures.items()]
    machine = {
        "machine": any_meta.get("machine"),
        "versions": any_meta.get("versions"),
        "wall_time_s": {n: m.get("wall_time_s") for n, m in metas.items()},
    }
    sections.append(("Machine and versions", 2, [("pre", json.dumps(machine, indent=2))]))
    paths = write_document(directory, "report", TITLE, sections)
    return {**paths, "tables": tables_dir}
