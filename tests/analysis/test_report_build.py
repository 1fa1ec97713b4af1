"""analysis/report.py on made-up result directories: what the report says, which tables and figures it asks for.

tests/cosim/batch/test_reproduce.py reads the report of a full `cosim reproduce`; here the runs are written by hand,
with numbers chosen so that each sentence's figures are known from arithmetic, and the figures are recorded instead of
drawn (tests/analysis/test_figures.py checks the drawing), so that the whole report is built in a second or two.
"""

import json
import math
import re

import numpy as np
import pandas as pd
import pytest
from PIL import Image, PngImagePlugin

from sprayer_cosim.analysis import report
from sprayer_cosim.analysis.figures import figure_path
from sprayer_cosim.analysis.metrics import position_summary
from sprayer_cosim.analysis.paper_figures import PAPER_FIGURES
from sprayer_cosim.analysis.report import (
    PAPER_SCENARIOS,
    TITLE,
    ReportError,
    build_report,
    counterfactual_demands,
    load_runs,
    path_finding,
    title_for,
)
from sprayer_cosim.analysis.tables import BASELINE_TITLE, COUNTERFACTUALS, TABLE_TITLES, VELOCITY_MODELS

T = np.linspace(0.0, 10.0, 201)


def run(scale: float = 1.0, **columns) -> pd.DataFrame:
    """A run: first-order speeds, decaying pose errors, constant duties, a solve time every other sample."""
    df = pd.DataFrame(
        {
            "time": T,
            "x": np.cos(T),
            "y": np.sin(T),
            "x_ref": np.cos(T) + 0.1,
            "y_ref": np.sin(T),
            "v": 1 - np.exp(-T / 0.5),
            "v_ref": np.full_like(T, 1.0),
            "omega": -(1 - np.exp(-T / 0.25)),
            "omega_ref": np.full_like(T, -1.0),
            "e_v": np.exp(-T / 0.5) * scale,
            "e_omega": -np.exp(-T / 0.25) * scale,
            "e_x": 0.3 * np.exp(-T) * scale,
            "e_y": 0.4 * np.exp(-T) * scale,
            "e_alpha": 0.1 * np.exp(-2 * T) * scale,
            "u_L": np.full_like(T, 0.5),
            "u_R": np.full_like(T, -0.75),
            "i_L": np.zeros_like(T),
            "i_R": np.zeros_like(T),
            "m_h": np.full_like(T, 10.0),
            "F_d": np.zeros_like(T),
            "solve_time": np.where(np.arange(T.size) % 2 == 0, 2e-3, np.nan),
        }
    )
    for k, v in columns.items():
        df[k] = v
    return df


def meta(controller="LTVMPC", **scenario) -> dict:
    return {"controller": controller, "scenario": scenario, "solver_failures": 0, "wall_time_s": 1.5}


def write(directory, name, df, record=None):
    (directory / name).mkdir(parents=True)
    df.to_parquet(directory / name / "timeseries.parquet")
    if record is not None:
        (directory / name / "run.json").write_text(json.dumps(record))


class Drawn:
    """Stands in for render_figures: records the jobs and writes a small PNG with each one's title."""

    def __init__(self):
        self.jobs, self.workers = [], []

    def __call__(self, jobs, workers):
        self.jobs += jobs
        self.workers.append(workers)
        for _, _, path, title, _ in jobs:
            path.parent.mkdir(parents=True, exist_ok=True)
            info = PngImagePlugin.PngInfo()
            info.add_text("Title", title)
            Image.new("RGB", (2, 2)).save(path, pnginfo=info)
        return [job[2] for job in jobs]

    def kinds(self) -> dict[str, tuple]:
        return {title: (kind, path.name) for kind, _, path, title, _ in self.jobs}

    def job(self, title: str) -> tuple:
        """The one job of that title: (kind, args, path, title, description)."""
        (job,) = [j for j in self.jobs if j[3] == title]
        return job

    def args(self, title: str) -> tuple:
        return self.job(title)[1]


def summary_items(md: str) -> list[str]:
    """The report's summary, a line per item."""
    return md.split("## Summary\n\n")[1].split("\n\n")[0].splitlines()


def machine_block(md: str) -> dict:
    """The report's machine and versions, read back from its JSON block."""
    return json.loads(md.split("## Machine and versions\n\n```\n")[1].split("\n```")[0])


@pytest.fixture
def drawn(monkeypatch) -> Drawn:
    d = Drawn()
    monkeypatch.setattr(report, "render_figures", d)
    return d


# ------------------------------------------------------------------------------------------ the small parts


def test_the_runs_are_every_folder_with_a_time_series_in_name_order(tmp_path):
    write(tmp_path, "b.kanayama-pi", run(), meta("kanayama-pi"))
    write(tmp_path, "a", run(2.0))  # no run.json: an empty record
    write(tmp_path, ".b.partial", run())  # a run being written
    (tmp_path / "c").mkdir()  # a folder without results
    (tmp_path / "model_facts.json").write_text("{}")
    runs, metas = load_runs(tmp_path)
    assert list(runs) == ["a", "b.kanayama-pi"] and list(metas) == ["a", "b.kanayama-pi"]
    assert metas == {"a": {}, "b.kanayama-pi": meta("kanayama-pi")}
    assert runs["a"]["e_x"].iloc[0] == pytest.approx(0.6)
    with pytest.raises(ReportError, match=re.escape(f"no results (no <run>/timeseries.parquet) in {tmp_path / 'c'}")):
        load_runs(tmp_path / "c")
    assert issubclass(ReportError, ValueError)


