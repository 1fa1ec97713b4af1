"""How fast the command line answers: the light verbs, and `cosim reproduce` end to end.

Usage: python benchmarks/cli_speed.py [--repeats 5] [--reproduce-repeats 3] [--fresh-venv]

Each figure is the median wall time of whole `cosim` processes (interpreter
start and imports included), run one after another on this machine:

- `cosim --help`, `cosim --version`, `cosim scenarios` (target: under 0.5 s);
- `cosim reproduce --out NEW_DIR` (target: at most 12 s), every scenario, the
  tables, the figures and the report.

With --fresh-venv the script first makes a new virtual environment, installs
the project into it with pip (not timed), and times that venv's *first*
`cosim reproduce` on its own: no byte-code or font cache of a previous run.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def timed(cmd: list[str], **kw) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)
    return time.perf_counter() - t0


def cosim_of(python: Path) -> str:
    exe = python.parent / "cosim"
    if not exe.exists():
        sys.exit(f"no cosim next to {python}; install the project first (pip install .)")
    return str(exe)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="runs of each light verb (default 5)")
    ap.add_argument("--reproduce-repeats", type=int, default=3, help="runs of cosim reproduce (default 3)")
    ap.add_argument("--fresh-venv", action="store_true", help="also time the first reproduce in a new venv")
    args = ap.parse_args()
    cosim = cosim_of(Path(sys.executable))
    rows = []
    for verb in (["--help"], ["--version"], ["scenarios"]):
        times = [timed([cosim, *verb]) for _ in range(args.repeats)]
        rows.append((f"cosim {' '.join(verb)}", statistics.median(times), max(times)))
    with tempfile.TemporaryDirectory() as tmp:
        times = [timed([cosim, "reproduce", "--out", str(Path(tmp) / f"r{k}")]) for k in range(args.reproduce_repeats)]
    rows.append(("cosim reproduce", statistics.median(times), max(times)))
    if args.fresh_venv:
        with tempfile.TemporaryDirectory() as tmp:
            venv = Path(tmp) / "venv"
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
            subprocess.run([venv / "bin" / "pip", "install", "-q", str(ROOT)], check=True)
            mpl = Path(tmp) / "mplconfig"  # a matplotlib with no font cache yet, as on a new machine
            env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "MPLCONFIGDIR": str(mpl), "HOME": tmp}
            first = timed([str(venv / "bin" / "cosim"), "reproduce", "--out", str(Path(tmp) / "r")], env=env)
            rows.append(("cosim reproduce, first run in a fresh venv", first, first))
            shutil.rmtree(mpl, ignore_errors=True)
    print(f"{'command':<46} {'median [s]':>10} {'max [s]':>8}")
    for name, med, worst in rows:
        print(f"{name:<46} {med:>10.2f} {worst:>8.2f}")


if __name__ == "__main__":
    main()
