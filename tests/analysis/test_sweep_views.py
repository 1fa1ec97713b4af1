"""analysis/sweep.py on a made-up batch table: the swept settings, the statistics, the figures and the report.

tests/cosim/batch/test_batch.py runs real batches end to end; here the table is built by hand, so that each view can be
checked against numpy on known values without running a simulation.
"""

import json
import math

import matplotlib
import matplotlib.pyplot
import numpy as np
import pandas as pd
import pytest

from sprayer_cosim.analysis.figures import png_title
from sprayer_cosim.analysis.sweep import (
    build_batch_report,
    describe,
    distribution,
    metric_vs_setting,
    settings_of,
)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    matplotlib.pyplot.close("all")


def batch(n_w=3, n_p=2, failed=1) -> pd.DataFrame:
    rows = []
    for i, (w, p) in enumerate((w, p) for w in range(n_w) for p in range(n_p)):
        rows.append(
            {
                "index": i,
                "setting.mpc.W": float(10 + w),
                "setting.mpc.P": 5 + p,
                "setting.duration": 10.0,  # fixed: not swept
                "IAE.position": 0.1 * (w + 1) + 0.01 * p,
                "IAE.e_v": math.nan,  # never computed: not shown
                "status": "ok",
                "error": "",
                "wall_time_s": 1.0 + i,
            }
        )
    for k in range(failed):
        rows[k]["status"], rows[k]["error"], rows[k]["IAE.position"] = "failed", "diverged at t = 1 s", math.nan
    return pd.DataFrame(rows)


def test_the_swept_settings_are_those_that_take_more_than_one_value():
    assert settings_of(batch()) == ["setting.mpc.W", "setting.mpc.P"]
    t = batch().assign(**{"setting.seedless": [math.nan] * 5 + [1.0]})
    assert settings_of(t) == ["setting.mpc.W", "setting.mpc.P", "setting.seedless"]  # NaN counts as a value
    assert settings_of(batch(1, 1, 0)) == []


def test_describe_against_numpy():
    v = np.array([3.0, 1.0, 4.0, 1.5, 5.0, 9.0, 2.0, 6.0])
    d = describe(v)
    assert d["runs"] == 8.0 and d["mean"] == v.mean() and d["std"] == pytest.approx(np.std(v, ddof=1))
    assert (d["min"], d["max"]) == (1.0, 9.0)
    assert [d["p5"], d["p50"], d["p95"]] == pytest.approx(list(np.percentile(v, [5, 50, 95])), rel=1e-12)
    assert describe(np.array([1.0, 3.0]))["std"] == pytest.approx(math.sqrt(2.0))  # two runs have a spread
    one = describe(np.array([2.0]))
    assert one["runs"] == 1.0 and one["mean"] == 2.0 and math.isnan(one["std"])
    none = describe(np.array([]))
    assert list(none) == ["runs", "mean", "std", "min", "p5", "p50", "p95", "max"]
    assert all(math.isnan(x) for x in none.values())