def test_the_title_is_the_reproductions_only_with_every_paper_scenario():
    every = dict.fromkeys(PAPER_SCENARIOS)
    assert (
        title_for(every) == TITLE == "Reproduction of Mekonen, Salau et al. (2024): MPC of a pesticide-spraying robot"
    )
    assert title_for({**every, "mine": None}) == TITLE
    assert title_for(dict.fromkeys(PAPER_SCENARIOS[:-1])) == (
        "Co-simulation report: velocity-step, circle, eight, velocity-disturbed and 1 more"
    )
    assert title_for(dict.fromkeys("abcd")) == "Co-simulation report: a, b, c, d"
    assert title_for(dict.fromkeys("abcdefg")) == "Co-simulation report: a, b, c, d and 3 more"
    assert title_for({"mine": None}) == "Co-simulation report: mine"


def test_the_path_sentence_from_the_last_four_seconds():
    t = np.arange(11.0)  # whole seconds: the tail of the timed run is 6 to 10 s
    timed = pd.DataFrame({"time": t, "e_x": np.where(t >= 6, 3.0, 100.0), "e_y": np.where(t >= 8, 4.0, 0.0)})
    t2 = np.arange(21.0)  # followed as a path over 20 s: its tail is 16 to 20 s
    lateral = np.where(t2 >= 16, -0.02, 9.0)
    lateral[16] = 0.05  # the largest of the tail is its first sample
    followed = pd.DataFrame({"time": t2, "e_lat": lateral, "v": np.where(t2 >= 16, 0.5, 9.0)})
    assert path_finding("eight", timed, followed) == (
        "**eight**: over the last 4 s, followed as a path the robot stays within 0.05 m of the path "
        "(mean 0.026 m) at a mean ground speed of 0.50 m/s; tracked in time it is "
        "4.20 m from its reference point on average (5.00 m at most)."
    )  # (0.05 + 4 x 0.02) / 5 from the path; (2 x 3 + 3 x 5) / 5 from the reference point


def test_the_summary_rows_of_runs_without_records():
    runs = {"a": run(solve_time=math.nan), "b": run()}
    rows = report.summary_table(runs, {})
    assert rows["controller"].tolist() == ["?", "?"]
    for column in ("solver failures", "wall [s]"):
        assert all(isinstance(v, float) and math.isnan(v) for v in rows[column]), column
    assert math.isnan(rows["controller median [ms]"].iloc[0]) and rows["controller median [ms]"].iloc[1] == 2.0
    items = report.run_items(rows, {}, skip={"b"})
    assert len(items) == 1 and items[0].startswith("**a** (?): ")
    assert items[0].endswith("max |v| 1 m/s, within its bound 1.2; n/a solver failures.")  # the paper's bound


def test_the_papers_sentences_each_need_their_own_runs():
    timedomain = pd.DataFrame(
        {
            "signal": ["omega", "v", "v"],
            "metric": ["rise_time", "overshoot_pct", "rise_time"],
            "paper": [9.0, 8.0, 0.25],
            "ours": [9.0, 8.0, 1.234],
            "ratio": [1.0, 1.0, 4.936],
        }  # fmt: skip
    )
    feasible = run(e_x=np.linspace(1.0, 0.009949, T.size), e_y=np.zeros_like(T))
    items = report.paper_items({"timedomain": timedomain}, {"circle-feasible": feasible}, FACTS)
    assert items == [
        "Of the 3 published values compared, 2 lie within a factor of 2 of ours and 0 are 10x or more off; 0 more "
        "are undefined for our runs.",
        "**Does not reproduce: the rise times.** The paper's v rises in 0.25 s, ours in 1.23 s; no controller "
        "bounded by |duty| <= 1 can beat the 0.46 s full-voltage rise of Table 1's motors.",
        "**Reproduces in kind: tracking inside the bounds.** On a circle the bounds allow (circle-feasible), the "
        "same MPC converges from 1 m off to 9.9 mm at the end.",
    ]
    assert report.paper_items({}, {}, {}) == []
    assert len(report.paper_items({"timedomain": timedomain}, {}, {})) == 1  # the rise needs the model's facts


def test_a_directory_of_one_run_without_a_record(tmp_path, drawn):
    write(tmp_path, "circle-feasible", run())  # not one of the paper's scenarios, so reported as a run of its own
    md = build_report(tmp_path, workers=1)["md"].read_text()
    items = summary_items(md)
    assert len(items) == 1 and items[0].startswith("- **circle-feasible** (?): position error ")
    assert items[0].endswith("; n/a solver failures.")
    machine = machine_block(md)
    assert machine == {"machine": None, "versions": None, "wall_time_s": {"circle-feasible": None}}
    assert "| circle-feasible | ? | 1 | 1 | 1 | 0.75 |" in md and "| n/a | 2 | n/a |" in md


