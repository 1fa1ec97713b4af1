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
from sprayer_cosim.cosim.workers import run_one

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
    host = os.uname().nodename
    assert set(pd.read_parquet(out / "runs.parquet")["worker"]) == {f"{host}:{os.getpid()}"}  # in this process
    two = set(pd.read_parquet(tmp / "two" / "runs.parquet")["worker"])
    assert len(two) == 2 and f"{host}:{os.getpid()}" not in two  # two worker processes did the runs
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


# -- faults, identity, exit statuses -----------------------------------------------------------------------

SLOW = SMALL.replace("duration = 1.0", "duration = 4.0").replace('"mpc.P" = [6, 10]', '"mpc.P" = [6, 7, 8, 9, 10]')


def _batch_process(sweep, out, *extra):
    cmd = [sys.executable, "-m", "sprayer_cosim.cosim.cli", "batch", str(sweep), "--out", str(out), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _children(pid: int) -> list[int]:
    found = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            fields = dict(line.split(":\t", 1) for line in status.read_text().splitlines() if ":\t" in line)
        except OSError:
            continue
        if int(fields.get("PPid", "0").strip() or 0) == pid:
            found.append(int(status.parent.name))
    return found


def _wait_rows(out: Path, n: int, timeout: float = 120) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline and len(list((out / "rows").glob("[0-9]*.json"))) < n:
        time.sleep(0.05)


def test_killing_the_master_leaves_no_orphan_workers(tmp_path):
    out = tmp_path / "out"
    proc = _batch_process(_sweep(tmp_path, SLOW), out, "--workers", "2", "--no-timeseries")
    _wait_rows(out, 1)
    workers = _children(proc.pid)
    assert len(workers) >= 2, workers  # the pool's worker processes
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 5
    while time.time() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.05)
    alive = [w for w in workers if Path(f"/proc/{w}").exists() and "Z" not in Path(f"/proc/{w}/stat").read_text()]
    assert not alive, f"workers {alive} outlived their master"
    rows = sorted((out / "rows").glob("[0-9]*.json"))
    time.sleep(1.0)
    assert sorted((out / "rows").glob("[0-9]*.json")) == rows  # nothing written after the master died
    res = run_batch(load_sweep(tmp_path / "sweep.toml"), out, workers=2, progress=False, timeseries=False)
    assert res.failed == 0 and len(res.table) == 10 and res.skipped == len(rows)


def test_a_killed_local_worker_is_replaced_and_its_runs_retried(tmp_path):
    out = tmp_path / "out"
    proc = _batch_process(_sweep(tmp_path, SLOW), out, "--workers", "2", "--no-timeseries")
    _wait_rows(out, 1)
    workers = _children(proc.pid)
    os.kill(max(workers), signal.SIGKILL)  # one worker dies mid-batch
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 0, stdout + stderr
    table = pd.read_parquet(out / "runs.parquet")
    assert len(table) == 10 and (table["status"] == "ok").all()
    assert len(list((out / "rows").glob("*.json"))) == 10


def dies_on_index_1(task):
    """A run that kills its worker process (module level: the pool pickles it by name)."""
    if task["index"] == 1:
        os._exit(9)
    return run_one(task)


def test_a_run_whose_worker_always_dies_becomes_a_failed_row(tmp_path, monkeypatch):
    from sprayer_cosim.cosim import executors

    monkeypatch.setattr(executors, "run_one", dies_on_index_1)
    res = run_batch(load_sweep(_sweep(tmp_path)), tmp_path / "out", workers=2, progress=False, retries=2)
    table = res.table.set_index("index")
    assert (
        table.loc[1, "status"] == "failed" and table.loc[1, "error"] == "WorkerDied: its worker process died on 3 tries"
    )
    assert (table.drop(index=1)["status"] == "ok").all() and res.failed == 1


