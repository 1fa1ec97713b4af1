"""`cosim reproduce` and `cosim report`: files, tables against the paper, the page in a real browser."""

import ast
import shutil
from pathlib import Path

import pandas as pd
import pytest

from sprayer_cosim.analysis.tables import comparison, paper_values
from sprayer_cosim.cosim.cli import main

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ["velocity-step", "circle", "eight", "circle-disturbed", "eight-disturbed", "circle-feasible"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--out", str(out)]) == 0
    return out


def test_reproduce_writes_every_scenario_tables_and_report(results):
    for name in SCENARIOS:
        for f in ("timeseries.parquet", "timeseries.csv", "metrics.json", "run.json"):
            assert (results / name / f).exists(), f"{name}/{f}"
    for key in ("table2", "table3", "disturbance", "timedomain"):
        assert (results / "tables" / f"{key}.csv").exists() and (results / "tables" / f"{key}.md").exists()
    md = (results / "report.md").read_text()
    assert "assumed" in md and "Rise times" in md and "Speed bounds" in md and "versions" in md
    for name in SCENARIOS:
        assert (results / "figures" / f"{name}.png").exists() and (results / "figures" / f"{name}.svg").exists()
    html = (results / "report.html").read_text()
    # the MPC and the baseline on every scenario, plus the estimated, offset-free run of circle-disturbed
    assert html.count("data:image/png;base64,") == 2 * len(SCENARIOS) + 1
    assert "<img" in html and "src='figures/" not in html  # self-contained


def test_tables_put_paper_beside_ours(results):
    t2 = pd.read_csv(results / "tables" / "table2.csv")
    assert len(t2) == 8 and set(t2.signal) == {"e_v", "e_omega"}
    pv = paper_values()
    row = t2[(t2.signal == "e_v") & (t2.metric == "IAE")].iloc[0]
    assert row.paper == pv[(pv.table == "table2") & (pv.signal == "e_v") & (pv.metric == "IAE")].value.iloc[0]
    assert row.difference == pytest.approx(row.ours - row.paper)
    runs = {"velocity-step": pd.read_parquet(results / "velocity-step" / "timeseries.parquet")}
    assert comparison(runs, "table2").ours.tolist() == pytest.approx(t2.ours.tolist())
    assert all(s for s in pv.source)  # every published value cites where it is in the paper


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
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module.split(".")[0])
    return names


def test_layout_analysis_never_imports_cosim_and_models_imports_none_of_ours():
    assert "cosim" not in _imports("analysis")
    assert not {"cosim", "fmu", "analysis"} & _imports("models")


def test_report_opens_in_headless_chromium(results):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    playwright = pytest.importorskip("playwright.sync_api")
    if not chromium:
        pytest.skip("chromium is not installed (.ci/run installs Debian's chromium)")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": 1200, "height": 900})
        page.goto((results / "report.html").resolve().as_uri())
        widths = page.eval_on_selector_all("img", "imgs => imgs.map(i => i.complete ? i.naturalWidth : 0)")
        n_tables = page.eval_on_selector_all("table", "ts => ts.length")
        page.screenshot(path=str(results / "report-screenshot.png"), full_page=False)
        browser.close()
    assert len(widths) == 2 * len(SCENARIOS) + 1 and all(w > 0 for w in widths)
    assert n_tables >= 6
    assert (results / "report-screenshot.png").stat().st_size > 10000


def test_report_puts_the_baseline_beside_the_mpc(results):
    table = pd.read_csv(results / "tables" / "baseline.csv")
    assert len(table) == 2 * len(SCENARIOS) and set(table.scenario) == set(SCENARIOS)
    assert set(table.controller) == {"LTVMPC", "kanayama-pi"}
    assert (table["controller median [ms]"] > 0).all()
    md = (results / "report.md").read_text()
    assert "classical baseline" in md and "more time per step" in md


def test_report_compares_full_state_and_estimated_offset_free_mpc(results):
    table = pd.read_csv(results / "tables" / "estimation.csv")
    disturbance = pd.read_csv(results / "tables" / "disturbance.csv")
    assert list(table.columns) == ["signal", "metric", "paper", "full-state MPC", "estimated, offset-free MPC", "ratio"]
    assert len(table) == len(disturbance) + 1  # the disturbance table's rows plus the tail position error
    assert table["full-state MPC"].iloc[:-1].tolist() == pytest.approx(disturbance["ours"].tolist())
    est = pd.read_parquet(results / "circle-disturbed.estimated" / "timeseries.parquet")
    assert {"est_x", "var_x", "innov_x", "est_d_F"} <= set(est.columns)
    assert "estimated, offset-free MPC" in (results / "report.md").read_text()
