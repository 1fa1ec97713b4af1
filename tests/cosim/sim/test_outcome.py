"""A mission's outcome (cosim/sim/outcome.py): a run that ends without an error but did not do its job exits 1 with
one line, its report says so first, and a batch's table carries it."""

import json

import pytest

from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.outcome import failure_line, mission

ONE_ROW = ["--set", "field.rows=1"]


def _field(**over):
    base = {"rows": 4, "rows_completed": 4, "tank_dry": False, "clipped_steps": 0}
    return {"field": {**base, **over}}


def test_each_failure_is_named_and_the_clipped_share_is_a_setting():
    sc = load_scenario("field")
    meta = {"safe_stop_time_s": None, "lost": None}
    assert mission(sc, _field(), meta, 1000) == {"ok": True, "failed": []}
    assert mission(sc, _field(clipped_steps=50), meta, 1000)["ok"]  # 5 %: at the bound, not over it
    over = mission(sc, _field(clipped_steps=51), meta, 1000)
    assert over["failed"] == [
        "the nozzle's flow was clipped to its range for 5 % of the run (spray.clipped_share = 5 %)"
    ]
    assert mission(load_scenario("field", {"spray.clipped_share": 0.1}), _field(clipped_steps=51), meta, 1000)["ok"]
    both = mission(sc, _field(rows_completed=1, tank_dry=True), {"safe_stop_time_s": 2.5, "lost": None}, 1000)
    assert both["failed"] == [
        "a safe stop at t = 2.5 s after 5 failed solves in a row",
        "1 of 4 rows completed",
        "the tank ran dry",
    ]
    assert failure_line("f", both) == "f: mission failed: " + "; ".join(both["failed"])
    with pytest.raises(Exception, match=r"spray.clipped_share must be in \[0, 1\]"):
        load_scenario("field", {"spray.clipped_share": 1.5})


@pytest.mark.parametrize(
    "settings, words",
    [
        (["--set", "duration=5"], "0 of 1 rows completed"),
        (["--set", "parameters.m_h0=0.02"], "the tank ran dry"),
        (["--set", "spray.rate=5000"], "the nozzle's flow was clipped to its range for"),
    ],
    ids=["rows-undone", "tank-dry", "flow-clipped"],
)
def test_a_failed_mission_exits_1_in_one_line_and_its_report_says_so_first(settings, words, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "field", *ONE_ROW, *settings, "--out", str(out)]) == 1
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cosim run: field: mission failed: ") and words in err[0], err
    assert captured.out.startswith("field: ") and " rows " in captured.out  # the field's figures lead
    run = json.loads((out / "field" / "run.json").read_text())
    assert run["mission"]["ok"] is False and any(words in f for f in run["mission"]["failed"])
    assert main(["report", str(out)]) == 0
    summary = (out / "report.md").read_text().split("## Summary", 1)[1].strip().splitlines()
    assert summary[0].startswith("- **field: mission failed**") and words in summary[0], summary[:2]


def test_a_mission_done_exits_0_and_a_batch_counts_the_missions_failed(tmp_path, capsys):
    assert main(["run", "field", *ONE_ROW, "--out", str(tmp_path / "one")]) == 0
    assert capsys.readouterr().err == ""
    assert main(["report", str(tmp_path / "one")]) == 0
    summary = (tmp_path / "one" / "report.md").read_text().split("## Summary", 1)[1].strip().splitlines()
    assert summary[0].startswith("- **field** (a field): 1 of 1 rows in ") and "position error" not in summary[0]
    assert " L/ha against 200, an area CV of " in summary[0] and " Wh from the supply." in summary[0]
    sweep = tmp_path / "tank.toml"
    sweep.write_text('base = "field"\n[set]\n"field.rows" = 1\n[grid]\n"parameters.m_h0" = [2.0, 0.02]\n')
    assert main(["batch", str(sweep), "--out", str(tmp_path / "b"), "--no-timeseries"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert "run 1: mission failed" in err[-2], err  # the progress line
    assert err[-1] == "  1 run(s) failed their mission (runs 1); run 1: 0 of 1 rows completed; the tank ran dry"
    import pandas as pd

    table = pd.read_parquet(tmp_path / "b" / "runs.parquet")
    assert list(table["status"]) == ["ok", "ok"]
    assert list(table["mission"]) == ["ok", "0 of 1 rows completed; the tank ran dry"]


def test_a_field_batchs_report_leads_with_the_field_and_names_the_missions_failed(tmp_path, capsys):
    sweep = tmp_path / "tank.toml"
    sweep.write_text('base = "field"\n[set]\n"field.rows" = 1\n[grid]\n"parameters.m_h0" = [2.0, 0.02]\n')
    assert main(["batch", str(sweep), "--out", str(tmp_path / "b"), "--no-timeseries"]) == 1
    assert main(["report", str(tmp_path / "b")]) == 0
    md = (tmp_path / "b" / "report.md").read_text()
    assert "**1 failed their mission**" in md and "## Runs that failed their mission" in md
    stats = md.split("## Metrics over all finished runs", 1)[1].split("\n## ", 1)[0]
    rows = [line.split("|")[1].strip() for line in stats.splitlines() if line.startswith("| ")][2:]
    assert rows[:3] == ["rows_completed.field", "dose_cv.field", "dose_mean_ratio.field"], rows
    assert "| dose_cv.field | % |" in stats and "energy_Wh.field" in stats
    import pandas as pd

    cv = pd.read_parquet(tmp_path / "b" / "runs.parquet")["dose_cv.field"]
    p50 = float(
        next(line for line in stats.splitlines() if "| dose_cv.field |" in line).split("|")[8]
    )  # the p50 column
    assert p50 == pytest.approx(100 * cv.median(), rel=1e-3)  # the table's fraction, shown in %


def test_many_failed_missions_are_one_line_of_the_summary():
    from sprayer_cosim.analysis.sections import mission_items

    def meta(*failed):
        return {"mission": {"ok": not failed, "failed": list(failed)}}

    two = mission_items({"a": meta("x", "y"), "b": meta(), "c": meta("z")})
    assert two == ["**a: mission failed**: x; y.", "**c: mission failed**: z."]
    three = mission_items({"a": meta("x", "y"), "c": meta("z"), "d": meta("w"), "e": {}})
    assert three == ["**3 runs failed their mission**: a (x); c (z); d (w)."]