def test_two_sweeps_sharing_a_name_and_a_scheduler_never_share_results(tmp_path):
    """Two `cosim batch` commands at once on one scheduler: the same sweep name, another seed, other folders."""
    distributed = pytest.importorskip("distributed")
    a = _sweep(tmp_path, SMALL.replace("seed = 11", "seed = 7"), "a.toml")
    b = _sweep(tmp_path, SMALL.replace("seed = 11", "seed = 8"), "b.toml")  # same name "small", another seed
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        procs = [
            _batch_process(s, tmp_path / name, "--scheduler", cl.scheduler_address, "--no-timeseries")
            for s, name in ((a, "A"), (b, "B"))
        ]
        for proc in procs:
            stdout, stderr = proc.communicate(timeout=180)
            assert proc.returncode == 0, stdout + stderr
        deadline = time.time() + 10
        while cl.scheduler.tasks and time.time() < deadline:
            time.sleep(0.05)
        assert not cl.scheduler.tasks  # every future was released once its row was written: nothing to recompute
    for s, name in ((a, "A"), (b, "B")):
        alone = run_batch(load_sweep(s), tmp_path / f"{name}-local", progress=False, timeseries=False)
        pd.testing.assert_frame_equal(_table(tmp_path / name), _table(alone.out), check_exact=True)
    assert not np.allclose(_table(tmp_path / "A")["IAE.e_x"], _table(tmp_path / "B")["IAE.e_x"])  # seeds differ


def test_an_unwritable_output_stops_the_batch_at_once_and_a_resume_finishes_it(tmp_path, monkeypatch, capsys):
    import errno

    from sprayer_cosim.cosim import batch

    real, written = batch.atomic_write_text, []

    def disk_full_after_three(path, text):
        if path.parent.name == "rows":
            if len(written) >= 3:
                raise OSError(errno.ENOSPC, "No space left on device")
            written.append(path)
        real(path, text)

    monkeypatch.setattr(batch, "atomic_write_text", disk_full_after_three)
    sweep = _sweep(tmp_path, SLOW)
    out = tmp_path / "out"
    t0 = time.perf_counter()
    assert main(["batch", str(sweep), "--out", str(out), "--workers", "2", "--no-timeseries"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("cosim batch: error: cannot write the results to") and "No space left" in err[-1]
    assert "re-run the same command to resume" in err[-1]
    assert time.perf_counter() - t0 < 20  # stopped at once, not after the queued runs
    assert len(list((out / "rows").glob("*.json"))) == 3
    monkeypatch.setattr(batch, "atomic_write_text", real)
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
    from sprayer_cosim.cosim import executors

    real = executors.run_one
    monkeypatch.setattr(
        executors,
        "run_one",
        lambda t: {**real(t), "status": "failed", "error": "flaky"} if t["index"] == 2 else real(t),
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
        "import sys, time\nfrom pathlib import Path\nfrom sprayer_cosim.cosim.batch import _locked\n"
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


def test_ctrl_c_ends_a_batch_with_130_and_one_line(tmp_path, monkeypatch, capsys):
    from sprayer_cosim.cosim import executors

    def interrupted(task):
        raise KeyboardInterrupt

    monkeypatch.setattr(executors, "run_one", interrupted)
    assert main(["batch", str(_sweep(tmp_path)), "--out", str(tmp_path / "o"), "--no-timeseries"]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "cosim batch: interrupted"


def test_a_published_run_folder_survives_a_second_writer_of_the_same_run(tmp_path):
    from sprayer_cosim.cosim.errors import OutputExistsError
    from sprayer_cosim.cosim.results import write_run
    from sprayer_cosim.cosim.runner import run_scenario

    r = run_scenario("circle-feasible", duration=0.5)
    first = write_run(r, tmp_path, "7")
    stamp = (first / "run.json").stat().st_mtime_ns
    assert write_run(r, tmp_path, "7") == first  # the same run: the one in place is kept
    assert (first / "run.json").stat().st_mtime_ns == stamp and not list(tmp_path.glob(".*"))
    other = run_scenario("circle-feasible", duration=0.6)
    with pytest.raises(OutputExistsError):
        write_run(other, tmp_path, "7")


def test_workers_run_their_numerical_libraries_single_threaded():
    code = (
        "import numpy, threadpoolctl\n"
        "from sprayer_cosim.cosim.workers import single_threaded\n"
        "single_threaded()\n"
        "print(max(i['num_threads'] for i in threadpoolctl.threadpool_info()))"
    )
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.strip() == "1"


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
