"""The dose map's cost per field run, against the run's own wall time, in one process.

Usage: python benchmarks/dose.py [--repeats 5]

Runs each built-in field scenario once (its wall time, dose map included, from run.json) and then times the
dose map and the field's metrics (analysis/dose.py) on its record ``--repeats`` times; prints the medians and
the map's share of the run. The issue's bound: under 20 % of a field run's wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

from sprayer_cosim.analysis.dose import dose_map, field_metrics
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.runner import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{'scenario':<16} {'samples':>8} {'run [s]':>8} {'map [s]':>8} {'metrics [s]':>11} {'share':>6}")
    for name in ("field", "field-waypoints"):
        sc = load_scenario(name)
        r = simulate(sc)
        spray = dataclasses.asdict(sc.spray)
        maps, metrics = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            m = dose_map(r.timeseries, sc.field_plan, spray, sc.parameters.rho)
            t1 = time.perf_counter()
            field_metrics(r.timeseries, sc.field_plan, spray, sc.parameters.rho, m)
            maps.append(t1 - t0)
            metrics.append(time.perf_counter() - t1)
        wall = r.meta["wall_time_s"]
        share = (statistics.median(maps) + statistics.median(metrics)) / wall
        print(
            f"{name:<16} {len(r.timeseries):>8} {wall:>8.2f} {statistics.median(maps):>8.3f} "
            f"{statistics.median(metrics):>11.3f} {100 * share:>5.1f}%"
        )


if __name__ == "__main__":
    main()
