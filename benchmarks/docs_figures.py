"""The figures the README and docs/performance.md quote, measured here and written into them.

Usage: python benchmarks/docs_figures.py [--repeats 3] [--suite] [--check]

It measures, on this machine, one after another:

- `cosim reproduce --out NEW_DIR` as a whole process (median and max of
  ``--repeats``), and counts the runs and figures it wrote;
- the number of tests (`pytest --collect-only -q`);
- with ``--suite`` (some 15 minutes): the README's install into a fresh
  virtual environment (`pip install .`, then the test extra), the fast subset
  (`pytest -q -m "not slow"`) and the whole suite (`pytest -q`), each with the
  load average before it; without it, the figures of the last ``--suite``
  run are kept;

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
DOCUMENTS = (ROOT / "README.md", ROOT / "docs" / "performance.md", ROOT / "CONTRIBUTING.md")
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
    s = m.get("suite")
    if s:
        at = f"{m['machine']['cores']} cores, {s['date']}"
        texts |= {
            "install": (
                f"{_minutes(s['install_s'])} with pip's download cache warm (load {s['install_load']:.1f} before; {at})"
            ),
            "install_test": f"{_minutes(s['install_test_s'])}",
            "suite_fast": (
                f"{s['fast_tests']} tests in {_minutes(s['fast_s'])} (load {s['fast_load']:.1f} before; {at})"
            ),
            "suite_full": (
                f"{s['full_tests']} tests in {_minutes(s['full_s'])} (load {s['full_load']:.1f} before; {at})"
            ),
        }
    return texts[name]


def _minutes(seconds: float) -> str:
    m, s = divmod(round(seconds), 60)
    return f"{m} min {s:02d} s" if m else f"{s} s"


def _timed(cmd: list[str], cwd: Path, env: dict | None = None) -> tuple[float, float, str]:
    """(wall seconds, the load average before, stdout) of a command that must succeed."""
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return time.perf_counter() - t0, load, proc.stdout


def measure_suite() -> dict:
    """The README's install into a fresh venv, then the fast subset and the whole suite in the checkout's venv."""
    counted = re.compile(r"(\d+) (?:passed|skipped)")
    with tempfile.TemporaryDirectory() as tmp:
        venv = Path(tmp) / "venv"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        pip = str(venv / "bin" / "pip")
        install, install_load, _ = _timed([pip, "install", "-q", "."], ROOT)
        extra, _, _ = _timed([pip, "install", "-q", ".[test]"], ROOT)
    # the docs' own check of these figures is stale while they are measured: it alone is left out
    stale = "tests/test_docs.py::test_the_measured_figures_of_the_docs_are_those_of_docs_measured_json"
    pytest = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--deselect", stale]
    fast, fast_load, out_fast = _timed([*pytest, "-m", "not slow"], ROOT)
    full, full_load, out_full = _timed(pytest, ROOT)
    return {
        "install_s": round(install, 1),
        "install_load": install_load,
        "install_test_s": round(extra, 1),
        "fast_s": round(fast, 1),
        "fast_load": fast_load,
        "fast_tests": sum(int(n) for n in counted.findall(out_fast.splitlines()[-1])) + 1,  # and the one left out
        "full_s": round(full, 1),
        "full_load": full_load,
        "full_tests": sum(int(n) for n in counted.findall(out_full.splitlines()[-1])) + 1,
        "date": datetime.date.today().isoformat(),
        "commands": {
            "install": "pip install . (a fresh venv), then pip install '.[test]'",
            "fast": 'pytest -q -m "not slow"',
            "full": "pytest -q",
        },
    }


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
    ap.add_argument("--suite", action="store_true", help="also time the install, the fast subset and the suite")
    ap.add_argument("--check", action="store_true", help="only check the documents against docs/measured.json")
    args = ap.parse_args()
    if args.check:
        m = json.loads(MEASURED.read_text())
        stale = [str(d.relative_to(ROOT)) for d in DOCUMENTS if rewrite(d.read_text(), m) != d.read_text()]
        for d in stale:
            print(f"{d}: its measured figures differ from docs/measured.json; run {COMMAND}", file=sys.stderr)
        return 1 if stale else 0
    m = measure(args.repeats)
    old = json.loads(MEASURED.read_text()) if MEASURED.exists() else {}
    suite = measure_suite() if args.suite else old.get("suite")
    if suite:
        m["suite"] = suite
    MEASURED.write_text(json.dumps(m, indent=2) + "\n")
    for d in DOCUMENTS:
        d.write_text(rewrite(d.read_text(), m))
    print(json.dumps(m, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