def test_each_counterfactual_says_what_it_demands_of_the_robot():
    runs = {
        "paper-unbounded": run(u_L=np.linspace(0, 3.0, T.size), u_R=np.linspace(0, -4.0, T.size)),
        "paper-jm-kgcm2": run(u_L=np.full_like(T, 0.25), u_R=np.full_like(T, 0.5)),
    }
    params = {"U_0": 12.0, "J_m": 0.05, "m_b": 30.0, "m_h0": 8.0}
    metas = {n: {"scenario": {"parameters": {**params, "J_m": 0.05 * (k + 1)}}} for k, n in enumerate(runs)}
    table = pd.DataFrame(
        {
            "signal": ["v", "omega", "v"],
            "metric": ["rise_time", "rise_time", "settling_time"],
            "paper-unbounded": [0.0123, 9.0, 9.0],
            "paper-jm-kgcm2": [0.5, 9.0, 9.0],
        }  # fmt: skip
    )
    first, second = counterfactual_demands(runs, metas, table)
    assert first == (
        "**paper-unbounded**: v rises (10-90 %) in 0.012 s, applying up to 48 V to the motors (U_0 = 12 V), with "
        "J_m = 0.05 kg m^2 and a 38 kg robot."
    )
    assert second == (
        "**paper-jm-kgcm2**: v rises (10-90 %) in 0.500 s, applying up to 6 V to the motors (U_0 = 12 V), with "
        "J_m = 0.1 kg m^2 and a 38 kg robot."
    )
    assert COUNTERFACTUALS == ("paper-unbounded", "paper-jm-kgcm2")  # the order of the sentences
    unknown = counterfactual_demands(runs, {}, table)  # a run without its record: nan, not an error
    assert "up to nan V to the motors (U_0 = nan V), with J_m = nan kg m^2 and a nan kg robot." in unknown[0]


# ------------------------------------------------------------------------------------------ a user's own runs


