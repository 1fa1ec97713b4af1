"""Closed-loop cost of the MPC master per scenario.

Usage: python benchmarks/closed_loop.py [--repeats 5] [scenario ...]
Per scenario: median and p95 controller time per control step (over all
steps of all repeats), and the median closed-loop wall time (after imports,
including the FMU, the recording at 0.01 s and the metrics) against the
simulated time.
"""

import argparse
import statistics

import numpy as np

from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.sim.runner import run_scenario


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("scenarios", nargs="*")
    args = ap.parse_args()
    names = args.scenarios or builtin_scenarios()
    run_scenario(names[0], duration=0.5)  # warm-up: imports, FMU extraction, first canonicalisation
    print(f"{'scenario':<18} {'sim [s]':>7} {'median [ms]':>11} {'p95 [ms]':>8} {'wall [s]':>8} {'x realtime':>10}")
    for name in names:
        walls, steps = [], []
        for _ in range(args.repeats):
            r = run_scenario(name)
            walls.append(r.meta["wall_time_s"])
            steps.extend(r.timeseries.solve_time.dropna().tolist())
        wall = statistics.median(walls)
        sim = r.meta["simulated_time_s"]
        print(
            f"{name:<18} {sim:>7.1f} {1e3 * np.median(steps):>11.2f} {1e3 * np.percentile(steps, 95):>8.2f} "
            f"{wall:>8.3f} {sim / wall:>10.1f}"
        )


if __name__ == "__main__":
    main()
