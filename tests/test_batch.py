"""`cosim batch`: grid and Monte Carlo designs, local pool and Dask, resume, failures, bad input."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sprayer_cosim.cosim.batch import (
    TIMING_COLUMNS,
    SweepError,
    grid_samples,
    load_sweep,
    montecarlo_samples,
    run_batch,
    run_seed,
)
from sprayer_cosim.cosim.cli import main

ROOT = Path(__file__).resolve().parent.parent

SMALL = """
name = "small"
base = "circle-feasible"
seed = 11
[set]
duration = 1.0
"measurement.noise.x" = 0.01
[grid]
"parameters.m_h0" = [0.0, 10.0]
"mpc.P" = [6, 10]
"""


def _sweep(tmp_path, text=SMALL, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _table(directory):
    return pd.read_parquet(Path(directory) / "runs.parquet").drop(columns=list(TIMING_COLUMNS))


def test_grid_product_and_zip():
    rows = grid_samples({"a": [1, 2], "b": [0.1, 0.2, 0.3]})
    assert len(rows) == 6 and rows[0] == {"a": 1, "b": 0.1} and rows[-1] == {"a": 2, "b": 0.3}
    assert grid_samples({"combine": "zip", "a": [1, 2], "b": [5, 6]}) == [{"a": 1, "b": 5}, {"a": 2, "b": 6}]
    with pytest.raises(SweepError, match="lists of one length"):
        grid_samples({"combine": "zip", "a": [1, 2], "b": [5]})
    with pytest.raises(SweepError, match="non-empty list"):
        grid_samples({"a": 3})


def test_montecarlo_same_seed_same_samples_and_distributions_are_honoured():
    design = {
        "samples": 2000,
        "settings": {
            "u": {"dist": "uniform", "low": 2.0, "high": 3.0},
            "n": {"dist": "normal", "mean": 5.0, "std": 0.5},
            "c": {"dist": "choice", "values": [8, 10, 12]},
        },
    }
    a, b = montecarlo_samples(design, 3), montecarlo_samples(design, 3)
    assert a == b
    assert a != montecarlo_samples(design, 4)
    reordered = {"samples": 2000, "settings": dict(reversed(list(design["settings"].items())))}
    assert montecarlo_samples(reordered, 3) == a  # file order does not change the draws
    u = np.array([r["u"] for r in a])
    n = np.array([r["n"] for r in a])
    assert u.min() >= 2.0 and u.max() < 3.0 and abs(u.mean() - 2.5) < 0.03
    assert abs(n.mean() - 5.0) < 0.05 and abs(n.std() - 0.5) < 0.05
    assert {r["c"] for r in a} == {8, 10, 12} and all(isinstance(r["c"], int) for r in a)
    assert run_seed(3, 0) == run_seed(3, 0) != run_seed(3, 1)


@pytest.mark.parametrize(
    "text, message",
    [
        (SMALL.replace('"mpc.P"', '"mpc.Q"'), "unknown setting 'mpc.Q'"),
        (SMALL.replace('"parameters.m_h0"', '"parameters.zz"'), "'parameters' has no key 'zz'"),
        (
            'base = "circle"\n[montecarlo]\nsamples = 3\n[montecarlo.settings."parameters.m_b"]\ndist = "gamma"\n',
            "needs dist = uniform | normal | choice",
        ),
        (
            'base = "circle"\n[montecarlo]\nsamples = 3\n[montecarlo.settings."parameters.m_b"]\n'
            'dist = "uniform"\nlow = 3\n',
            "missing 'high'",
        ),
        ('base = "circle"\n', "exactly one of [grid] or [montecarlo]"),
        ('base = "nowhere"\n[grid]\nduration = [1.0]\n', "unknown scenario 'nowhere'"),
    ],
)
def test_bad_sweeps_exit_2_with_one_line_before_any_run(tmp_path, capsys, text, message):
    out = tmp_path / "out"
    assert main(["batch", str(_sweep(tmp_path, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_sweep_may_vary_the_estimator_and_the_measured_outputs(tmp_path):
    text = """