def test_a_directory_of_own_runs_is_reported_for_those_runs(tmp_path, drawn):
    record = meta(description="my field", mpc={"v_max": 0.8, "omega_max": 0.7, "u_max": 0.9})
    edge = 0.8 + 1e-3  # the largest |v| still within 0.8 (the record's bound is rounded to 1e-3)
    write(tmp_path, "field", run(v=np.linspace(0.0, -edge, T.size)), record)
    # the baseline's record says velocity: the comparison's mode is the MPC run's
    write(tmp_path, "field.kanayama-pi", run(2.0, v=np.full_like(T, 1.3)), meta("kanayama-pi", mode="velocity"))
    odd = run(solve_time=math.nan, v_ref=np.full_like(T, 2.5))
    write(tmp_path, "zz", odd, {"scenario": {"mpc": {"v_max": 1.25}}})  # no controller, failures or wall time
    paths = build_report(tmp_path, workers=3)
    assert set(paths) == {"md", "html", "tables"} and paths["tables"] == tmp_path / "tables"
    assert paths["md"] == tmp_path / "report.md" and paths["html"] == tmp_path / "report.html"
    assert drawn.workers == [3]
    md = paths["md"].read_text()
    assert md.startswith("# Co-simulation report: field, field.kanayama-pi, zz\n")
    headings = re.findall(r"^(#+) (.+)$", md, flags=re.M)
    assert headings[1:] == [
        ("##", "Summary"), ("##", "Runs"), ("##", "Settings of each run"), ("##", BASELINE_TITLE),
        ("##", "Assumptions"), ("##", "Figures of every run"), ("###", "field"), ("###", "field.kanayama-pi"),
        ("###", "zz"), ("##", "Machine and versions")]  # fmt: skip
    assert "Where and why" not in md and "The paper's figures" not in md and "Does not reproduce" not in md
    assert sorted(p.name for p in (tmp_path / "tables").iterdir()) == [
        "baseline.csv", "baseline.md", "settings.csv", "settings.md", "summary.csv", "summary.md"]  # fmt: skip
    assert drawn.kinds() == {
        "field": ("run", "field.png"),
        "field.kanayama-pi": ("run", "field.kanayama-pi.png"),
        "zz": ("run", "zz.png"),
        "field.mpc-vs-kanayama-pi": ("controllers", "field.mpc-vs-kanayama-pi.png"),
    }
    df, name, desc, v_max, omega_max, u_max = drawn.args("field")
    assert (name, desc, v_max, omega_max, u_max) == ("field", "my field", 0.8, 0.7, 0.9) and df.equals(
        pd.read_parquet(tmp_path / "field" / "timeseries.parquet"))  # fmt: skip
    assert drawn.args("zz")[1:] == ("zz", "", 1.25, 1.2, 1.0)  # the paper's bounds where the run set none
    assert drawn.args("field.kanayama-pi")[1:] == ("field.kanayama-pi", "", 1.2, 1.2, 1.0)
    both, scenario, mode = drawn.args("field.mpc-vs-kanayama-pi")
    assert list(both) == ["MPC", "kanayama-pi"] and (scenario, mode) == ("field", "tracking")
    assert both["kanayama-pi"]["e_x"].iloc[0] == pytest.approx(0.6)
    job = drawn.job("field.mpc-vs-kanayama-pi")
    assert job[2] == figure_path(tmp_path / "figures", "field.mpc-vs-kanayama-pi")
    assert job[4] == "field: MPC against kanayama-pi"
    job = drawn.job("field")
    assert job[2] == tmp_path / "figures" / "field.png" and job[4] == "my field"

    summary = summary_items(md)
    pos = position_summary(T, run()["e_x"], run()["e_y"])
    pos2 = position_summary(T, run(2.0)["e_x"], run(2.0)["e_y"])
    assert summary[0].startswith("- **Against the classical baseline**, the MPC is better on every compared signal")
    assert summary[0].endswith("in 1 of 1 scenarios (see its section for each signal).")
    assert summary[1:] == [
        f"- **field** (LTVMPC): position error {pos['tail_mean']:.3g} m on average over the tail of the run, "
        f"{pos['end']:.3g} m at the end; max |v| 0.801 m/s, within its bound 0.8; 0 solver failures.",
        f"- **field.kanayama-pi** (kanayama-pi): position error {pos2['tail_mean']:.3g} m on average over the tail "
        f"of the run, {pos2['end']:.3g} m at the end; max |v| 1.3 m/s, beyond its bound 1.2; 0 solver failures.",
        f"- **zz** (?): position error {pos['tail_mean']:.3g} m on average over the tail of the run, "
        f"{pos['end']:.3g} m at the end; max |v| 1 m/s, within its bound 1.25; n/a solver failures.",
    ]
    rows = pd.read_csv(tmp_path / "tables" / "summary.csv")
    assert list(rows.columns) == [
        "run", "controller", "max v_ref [m/s]", "max |v| [m/s]", "max |omega| [rad/s]", "max |duty|",
        "position error, mean of the tail [m]", "position error at end [m]", "solver failures",
        "controller median [ms]", "wall [s]"]  # fmt: skip
    assert rows["run"].tolist() == ["field", "field.kanayama-pi", "zz"]
    assert rows["controller"].tolist() == ["LTVMPC", "kanayama-pi", "?"]
    assert rows["max v_ref [m/s]"].tolist() == [1.0, 1.0, 2.5]
    assert rows["max |v| [m/s]"].tolist() == pytest.approx([0.801, 1.3, 1 - math.exp(-20)], rel=1e-12)
    assert rows["max |omega| [rad/s]"].tolist() == pytest.approx([1 - math.exp(-40)] * 3, rel=1e-12)
    assert rows["max |duty|"].tolist() == [0.75, 0.75, 0.75]
    assert rows["position error, mean of the tail [m]"].tolist() == pytest.approx(
        [pos["tail_mean"], pos2["tail_mean"], pos["tail_mean"]], rel=1e-9)  # fmt: skip
    assert rows["position error at end [m]"].tolist() == pytest.approx([pos["end"], pos2["end"], pos["end"]], rel=1e-9)
    assert rows["solver failures"].tolist()[:2] == [0, 0] and math.isnan(rows["solver failures"].iloc[2])
    assert rows["controller median [ms]"].tolist()[:2] == pytest.approx([2.0, 2.0], rel=1e-12)
    assert math.isnan(rows["controller median [ms]"].iloc[2])  # no step recorded
    assert rows["wall [s]"].tolist()[:2] == [1.5, 1.5] and math.isnan(rows["wall [s]"].iloc[2])
    machine = machine_block(md)
    assert machine == {"machine": None, "versions": None, "wall_time_s": {"field": 1.5, "field.kanayama-pi": 1.5,
                                                                          "zz": None}}  # fmt: skip
    html = paths["html"].read_text()
    assert html.count("data:image/png;base64,") == 4 and "<title>Co-simulation report: field" in html


def test_the_machine_comes_from_the_first_run_that_has_a_record(tmp_path, drawn):
    write(tmp_path, "a", run())  # no record
    write(tmp_path, "b", run(), {**meta(), "machine": {"cpu": "x"}, "versions": {"numpy": "2"}})
    write(tmp_path, "c", run(), {**meta(), "machine": {"cpu": "y"}})
    md = build_report(tmp_path, workers=1)["md"].read_text()
    machine = machine_block(md)
    assert machine == {"machine": {"cpu": "x"}, "versions": {"numpy": "2"},
                       "wall_time_s": {"a": None, "b": 1.5, "c": 1.5}}  # fmt: skip
    assert "\n- **a** (?): " in md and "Against the classical baseline" not in md


def test_the_figures_render_on_up_to_two_processes_by_default(tmp_path, drawn, monkeypatch):
    write(tmp_path, "a", run(), meta())
    monkeypatch.setattr(report.os, "cpu_count", lambda: 8)
    build_report(tmp_path)
    monkeypatch.setattr(report.os, "cpu_count", lambda: 1)
    build_report(tmp_path)
    monkeypatch.setattr(report.os, "cpu_count", lambda: None)  # unknown: one
    build_report(tmp_path)
    assert drawn.workers == [2, 1, 1]


