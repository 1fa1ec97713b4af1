"""cosim/batch/store.py: a batch's output folder: another sweep's refused, a stale base never resumed, leftovers
removed, one command at a time."""

import subprocess
import sys

import numpy as np
import pandas as pd
from sweeps import SMALL, _sweep

from sprayer_cosim.cosim.batch.run import run_batch
from sprayer_cosim.cosim.batch.sweep import (
    load_sweep,
)
from sprayer_cosim.cosim.cli import main


def test_an_output_directory_of_another_sweep_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(_sweep(tmp_path)), "--out", str(out), "--no-timeseries"]) == 0
    other = _sweep(tmp_path, SMALL.replace("[0.0, 10.0]", "[0.0, 5.0]"), "other.toml")
    assert main(["batch", str(other), "--out", str(out)]) == 2
    assert "holds the results of another sweep (its design changed)" in capsys.readouterr().err


def test_a_changed_base_scenario_file_is_never_resumed_onto_stale_rows(tmp_path, capsys):
    base = tmp_path / "mine.toml"
    base.write_text('base = "circle-feasible"\nname = "mine"\nduration = 1.0\n[parameters]\nm_b = 30.0\n')
    sweep = _sweep(tmp_path, 'name = "s"\nbase = "mine.toml"\n[grid]\n"mpc.P" = [6, 10]\n')
    out = tmp_path / "out"
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 0
    before = pd.read_parquet(out / "runs.parquet")
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 0  # unchanged: resumes
    assert "2 resumed" in capsys.readouterr().out
    base.write_text(base.read_text().replace("m_b = 30.0", "m_b = 45.0"))  # the same path, another content
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 2
    err = capsys.readouterr().err
    assert "holds the results of another sweep (its base scenario's content changed)" in err
    assert len(err.strip().splitlines()) == 1
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), before)  # nothing touched
    assert main(["batch", str(sweep), "--out", str(tmp_path / "fresh"), "--no-timeseries"]) == 0
    fresh = pd.read_parquet(tmp_path / "fresh" / "runs.parquet")
    assert not np.allclose(fresh["IAE.e_x"], before["IAE.e_x"])  # the edit does change the results


def test_leftovers_of_a_killed_batch_are_removed_on_resume(tmp_path):
    sweep, out = load_sweep(_sweep(tmp_path)), tmp_path / "out"
    run_batch(sweep, out, progress=False)
    (out / "runs" / ".3.x1y2.partial").mkdir()
    (out / "runs" / ".3.x1y2.partial" / "timeseries.csv").write_text("half")
    (out / "rows" / ".1.json.abc").write_text("{")
    res = run_batch(sweep, out, progress=False)
    assert res.skipped == 4 and not list((out / "runs").glob(".*")) and not list((out / "rows").glob(".*"))


def test_a_second_command_into_the_same_folder_is_refused(tmp_path, capsys):
    sweep, out = _sweep(tmp_path), tmp_path / "out"
    out.mkdir()
    holder = (
        "import sys, time\nfrom pathlib import Path\nfrom sprayer_cosim.cosim.batch.store import locked as _locked\n"
        "with _locked(Path(sys.argv[1])):\n    print('locked', flush=True)\n    time.sleep(30)\n"
    )
    other = subprocess.Popen([sys.executable, "-c", holder, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline().strip() == "locked"
        assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 2
        assert f"is in use by another cosim batch (pid {other.pid})" in capsys.readouterr().err
    finally:
        other.kill()
        other.wait()
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 0  # the lock died with its holder


def test_a_changed_set_table_is_named_as_itself_not_as_the_base(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(_sweep(tmp_path)), "--out", str(out), "--no-timeseries"]) == 0
    text = _sweep(tmp_path).read_text()
    assert "[set]" in text
    other = _sweep(tmp_path, text.replace("[set]\n", '[set]\n"mpc.du_weight" = [0.1, 0.1]\n'), "other.toml")
    assert main(["batch", str(other), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds the results of another sweep (its [set] table changed)" in err, err
