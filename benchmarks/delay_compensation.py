"""Delay compensation against the one-step delay of an engine's exchange, on every built-in scenario the
closed-loop SSP carries.

For each: the end error of the zero-delay master (the paper's loop, no delay: the ideal), of the loop whose
duties act one step late (libcosim's and Ecos's order, and a real robot's computing delay) without
compensation, and with ``mpc.delay_compensation`` (the exported SSP's default) in that order and in FMPy's
zero-start order. The end error is the position error at the end (tracking) or |(e_v, e_omega)| (velocity
mode). The engines equal these master runs in their orders to 1e-9 m (tests/cosim/sim/test_engines.py), so
the ratios are theirs.

    python benchmarks/delay_compensation.py
"""

from __future__ import annotations

import math
from pathlib import Path

from sprayer_cosim.cosim.config.c_support import closed_loop_ssp_refusal
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.runner import simulate

RUNS = {
    "zero-delay (ideal)": {},
    "one step late": {"sim.exchange": "one-step-late"},
    "compensated (libcosim, Ecos)": {"sim.exchange": "one-step-late", "mpc.delay_compensation": True},
    "compensated (FMPy)": {"sim.exchange": "one-step-late-zero-start", "mpc.delay_compensation": True},
}
#: a user's own scenario file (the one tests/cosim/sim/test_engines.py runs in every engine)
OWN_ROBOT = Path(__file__).resolve().parents[1] / "examples" / "own-robot.toml"


def end_error(result) -> float:
    ts = result.timeseries.iloc[-1]
    if result.scenario.mode == "velocity":
        return math.hypot(ts["e_v"], ts["e_omega"])
    return math.hypot(ts["e_x"], ts["e_y"])


def rows() -> list[tuple[str, dict[str, float]]]:
    cases = [(n, n) for n in builtin_scenarios() if not closed_loop_ssp_refusal(load_scenario(n))]
    out = []
    for label, name in [*cases, ("a user's own (examples/own-robot.toml)", OWN_ROBOT)]:
        errors = {}
        for run, overrides in RUNS.items():
            sc = load_scenario(name, {"controller": "ltv-mpc-c", **overrides})
            errors[run] = end_error(simulate(sc))
        out.append((label, errors))
    return out


def main() -> None:
    print("| scenario | " + " | ".join(RUNS) + " | compensated / ideal (libcosim, FMPy) |")
    print("| --- " * (len(RUNS) + 2) + "|")
    for label, e in rows():
        ideal = e["zero-delay (ideal)"]
        ratios = [e[k] / ideal for k in ("compensated (libcosim, Ecos)", "compensated (FMPy)")]
        cells = " | ".join(f"{e[k]:.3g}" for k in RUNS)
        print(f"| {label} | {cells} | {ratios[0]:.2f}, {ratios[1]:.2f} |")


if __name__ == "__main__":
    main()