def test_the_distribution_counts_only_the_finished_runs():
    t = batch(4, 5, failed=3)
    fig, stats = distribution(t, "IAE.position", "IAE")
    ok = t.loc[t.status == "ok", "IAE.position"].to_numpy()
    assert stats == describe(ok) and stats["runs"] == 17
    ax = fig.axes[0]
    assert tuple(fig.get_size_inches()) == (7.0, 4.5) and fig.get_layout_engine().__class__.__name__ == (
        "ConstrainedLayoutEngine")  # fmt: skip
    assert ax.get_title() == "IAE over 17 runs (lines: 5, 50, 95 %)" and ax.get_xlabel() == "IAE"
    assert {p.get_facecolor()[:3] for p in ax.patches} == {matplotlib.colors.to_rgb("C0")}
    assert {p.get_facecolor()[3] for p in ax.patches} == {0.8}
    styles = {line.get_xdata()[0]: (line.get_linestyle(), line.get_color(), line.get_linewidth()) for line in ax.lines}
    assert styles[stats["p50"]] == ("-", "k", 1.0) and styles[stats["p5"]] == styles[stats["p95"]] == (":", "k", 1.0)
    assert ax.get_ylabel() == "runs"
    assert sum(p.get_height() for p in ax.patches) == 17  # every finished run in one bar
    assert len(ax.patches) == 8  # twice the root of the count, at least 5 and at most 40
    assert len(distribution(batch(3, 1, failed=0), "IAE.position")[0].axes[0].patches) == 5
    many = pd.DataFrame({"status": ["ok"] * 900, "m": np.arange(900.0)})
    assert len(distribution(many, "m")[0].axes[0].patches) == 40
    lines = sorted(line.get_xdata()[0] for line in ax.lines)
    assert lines == pytest.approx(sorted([stats["p5"], stats["p50"], stats["p95"]]))
    fig, stats = distribution(t.assign(status="failed"), "IAE.position")
    assert stats["runs"] != stats["runs"] and fig.axes[0].get_title().startswith("IAE.position over 0 runs")


def test_a_metric_against_a_setting_one_line_per_other_setting():
    t = batch(3, 2, failed=1)
    fig = metric_vs_setting(t, "setting.mpc.W", "IAE.position", "IAE [m s]")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "mpc.W" and ax.get_ylabel() == "IAE [m s]"
    assert ax.get_title() == "IAE [m s] against mpc.W"
    assert [line.get_label() for line in ax.lines] == ["mpc.P = 5", "mpc.P = 6"]
    assert tuple(fig.get_size_inches()) == (7.0, 4.5) and fig.get_layout_engine() is not None
    assert {(line.get_marker(), line.get_linestyle()) for line in ax.lines} == {("o", "-")}
    assert ax.get_xgridlines()[0].get_visible() and ax.get_xgridlines()[0].get_alpha() == 0.3
    legend = ax.get_legend()
    assert legend.get_texts()[0].get_fontsize() == 8 and legend.get_title().get_fontsize() == 8
    first, second = ax.lines
    np.testing.assert_array_equal(first.get_xdata(), [11.0, 12.0])  # run 0 (W = 10, P = 5) failed: left out
    np.testing.assert_allclose(first.get_ydata(), [0.2, 0.3])
    np.testing.assert_allclose(second.get_ydata(), [0.11, 0.21, 0.31])
    assert ax.get_legend().get_title().get_text() == "other settings"
    alone = metric_vs_setting(batch(3, 1, 0), "setting.mpc.W", "IAE.position").axes[0]
    assert len(alone.lines) == 1 and alone.get_legend() is None and alone.get_ylabel() == "IAE.position"
    mc = metric_vs_setting(t, "setting.mpc.W", "IAE.position", design="montecarlo").axes[0]
    assert len(mc.lines) == 1 and mc.get_legend() is None
    ok = t[t.status == "ok"]
    np.testing.assert_array_equal(mc.lines[0].get_xdata(), ok["setting.mpc.W"])
    np.testing.assert_array_equal(mc.lines[0].get_ydata(), ok["IAE.position"])
    assert mc.lines[0].get_marker() == "." and mc.lines[0].get_linestyle() == "None" and mc.lines[0].get_alpha() == 0.7
    # two other settings name each line by both; more than 12 lines are cut at 12
    three = batch(2, 2, failed=0).assign(**{"setting.seed": [1, 2, 3, 4]})
    names = [line.get_label() for line in metric_vs_setting(three, "setting.mpc.W", "IAE.position").axes[0].lines]
    assert names == ["mpc.P = 5, seed = 1", "mpc.P = 5, seed = 3", "mpc.P = 6, seed = 2", "mpc.P = 6, seed = 4"]
    wide = batch(2, 13, failed=0)
    assert len(metric_vs_setting(wide, "setting.mpc.W", "IAE.position").axes[0].lines) == 12


