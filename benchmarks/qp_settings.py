"""What the MPC's Clarabel settings (``cosim.qp.SETTINGS``) cost in accuracy and buy in time, per built-in scenario.

    python benchmarks/qp_settings.py [--rounds 3]

Each scenario runs in closed loop with Clarabel's defaults and with our
settings, interleaved over the rounds; prints the largest difference of the
applied duties between the two (round 1), and the median Clarabel iterations
and controller time per step of each.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from sprayer_cosim.cosim import mpc, qp
from sprayer_cosim.cosim.catalog import builtin_scenarios
from sprayer_cosim.cosim.runner import simulate
from sprayer_cosim.cosim.scenario import load_scenario

OURS = dict(qp.SETTINGS)


def _run(name: str, settings: dict) -> tuple[np.ndarray, float, float]:
    qp.SETTINGS.clear()
    qp.SETTINGS.update(settings)
    mpc._structure_cache().clear()  # compiled anew, with these settings
    sc = load_scenario(name)
    ctl = mpc.LTVMPC(sc.mpc, sc.parameters, sc.mode)
    iterations = []
    solve = ctl._solve_qp

    def counted():
        status = solve()
        iterations.append(ctl._compiled.iterations)
        return status

    ctl._solve_qp = counted
    r = simulate(sc, controller=ctl)
    return r.timeseries[["u_L", "u_R"]].to_numpy(), float(np.median(iterations)), r.meta["solve_time_median_s"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(f"our settings: {OURS}")
    head = f"{'scenario':<18} {'max |du|':>9} {'iterations default/ours':>24} {'step default/ours [ms]':>23}"
    print(f"{head} {'ratio':>6}")
    for name in builtin_scenarios():
        times: dict[str, list[float]] = {"default": [], "ours": []}
        duties, its = {}, {}
        for _ in range(args.rounds):
            for label, settings in (("default", {}), ("ours", OURS)):
                u, it, step = _run(name, settings)
                duties.setdefault(label, u)
                its[label] = it
                times[label].append(step)
        d, o = (statistics.median(times[k]) for k in ("default", "ours"))
        du = float(np.abs(duties["default"] - duties["ours"]).max())
        print(
            f"{name:<18} {du:>9.1e} {its['default']:>11.0f} / {its['ours']:<10.0f} "
            f"{1e3 * d:>10.3f} / {1e3 * o:<10.3f} {d / o:>6.2f}"
        )
    qp.SETTINGS.clear()
    qp.SETTINGS.update(OURS)


if __name__ == "__main__":
    main()
