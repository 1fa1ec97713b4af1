"""The figures the README and docs/performance.md quote, measured here and written into them.

Usage: python benchmarks/docs_figures.py [--repeats 3] [--check]

It measures, on this machine, one after another:

- `cosim reproduce --out NEW_DIR` as a whole process (median and max of
  ``--repeats``), and counts the runs and figures it wrote;
- the number of tests (`pytest --collect-only -q`);

and writes them, with the machine (cores, processor, load average before the
runs), the date and the commands, to ``docs/measured.json``. Then it rewrites
every span ``<!-- measured:NAME -->...<!-- /measured -->`` of the documents
in :data:`DOCUMENTS` from that file. ``--check`` rewrites nothing: it exits 1
when a document's spans differ from what ``docs/measured.json`` gives (the
suite runs the same check, tests/test_docs.py).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MEASURED = ROOT / "docs" / "measured.json"
DOCUMENTS = (ROOT / "README.md", ROOT / "docs" / "performance.md")
SPAN = re.compile(r"<!-- measured:([a-z_]+) -->(.*?)<!-- /measured -->", re.S)
COMMAND = "python benchmarks/docs_figures.py"


def render(name: str, m: dict) -> str:
    """The text of span ``name`` from the measured figures ``m``."""
    machine = f"{m['machine']['cores']} cores, load {m['machine']['load_before']:.1f} before"
    texts = {
        "reproduce": f"about {m['reproduce_s_median']:.0f} s",
        "reproduce_detail": (
            f"{m['runs']} runs, {m['figures']} figures and the report in {m['reproduce_s_median']:.1f} s "
            f"(median of {m['repeats']}, max {m['reproduce_s_max']:.1f} s; {machine}; {m['date']})"
        ),
        "runs_figures": f"{m['runs']} runs, {m['figures']} figures",
        "tests": f"{m['tests']} tests",
    }
    return texts[name]


def rewrite(text: str, m: dict) -> str:
    return SPAN.sub(lambda g: f"<!-- measured:{g.group(1)} -->{render(g.group(1), m)}<!-- /measured -->", text)


def measure(repeats: int) -> dict:
    cosim = str(Path(sys.executable).parent / "cosim")
    if not Path(cosim).exists():
        sys.exit(f"no cosim next to {sys.executable}; install the project first (pip install -e '.[test]')")
    load = os.getloadavg()[0]
    times, runs, figures = [], 0, 0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            out = Path(tmp) / f"r{k}"
            t0 = time.perf_counter()
            subprocess.run([cosim, "reproduce", "--out", str(out)], check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
            runs = sum(1 for d in out.iterdir() if (d / "timeseries.parquet").exists())
            figures = sum(1 for _ in (out / "figures").glob("*.png"))
    collected = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-o", "addopts="],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    tests = int(re.search(r"(\d+) tests? collected", collected).group(1))
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")), "?")
    return {
        "reproduce_s_median": round(statistics.median(times), 2),
        "reproduce_s_max": round(max(times), 2),
        "repeats": repeats,
        "runs": runs,
        "figures": figures,
        "tests": tests,
        "machine": {"cores": os.cpu_count(), "processor": cpu, "system": platform.platform(), "load_before": load},
        "date": datetime.date.today().isoformat(),
        "commands": {"reproduce": "cosim reproduce --out NEW_DIR", "tests": "pytest --collect-only -q", "all": COMMAND},
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="runs of cosim reproduce (default 3)")
    ap.add_argument("--check", action="store_true", help="only check the documents against docs/measured.json")
    args = ap.parse_args()
    if args.check:
        m = json.loads(MEASURED.read_text())
        stale = [str(d.relative_to(ROOT)) for d in DOCUMENTS if rewrite(d.read_text(), m) != d.read_text()]
        for d in stale:
            print(f"{d}: its measured figures differ from docs/measured.json; run {COMMAND}", file=sys.stderr)
        return 1 if stale else 0
    m = measure(args.repeats)
    MEASURED.write_text(json.dumps(m, indent=2) + "\n")
    for d in DOCUMENTS:
        d.write_text(rewrite(d.read_text(), m))
    print(json.dumps(m, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