def test_a_batch_directory_gets_the_batch_report(tmp_path, monkeypatch):
    (tmp_path / "runs.parquet").write_bytes(b"")
    write(tmp_path, "a", run(), meta())
    monkeypatch.setattr(report, "build_batch_report", lambda d: {"batch": d})
    assert build_report(str(tmp_path)) == {"batch": tmp_path}


def test_a_folder_with_only_a_batchs_design_or_rows_gets_the_batch_report(tmp_path, monkeypatch):
    monkeypatch.setattr(report, "build_batch_report", lambda d: {"batch": d})
    for marker in ("sweep.json", "rows"):  # an interrupted or running batch has no runs.parquet yet
        folder = tmp_path / marker.replace(".", "_")
        folder.mkdir()
        (folder / marker).mkdir() if marker == "rows" else (folder / marker).write_text("{}")
        assert build_report(folder) == {"batch": folder}


def test_a_variant_runs_figure_says_what_the_variant_changes(tmp_path, drawn):
    described = "the paper's circle (Table 3, Figs. 10-11)"
    for name in ("circle", "circle.path", "circle.kanayama-pi", "circle.mine"):
        write(tmp_path, name, run(), meta(name="circle", description=described))
    write(tmp_path, "other", run(), meta(name="circle", description=described))  # renamed, not a variant
    build_report(tmp_path)
    desc = {title: job[4] for title, job in ((j[3], j) for j in drawn.jobs) if job[0] == "run"}
    assert desc == {
        "circle": described,
        "circle.path": "the circle scenario, followed as a path (its progress governed) instead of in time",
        "circle.kanayama-pi": "the circle scenario, with the classical baseline (Kanayama + PI) instead of the MPC",
        "circle.mine": "the circle scenario, its variant 'mine'",
        "other": described,
    }
    assert drawn.args("circle.path")[2] == desc["circle.path"]  # the figure's own title


def test_a_directory_without_runs_is_refused(tmp_path, drawn):
    with pytest.raises(ReportError, match="no results"):
        build_report(tmp_path)
    assert drawn.jobs == [] and list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------------ the paper's directory

FACTS = {
    "full_voltage_rise_time_s": 0.456,
    "full_voltage_time_to_1mps_s": 1.234,
    "mechanical_poles": [-1.5, -2.5],
    "circle_v_demand": 2.0,
    "circle_omega_demand": 2.0,
    "eight_v_peak": 1.79,
    "bound": 1.2,
    "top_speed_mps": 1.5,
}


@pytest.fixture
def paper_dir(tmp_path):
    """Every run `cosim reproduce` writes (made up), the model's facts, and a run of the user's own."""
    velocity = meta(mode="velocity", description="the velocity step")
    tracking = meta(mode="tracking")
    for k, name in enumerate(PAPER_SCENARIOS):
        rec = velocity if name.startswith("velocity") else tracking
        write(tmp_path, name, run(1.0 + 0.1 * k, v_ref=np.full_like(T, 2.0 + k)), rec)
        write(tmp_path, f"{name}.kanayama-pi", run(3.0 + k), {**rec, "controller": "kanayama-pi"})
    for k, name in enumerate(VELOCITY_MODELS):  # circle-feasible and its two lag-free models
        write(tmp_path, name, run(1e-3 * (3 - k)), tracking)
    params = {"U_0": 24.0, "J_m": 0.01, "m_b": 40.0, "m_h0": 10.0}
    for name in COUNTERFACTUALS:
        write(tmp_path, name, run(), {**velocity, "scenario": {"parameters": params, "mode": "velocity"}})
    write(tmp_path, "circle-disturbed.estimated", run(1.1), tracking)
    for name in ("circle", "eight"):
        followed = run(0.5, time=2 * T, e_lat=np.full_like(T, 0.01), v=np.full_like(T, 0.5))
        write(tmp_path, f"{name}.path", followed, tracking)
    write(tmp_path, "mine", run(), meta(description="own"))
    (tmp_path / "model_facts.json").write_text(json.dumps(FACTS))
    return tmp_path


