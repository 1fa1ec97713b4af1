"""The batch tests' shared sweeps and process helpers (imported by the tests beside this file)."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from sprayer_cosim.cosim.batch.sweep import (
    TIMING_COLUMNS,
)
from sprayer_cosim.cosim.batch.workers import run_one

ROOT = Path(__file__).resolve().parents[3]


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


def dies_on_index_1(task):
    """A run that kills its worker process (module level: the pool pickles it by name)."""
    if task.index == 1:
        os._exit(9)
    return run_one(task)
