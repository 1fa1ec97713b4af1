"""`cosim reproduce` and `cosim report`: files, tables against the paper, the page in a real browser."""

import ast
import base64
import hashlib
import io
import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from sprayer_cosim.analysis.figures import png_title
from sprayer_cosim.analysis.metrics import integral_indices, step_info
from sprayer_cosim.analysis.paper_figures import PAPER_FIGURES
from sprayer_cosim.analysis.tables import comparison, paper_values
from sprayer_cosim.cosim.batch.reproduce import study_scenarios
from sprayer_cosim.cosim.cli import main

ROOT = Path(__file__).resolve().parents[3]
#: `cosim reproduce` runs them all, the fields aside (tests/cosim/test_cli.py: their order)
SCENARIOS = study_scenarios()
#: the runs of `cosim reproduce` beyond the MPC and the baseline on each scenario: the estimated disturbed circle,
#: the circle and eight followed as paths, the feasible circle under the two lag-free velocity models
EXTRA_RUNS = 1 + 2 + 2


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_reproduce_writes_every_scenario_tables_and_report(results):
    for name in SCENARIOS:
        for f in ("timeseries.parquet", "timeseries.csv", "metrics.json", "run.json"):
            assert (results / name / f).exists(), f"{name}/{f}"
    for key in ("table2", "table3", "disturbance", "velocity_disturbance", "timedomain"):
        assert (results / "tables" / f"{key}.csv").exists() and (results / "tables" / f"{key}.md").exists()
    md = (results / "report.md").read_text()
    assert md.startswith("# Reproduction of Mekonen, Salau et al.")
    assert "assumed" in md and "Rise times" in md and "Speed bounds" in md and "versions" in md
    for name in SCENARIOS:
        assert (results / "figures" / f"{name}.png").exists() and (
            results / "figures" / f"{name}.kanayama-pi.png"
        ).exists()
    html = (results / "report.html").read_text()
    # every run (the MPC and the baseline on every scenario, and the extra runs), the paper's Figs. 8-14, one
    # MPC-against-baseline figure per scenario, and one time-against-path figure for each of the circle and the eight
    assert html.count('src="data:image/png;base64,') == (2 * len(SCENARIOS) + EXTRA_RUNS) + 7 + len(SCENARIOS) + 2
    assert "<img" in html and 'src="figures/' not in html  # self-contained


@pytest.mark.slow
def test_tables_put_paper_beside_ours(results):
    t2 = pd.read_csv(results / "tables" / "table2.csv")
    assert len(t2) == 8 and set(t2.signal) == {"e_v", "e_omega"}
    pv = paper_values()
    row = t2[(t2.signal == "e_v") & (t2.metric == "IAE")].iloc[0]
    assert row.paper == pv[(pv.table == "table2") & (pv.signal == "e_v") & (pv.metric == "IAE")].value.iloc[0]
    assert row.difference == pytest.approx(row.ours - row.paper)
    runs = {"velocity-step": pd.read_parquet(results / "velocity-step" / "timeseries.parquet")}
    assert comparison(runs, "table2").ours.tolist() == pytest.approx(t2.ours.tolist())
    df = runs["velocity-step"]  # and against an independent recomputation: the trapezoid rule, by hand
    t, e = df["time"].to_numpy(), df["e_v"].abs().to_numpy()
    iae = sum(0.5 * (e[k] + e[k + 1]) * (t[k + 1] - t[k]) for k in range(len(t) - 1))
    assert row.ours == pytest.approx(iae, rel=1e-12)
    ise = sum(0.5 * (e[k] ** 2 + e[k + 1] ** 2) * (t[k + 1] - t[k]) for k in range(len(t) - 1))
    assert t2[(t2.signal == "e_v") & (t2.metric == "ISE")].ours.iloc[0] == pytest.approx(ise, rel=1e-12)
    assert all(s for s in pv.source)  # every published value cites where it is in the paper


