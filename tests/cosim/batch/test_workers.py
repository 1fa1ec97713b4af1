"""cosim/batch/workers.py: a run in a worker (single-threaded numerics, a diverged run as a failed row)."""

import os
import subprocess
import sys

from sweeps import SMALL, _sweep

from sprayer_cosim.cosim.batch.run import run_batch
from sprayer_cosim.cosim.batch.sweep import (
    load_sweep,
)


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


def test_workers_run_their_numerical_libraries_single_threaded():
    code = (
        "import numpy, threadpoolctl\n"
        "from sprayer_cosim.cosim.batch.workers import single_threaded\n"
        "single_threaded()\n"
        "print(max(i['num_threads'] for i in threadpoolctl.threadpool_info()))"
    )
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.strip() == "1"
