"""Batch throughput: a 40-run Monte Carlo sweep on 1 and 2 local workers, and on Dask (2 workers).

    python benchmarks/batch.py [--repeats 3]

Prints runs per minute (median over repeats), the 2-worker speed-up and the
Dask path's overhead against the local pool. Each repeat writes a fresh
output directory (no resume), without time series.
"""

from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
import time
from pathlib import Path

from sprayer_cosim.cosim.batch import load_sweep, run_batch

SWEEP = Path(__file__).resolve().parent.parent / "examples" / "noise-montecarlo.toml"


def _time(sweep, **kw) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_batch(sweep, Path(tmp) / "out", progress=False, timeseries=False, **kw)
        wall = time.perf_counter() - t0
    assert res.failed == 0, res.table[res.table.status != "ok"]
    return wall


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    sweep = load_sweep(SWEEP)
    n = len(sweep.samples)
    walls: dict[str, list[float]] = {"local, 1 worker": [], "local, 2 workers": [], "dask, 2 workers": []}
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        for _ in range(args.repeats):  # interleaved, so that machine drift hits every variant alike
            walls["local, 1 worker"].append(_time(sweep, workers=1))
            walls["local, 2 workers"].append(_time(sweep, workers=2))
            with cluster.get_client() as client:
                walls["dask, 2 workers"].append(_time(sweep, client=client))
    med = {k: statistics.median(v) for k, v in walls.items()}
    print(f"{n}-run sweep {sweep.name} ({sweep.base}), median of {args.repeats}:")
    for k, w in med.items():
        print(f"  {k:<18} {w:6.2f} s  {60 * n / w:6.1f} runs/min")
    print(f"  speed-up, 2 local workers over 1: {med['local, 1 worker'] / med['local, 2 workers']:.2f}x")
    print(f"  Dask over the local pool (2 workers): {med['dask, 2 workers'] / med['local, 2 workers']:.2f}x wall time")
    rss_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rss_child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"  peak resident memory: master {rss_self:.0f} MiB, largest local worker {rss_child:.0f} MiB")


if __name__ == "__main__":
    main()