@pytest.mark.slow
def test_the_batch_report_of_a_grid_and_of_a_monte_carlo_batch(tmp_path):
    t = batch(3, 2, failed=1)
    t.to_parquet(tmp_path / "runs.parquet")
    (tmp_path / "sweep.json").write_text(
        json.dumps(
            {
                "name": "mine",
                "base": "circle-feasible",
                "set": {"duration": 10, "mpc.L": [0.1, 0.2]},
                "design": "grid",
                "seed": 7,
                "units": {"mpc.P": "steps"},
            }
        )  # fmt: skip
    )
    from sprayer_cosim.analysis import sweep

    labels = []
    real = sweep.metric_vs_setting
    with pytest.MonkeyPatch.context() as mp:  # the figures get the metric's label and the batch's design
        mp.setattr(sweep, "metric_vs_setting", lambda *a: labels.append(a[3:]) or real(*a))
        paths = build_batch_report(tmp_path)
    label = "IAE of the position error [m s]"
    assert labels == [(label, "grid", ""), (label, "grid", "steps")]  # with the swept setting's unit
    assert paths["md"].name == "report.md" and paths["html"].name == "report.html"
    md = paths["md"].read_text()
    assert md.startswith("# Batch mine\n")
    headings = [line for line in md.splitlines() if line.startswith("#")]
    assert headings == [
        "# Batch mine", "## The batch", "## Failed runs", "## Metrics over all finished runs", "## Figures",
        "### IAE.position against mpc.W", "### IAE.position against mpc.P",
    ]  # fmt: skip
    assert "| metric | unit | runs | mean |" in md and "| index | setting.mpc.W | setting.mpc.P | error |" in md
    assert "| IAE.position | m s | 5 |" in md  # each metric with its unit
    assert "**base scenario**: circle-feasible; fixed settings: duration = 10, mpc.L = [0.1, 0.2]" in md
    assert "**design**: grid, 6 runs over the setting(s) mpc.W, mpc.P; sweep seed 7" in md
    assert f"**finished**: 5 ok, 1 failed; median wall time per run {np.median(t.wall_time_s):.2f} s" in md
    assert "## Failed runs" in md and "diverged at t = 1 s" in md
    stats = md.split("## Metrics over all finished runs", 1)[1]
    assert "| IAE.position | m s | 5 |" in stats and "IAE.e_v" not in stats  # a metric never computed is not shown
    figures = sorted(p.name for p in (tmp_path / "figures").iterdir())
    assert figures == ["IAE_position-vs-mpc_P.png", "IAE_position-vs-mpc_W.png"]
    assert png_title(tmp_path / "figures" / "IAE_position-vs-mpc_W.png") == "IAE_position-vs-mpc_W"
    assert "### IAE.position against mpc.W" in md and "### IAE.position against mpc.P" in md
    # Monte Carlo, no sweep.json, nothing failed: a distribution per metric, the folder's name as the title
    mc = tmp_path / "mc"
    mc.mkdir()
    batch(4, 1, failed=0).to_parquet(mc / "runs.parquet")
    (mc / "sweep.json").write_text(json.dumps({"design": "montecarlo"}))
    dists = []
    real = sweep.distribution
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sweep, "distribution", lambda *a: dists.append(a[2]) or real(*a))
        md = build_batch_report(mc)["md"].read_text()
    assert dists == ["IAE of the position error [m s]"]
    assert md.startswith("# Batch mc\n") and "## Failed runs" not in md and "**base scenario**: ?" in md
    assert "### distribution of IAE.position" in md
    assert png_title(mc / "figures" / "dist-IAE_position.png") == "dist-IAE_position"
    crowd = tmp_path / "crowd"
    crowd.mkdir()
    batch(10, 6, failed=60).to_parquet(crowd / "runs.parquet")  # every run failed
    md = build_batch_report(crowd)["md"].read_text()
    failed_rows = md.split("## Failed runs", 1)[1].split("##", 1)[0].strip().splitlines()[2:]
    assert len(failed_rows) == 50  # the first 50 failures, not all 60
    assert sorted(p.name for p in (mc / "figures").iterdir()) == [
        "IAE_position-vs-mpc_W.png", "dist-IAE_position.png", "spread.png"]  # fmt: skip
    bare = tmp_path / "bare"
    bare.mkdir()
    batch(2, 1, failed=0).to_parquet(bare / "runs.parquet")
    md = build_batch_report(bare)["md"].read_text()
    assert "**design**: grid, 2 runs" in md and "sweep seed ?" in md and "fixed settings: none" in md


