"""A/B of the MPC step and the closed loop: another checkout of this project (an older commit) against this one.

    git worktree add /tmp/old 97507d9      # any commit since the one import namespace
    python benchmarks/closed_loop_ab.py /tmp/old [--rounds 5] [--solver daqp] [scenario ...]

The machines are shared and noisy (figures up to 2x apart from one minute to
the next), so the two are measured in one run, interleaved: each round runs,
in a fresh process per checkout, every scenario once for its wall time and
then replays the run's controller calls in a tight loop for the step time
(the same inputs for both checkouts' controllers: the calls of this
checkout's run). Prints per scenario the medians of both and their ratio.
``--solver daqp`` runs both with ``mpc.solver = "daqp"`` (the older checkout
must have it).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

CODE = """
import dataclasses, json, pickle, sys, time
import numpy as np
{path}
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.sim.runner import run_scenario
from sprayer_cosim.cosim.config.scenario import load_scenario
calls = pickle.load(open({calls!r}, "rb"))
run_scenario("circle-feasible", duration=0.5)  # warm-up: imports, FMU, the first canonicalisation
out = {{}}
for name, seq in calls.items():
    wall = run_scenario(name, {{"mpc.solver": {solver!r}}}).meta["wall_time_s"]
    sc = load_scenario(name)
    ctl = LTVMPC(dataclasses.replace(sc.mpc, solver={solver!r}), sc.parameters, sc.mode)
    steps = []
    for meas, ref in seq:
        t = time.perf_counter()
        ctl.solve(meas, ref)
        steps.append(time.perf_counter() - t)
    out[name] = (wall, float(np.median(steps)), float(np.percentile(steps, 95)))
print(json.dumps(out))
"""

RECORD = """
import pickle
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.cosim.config.scenario import load_scenario
calls = {{}}
for name in {names!r}:
    sc = load_scenario(name)
    seq = calls[name] = []

    class Recording(LTVMPC):
        def solve(self, meas, ref):
            seq.append((dict(meas), ref))
            return super().solve(meas, ref)

    simulate(sc, controller=Recording(sc.mpc, sc.parameters, sc.mode))
pickle.dump(calls, open({calls!r}, "wb"))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="the other checkout (a git worktree of an older commit)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--solver", default="clarabel", choices=("clarabel", "daqp"), help="mpc.solver of both")
    ap.add_argument("scenarios", nargs="*")
    args = ap.parse_args()
    from sprayer_cosim.cosim.config.catalog import builtin_scenarios

    names = args.scenarios or builtin_scenarios()
    old = args.old.resolve()
    with tempfile.TemporaryDirectory() as tmp:
        calls = str(Path(tmp) / "calls.pkl")
        subprocess.run([sys.executable, "-c", RECORD.format(names=names, calls=calls)], check=True, cwd="/")
        # the old checkout imported from its folder: a sprayer_cosim/ of links to its four folders
        shim = Path(tmp) / "old"
        (shim / "sprayer_cosim").mkdir(parents=True)
        (shim / "sprayer_cosim" / "__init__.py").write_text("")
        for part in ("models", "fmu", "cosim", "analysis"):
            (shim / "sprayer_cosim" / part).symlink_to(old / part)
        variants = {"old": f"sys.path.insert(0, {str(shim)!r})", "new": ""}
        res: dict[str, list[dict]] = {k: [] for k in variants}
        for _ in range(args.rounds):  # interleaved: machine drift hits both alike
            for name, path in variants.items():
                code = CODE.format(path=path, calls=calls, solver=args.solver)
                out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/")
                res[name].append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(
        f"{'scenario':<18} {'step old/new [ms]':>18} {'ratio':>6} {'p95 old/new [ms]':>17} "
        f"{'10 s wall old/new [ms]':>23} {'ratio':>6}"
    )
    for n in names:
        med = {k: [statistics.median(r[n][i] for r in res[k]) for i in range(3)] for k in res}
        (wo, so, po), (wn, sn, pn) = med["old"], med["new"]
        print(
            f"{n:<18} {1e3 * so:>8.3f} / {1e3 * sn:<7.3f} {so / sn:>6.2f} {1e3 * po:>7.3f} / {1e3 * pn:<7.3f} "
            f"{1e3 * wo:>11.1f} / {1e3 * wn:<9.1f} {wo / wn:>6.2f}"
        )


if __name__ == "__main__":
    main()
