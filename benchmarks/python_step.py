"""The Python MPC's step by part, Clarabel against DAQP (``mpc.solver``), on the calls of recorded closed loops.

    python benchmarks/python_step.py [--rounds 5] [scenario ...]

Each scenario runs once in closed loop (with Clarabel) to record its
controller calls (measurements and reference); then, for each solver in
turn and each round, a fresh controller replays those calls in order, timed
by part: the stages (reference, steady state, error state, the affine map of
the step's inputs), the cost and parameter values (the position errors, the
Hessian, its Cholesky factor, the values written into the QP's parameter
vector), the QP (its data and the solve) and the plan (the moves, the slack,
the applied duty, and the rest: the mass check, the safe stop's). Prints per
scenario and solver the medians over the steps (median of the rounds), and how far each solver's applied duties are from
Clarabel's at tolerances of 1e-12 on the same calls (the oracle). The step
in the closed loop, with the FMU between steps, is ``benchmarks/peers.py``'s.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.control.qp import ORACLE_SETTINGS
from sprayer_cosim.cosim.sim.runner import simulate

PARTS = ("stages", "cost", "qp", "plan")
SCENARIOS = ["velocity-step", "circle-feasible", "circle", "eight", "field"]


class _Timed(LTVMPC):
    """LTVMPC with its step's parts timed (the same methods, a clock around each)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.times: dict[str, list[float]] = {k: [] for k in (*PARTS, "step")}

    def _stages(self, ref, meas, z0):
        t = time.perf_counter()
        out = super()._stages(ref, meas, z0)
        self._t_stages = time.perf_counter() - t
        return out

    def _pose(self, stages, ref):
        t = time.perf_counter()
        super()._pose(stages, ref)
        self._t_cost = time.perf_counter() - t

    def _solve_qp(self):
        t = time.perf_counter()
        out = super()._solve_qp()
        self._t_qp = time.perf_counter() - t
        return out

    def solve(self, meas, ref):
        self._t_stages = self._t_cost = self._t_qp = 0.0
        plan = super().solve(meas, ref)
        parts = {"stages": self._t_stages, "cost": self._t_cost, "qp": self._t_qp}
        parts["plan"] = plan.solve_time - sum(parts.values())
        for k, v in parts.items():
            self.times[k].append(v)
        self.times["step"].append(plan.solve_time)
        return plan


def record(name: str) -> list:
    """The controller calls of the scenario's closed loop."""
    calls = []

    class Recording(LTVMPC):
        def solve(self, meas, ref):
            calls.append((dict(meas), ref))
            return super().solve(meas, ref)

    sc = load_scenario(name)
    simulate(sc, controller=Recording(sc.mpc, sc.parameters, sc.mode))
    return calls


def replay(name: str, calls: list, solver: str | None) -> tuple[dict[str, float], np.ndarray]:
    """Median time per part over the calls [s], and the applied duties; ``solver`` None: the oracle."""
    sc = load_scenario(name)
    config = sc.mpc if solver is None else dataclasses.replace(sc.mpc, solver=solver)
    ctl = _Timed(config, sc.parameters, sc.mode)
    if solver is None:
        ctl.solver = ctl._new_solver().with_settings(**ORACLE_SETTINGS)
    duties = np.array([ctl.solve(meas, ref).u for meas, ref in calls])
    return {k: float(np.median(v)) for k, v in ctl.times.items()}, duties


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="replays per scenario and solver; figures are medians")
    ap.add_argument("scenarios", nargs="*", default=SCENARIOS)
    args = ap.parse_args(argv)
    head = " ".join(f"{k + ' [us]':>12}" for k in (*PARTS, "step"))
    print(f"{'scenario':<16} {'solver':<9} {head}  duties vs oracle")
    for name in args.scenarios:
        calls = record(name)
        replay(name, calls[:5], "clarabel")  # warm-up: the problem's compilation
        _, oracle = replay(name, calls, None)
        for solver in ("clarabel", "daqp"):
            rounds = [replay(name, calls, solver) for _ in range(args.rounds)]
            med = {k: statistics.median(r[0][k] for r in rounds) for k in (*PARTS, "step")}
            dev = float(np.abs(rounds[0][1] - oracle).max())
            row = " ".join(f"{1e6 * med[k]:>12.1f}" for k in (*PARTS, "step"))
            print(f"{name:<16} {solver:<9} {row}  {dev:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
