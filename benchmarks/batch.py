"""Batch throughput and the master's per-row cost, in one run on this machine.

    python benchmarks/batch.py [--repeats 3] [--runs 40] [--rows 200,2000,20000]

1. Throughput: a Monte Carlo sweep of circle-feasible runs without time
   series, of 10 s and of 1 s, on 1 and 2 local workers and on a Dask
   LocalCluster (2 workers, 1 thread each); runs per minute, median over the
   repeats (interleaved, so machine drift hits every variant alike).
2. What the workers' single-threaded BLAS buys: the 10 s sweep on 2 local
   workers with the workers' BLAS left multi-threaded, in the same run.
3. The master's cost per row (write the row file atomically, as a finished
   run does) at 200, 2000 and 20,000 rows of synthetic data, and the final
   table's compaction; the master's peak memory.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import tempfile
import time
from pathlib import Path
from unittest import mock

from sprayer_cosim.cosim.batch import workers as worker_module
from sprayer_cosim.cosim.batch.run import run_batch
from sprayer_cosim.cosim.batch.store import write_tables
from sprayer_cosim.cosim.batch.sweep import Sweep, load_sweep
from sprayer_cosim.cosim.sim.results import json_ready

SWEEP = Path(__file__).resolve().parent.parent / "examples" / "noise-montecarlo.toml"


def _sweep(duration: float, runs: int) -> Sweep:
    text = SWEEP.read_text()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        text = text.replace("samples = 40", f"samples = {runs}")
        path.write_text(text.replace("[montecarlo]\n", f"[set]\nduration = {duration}\n\n[montecarlo]\n", 1))
        sweep = load_sweep(path)
    assert sweep.fixed == {"duration": duration} and len(sweep.samples) == runs
    return sweep


def _time(sweep, **kw) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_batch(sweep, Path(tmp) / "out", progress=False, timeseries=False, **kw)
        wall = time.perf_counter() - t0
    assert res.failed == 0, res.table[res.table.status != "ok"]
    return wall


def throughput(repeats: int, runs: int) -> None:
    from distributed import LocalCluster

    sweeps = {"10 s runs": _sweep(10.0, runs), "1 s runs": _sweep(1.0, 4 * runs)}
    variants = ["local, 1 worker", "local, 2 workers", "dask, 2 workers"]
    walls = {(s, v): [] for s in sweeps for v in variants}
    walls[("10 s runs", "local, 2 workers, multi-threaded BLAS")] = []
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        for _ in range(repeats):
            for name, sweep in sweeps.items():
                walls[(name, variants[0])].append(_time(sweep, workers=1))
                walls[(name, variants[1])].append(_time(sweep, workers=2))
                with cluster.get_client() as client:
                    walls[(name, variants[2])].append(_time(sweep, client=client))
            with mock.patch.object(worker_module, "single_threaded", lambda: None):
                walls[("10 s runs", "local, 2 workers, multi-threaded BLAS")].append(
                    _time(sweeps["10 s runs"], workers=2)
                )
    print(f"throughput, median of {repeats} (circle-feasible Monte Carlo, no time series):")
    for (name, variant), w in walls.items():
        n = len(sweeps[name].samples)
        med = statistics.median(w)
        print(f"  {name:<10} {variant:<40} {n:4d} runs {med:7.2f} s {60 * n / med:8.0f} runs/min")
    base = statistics.median(walls[("10 s runs", "local, 2 workers, multi-threaded BLAS")])
    single = statistics.median(walls[("10 s runs", "local, 2 workers")])
    print(f"  single-threaded BLAS in the workers: {base / single:.2f}x the throughput of multi-threaded")


def row_cost(sizes: list[int]) -> None:
    print("the master's cost per row (atomic row file) and the final table, synthetic rows:")
    template = {f"IAE.e_{k}": 1.0 for k in "xyav"} | {"status": "ok", "error": "", "wall_time_s": 0.1, "seed": 1}
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            (out / "rows").mkdir()
            sweep = Sweep("synthetic", "x", 0, {}, [{"mpc.P": 10}] * n)
            from sprayer_cosim.analysis.files import atomic_write_text

            t0 = time.perf_counter()
            rows = {}
            for i in range(n):
                row = json_ready({**template, "index": i, "setting.mpc.P": 10})
                atomic_write_text(out / "rows" / f"{i}.json", json.dumps(row) + "\n")
                rows[i] = row
            per_row = (time.perf_counter() - t0) / n
            t1 = time.perf_counter()
            write_tables(out, rows.values(), sweep)
            table = time.perf_counter() - t1
        print(f"  {n:6d} rows: {1e6 * per_row:7.1f} us per row while running; final table {table:6.3f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runs", type=int, default=40, help="runs of the 10 s sweep (the 1 s one has 4x as many)")
    ap.add_argument("--rows", default="200,2000,20000")
    args = ap.parse_args()
    throughput(args.repeats, args.runs)
    row_cost([int(x) for x in args.rows.split(",")])
    rss_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rss_child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"peak resident memory: master {rss_self:.0f} MiB, largest local worker {rss_child:.0f} MiB")


if __name__ == "__main__":
    main()
