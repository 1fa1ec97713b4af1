"""A/B of batch throughput: another checkout of this project (an older commit) against this one, in one run.

    git worktree add /tmp/old 887d931      # any earlier commit
    python benchmarks/batch_ab.py /tmp/old [--rounds 3]

Each round runs the 40-run examples/noise-montecarlo.toml sweep (circle-feasible, 10 s runs, no time series)
on 2 local workers with the old code and then with this one, each in a fresh process; prints both medians and
their ratio. The old checkout is imported from its folder, under its own package names.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from pathlib import Path

CODE = """
import sys, tempfile, time
from pathlib import Path
sys.path.insert(0, {root!r})
try:
    from sprayer_cosim.cosim.batch import load_sweep, run_batch
except ImportError:  # before the one import namespace
    from cosim.batch import load_sweep, run_batch
sweep = load_sweep({sweep!r})
with tempfile.TemporaryDirectory() as tmp:
    t0 = time.perf_counter()
    run_batch(sweep, Path(tmp) / "o", workers=2, progress=False, timeseries=False)
    print(time.perf_counter() - t0)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="the other checkout (a git worktree of an older commit)")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    here = Path(__file__).resolve().parent.parent
    sweep = here / "examples" / "noise-montecarlo.toml"
    variants = {"old": args.old.resolve(), "new": None}
    walls: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(args.rounds):  # interleaved: machine drift hits both alike
        for name, root in variants.items():
            code = CODE.format(root=str(root) if root else "", sweep=str(sweep))
            if root is None:
                code = code.replace("sys.path.insert(0, '')\n", "")
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/")
            walls[name].append(float(out.stdout.strip().splitlines()[-1]))
    for name, w in walls.items():
        med = statistics.median(w)
        print(f"{name}: {', '.join(f'{x:.2f}' for x in w)} s; median {med:.2f} s, {60 * 40 / med:.0f} runs/min")
    print(f"new / old throughput: {statistics.median(walls['old']) / statistics.median(walls['new']):.2f}x")


if __name__ == "__main__":
    main()
