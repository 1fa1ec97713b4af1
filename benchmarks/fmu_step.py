"""Time one 0.1 s fmi2DoStep of SprayerRobot.fmu (h_int = 1 ms, so 100 RK4 steps) through FMPy.

Usage: python benchmarks/fmu_step.py [--steps 2000] [--repeats 7]
Prints the median over repeats of the mean microseconds per doStep, and the
cost of the getReal/setReal calls the master makes around each step.
"""

import argparse
import statistics
import time

from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    with FMUPlant() as plant:
        step_us, io_us = [], []
        for _ in range(args.repeats):
            plant.initialize({})
            plant.set_inputs([0.5, 0.6, 0.0, 0.0, 1.0])
            t0 = time.perf_counter()
            for k in range(args.steps):
                plant.do_step(k * 0.1, 0.1)
            step_us.append((time.perf_counter() - t0) / args.steps * 1e6)
            t0 = time.perf_counter()
            for _ in range(args.steps):
                plant.set_inputs([0.5, 0.6, 0.0, 0.0, 1.0])
                plant.outputs()
            io_us.append((time.perf_counter() - t0) / args.steps * 1e6)
    print(
        f"doStep(0.1 s, h_int 1 ms) via FMPy: median {statistics.median(step_us):.1f} us/step "
        f"(min {min(step_us):.1f}, max {max(step_us):.1f}; {args.repeats} x {args.steps} steps)"
    )
    print(f"setReal(5 inputs) + getReal(10 outputs):  median {statistics.median(io_us):.1f} us")


if __name__ == "__main__":
    main()