@pytest.mark.slow
def test_the_reproductions_report_has_every_section_in_order(paper_dir, drawn):
    md = build_report(paper_dir, workers=1)["md"].read_text()
    assert md.startswith(f"# {TITLE}\n")
    headings = [h for level, h in re.findall(r"^(#+) (.+)$", md, flags=re.M) if level == "##"]
    from sprayer_cosim.analysis.tables import COUNTERFACTUAL_TITLE, ESTIMATION_TITLE, LAG_TITLE

    assert headings == [
        "Summary", "Runs", "Settings of each run", "Which run is which: our reading of the paper",
        "Where and why our figures differ from the paper's",
        "The paper's numbers against each other", *TABLE_TITLES.values(), "The paper's figures, one for one",
        COUNTERFACTUAL_TITLE, BASELINE_TITLE, ESTIMATION_TITLE, report.PATH_TITLE, LAG_TITLE, "Assumptions",
        "Figures of every run", "Machine and versions"]  # fmt: skip
    runs = sorted(p.name for p in paper_dir.iterdir() if (p / "timeseries.parquet").exists())
    assert [h for level, h in re.findall(r"^(#+) (.+)$", md, flags=re.M) if level == "###"] == runs
    tables = sorted(p.name for p in (paper_dir / "tables").iterdir() if p.suffix == ".csv")
    assert tables == sorted(
        f"{k}.csv" for k in ("table2", "table3", "disturbance", "velocity_disturbance", "timedomain", "summary",
                             "settings", "baseline", "estimation", "velocity_lag", "counterfactuals"))  # fmt: skip
    t2 = pd.read_csv(paper_dir / "tables" / "table2.csv")
    assert list(t2.columns) == ["table", "scenario", "signal", "metric", "unit", "paper", "ours", "difference", "ratio",
                                "why n/a", "source"]  # fmt: skip
    assert "| signal | metric | unit | paper | ours | difference | ratio | why n/a |\n" in md  # eight columns
    from sprayer_cosim.analysis.paper_figures import readings

    section = md.split("## Which run is which: our reading of the paper\n", 1)[1].split("\n## ", 1)[0]
    assert all(f"- {line}" in section for line in readings()) and section.count("**assumed**") >= 3
    assert report.NA_NOTE in md and report.PATH_NOTE in md


@pytest.mark.slow
def test_each_section_of_the_reproduction_carries_its_text_and_each_table_file_its_title(paper_dir, drawn):
    from sprayer_cosim.analysis import tables as t
    from sprayer_cosim.analysis.consistency import paper_inconsistencies
    from sprayer_cosim.analysis.findings import controller_findings
    from sprayer_cosim.analysis.gaps import gaps
    from sprayer_cosim.analysis.settings import weights_note

    md = build_report(paper_dir, workers=1)["md"].read_text()
    runs, metas = load_runs(paper_dir)
    section = {h: body for h, body in re.findall(r"^## (.+?)\n\n(.*?)(?=^## |\Z)", md, flags=re.M | re.S)}
    assert section["Runs"].startswith(
        "Plant: SprayerRobot.fmu (FMI co-simulation, our C source), driven by the master through FMPy. Every figure "
        "below was computed from the saved time series in this directory; the tail is the last 4 s of a run (half "
        "a shorter run).\n\n| run | controller |"
    )
    assert section["Settings of each run"].startswith(weights_note(metas) + "\n\n| run |")
    where = section["Where and why our figures differ from the paper's"]
    assert where == "".join(f"- {g}\n" for g in gaps(FACTS, runs)) + "\n" + report.NA_NOTE + "\n\n"
    against = section["The paper's numbers against each other"]
    intro = (
        "Some of the paper's figures cannot all hold, by its own numbers (each with the arithmetic). The tables "
        "below keep every value as printed."
    )
    assert against == intro + "\n\n" + "".join(f"- {c}\n" for c in paper_inconsistencies(t.paper_values())) + "\n"
    cf = section[t.COUNTERFACTUAL_TITLE]
    assert cf.startswith(t.COUNTERFACTUAL_NOTE + "\n\n| signal | metric | paper | ours | paper-unbounded |")
    assert cf.endswith("".join(f"- {d}\n" for d in counterfactual_demands(
        runs, metas, pd.read_csv(paper_dir / "tables" / "counterfactuals.csv"))) + "\n")  # fmt: skip
    base = section[BASELINE_TITLE]
    verdicts = controller_findings(pd.read_csv(paper_dir / "tables" / "baseline.csv"))
    assert base.startswith(t.BASELINE_NOTE + "\n\n" + "".join(f"- {v}\n" for v in verdicts) + "\n| scenario |")
    assert section[t.ESTIMATION_TITLE].startswith(t.ESTIMATION_NOTE + "\n\nOver these rows")
    assert section[t.LAG_TITLE].startswith(t.LAG_NOTE + "\n\nWithout the lag")
    assert section[report.PATH_TITLE].startswith(report.PATH_NOTE + "\n\n**circle**: over the last 4 s")
    assert section["Assumptions"].startswith("| ")
    assert section["Figures of every run"].startswith("### ")
    machine = {"machine": None, "versions": None, "wall_time_s": {n: m.get("wall_time_s") for n, m in metas.items()}}
    assert section["Machine and versions"] == "```\n" + json.dumps(machine, indent=2) + "\n```\n\n"
    titles = {"summary": "Runs", "settings": "Settings of each run", "baseline": BASELINE_TITLE,
              "estimation": t.ESTIMATION_TITLE, "velocity_lag": t.LAG_TITLE,
              "counterfactuals": t.COUNTERFACTUAL_TITLE, **TABLE_TITLES}  # fmt: skip
    for key, title in titles.items():
        text = (paper_dir / "tables" / f"{key}.md").read_text()
        assert text.startswith(f"## {title}\n\n| "), key
        if key in TABLE_TITLES:  # the paper's tables show the six columns a reader compares
            assert text.split("\n")[2] == "| signal | metric | unit | paper | ours | difference | ratio | why n/a |", (
                key
            )
    assert all(job[2].parent == paper_dir / "figures" for job in drawn.jobs)
    job = drawn.job("velocity-step")
    assert job[4] == "the velocity step" and job[1][2] == "the velocity step"


