"""A/B of batch throughput: another checkout of this project (an older commit) against this one, in one run.

    git worktree add /tmp/old 887d931      # any earlier commit, before or since the one import namespace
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
import tempfile
from pathlib import Path

CODE = """
import sys, tempfile, time
from pathlib import Path
{path}
if {namespace!r}:
    from sprayer_cosim.cosim.batch.run import run_batch
    from sprayer_cosim.cosim.batch.sweep import load_sweep
else:  # before the one import namespace: the checkout's own top-level packages
    from cosim.batch.run import load_sweep, run_batch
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
    old = args.old.resolve()
    with tempfile.TemporaryDirectory() as tmp:
        if "sprayer_cosim" in (old / "cosim" / "batch.py").read_text():
            # a checkout since the one import namespace: a sprayer_cosim/ of links to its four folders
            shim = Path(tmp) / "sprayer_cosim"
            shim.mkdir()
            (shim / "__init__.py").write_text("")
            for part in ("models", "fmu", "cosim", "analysis"):
                (shim / part).symlink_to(old / part)
            old_code = CODE.format(path=f"sys.path.insert(0, {tmp!r})", namespace=True, sweep=str(sweep))
        else:
            old_code = CODE.format(path=f"sys.path.insert(0, {str(old)!r})", namespace=False, sweep=str(sweep))
        variants = {"old": old_code, "new": CODE.format(path="", namespace=True, sweep=str(sweep))}
        walls: dict[str, list[float]] = {k: [] for k in variants}
        for _ in range(args.rounds):  # interleaved: machine drift hits both alike
            for name, code in variants.items():
                out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd="/")
                walls[name].append(float(out.stdout.strip().splitlines()[-1]))
    for name, w in walls.items():
        med = statistics.median(w)
        print(f"{name}: {', '.join(f'{x:.2f}' for x in w)} s; median {med:.2f} s, {60 * 40 / med:.0f} runs/min")
    print(f"new / old throughput: {statistics.median(walls['old']) / statistics.median(walls['new']):.2f}x")


if __name__ == "__main__":
    main()