@pytest.mark.slow
def test_fig13s_values_are_compared_on_the_disturbed_velocity_run(results):
    """The paper's four averages of Fig. 13 belong to the velocity set-point with the disturbance, not the circle."""
    table = pd.read_csv(results / "tables" / "velocity_disturbance.csv")
    assert list(table.metric) == ["IAE", "ISE", "ITSE", "ITAE"] and set(table.signal) == {"mean(e_v;e_omega)"}
    df = pd.read_parquet(results / "velocity-disturbed" / "timeseries.parquet")
    assert df["F_d"].iloc[0] == 0.0 and df["F_d"].iloc[-1] == -1.0 and df["m_h"].iloc[-1] < df["m_h"].iloc[0]
    t = df["time"].to_numpy()
    iae = [sum(0.5 * (e[k] + e[k + 1]) * (t[k + 1] - t[k]) for k in range(len(t) - 1)) for e in
           (df["e_v"].abs().to_numpy(), df["e_omega"].abs().to_numpy())]  # fmt: skip
    assert table[table.metric == "IAE"].ours.iloc[0] == pytest.approx(0.5 * sum(iae), rel=1e-12)
    html = (results / "report.html").read_text()
    assert "ITAE/IAE = 2.09 s" in html  # the paper's increments over Table 2, at the disturbance's 2 s


@pytest.mark.slow
def test_report_rebuilds_from_saved_results(results, capsys):
    ts = results / "circle" / "timeseries.parquet"
    before = ts.stat().st_mtime_ns
    (results / "report.html").unlink()
    assert main(["report", str(results)]) == 0
    assert (results / "report.html").exists()
    assert ts.stat().st_mtime_ns == before


