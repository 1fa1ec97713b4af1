"""The C controller's step: its dual active set against its interior point, and DAQP and OSQP on its QPs.

In one run on this machine (OSQP through cvxpygen's generated C).

    python benchmarks/c_step.py [--repeats 5] [--no-osqp] [--json FILE]

1. **The step alone.** benchmarks/c/mpc_harness.c over circle-feasible's 100 closed-loop measurements
   (``mpc_c.py``'s harness), built with the controller's flags twice: as shipped (the active set,
   fmu/c/mpc/qpas.c, with the interior point where it hands over) and with ``-DMPC_IPM_ONLY`` (the interior
   point alone, the controller before); the two builds interleaved; median and p95 [us].
2. **Every built-in scenario the C controller runs**, in closed loop with the controller as the host PIL program
   (``pil.target = "host"``: its own clock times each step and, again on a copy of its solver, the step's QP
   alone, data and solve). On each step's measurement two shadows: the Python MPC with Clarabel at tolerances of
   1e-12 (the oracle) and at its defaults (what ``controller = "ltv-mpc"`` runs); the applied duties' largest
   difference from each. DAQP (``daqp.solve``: its own setup and solve times) and OSQP through cvxpygen (the
   cvxpy problem's generated C, its own timer around parameters and solve; OSQP's default settings) solve each
   step's QP: the Python MPC's canonical data at the same measurement.

cvxpygen is not a dependency of the project (``pip install cvxpygen``; it compiles its module with cmake):
without it, or with ``--no-osqp``, the OSQP column is left out. The machine is shared and noisy: compare
within one run; the ratios are the figures to quote.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mpc_c import c_harness  # noqa: E402

from sprayer_cosim.cosim.config.c_support import c_unsupported  # noqa: E402
from sprayer_cosim.cosim.config.catalog import builtin_scenarios  # noqa: E402
from sprayer_cosim.cosim.config.scenario import load_scenario  # noqa: E402
from sprayer_cosim.cosim.control.mpc import LTVMPC  # noqa: E402
from sprayer_cosim.cosim.control.mpc.problem import shared_problem, structure_key  # noqa: E402
from sprayer_cosim.cosim.control.protocol import ControllerBase  # noqa: E402
from sprayer_cosim.cosim.control.qp import ORACLE_SETTINGS  # noqa: E402
from sprayer_cosim.cosim.errors import ScenarioError  # noqa: E402
from sprayer_cosim.cosim.sim.parts import make_controller  # noqa: E402
from sprayer_cosim.cosim.sim.runner import simulate  # noqa: E402


def oracle(sc) -> LTVMPC:
    """The Python MPC of ``sc`` with Clarabel at tolerances of 1e-12."""
    mpc = LTVMPC(sc.mpc, sc.model, sc.mode)
    mpc.solver = mpc._new_solver().with_settings(**ORACLE_SETTINGS)
    return mpc


class OSQPGen:
    """OSQP through cvxpygen: the C that cvxpygen generates from the MPC's cvxpy problem, one module per
    structure, compiled once into ``folder``."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.modules: dict = {}

    def module(self, sc):
        key = structure_key(sc.mpc, sc.mode)
        if key not in self.modules:
            from cvxpygen import cpg

            name = f"osqp{len(self.modules)}"
            problem = shared_problem(sc.mpc, sc.mode).problem
            for p in problem.parameters():
                if p.value is None:
                    p.value = np.zeros(p.shape)
            here = Path.cwd()
            os.chdir(self.folder)
            try:
                with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
                    cpg.generate_code(problem, code_dir=name, solver="OSQP", prefix=name, wrapper=True)
            finally:
                os.chdir(here)
            if str(self.folder) not in sys.path:
                sys.path.insert(0, str(self.folder))
            self.modules[key] = (name, importlib.import_module(f"{name}.cpg_module"))  # generate_code imported it
        return self.modules[key]

    def solve(self, sc, values: dict) -> tuple[float, int, str]:
        """OSQP's time on the QP of parameter ``values`` [s] (its own timer), its iterations and status."""
        prefix, mod = self.module(sc)
        upd, par = getattr(mod, f"{prefix}_cpg_updated")(), getattr(mod, f"{prefix}_cpg_params")()
        mod.set_solver_default_settings()
        for p, value in values.items():
            setattr(upd, p.name(), True)
            setattr(par, p.name(), list(np.ravel(value, order="F")))
        res = mod.solve(upd, par)
        return float(res.cpg_info.time), int(res.cpg_info.iter), str(res.cpg_info.status)