def test_the_papers_contradictions_section_is_there_only_when_it_has_some(paper_dir, drawn, monkeypatch):
    from sprayer_cosim.analysis import consistency

    monkeypatch.setattr(consistency, "paper_inconsistencies", lambda pv: [])
    md = build_report(paper_dir, workers=1)["md"].read_text()
    assert "## The paper's numbers against each other" not in md and "## Where and why" in md


def test_a_directory_with_one_of_the_papers_scenarios_gets_what_that_run_supports(tmp_path, drawn):
    write(tmp_path, "eight", run(v_ref=np.full_like(T, 1.75)), meta())
    write(tmp_path, "eight.kanayama-pi", run(2.0), meta("kanayama-pi"))
    md = build_report(tmp_path, workers=1)["md"].read_text()
    items = summary_items(md)
    end = position_summary(T, run()["e_x"], run()["e_y"])["end"]
    assert items[0] == (
        f"- **Does not reproduce: the eight.** They demand up to 1.75 m/s against the paper's own bound of 1.2; "
        f"holding the bound, our robot falls behind the reference point: at the end it is {end:.2f} m (eight) away."
    )
    assert items[1].startswith("- **Against the classical baseline**") and len(items) == 2  # both runs derived
    assert md.startswith("# Co-simulation report: eight, eight.kanayama-pi\n")
    headings = re.findall(r"^## (.+)$", md, flags=re.M)
    assert "Where and why our figures differ from the paper's" in headings
    assert not set(TABLE_TITLES.values()) & set(headings)  # no table has its runs
    assert "The paper's figures, one for one" in headings  # Fig. 12 is drawn from the eight alone
    assert [t for t, (k, _) in drawn.kinds().items() if k == "paper"] == ["paper-fig12"]
    assert "Of the " not in md and "rise times" not in md.split("## Runs")[0]


@pytest.mark.slow
def test_the_reproductions_figures_are_every_run_the_papers_the_comparisons_and_the_paths(paper_dir, drawn):
    build_report(paper_dir, workers=1)
    kinds = drawn.kinds()
    runs = [p.name for p in sorted(paper_dir.iterdir()) if (p / "timeseries.parquet").exists()]
    assert {t for t, (k, _) in kinds.items() if k == "run"} == set(runs)
    assert all(kinds[t][1] == f"{t}.png" for t in kinds)
    papers = {t: drawn.args(t) for t, (k, _) in kinds.items() if k == "paper"}
    assert list(papers) == [f"paper-fig{n}" for n in PAPER_FIGURES]
    for number, (caption, names) in PAPER_FIGURES.items():
        n, shown, cap = papers[f"paper-fig{number}"]
        assert (n, list(shown), cap) == (number, list(names), caption)
    job = drawn.job("paper-fig14")
    assert job[4] == PAPER_FIGURES[14][0]
    controllers = [t for t, (k, _) in kinds.items() if k == "controllers"]
    assert controllers == [f"{s}.mpc-vs-kanayama-pi" for s in sorted(PAPER_SCENARIOS)]
    _, scenario, mode = drawn.args("velocity-step.mpc-vs-kanayama-pi")
    assert (scenario, mode) == ("velocity-step", "velocity")
    assert drawn.args("circle.mpc-vs-kanayama-pi")[2] == "tracking"
    paths = [t for t, (k, _) in kinds.items() if k == "path"]
    assert paths == ["circle.time-vs-path", "eight.time-vs-path"]
    timed, followed, scenario = drawn.args("eight.time-vs-path")
    assert scenario == "eight" and timed["time"].iloc[-1] == 10.0 and followed["time"].iloc[-1] == 20.0
    job = drawn.job("eight.time-vs-path")
    assert job[4] == "eight.time-vs-path"
    md = (paper_dir / "report.md").read_text()
    from sprayer_cosim.analysis.paper_figures import differs
    from sprayer_cosim.analysis.tables import paper_values

    runs, _ = load_runs(paper_dir)
    for number, (caption, _) in PAPER_FIGURES.items():
        note = differs(number, runs, paper_values())
        assert (
            f"![paper-fig{number}](figures/paper-fig{number}.png)\n\n*Paper's Fig. {number}: {caption}. {note}*" in md
        )
    assert (
        "![circle.mpc-vs-kanayama-pi](figures/circle.mpc-vs-kanayama-pi.png)\n\n*circle: the MPC and the baseline*"
        in md
    )
    assert "![eight.time-vs-path](figures/eight.time-vs-path.png)\n\n*eight: in time and as a path*" in md
    assert "### mine\n\n![mine](figures/mine.png)\n" in md