def test_report_of_empty_directory_is_refused(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no results" in capsys.readouterr().err


def _imports(package: str) -> set[str]:
    names = set()
    for f in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                modules = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                modules = [node.module]
            else:
                continue
            for m in modules:  # sprayer_cosim.cosim.sim.runner counts as cosim, and also as sprayer_cosim
                parts = m.split(".")
                names.add(parts[0])
                if parts[0] == "sprayer_cosim" and len(parts) > 1:
                    names.add(parts[1])
    return names


def test_layout_analysis_never_imports_cosim_and_models_imports_none_of_ours():
    assert "cosim" not in _imports("analysis")
    assert not {"cosim", "fmu", "analysis"} & _imports("models")
    assert "sprayer_cosim" in _imports("cosim")  # the check reads the namespace's second part


@pytest.mark.browser
@pytest.mark.slow
def test_report_opens_in_headless_chromium(results):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    playwright = pytest.importorskip("playwright.sync_api")
    if not chromium:
        pytest.skip("chromium is not installed (.ci/run installs Debian's chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.goto((results / "report.html").resolve().as_uri())
        images = page.eval_on_selector_all(
            "img", "imgs => imgs.map(i => [i.alt, i.complete ? i.naturalWidth : 0, i.src.length, i.src.slice(-200)])"
        )
        n_tables = page.eval_on_selector_all("table", "ts => ts.length")
        page.screenshot(path=str(results / "report-screenshot.png"), full_page=False)
        browser.close()
    n_images = 3 * len(SCENARIOS) + EXTRA_RUNS + 7 + 2  # runs, baselines, comparisons, extra runs, Figs. 8-14, paths
    assert len(images) == n_images and all(w > 0 for _, w, _, _ in images)  # every figure loads
    runs = [(alt, size, tail) for alt, _, size, tail in images if (results / alt).is_dir()]
    assert len(runs) == 2 * len(SCENARIOS) + EXTRA_RUNS
    assert len({(size, tail) for _, size, tail in runs}) == len(runs)  # different runs show different pictures
    assert n_tables >= 6
    assert (results / "report-screenshot.png").stat().st_size > 10000


@pytest.mark.slow
def test_report_puts_the_baseline_beside_the_mpc(results):
    table = pd.read_csv(results / "tables" / "baseline.csv")
    assert len(table) == 2 * len(SCENARIOS) and set(table.scenario) == set(SCENARIOS)
    assert set(table.controller) == {"LTVMPC", "kanayama-pi"}
    assert (table["controller median [ms]"] > 0).all()
    md = (results / "report.md").read_text()
    assert "classical baseline" in md and "more time per step" in md


@pytest.mark.slow
def test_report_compares_full_state_and_estimated_offset_free_mpc(results):
    table = pd.read_csv(results / "tables" / "estimation.csv")
    disturbance = pd.read_csv(results / "tables" / "disturbance.csv")
    assert list(table.columns) == ["signal", "metric", "paper", "full-state MPC", "estimated, offset-free MPC", "ratio"]
    assert len(table) == len(disturbance) + 1  # the disturbance table's rows plus the tail position error
    assert table["full-state MPC"].iloc[:-1].tolist() == pytest.approx(disturbance["ours"].tolist())
    est = pd.read_parquet(results / "circle-disturbed.estimated" / "timeseries.parquet")
    assert {"est_x", "var_x", "innov_x", "est_d_F"} <= set(est.columns)
    assert "estimated, offset-free MPC" in (results / "report.md").read_text()


def _html_images(html: str) -> list[tuple[str, bytes]]:
    return [
        (alt, base64.b64decode(data))
        for alt, data in re.findall(r'<img alt="([^"]+)"[^>]*src="data:image/png;base64,([^"]+)"', html)
    ]


@pytest.mark.slow
def test_every_image_in_the_report_is_its_own_runs_figure(results):
    """Each picture names its run in its own PNG metadata, and no two runs share a picture (report.html and .md)."""
    html_images = _html_images((results / "report.html").read_text())
    md_links = re.findall(r"!\[([^\]]+)\]\(([^)]+\.png)\)", (results / "report.md").read_text())
    assert len(html_images) == len(md_links) > 0
    runs = {d.name for d in results.iterdir() if (d / "timeseries.parquet").exists()}
    for images in (html_images, [(alt, (results / link).read_bytes()) for alt, link in md_links]):
        for alt, data in images:
            assert png_title(data) == alt  # the picture says which run (or figure) it shows
        shown = {alt: data for alt, data in images if alt in runs}
        assert set(shown) == runs  # every run has its figure in the report
        assert len({hashlib.sha256(d).hexdigest() for d in shown.values()}) == len(shown)  # none shares a picture
        for alt, data in images:
            if alt in runs:  # the figure's title names the run: read back from the image's own metadata
                scenario = json.loads((results / alt / "run.json").read_text())["scenario"]
                described = Image.open(io.BytesIO(data)).text["Description"]
                if alt == scenario["name"]:
                    assert described == scenario["description"]
                else:  # a variant says what it changes, not its scenario's paper figures
                    assert described.startswith(f"the {scenario['name']} scenario, ") and "Fig" not in described


@pytest.mark.slow
def test_paper_figures_carry_the_paper_caption_and_what_differs(results):
    md = (results / "report.md").read_text()
    for number, (caption, _) in PAPER_FIGURES.items():
        assert f"Paper's Fig. {number}: {caption}." in md
    fig8 = re.search(r"Paper's Fig\. 8: .*ours take ([\d.]+) s and ([\d.]+) s", md)
    df = pd.read_parquet(results / "velocity-step" / "timeseries.parquet")
    t = df["time"].to_numpy()
    assert float(fig8.group(1)) == pytest.approx(
        step_info(t, df["v"].to_numpy(), final=1.0, initial=0.0).rise_time, abs=0.006
    )


NUMBER = r"([-+]?[\d.]+(?:e[-+]?\d+)?)"


@pytest.mark.slow
def test_baseline_summary_wording_follows_the_numbers(results):
    """Every comparison word in the MPC-against-baseline sentences agrees with the numbers beside it and the table."""
    table = pd.read_csv(results / "tables" / "baseline.csv")
    md = (results / "report.md").read_text()
    sentences = [line[2:] for line in md.splitlines() if line.startswith("- **") and "(MPC) against" in line]
    assert {re.match(r"- \*\*([^*]+)\*\*", "- " + s).group(1) for s in sentences} == set(SCENARIOS)
    checked = 0
    for sentence in sentences:
        scenario = re.match(r"\*\*([^*]+)\*\*", sentence).group(1)
        rows = table[table.scenario == scenario]
        labels = (
            ["IAE(e_v)", "IAE(e_omega)"]
            if rows.iloc[0]["mode"] == "velocity"
            else ["IAE(position)", "IAE(e_alpha)", "effort"]
        )
        mpc_better, other_better = [], []
        for label in labels:  # every tracked signal is compared, not one
            m = re.search(
                re.escape(label)
                + rf" {NUMBER} \(MPC\) against {NUMBER} \(kanayama-pi\), the MPC's (lower|higher|equal)",
                sentence,
            )
            assert m, (label, sentence)
            a, b, word = float(m.group(1)), float(m.group(2)), m.group(3)
            col = {
                v: k
                for k, v in (
                    ("IAE e_v [m]", "IAE(e_v)"),
                    ("IAE e_omega [rad]", "IAE(e_omega)"),
                    ("IAE position [m s]", "IAE(position)"),
                    ("IAE e_alpha [rad s]", "IAE(e_alpha)"),
                    ("effort [s]", "effort"),
                )
            }[label]
            assert a == pytest.approx(rows[col].iloc[0], rel=5e-3) and b == pytest.approx(rows[col].iloc[1], rel=5e-3)
            assert word == ("lower" if a < b else "higher" if a > b else "equal")
            (mpc_better if a < b else other_better).append(label)
            checked += 1
        if not other_better and not mpc_better:
            assert "equal on every signal" in sentence
        elif not other_better:
            assert "the MPC is better on" in sentence
        elif not mpc_better:
            assert "kanayama-pi is better on" in sentence
        else:
            assert "neither is better on every signal" in sentence
    velocity = sum(table[table.scenario == s].iloc[0]["mode"] == "velocity" for s in SCENARIOS)
    assert checked == 2 * velocity + 3 * (len(SCENARIOS) - velocity)
    ve = table[table.scenario == "velocity-step"]
    assert "IAE(e_omega)" in next(s for s in sentences if s.startswith("**velocity-step**"))
    assert ve["IAE e_omega [rad]"].iloc[0] < ve["IAE e_omega [rad]"].iloc[1]  # the signal the old summary left out


@pytest.mark.slow
def test_report_of_a_users_own_run_fits_that_run(tmp_path):
    out = tmp_path / "mine"
    argv = ["run", "circle-feasible", "--out", str(out), "--set", "duration=3", "--set", "mpc.W=[20, 20, 5]"]
    assert main([*argv, "--set", "parameters.m_b=45"]) == 0
    assert main(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert not md.startswith("# Reproduction") and md.startswith("# Co-simulation report: circle-feasible")
    assert "Table 2" not in md and "Table 3" not in md and "Fig. 8" not in md  # no paper tables full of n/a
    settings = pd.read_csv(out / "tables" / "settings.csv")
    row = settings.iloc[0]
    assert row["W (x, y, alpha)"] == "20, 20, 5" and row["L (u_L, u_R)"] == "0.1, 0.1 (assumed)"
    assert row["parameters the run set"] == "m_b = 45" and row["duration [s]"] == 3
    assert "diag(10, 10, 10)" not in md and "Run circle-feasible sets its own weights (below)." in md
    assumptions = (out / "report.md").read_text().split("## Assumptions", 1)[1]
    m_b = next(line for line in assumptions.splitlines() if line.startswith("| m_b |"))
    assert "set by the scenario" in m_b and "assumed" not in m_b and "| 45 |" in m_b
    r_w = next(line for line in assumptions.splitlines() if line.startswith("| r_w |"))
    assert "| assumed |" in r_w  # nobody set it
    summary = md.split("## Summary", 1)[1].split("##", 1)[0]
    assert "**circle-feasible** (LTVMPC)" in summary and "within its bound 1.2" in summary


@pytest.mark.slow
def test_the_papers_contradictions_are_flagged_with_their_arithmetic_and_vanish_when_corrected(results):
    from sprayer_cosim.analysis.consistency import paper_inconsistencies

    pv = paper_values()
    found = paper_inconsistencies(pv)
    assert len(found) == 7
    md = (results / "report.md").read_text()
    assert all(sentence in md for sentence in found)
    assert "0.90 s for e_y" in md and "0.1 x 0.0723 = 0.00723" in md and "until t = 0.472 s" in md

    def corrected(table, signal, metric, value):
        fixed = pv.copy()
        fixed.loc[(fixed.table == table) & (fixed.signal == signal) & (fixed.metric == metric), "value"] = value
        return paper_inconsistencies(fixed)

    assert len(corrected("table3", "e_y", "ITSE", 0.001516)) == 6  # the decimal point moved: that check is silent
    assert len(corrected("disturbance", "e_alpha", "IAE", 0.0282)) == 6
    assert len(corrected("text", "e_y", "ITAE", 0.008602)) == 6
    assert len(corrected("table2", "e_v", "IAE", 0.0080)) == 6
    assert len(corrected("timedomain", "e_x", "settling_time", 0.5)) == 6
    assert len(corrected("text", "e_v", "max_abs", 1.0)) == 6


@pytest.mark.slow
def test_the_report_sets_time_tracking_against_path_following(results):
    md = (results / "report.md").read_text()
    title = "## Beyond the paper: the paper's circle and figure-eight followed as paths"
    section = md.split(title)[1].split("\n## ")[0]
    for scenario in ("circle", "eight"):
        followed = pd.read_parquet(results / f"{scenario}.path" / "timeseries.parquet")
        tail = followed["time"] >= followed["time"].iloc[-1] - 4.0
        assert f"**{scenario}**: over the last 4 s, followed as a path the robot stays within " in section
        assert f"{followed.loc[tail, 'e_lat'].abs().max():.2g} m of the path" in section
        assert (results / "figures" / f"{scenario}.time-vs-path.png").exists()


@pytest.mark.slow
def test_the_counterfactuals_reach_the_papers_rise_times_and_stand_beside_it(results):
    """Each reading of the paper that reproduces its sub-0.1 s rise, on the FMU, and what it demands."""
    table = pd.read_csv(results / "tables" / "counterfactuals.csv")
    rise = table[table.metric == "rise_time"].set_index("signal")
    for name in ("paper-unbounded", "paper-jm-kgcm2"):
        assert (rise[name] < 0.1).all()  # measured 0.069-0.077 s for v and omega
        df = pd.read_parquet(results / name / "timeseries.parquet")
        info = step_info(df["time"].to_numpy(), df["v"].to_numpy(), final=1.0, initial=0.0)
        assert rise.loc["v", name] == pytest.approx(info.rise_time)
    assert (rise["ours"] > 1.0).all()  # Table 1's motors at 24 V, as the robot is
    md = (results / "report.md").read_text()
    assert "**paper-unbounded**: v rises (10-90 %) in 0.077 s, applying up to 320 V" in md
    assert "Counterfactuals, not the robot." in md


@pytest.mark.slow
def test_the_velocity_lag_is_reported_against_the_lag_free_models(results):
    table = pd.read_csv(results / "tables" / "velocity_lag.csv")
    assert list(table["velocity model"]) == ["lagged (eq. 21)", "current", "trapezoid"]
    names = ("circle-feasible", "circle-feasible.current", "circle-feasible.trapezoid")
    for name, row in zip(names, table.itertuples(), strict=True):
        meta = json.loads((results / name / "run.json").read_text())
        assert meta["scenario"]["mpc"]["velocity_model"] == row[1].split(" ")[0]
        metrics = json.loads((results / name / "metrics.json").read_text())
        assert row[2] == pytest.approx(metrics["position"]["IAE"], rel=1e-9)
    assert table["IAE position [m s]"].iloc[2] < table["IAE position [m s]"].iloc[0]


@pytest.mark.slow
def test_the_papers_reading_marks_what_is_assumed_and_tells_the_counterfactuals_whole(results):
    md = (results / "report.md").read_text()
    # artefacts are no results: each time-domain figure the signal cannot carry reads n/a, with its reason
    t = pd.read_csv(results / "tables" / "timedomain.csv").set_index(["signal", "metric"])
    assert math.isnan(t.loc[("e_alpha", "rise_time"), "ours"])
    assert t.loc[("e_alpha", "rise_time"), "why n/a"].startswith("the angle wraps (by 2 pi) at t = ")
    assert math.isnan(t.loc[("omega", "peak_time"), "ours"]) and math.isnan(t.loc[("v", "peak_time"), "ours"])
    assert t.loc[("omega", "peak_time"), "why n/a"].startswith("no overshoot beyond 0.1 % of the change")
    assert "no step to time" in t.loc[("e_y", "rise_time"), "why n/a"]
    m = json.loads((results / "circle" / "metrics.json").read_text())
    assert "swing of" in m["e_y"]["notes"]["rise_time"] and "does not change" not in json.dumps(m["e_y"])
    # the readings of which run is which, marked
    assert "## Which run is which: our reading of the paper" in md
    assert "**Table 3, Figs. 10-11** is read as **circle**: **assumed**" in md
    assert "(circle, an assumed reading)" in md
    # the counterfactuals, told whole: the current, both readings, and the bound for any gear
    assert "Its motors draw up to" in md and "times the 5.0 A that Table 1's 24 V can drive" in md
    assert "The kg cm^2 reading alone is not enough" in md and "Both readings are needed." in md
    assert "no robot heavier than 0.41 kg can show it" in md
    assert "lists only the speed bounds" not in md and "claim constraints on the motors' supply voltage" in md

    # the disturbance opposes the motion, as the paper's grown indices need: ours grow too
    def mean_iae(name):
        ts = pd.read_parquet(results / name / "timeseries.parquet")
        return np.mean([integral_indices(ts["time"], ts[e])["IAE"] for e in ("e_v", "e_omega")])

    assert mean_iae("velocity-disturbed") > mean_iae("velocity-step")


def test_the_reproduction_page_says_the_lag_free_model_is_controllable():
    text = (Path(__file__).resolve().parents[3] / "docs" / "reproduction.md").read_text()
    assert "loses rank" not in text and "it has rank 7 (fully controllable)" in text
    assert "a_max = 2 K_b i r* / (4 J_m) = K_b i / sqrt(2 J_m m)" in text