def list_valued_settings() -> list[str]:
    """Every scenario key whose value is a list (from the scenario reference): each can be swept."""
    from sprayer_cosim.cosim.config.schema import rows

    return [k.split(" (")[0] for _, entries in rows() for k, t, *_ in entries if t.startswith("list")]


@pytest.mark.slow
@pytest.mark.parametrize("key", list_valued_settings())
def test_a_sweep_over_a_list_valued_setting_is_reported(tmp_path, key):
    values = [[10.0, 10.0, 10.0], [30.0, 30.0, 5.0], [100.0, 100.0, 1.0]]
    t = batch(3, 2, failed=0).assign(**{"setting.mpc.W": [v for v in values for _ in range(2)]})
    t = t.rename(columns={"setting.mpc.W": f"setting.{key}"})
    t.to_parquet(tmp_path / "runs.parquet")  # lists come back from parquet as numpy arrays
    md = build_batch_report(tmp_path)["md"].read_text()
    assert f"over the setting(s) {key}, mpc.P" in md
    a = metric_vs_setting(pd.read_parquet(tmp_path / "runs.parquet"), f"setting.{key}", "IAE.position").axes[0]
    assert [x.get_text() for x in a.get_xticklabels()] == ["[10, 10, 10]", "[30, 30, 5]", "[100, 100, 1]"]
    assert [line.get_label() for line in a.lines] == ["mpc.P = 5", "mpc.P = 6"]
    np.testing.assert_array_equal(a.lines[0].get_xdata(), [0, 1, 2])  # categories, in the order they first appear
    np.testing.assert_allclose(a.lines[1].get_ydata(), [0.11, 0.21, 0.31])
    assert settings_of(t) == [f"setting.{key}", "setting.mpc.P"]


def test_every_list_valued_setting_is_known():
    assert {"mpc.W", "mpc.L", "mpc.du_weight", "measurement.outputs"} <= set(list_valued_settings())


def test_a_whole_number_axis_has_whole_number_ticks_and_a_unit():
    t = batch(2, 4, failed=0)
    a = metric_vs_setting(t, "setting.mpc.P", "IAE.position", unit="steps").axes[0]
    a.figure.canvas.draw()
    ticks = [x for x in a.get_xticks() if 5 <= x <= 8]
    assert ticks and all(float(x).is_integer() for x in ticks)  # no tick at 8.5
    assert a.get_xlabel() == "mpc.P [steps]"
    assert metric_vs_setting(t, "setting.mpc.P", "IAE.position").axes[0].get_xlabel() == "mpc.P"


def test_a_timing_metric_is_drawn_as_points_not_a_trend():
    t = batch(2, 3, failed=0).assign(solve_time_median_s=np.linspace(1e-3, 2e-3, 6))
    a = metric_vs_setting(t, "setting.mpc.P", "solve_time_median_s", "time").axes[0]
    assert {line.get_linestyle() for line in a.lines} == {"None"} and {line.get_marker() for line in a.lines} == {"o"}
    assert "timing noise: points, not a trend" in a.get_title()
    trend = metric_vs_setting(t, "setting.mpc.P", "IAE.position").axes[0]
    assert {line.get_linestyle() for line in trend.lines} == {"-"} and "timing" not in trend.get_title()


