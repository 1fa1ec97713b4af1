"""Our MPC against do-mpc and python-control on the same FMU, master loop, scenarios, horizons and bounds.

    python benchmarks/peers.py [--json FILE] [--pc-duration S] [--scenarios ...]

Every controller drives SprayerRobot.fmu through ``cosim.sim.runner.simulate``
on velocity-step, circle-feasible and circle, in one run, so machine drift
cancels in the ratios (peer time over ours). Per controller and scenario:
median and p95 controller time per step, closed-loop wall time, IAE of the
position error and of the velocity errors, and how far |v|, |omega| went
beyond the 1.2 bound. python-control takes about 0.2 s per step, so
``--pc-duration`` can shorten its runs (its rows then say so).
Needs ``pip install '.[peers]'`` (do-mpc, CasADi).
"""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.control.peers import DoMPC, PythonControlMPC
from sprayer_cosim.cosim.sim.runner import simulate

SCENARIOS = ["velocity-step", "circle-feasible", "circle"]


def _ours_daqp(config, params, mode):
    """Our MPC with mpc.solver = "daqp": the same problem, DAQP's dual active set instead of Clarabel."""
    import dataclasses

    return LTVMPC(dataclasses.replace(config, solver="daqp"), params, mode)


CONTROLLERS = {"ours": LTVMPC, "ours (DAQP)": _ours_daqp, "do-mpc": DoMPC, "python-control": PythonControlMPC}
TARGETS = {"median_ms": 0.3, "p95_ms": 0.5, "wall_10s_s": 0.06, "speedup_vs_do_mpc": 40.0, "iae_margin": 0.10}
DAQP_MEDIAN_MS = 0.15  # issue 30: the Python step with mpc.solver = "daqp"


def measure(controller: str, scenario: str, duration: float | None = None) -> dict:
    sc = load_scenario(scenario, {"duration": duration} if duration else None)
    ctl = CONTROLLERS[controller](sc.mpc, sc.parameters, sc.mode)
    r = simulate(sc, controller=ctl)
    df = r.timeseries
    t = df["time"].to_numpy()
    st = df["solve_time"].dropna().to_numpy()
    mpc = sc.mpc
    return {
        "controller": controller,
        "scenario": scenario,
        "duration_s": sc.duration,
        "median_ms": 1e3 * float(np.median(st)),
        "p95_ms": 1e3 * float(np.percentile(st, 95)),
        "wall_s": r.meta["wall_time_s"],
        "iae_position": float(np.trapezoid(np.hypot(df["e_x"], df["e_y"]), t)),
        "iae_v": float(np.trapezoid(np.abs(df["e_v"]), t)),
        "iae_omega": float(np.trapezoid(np.abs(df["e_omega"]), t)),
        "v_excess": max(0.0, float(df["v"].abs().max()) - mpc.v_max),
        "omega_excess": max(0.0, float(df["omega"].abs().max()) - mpc.omega_max),
        "failures": r.meta["solver_failures"],
    }