class Shadowed(ControllerBase):
    """The host PIL controller, with the oracle, the default Python MPC, DAQP and OSQP on each measurement."""

    def __init__(self, sc, osqp: OSQPGen | None):
        self.sc, self.osqp_gen = sc, osqp
        self.c = make_controller(sc)
        self.name = self.c.name
        self.exact, self.default = oracle(sc), LTVMPC(sc.mpc, sc.model, sc.mode)
        self.H: np.ndarray | None = None  # the QP's Hessian, constant
        self.du_exact, self.du_default, self.daqp_solve, self.daqp_total, self.osqp = [], [], [], [], []

    def solve(self, meas, ref):
        import daqp

        plan = self.c.solve(meas, ref)
        exact, default = self.exact.solve(meas, ref), self.default.solve(meas, ref)
        self.du_exact.append(float(np.abs(plan.u - exact.u).max()))
        self.du_default.append(float(np.abs(plan.u - default.u).max()))
        solver = self.default.solver
        if solver is not None:
            q, A, b = solver.data(self.default.parameter_values)
            if self.H is None:
                self.H = solver.hessian()
            m = A.shape[0]
            _, _, flag, info = daqp.solve(self.H, q, A.toarray(), b, np.full(m, -1e30), np.zeros(m, dtype=np.intc))
            if flag >= 1:
                self.daqp_solve.append(info["solve_time"])
                self.daqp_total.append(info["solve_time"] + info["setup_time"])
            if self.osqp_gen is not None:
                self.osqp.append(self.osqp_gen.solve(self.sc, self.default.parameter_values))
        return plan

    def report(self) -> dict:
        return self.c.report()

    def close(self) -> None:
        self.c.close()


def scenarios(names: list[str], osqp: OSQPGen | None) -> list[dict]:
    rows = []
    for name in names:
        try:
            sc = load_scenario(name, {"controller": "ltv-mpc-c", "pil.target": "host"})
        except ScenarioError as e:
            print(f"{name}: not run ({e})", file=sys.stderr)
            continue
        if c_unsupported(sc.mpc, sc.mode):
            continue
        ctl = Shadowed(sc, osqp)
        try:
            simulate(sc, controller=ctl)
        finally:
            ctl.close()
        pil = ctl.c
        us = np.array(pil.seconds) * 1e6
        qp = np.array(pil.qp_seconds) * 1e6
        row = {
            "scenario": name,
            "steps": len(us),
            "step_median_us": float(np.median(us)),
            "step_p95_us": float(np.percentile(us, 95)),
            "qp_median_us": float(np.median(qp)),
            "iterations_median": float(np.median(pil.iterations)),
            "iterations_max": int(max(pil.iterations)),
            "handed_to_interior_point": pil.handovers,
            "du_vs_oracle_max": max(ctl.du_exact),
            "du_vs_clarabel_default_max": max(ctl.du_default),
            "daqp_solve_median_us": float(np.median(ctl.daqp_solve)) * 1e6,
            "daqp_setup_solve_median_us": float(np.median(ctl.daqp_total)) * 1e6,
            "osqp_median_us": float(np.median([t for t, _, _ in ctl.osqp])) * 1e6 if ctl.osqp else None,
            "osqp_iterations_median": float(np.median([i for _, i, _ in ctl.osqp])) if ctl.osqp else None,
            "osqp_solved": sum(st == "solved" for _, _, st in ctl.osqp) if ctl.osqp else None,
        }
        rows.append(row)
        print(
            f"{name:18s} step {row['step_median_us']:6.1f} us (p95 {row['step_p95_us']:6.1f}), "
            f"QP {row['qp_median_us']:5.1f} us, "
            f"its {row['iterations_median']:.0f}/{row['iterations_max']}, to IPM {row['handed_to_interior_point']}; "
            f"|du| vs oracle {row['du_vs_oracle_max']:.1e}, vs Clarabel {row['du_vs_clarabel_default_max']:.1e}; "
            f"DAQP {row['daqp_solve_median_us']:.1f} us ({row['daqp_setup_solve_median_us']:.1f} with setup)"
            + (
                f", OSQP {row['osqp_median_us']:.1f} us ({row['osqp_iterations_median']:.0f} iterations, "
                f"{row['osqp_solved']} of {len(ctl.osqp)} solved)"
                if row["osqp_median_us"] is not None
                else ""
            ),
            flush=True,
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="rounds of the two harness builds, interleaved")
    ap.add_argument("--no-osqp", action="store_true", help="leave OSQP (cvxpygen) out")
    ap.add_argument("--scenarios", nargs="*", default=None, help="built-in scenarios (default: every one)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    rounds = {"active set": [], "interior point": []}
    for _ in range(args.repeats):
        rounds["active set"].append(c_harness(1))
        rounds["interior point"].append(c_harness(1, ("-DMPC_IPM_ONLY",)))
    harness = {
        k: {
            "median_us": float(np.median([r["median_us"] for r in v])),
            "p95_us": float(np.median([r["p95_us"] for r in v])),
            "iterations": v[0]["iterations"],
        }
        for k, v in rounds.items()
    }
    a, i = harness["active set"], harness["interior point"]
    print(
        f"the step alone (circle-feasible, {args.repeats} rounds): active set median {a['median_us']:.1f} us "
        f"(p95 {a['p95_us']:.1f}), interior point {i['median_us']:.1f} us (p95 {i['p95_us']:.1f}): "
        f"{i['median_us'] / a['median_us']:.1f}x; iterations a step {a['iterations']:.2f} against {i['iterations']:.2f}"
    )
    osqp = None
    if not args.no_osqp:
        try:
            import cvxpygen  # noqa: F401
        except ImportError:
            print("OSQP left out: pip install cvxpygen", file=sys.stderr)
        else:
            tmp = tempfile.mkdtemp(prefix="cpg-")
            osqp = OSQPGen(Path(tmp))
    rows = scenarios(args.scenarios or builtin_scenarios(), osqp)
    if args.json:
        args.json.write_text(json.dumps({"harness": harness, "scenarios": rows}, indent=2))


if __name__ == "__main__":
    main()
