"""The LQR terminal weight's cost per control step in Python, against no terminal weight, in one run.

Usage: python benchmarks/terminal.py [--repeats 5]

For each built-in tracking scenario that moves its reference's speeds (the eight, the circle) and
circle-feasible, it runs the closed loop with ``mpc.terminal = "none"`` and ``"lqr"`` alternately,
``--repeats`` times each, and prints the median controller time per step of each and their ratio.
The tail's Riccati equation is solved each step (its speeds change), by structure-preserving doubling
(cosim.control.mpc.dare_doubling, as the C controller does; scipy's QZ solver before, 1.7 ms of a 2.7 ms step).
"""

from __future__ import annotations

import argparse
import statistics

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
from sprayer_cosim.cosim.sim.runner import simulate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{'scenario':<16} {'none [ms]':>10} {'lqr [ms]':>10} {'ratio':>6}")
    with FMUPlant() as plant:
        for name in ("eight", "circle", "circle-feasible"):
            times: dict[str, list[float]] = {"none": [], "lqr": []}
            for _ in range(args.repeats):
                for terminal in times:
                    r = simulate(load_scenario(name, {"mpc.terminal": terminal}), plant=plant)
                    times[terminal].append(r.meta["solve_time_median_s"])
            none, lqr = (1e3 * statistics.median(times[k]) for k in ("none", "lqr"))
            print(f"{name:<16} {none:>10.3f} {lqr:>10.3f} {lqr / none:>6.2f}")


if __name__ == "__main__":
    main()