def targets(rows: list[dict]) -> list[tuple[str, bool, str]]:
    """Issue 17's targets for ours (and, where measured, ours with DAQP), and issue 30's for ours with DAQP."""
    by = {(r["controller"], r["scenario"]): r for r in rows}
    out = []
    for sc in sorted({r["scenario"] for r in rows}):
        dm = by.get(("do-mpc", sc))
        for name in ("ours", "ours (DAQP)"):
            ours = by.get((name, sc))
            if ours is None:
                continue
            who = f"{sc}, {name}"
            wall10 = ours["wall_s"] * 10.0 / ours["duration_s"]
            med, p95 = ours["median_ms"], ours["p95_ms"]
            out.append((f"{who}: median <= {TARGETS['median_ms']:g} ms", med <= TARGETS["median_ms"], f"{med:.3f} ms"))
            out.append((f"{who}: p95 <= {TARGETS['p95_ms']:g} ms", p95 <= TARGETS["p95_ms"], f"{p95:.3f} ms"))
            wall_target = TARGETS["wall_10s_s"]
            out.append((f"{who}: 10 s closed loop <= {wall_target:g} s", wall10 <= wall_target, f"{wall10:.3f} s"))
            if name == "ours (DAQP)":
                ok = med <= DAQP_MEDIAN_MS
                out.append((f"{who}: median <= {DAQP_MEDIAN_MS:g} ms (issue 30)", ok, f"{med:.3f} ms"))
            if dm is not None:
                ratio = dm["median_ms"] / med
                out.append(
                    (
                        f"{who}: >= {TARGETS['speedup_vs_do_mpc']:g}x faster than do-mpc",
                        ratio >= TARGETS["speedup_vs_do_mpc"],
                        f"{ratio:.1f}x",
                    )
                )
                if sc != "circle":  # the paper's circle is infeasible: no quality target there
                    for k in ("iae_position", "iae_v") if sc != "velocity-step" else ("iae_v", "iae_omega"):
                        rel = ours[k] / dm[k] - 1.0
                        out.append(
                            (f"{who}: {k} within +10 % of do-mpc", rel <= TARGETS["iae_margin"], f"{100 * rel:+.1f} %")
                        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="FILE", help="also write the rows, ratios and targets as JSON")
    ap.add_argument("--pc-duration", type=float, default=None, help="python-control's run length [s] (default: full)")
    ap.add_argument("--scenarios", nargs="*", default=SCENARIOS)
    ap.add_argument("--controllers", nargs="*", default=list(CONTROLLERS))
    ap.add_argument(
        "--repeats", type=int, default=3, help="runs of ours and do-mpc per scenario; timings are their medians"
    )
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    # warm-up: imports, FMU extraction, first canonicalisation (not timed)
    simulate(load_scenario("velocity-step", {"duration": 0.5}))
    rows = []
    for sc in args.scenarios:
        for name in args.controllers:
            dur = args.pc_duration if name == "python-control" else None
            n = 1 if name == "python-control" else args.repeats  # python-control takes ~15 s a run
            reps = [measure(name, sc, dur) for _ in range(n)]
            row = dict(reps[0])
            for key in ("median_ms", "p95_ms", "wall_s"):  # the machine is shared: the median of the runs
                row[key] = float(np.median([r[key] for r in reps]))
            row["runs"] = n
            rows.append(row)
            print(f"  done {name} on {sc}", file=sys.stderr)
    ours = {r["scenario"]: r for r in rows if r["controller"] == "ours"}
    head = (
        f"{'scenario':<16} {'controller':<15} {'sim [s]':>7} {'median [ms]':>11} {'p95 [ms]':>9} {'x ours':>7} "
        f"{'wall [s]':>8} {'IAE pos':>8} {'IAE v':>7} {'IAE w':>7} {'v exc':>6} {'w exc':>6} {'fail':>4}"
    )
    print(head)
    for r in rows:
        o = ours.get(r["scenario"])
        r["time_ratio_vs_ours"] = r["median_ms"] / o["median_ms"] if o else None
        ratio = f"{r['time_ratio_vs_ours']:.1f}" if o else "-"
        print(
            f"{r['scenario']:<16} {r['controller']:<15} {r['duration_s']:>7.1f} {r['median_ms']:>11.3f} "
            f"{r['p95_ms']:>9.3f} {ratio:>7} {r['wall_s']:>8.2f} {r['iae_position']:>8.3f} {r['iae_v']:>7.3f} "
            f"{r['iae_omega']:>7.3f} {r['v_excess']:>6.3f} {r['omega_excess']:>6.3f} {r['failures']:>4}"
        )
    checks = targets(rows)
    print("\ntargets (issue 17, issue 30's for DAQP; the IAE margins from issue 7):")
    for what, ok, value in checks:
        print(f"  {'PASS' if ok else 'FAIL'}  {what}: {value}")
    if args.json:
        from pathlib import Path

        from sprayer_cosim.cosim.sim.results import write_json

        write_json(Path(args.json), {"rows": rows, "targets": [dict(what=w, ok=o, value=v) for w, o, v in checks]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