@pytest.mark.slow
def test_the_reproductions_summary_sentences(paper_dir, drawn):
    md = build_report(paper_dir, workers=1)["md"].read_text()
    items = summary_items(md)
    from sprayer_cosim.analysis.findings import factor_counts
    from sprayer_cosim.analysis.tables import comparison

    runs, _ = load_runs(paper_dir)
    tables = [comparison(runs, k) for k, needs in report.TABLE_SCENARIOS.items()]
    c = factor_counts(pd.concat(tables, ignore_index=True))
    assert c["compared"] > 0 and c["within_2x"] + c["off_10x"] <= c["compared"]
    assert items[0] == (
        f"- Of the {c['compared']} published values compared, {c['within_2x']} lie within a factor of 2 of ours "
        f"and {c['off_10x']} are 10x or more off; {c['undefined']} more are undefined for our runs."
    )
    td = pd.read_csv(paper_dir / "tables" / "timedomain.csv")
    rise = td[(td.signal == "v") & (td.metric == "rise_time")].iloc[0]
    assert items[1] == (
        f"- **Does not reproduce: the rise times.** The paper's v rises in {rise.paper:g} s, ours in "
        f"{rise.ours:.2f} s; no controller bounded by |duty| <= 1 can beat the 0.46 s full-voltage rise of "
        f"Table 1's motors."
    )
    ends = [position_summary(T, runs[n]["e_x"], runs[n]["e_y"])["end"] for n in ("circle", "eight")]
    assert items[2] == (
        f"- **Does not reproduce: the circle and the eight.** They demand up to 4.00 m/s against the paper's own "
        f"bound of 1.2; holding the bound, our robot falls behind the reference point: at the end it is "
        f"{ends[0]:.2f} m (circle), {ends[1]:.2f} m (eight) away."
    )
    feasible = position_summary(T, runs["circle-feasible"]["e_x"], runs["circle-feasible"]["e_y"])["end"]
    assert items[3] == (
        f"- **Reproduces in kind: tracking inside the bounds.** On a circle the bounds allow (circle-feasible), "
        f"the same MPC converges from 1 m off to {1e3 * feasible:.2g} mm at the end."
    )
    assert items[4] == (
        "- **Against the classical baseline**, the MPC is better on every compared signal in 6 of 6 scenarios "
        "(see its section for each signal)."
    )
    # the derived runs (a paper scenario's baseline, estimate, path, velocity models) have no sentence of their
    # own; the counterfactuals and the user's own run do
    assert [re.match(r"- \*\*([^*]+)\*\*", i).group(1) for i in items[5:]] == sorted([*COUNTERFACTUALS, "mine"])


@pytest.mark.slow
def test_the_reproductions_findings_beyond_the_paper(paper_dir, drawn):
    md = build_report(paper_dir, workers=1)["md"].read_text()
    est = pd.read_csv(paper_dir / "tables" / "estimation.csv")["ratio"].dropna()
    assert (
        f"Over these rows the estimated, offset-free MPC's figures are {est.min():.3f} to {est.max():.3f} times the "
        f"full-state MPC's: on this circle" in md
    )
    assert est.min() != est.max()
    lag = pd.read_csv(paper_dir / "tables" / "velocity_lag.csv")
    best = lag.iloc[lag["IAE position [m s]"].idxmin()]
    assert best["velocity model"] == "trapezoid"  # the smallest errors were written there
    assert (
        f"Without the lag the position IAE is {100 * -best['against eq. 21']:.1f} % lower (trapezoid: "
        f"{best['IAE position [m s]']:.3f} m s, eq. 21: {lag['IAE position [m s]'].iloc[0]:.3f} m s)." in md
    )
    assert "is 66.7 % lower" in md  # 1e-3 against 3e-3 of the same errors
    assert "- **paper-unbounded**: v rises (10-90 %) in" in md and "applying up to 18 V" in md  # 0.75 of 24 V
    assert "with J_m = 0.01 kg m^2 and a 50 kg robot." in md
    path = [line for line in md.splitlines() if line.startswith("**circle**: over the last 4 s")]
    assert path == [path_finding("circle", *(pd.read_parquet(paper_dir / n / "timeseries.parquet")
                                              for n in ("circle", "circle.path")))]  # fmt: skip
    assert "**eight**: over the last 4 s, followed as a path the robot stays within 0.01 m" in md


def test_a_path_run_without_its_lateral_error_and_a_lone_estimate_add_nothing(paper_dir, drawn):
    df = pd.read_parquet(paper_dir / "eight.path" / "timeseries.parquet").drop(columns="e_lat")
    df.to_parquet(paper_dir / "eight.path" / "timeseries.parquet")
    for name in ("circle.path", "circle-disturbed.estimated", "circle-feasible.current", COUNTERFACTUALS[0]):
        (paper_dir / name / "timeseries.parquet").unlink()
    (paper_dir / "model_facts.json").unlink()
    md = build_report(paper_dir, workers=1)["md"].read_text()
    assert report.PATH_TITLE not in md and "time-vs-path" not in md
    assert "estimated, offset-free" not in md and "velocity_lag" not in str(list((paper_dir / "tables").iterdir()))
    assert "counterfactual" not in " ".join(p.name for p in (paper_dir / "tables").iterdir())
    assert "Does not reproduce: the rise times" not in md  # it needs the model's facts
    assert "Does not reproduce: the circle and the eight." in md