base = "circle-feasible"
[set]
duration = 1.0
"estimator.type" = "ekf"
"measurement.outputs" = ["x", "y", "alpha", "omega_L", "omega_R"]
[grid]
"measurement.noise.x" = [0.0, 0.02]
"""
    res = run_batch(load_sweep(_sweep(tmp_path, text)), tmp_path / "out", progress=False, timeseries=False)
    assert res.failed == 0 and len(res.table) == 2


def test_unreachable_scheduler_exits_2(tmp_path, capsys):
    t0 = time.perf_counter()
    code = main(["batch", str(_sweep(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"])
    assert code == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "o" / "rows").exists()


def test_an_output_directory_of_another_sweep_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(_sweep(tmp_path)), "--out", str(out), "--no-timeseries"]) == 0
    other = _sweep(tmp_path, SMALL.replace("[0.0, 10.0]", "[0.0, 5.0]"), "other.toml")
    assert main(["batch", str(other), "--out", str(out)]) == 2
    assert "holds the results of another sweep (its design changed)" in capsys.readouterr().err


@pytest.fixture(scope="module")
def reference_batch(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("batch")
    out = tmp / "one"
    res = run_batch(load_sweep(_sweep(tmp)), out, workers=1, progress=False)
    assert res.failed == 0 and len(res.table) == 4
    return tmp, out


def test_results_layout_and_one_row_per_run(reference_batch):
    _, out = reference_batch
    df = pd.read_parquet(out / "runs.parquet")
    assert df["index"].tolist() == [0, 1, 2, 3]
    assert {"setting.parameters.m_h0", "setting.mpc.P", "IAE.e_x", "status", "error", "wall_time_s"} <= set(df)
    assert (df["status"] == "ok").all()
    assert pd.read_csv(out / "summary.csv")["IAE.e_x"].tolist() == pytest.approx(df["IAE.e_x"].tolist(), rel=1e-12)
    for i in range(4):
        ts = pd.read_parquet(out / "runs" / str(i) / "timeseries.parquet")
        assert "meas_x" in ts  # the sensor-noise setting reached the controller's view
        assert json.loads((out / "runs" / str(i) / "run.json").read_text())["seed"] == run_seed(11, i)
    # the setting took effect: the heavier tank is slower to follow
    by = df.set_index(["setting.parameters.m_h0", "setting.mpc.P"])["IAE.position"]
    assert by[(10.0, 10)] != by[(0.0, 10)]


def test_two_local_workers_and_dask_give_bit_identical_tables(reference_batch):
    distributed = pytest.importorskip("distributed")
    tmp, out = reference_batch
    sweep = load_sweep(tmp / "sweep.toml")
    run_batch(sweep, tmp / "two", workers=2, progress=False, timeseries=False)
    pd.testing.assert_frame_equal(_table(out), _table(tmp / "two"), check_exact=True)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        res = run_batch(sweep, tmp / "dask", scheduler=cl.scheduler_address, progress=False, timeseries=False)
    assert res.failed == 0
    pd.testing.assert_frame_equal(_table(out), _table(tmp / "dask"), check_exact=True)


def test_resume_after_kill_equals_an_uninterrupted_batch(tmp_path):
    text = SMALL.replace("duration = 1.0", "duration = 2.0").replace("[6, 10]", "[6, 8, 10]")
    sweep = _sweep(tmp_path, text)
    whole = tmp_path / "whole"
    run_batch(load_sweep(sweep), whole, progress=False, timeseries=False)
    out = tmp_path / "killed"
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "sprayer_cosim.cosim.cli", "batch", str(sweep), "--out", str(out), "--no-timeseries"]
    proc = subprocess.Popen(cmd, env=env, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "rows").glob("*.json"))) < 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = sorted(int(f.stem) for f in (out / "rows").glob("*.json"))
    assert 2 <= len(done) < 6, done  # killed part-way
    for f in (out / "rows").glob("*.json"):
        assert json.loads(f.read_text())["status"] == "ok"  # only complete rows
    res = run_batch(load_sweep(sweep), out, progress=False, timeseries=False)
    assert res.skipped == len(done) and res.done == 6 - len(done)
    pd.testing.assert_frame_equal(_table(whole), _table(out), check_exact=True)


def test_one_bad_run_is_isolated_and_the_exit_status_says_so(tmp_path, capsys):
    text = SMALL.replace('"mpc.P" = [6, 10]\n', "").replace("[0.0, 10.0]", "[0.0, -5.0, 10.0]")
    out = tmp_path / "out"
    assert main(["batch", str(_sweep(tmp_path, text)), "--out", str(out), "--no-timeseries"]) == 1
    df = pd.read_parquet(out / "runs.parquet")
    assert df["status"].tolist() == ["ok", "failed", "ok"]
    assert "m_h0" in df.loc[1, "error"] and np.isnan(df.loc[1, "IAE.e_x"])
    assert "run 1 failed" in capsys.readouterr().err


def test_report_of_a_batch_directory_shows_the_sweep_views(reference_batch, capsys):
    _, out = reference_batch
    assert main(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "design**: grid, 4 runs" in md and "Metrics over all finished runs" in md
    for name in ("IAE_position-vs-parameters_m_h0", "IAE_position-vs-mpc_P"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 5000
    assert (out / "report.html").read_text().count("data:image/png;base64,") >= 2


def test_distribution_view_states_the_quantiles():
    from sprayer_cosim.analysis.sweep import distribution

    table = pd.DataFrame({"status": ["ok"] * 101 + ["failed"], "m": [*np.arange(101.0), 1e9]})
    _, stats = distribution(table, "m")
    assert stats["runs"] == 101 and stats["p50"] == 50.0 and stats["p5"] == 5.0 and stats["max"] == 100.0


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


def test_a_run_that_diverges_inside_the_loop_becomes_a_failed_row(tmp_path):
    text = SMALL.replace('"mpc.P" = [6, 10]\n', "").replace('"measurement.noise.x" = 0.01\n', "")  # no seed effect
    text = text.replace('"parameters.m_h0" = [0.0, 10.0]', '"inputs.F_d.value" = [0.0, 1e9, 0.0]')
    res = run_batch(load_sweep(_sweep(tmp_path, text)), tmp_path / "out", progress=False, timeseries=True)
    df = res.table
    assert df["status"].tolist() == ["ok", "failed", "ok"] and res.failed == 1
    assert df.loc[1, "error"].startswith("RunDiverged: the run diverged at t = 0.1 s")
    assert not (tmp_path / "out" / "runs" / "1").exists() and (tmp_path / "out" / "runs" / "2").is_dir()
    alone = run_batch(
        load_sweep(_sweep(tmp_path, text.replace("[0.0, 1e9, 0.0]", "[0.0]"), "alone.toml")),
        tmp_path / "alone",
        progress=False,
        timeseries=False,
    )
    cols = [c for c in df.columns if c.startswith(("IAE.", "ISE."))]
    assert df.loc[2, cols].tolist() == alone.table.loc[0, cols].tolist()  # the good run after it is untouched
