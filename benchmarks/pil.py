"""The C controller on its processors: each target's sizes, and each step's cost on the Cortex-M7 in
instructions (counted by qemu-system-arm under -icount), over every built-in scenario the C controller runs,
with the loop's largest departure from the host C controller's (SprayerMPC.fmu in the same master: the
Cortex-M7 in double, the Cortex-M4F in single precision).

    python benchmarks/pil.py

Sizes: ``text`` is code and constants (flash), ``data`` + ``bss`` is RAM (the bss holds the controller's static
workspace and, on the Cortex-M7, the linker script's 64 KB stack); the largest stack frame is gcc's
-fstack-usage, the high-water mark the painted stack's, both in bytes. The budget assumes one instruction per
cycle at the clock named: an estimate (a Cortex-M7 issues up to two a cycle, and flash wait states and cache
misses cost cycles a simulator does not count).
"""

from __future__ import annotations

import numpy as np

from sprayer_cosim.cosim.config.c_support import c_controller_refusal
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.pil import target_program
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.fmu.targets import TARGETS, sizes

#: each bare target's board clock for the budget: a Cortex-M7 board in double, a Cortex-M4F board in single precision
CLOCKS = {"cortex-m7": ("216 MHz (STM32F7)", 216e6), "cortex-m4f": ("168 MHz (STM32F4)", 168e6)}


def main() -> None:
    print("| target | text (flash) | data + bss (RAM) | largest stack frame |")
    print("| --- | --- | --- | --- |")
    for name in TARGETS:
        if TARGETS[name].missing():
            print(f"| {name} | (not built: {', '.join(TARGETS[name].missing())} missing) | | |")
            continue
        s = sizes(name, target_program(load_scenario("circle-feasible").mpc, name))
        print(f"| {name} | {s['text']} | {s['data'] + s['bss']} | {s['largest_frame']} |")
    host: dict = {}  # each scenario's loop with the host C controller
    for target, (clock, hz) in CLOCKS.items():
        if TARGETS[target].missing():
            continue
        print(f"\n{target}, instructions per control step:\n")
        print("| scenario | median | p95 | worst | per iteration (median) | most iterations | failed solves | "
              f"stack high-water | worst, % of Ts at {clock} | positions vs the host C [m] |")  # fmt: skip
        print("| --- " * 10 + "|")
        worst = []
        for name in builtin_scenarios():
            if c_controller_refusal(load_scenario(name)):  # what the C controller does not run (path following)
                continue
            run = simulate(load_scenario(name, {"controller": "ltv-mpc-c", "pil.target": target}))
            if name not in host:
                host[name] = simulate(load_scenario(name, {"controller": "ltv-mpc-c"})).timeseries[["x", "y"]]
            apart = float(np.abs(run.timeseries[["x", "y"]].to_numpy() - host[name].to_numpy()).max())
            r = run.meta["pil"]
            per_iteration = r["instructions_per_iteration_median"] or float("nan")  # None: no step iterated
            worst.append(r["instructions_max"])
            print(
                f"| {name} | {r['instructions_median']:.0f} | {r['instructions_p95']:.0f} | "
                f"{r['instructions_max']:.0f} | {per_iteration:.0f} | {r['iterations_max']} | "
                f"{run.meta['solver_failures']} | {r['stack_high_water_bytes']:.0f} | "
                f"{100 * r['instructions_max'] / hz / run.scenario.mpc.Ts:.2f} % | {apart:.1e} |"
            )
        print(f"\nworst step: {max(worst):.0f} instructions (median of the scenarios' worsts {np.median(worst):.0f})")


if __name__ == "__main__":
    main()
