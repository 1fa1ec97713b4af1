"""`cosim batch`: grid and Monte Carlo designs, local pool and Dask, resume, failures, bad input."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest
from sweeps import SLOW, SMALL, _sweep, _table

from sprayer_cosim.cosim.batch.run import run_batch
from sprayer_cosim.cosim.batch.sweep import (
    load_sweep,
    run_seed,
)
from sprayer_cosim.cosim.cli import main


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
        (
            'base = "circle"\n[set]\nduration = 2.0\n[grid]\nduration = [1.0, 3.0]\n',
            "duration is in [set] and in [grid]; give it in one of them",
        ),
        ('base = "own.toml"\n[grid]\nduration = [1.0]\n', "base scenario file "),
    ],
)
def test_bad_sweeps_exit_2_with_one_line_before_any_run(tmp_path, capsys, text, message):
    out = tmp_path / "out"
    assert main(["batch", str(_sweep(tmp_path, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_a_sweeps_base_file_is_found_beside_the_sweep_wherever_it_runs(tmp_path, monkeypatch):
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "heavy.toml").write_text('base = "circle"\n[parameters]\nm_b = 30.0\n')
    (folder / "sweep.toml").write_text('base = "heavy.toml"\n[grid]\nduration = [1.0, 2.0]\n')
    monkeypatch.chdir(tmp_path)
    sweep = load_sweep("study/sweep.toml")
    assert sweep.base_content["parameters"]["m_b"] == 30.0 and len(sweep.samples) == 2
    res = run_batch(sweep, tmp_path / "out", progress=False, timeseries=False)
    assert res.failed == 0 and len(res.table) == 2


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


@pytest.mark.slow
def test_unreachable_scheduler_exits_2(tmp_path, capsys):
    t0 = time.perf_counter()
    code = main(["batch", str(_sweep(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"])
    assert code == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "o" / "rows").exists()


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


@pytest.mark.slow
def test_two_local_workers_and_dask_give_bit_identical_tables(reference_batch):
    distributed = pytest.importorskip("distributed")
    tmp, out = reference_batch
    sweep = load_sweep(tmp / "sweep.toml")
    run_batch(sweep, tmp / "two", workers=2, progress=False, timeseries=False)
    pd.testing.assert_frame_equal(_table(out), _table(tmp / "two"), check_exact=True)
    host = os.uname().nodename
    assert set(pd.read_parquet(out / "runs.parquet")["worker"]) == {f"{host}:{os.getpid()}"}  # in this process
    two = set(pd.read_parquet(tmp / "two" / "runs.parquet")["worker"])
    assert len(two) == 2 and f"{host}:{os.getpid()}" not in two  # two worker processes did the runs
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        res = run_batch(sweep, tmp / "dask", scheduler=cl.scheduler_address, progress=False, timeseries=False)
    assert res.failed == 0
    pd.testing.assert_frame_equal(_table(out), _table(tmp / "dask"), check_exact=True)


@pytest.mark.slow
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
    # a valid setting whose run fails (a force that makes it diverge); an invalid one never runs (test_cli.py)
    text = SMALL.replace('"mpc.P" = [6, 10]\n', "").replace(
        '"parameters.m_h0" = [0.0, 10.0]', '"inputs.F_d.value" = [0.0, 1e9, 0.0]'
    )
    out = tmp_path / "out"
    assert main(["batch", str(_sweep(tmp_path, text)), "--out", str(out), "--no-timeseries"]) == 1
    df = pd.read_parquet(out / "runs.parquet")
    assert df["status"].tolist() == ["ok", "failed", "ok"]
    assert "RunDiverged" in df.loc[1, "error"] and np.isnan(df.loc[1, "IAE.e_x"])
    assert "run 1 failed" in capsys.readouterr().err


@pytest.mark.slow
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


# -- faults, identity, exit statuses -----------------------------------------------------------------------


@pytest.mark.slow
def test_an_unwritable_output_stops_the_batch_at_once_and_a_resume_finishes_it(tmp_path, monkeypatch, capsys):
    import errno

    from sprayer_cosim.cosim.batch import store

    real, written = store.atomic_write_text, []

    def disk_full_after_three(path, text):
        if path.parent.name == "rows":
            if len(written) >= 3:
                raise OSError(errno.ENOSPC, "No space left on device")
            written.append(path)
        real(path, text)

    monkeypatch.setattr(store, "atomic_write_text", disk_full_after_three)
    sweep = _sweep(tmp_path, SLOW)
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert main(["batch", str(sweep), "--out", str(out), "--workers", "2", "--no-timeseries"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("cosim batch: error: cannot write the results to") and "No space left" in err[-1]
    assert "re-run the same command to resume" in err[-1]
    assert time.perf_counter() - t0 < 20  # stopped at once, not after the queued runs
    assert len(list((out / "rows").glob("*.json"))) == 3
    monkeypatch.setattr(store, "atomic_write_text", real)
    assert main(["batch", str(sweep), "--out", str(out), "--workers", "2", "--no-timeseries"]) == 0
    assert "3 resumed" in capsys.readouterr().out


@pytest.mark.parametrize("target", ["a-file/sub", "/proc/no-such-dir"], ids=["under-a-file", "proc"])
def test_an_output_that_cannot_be_created_is_one_line_and_exit_2(tmp_path, capsys, target):
    (tmp_path / "a-file").write_text("")
    out = target if target.startswith("/") else str(tmp_path / target)
    assert main(["batch", str(_sweep(tmp_path)), "--out", out, "--no-timeseries"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err and "cosim batch: error:" in err


def test_failed_rows_are_kept_on_resume_unless_retry_failed(tmp_path, monkeypatch, capsys):
    from sprayer_cosim.cosim.batch import executors

    real = executors.run_one
    monkeypatch.setattr(
        executors,
        "run_one",
        lambda t: {**real(t), "status": "failed", "error": "flaky"} if t.index == 2 else real(t),
    )
    sweep, out = _sweep(tmp_path), tmp_path / "out"
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 1
    monkeypatch.setattr(executors, "run_one", real)  # the cause went away
    capsys.readouterr()
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 1  # kept, and said so
    captured = capsys.readouterr()
    assert "1 failed rows kept (--retry-failed re-runs them)" in captured.out
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries", "--retry-failed"]) == 0
    assert (pd.read_parquet(out / "runs.parquet")["status"] == "ok").all()


def test_ctrl_c_ends_a_batch_with_130_and_one_line(tmp_path, monkeypatch, capsys):
    from sprayer_cosim.cosim.batch import executors

    def interrupted(task):
        raise KeyboardInterrupt

    monkeypatch.setattr(executors, "run_one", interrupted)
    assert main(["batch", str(_sweep(tmp_path)), "--out", str(tmp_path / "o"), "--no-timeseries"]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "cosim batch: interrupted"


@pytest.mark.slow
def test_a_sweep_over_the_weights_runs_resumes_and_is_reported(tmp_path, capsys):
    """The weights are the main tuning setting: a grid over mpc.W (a list) times P, then `cosim report` on it."""
    sweep = _sweep(
        tmp_path,
        'name = "weights"\nbase = "circle-feasible"\n[set]\nduration = 1.5\n[grid]\n'
        '"mpc.W" = [[10, 10, 10], [30, 30, 5]]\n"mpc.P" = [8, 10]\n',
    )
    out = tmp_path / "b"
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 0
    ident = json.loads((out / "sweep.json").read_text())
    assert ident["units"] == {"duration": "s", "mpc.W": "1/m^2, 1/m^2, 1/rad^2", "mpc.P": "steps"}
    assert main(["batch", str(sweep), "--out", str(out), "--no-timeseries"]) == 0  # the units do not block a resume
    assert "4 resumed" in capsys.readouterr().out
    table = pd.read_parquet(out / "runs.parquet")
    assert (table["position_error_tail_s"] == 0.75).all()  # min(4 s, half the run), as metrics.json says
    assert main(["report", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "fixed settings: duration = 1.5" in md and "over the setting(s) mpc.W, mpc.P" in md
    assert (out / "figures" / "IAE_position-vs-mpc_W.png").stat().st_size > 5000
    from sprayer_cosim.analysis.sweep import metric_label

    assert metric_label(table, "position_error_tail_mean") == "mean position error, last 0.75 s [m]"