def test_the_tail_label_says_the_runs_own_tail():
    from sprayer_cosim.analysis.sweep import metric_label

    t = batch().assign(position_error_tail_s=1.5)
    assert metric_label(t, "position_error_tail_mean") == "mean position error, last 1.5 s [m]"
    mixed = t.assign(position_error_tail_s=[1.5, 4.0] * 3)
    assert metric_label(mixed, "position_error_tail_mean") == (
        "mean position error over each run's tail (min(4 s, half the run)) [m]")  # fmt: skip
    assert metric_label(batch(), "position_error_tail_mean").startswith("mean position error over each run's tail")
    assert metric_label(t, "IAE.position") == "IAE of the position error [m s]"
    assert metric_label(t, "nothing.known") == "nothing.known"


def test_an_unfinished_batch_is_reported_from_its_rows(tmp_path):
    (tmp_path / "rows").mkdir()
    (tmp_path / "sweep.json").write_text(json.dumps({"name": "half", "samples": [{}] * 6, "design": "grid"}))
    from sprayer_cosim.analysis.report import ReportError, build_report

    with pytest.raises(ReportError, match=r"is a batch folder with no finished run yet \(0 of 6 runs in rows/\)"):
        build_report(tmp_path)
    for _, row in batch(2, 2, failed=0).iterrows():  # 4 of the 6 runs finished, written as `cosim batch` does
        (tmp_path / "rows" / f"{row['index']}.json").write_text(json.dumps(row.to_dict()))
    (tmp_path / "rows" / "x.json").write_text("{not json")  # a foreign file is no run
    md = build_report(tmp_path)["md"].read_text()
    assert "This batch is unfinished (interrupted, or still running): 4 of 6 runs have finished" in md
    assert "Re-run the same `cosim batch` command to resume it." in md
    assert "**design**: grid, 4 runs over the setting(s) mpc.W, mpc.P" in md
    assert not (tmp_path / "runs.parquet").exists()  # the report writes no batch table of its own


@pytest.mark.slow
def test_a_monte_carlo_report_names_the_worst_run_of_each_metric(tmp_path):
    from sprayer_cosim.analysis.sweep import spread_figure, worst_cases

    t = batch(4, 5, failed=2).assign(**{"setting.parameters.C_rr": np.linspace(0.0, 0.1, 20)})
    worst = worst_cases(t, ["IAE.position"])
    ok = t[t.status == "ok"]
    k = int(ok.loc[ok["IAE.position"].idxmax(), "index"])
    assert list(worst.columns) == ["metric", "unit", "worst run", "worst", "median", "its settings"]
    row = worst.iloc[0]
    assert (row["metric"], row["unit"], row["worst run"]) == ("IAE.position", "m s", k)
    assert row["worst"] == ok["IAE.position"].max() and row["median"] == ok["IAE.position"].median()
    assert f"parameters.C_rr = {ok.loc[ok['index'] == k, 'setting.parameters.C_rr'].iloc[0]:g}" in row["its settings"]
    assert worst_cases(t, ["IAE.e_v"]).empty  # a metric never computed has no worst case
    fig = spread_figure(t, ["IAE.position"])
    ax = fig.axes[0]
    assert ax.get_title() == f"{len(ok)} runs" and ax.collections  # the violin
    (mark,) = [line for line in ax.lines if line.get_marker() == "v"]
    assert list(mark.get_ydata()) == [ok["IAE.position"].max()] and ax.texts[0].get_text() == f"worst: run {k}"
    t.to_parquet(tmp_path / "runs.parquet")
    (tmp_path / "sweep.json").write_text(json.dumps({"design": "montecarlo"}))
    md = build_batch_report(tmp_path)["md"].read_text()
    assert "## Robustness: the spread and the worst case" in md and f"| IAE.position | m s | {k} |" in md
    assert (tmp_path / "figures" / "spread.png").exists()
    grid = tmp_path / "grid"
    grid.mkdir()
    t.to_parquet(grid / "runs.parquet")
    assert "Robustness" not in build_batch_report(grid)["md"].read_text()  # a grid has no worst case to name
