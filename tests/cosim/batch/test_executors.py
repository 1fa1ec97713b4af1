"""cosim/batch/executors.py: a local pool whose workers die, a master that is killed, and Dask's keys."""

import os
import signal
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sweeps import SLOW, SMALL, _batch_process, _children, _sweep, _table, _wait_rows, dies_on_index_1

from sprayer_cosim.cosim.batch.run import run_batch
from sprayer_cosim.cosim.batch.sweep import (
    load_sweep,
)


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_a_run_whose_worker_always_dies_becomes_a_failed_row(tmp_path, monkeypatch):
    from sprayer_cosim.cosim.batch import executors

    monkeypatch.setattr(executors, "run_one", dies_on_index_1)
    res = run_batch(load_sweep(_sweep(tmp_path)), tmp_path / "out", workers=2, progress=False, retries=2)
    table = res.table.set_index("index")
    assert (
        table.loc[1, "status"] == "failed" and table.loc[1, "error"] == "WorkerDied: its worker process died on 3 tries"
    )
    assert (table.drop(index=1)["status"] == "ok").all() and res.failed == 1


@pytest.mark.slow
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
