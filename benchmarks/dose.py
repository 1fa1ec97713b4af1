"""The dose figures' cost per field run, and their dependence on the field's place, in one process.

Usage: python benchmarks/dose.py [--repeats 5]

Runs each built-in field scenario once (its wall time, metrics included, from run.json), then times on its record
the field's metrics (analysis/dose.py: the lattice laid along each pass, the swept-area deposit) and the raster
map that the report draws, ``--repeats`` times; prints the medians and the metrics' share of the run (the
issue's budget: 10 %).

Then the same record and field rigidly rotated by 37 degrees and moved to UTM-size coordinates: the lattice's
figures against those the raster's cell centres would give (the figures before the lattice: the cells whose
centres lie in a band, each counted whole).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import numpy as np

from sprayer_cosim.analysis.dose import UNDER, dose_map, field_metrics
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.models.field import plan_for


def _raster_figures(df, plan, spray, rho) -> tuple[float, float]:
    """The CV and the under-dosed area [m^2] over the raster's cells whose centres lie in the target."""
    m = dose_map(df, plan, spray, rho)
    on = m.dose[m.target]
    return float(np.std(on) / np.mean(on)), float(np.sum(on < UNDER * spray["rate"])) * m.cell**2


def _moved(sc, df, theta: float, shift: tuple[float, float]):
    c, s = math.cos(theta), math.sin(theta)
    out = df.copy()
    out["x"], out["y"] = c * df.x - s * df.y + shift[0], s * df.x + c * df.y + shift[1]
    out["alpha"] = df.alpha + theta
    f = dataclasses.asdict(sc.field)
    ox, oy = f["origin"]
    f["origin"] = [c * ox - s * oy + shift[0], s * ox + c * oy + shift[1]]
    f["heading"] += theta
    return out, plan_for(f, sc.path.margin * sc.mpc.omega_max, sc.spray.swath)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{'scenario':<16} {'samples':>8} {'run [s]':>8} {'metrics [s]':>11} {'share':>6} {'raster map [s]':>14}")
    runs = {}
    for name in ("field", "field-waypoints"):
        sc = load_scenario(name)
        r = simulate(sc)
        runs[name] = (sc, r)
        spray = dataclasses.asdict(sc.spray)
        maps, metrics = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            field_metrics(r.timeseries, sc.field_plan, spray, sc.parameters.rho)
            t1 = time.perf_counter()
            dose_map(r.timeseries, sc.field_plan, spray, sc.parameters.rho)
            metrics.append(t1 - t0)
            maps.append(time.perf_counter() - t1)
        wall = r.meta["wall_time_s"]
        print(
            f"{name:<16} {len(r.timeseries):>8} {wall:>8.2f} {statistics.median(metrics):>11.3f} "
            f"{100 * statistics.median(metrics) / wall:>5.1f}% {statistics.median(maps):>14.3f}"
        )
    sc, r = runs["field"]
    spray, rho = dataclasses.asdict(sc.spray), sc.parameters.rho
    print("\nthe built-in field's record, moved: lattice CV, under-dosed | raster CV, under-dosed")
    for label, theta, shift in (
        ("as run", 0.0, (0.0, 0.0)),
        ("37 deg, UTM", math.radians(37), (512_345.6, 5_612_345.7)),
    ):
        df, plan = (r.timeseries, sc.field_plan) if theta == 0 else _moved(sc, r.timeseries, theta, shift)
        f = field_metrics(df, plan, spray, rho)
        cv, under = _raster_figures(df, plan, spray, rho)
        print(
            f"{label:<12} {100 * f['dose_cv']:.2f} %, {f['under_dosed_m2']:.3f} m^2 | {100 * cv:.2f} %, {under:.3f} m^2"
        )


if __name__ == "__main__":
    main()
