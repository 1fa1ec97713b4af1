"""Grid search that chose the Kanayama + PI baseline's default gains (cosim.control.baseline.KanayamaGains).

Criterion: the IAE of the position error on circle-feasible run for 20 s
(twice the scenario, so that a slow but convergent gain set is not cut off).
The search is here so the choice can be checked and re-made; it takes about
a minute.

    python benchmarks/tune_baseline.py
"""

from __future__ import annotations

import itertools

import numpy as np

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.baseline import KanayamaGains, KanayamaPI
from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
from sprayer_cosim.cosim.sim.runner import simulate

GRID = {
    "K_x": [0.25, 0.5, 1.0, 2.0],
    "K_y": [1.0, 2.0, 3.0, 5.0, 8.0],
    "K_theta": [0.5, 1.0, 1.5, 2.0, 4.0],
    "tau_cl": [0.2, 0.3],
}


def main() -> None:
    sc = load_scenario("circle-feasible", {"duration": 20.0})
    rows = []
    with FMUPlant() as plant:
        for values in itertools.product(*GRID.values()):
            gains = KanayamaGains(**dict(zip(GRID, values, strict=True)))
            df = simulate(sc, plant=plant, controller=KanayamaPI(sc.mpc, sc.parameters, sc.mode, gains)).timeseries
            t, pos = df["time"].to_numpy(), np.hypot(df["e_x"], df["e_y"]).to_numpy()
            rows.append((float(np.trapezoid(pos, t)), float(pos[t >= 16].max()), gains))
    rows.sort(key=lambda r: r[0])
    print(f"{'IAE pos 0-20 s [m s]':>20} {'max pos 16-20 s [m]':>20}  gains")
    for iae, tail, gains in rows[:10]:
        print(f"{iae:20.3f} {tail:20.4f}  {gains}")


if __name__ == "__main__":
    main()
