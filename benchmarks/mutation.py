"""Mutation score of one module against its tests, measured by mutmut (``pip install mutmut``).

    python benchmarks/mutation.py analysis/metrics.py tests/test_metrics.py [more test files]

mutmut copies the source into ``mutants/`` and imports it from there; this project's folders install as
``sprayer_cosim.<folder>`` (an editable install maps that name to the checkout), so the script first copies the
checkout into a temporary folder laid out as the installed package (``sprayer_cosim/analysis/...``), points
mutmut at the one module, runs the given tests against every mutant, and prints the counts and the score: killed
over all mutants, and killed over the mutants that the tests reach. The survivors are listed by function.
"""

from __future__ import annotations

import argparse
import collections
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = ("models", "fmu", "cosim", "analysis")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("module", help="the module to mutate, as a path in the checkout (analysis/metrics.py)")
    ap.add_argument("tests", nargs="+", help="the test files to run against each mutant")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (to browse the mutants)")
    ap.add_argument(
        "--deselect",
        action="append",
        default=[],
        metavar="NODEID",
        help="a test to leave out (one that reads the module's own source, which mutmut rewrites)",
    )
    args = ap.parse_args()
    mutmut = Path(sys.executable).parent / "mutmut"
    if not mutmut.exists():
        sys.exit("mutmut is not installed here: pip install mutmut")
    module = Path(args.module)
    if module.parts[0] not in FOLDERS or not (ROOT / module).is_file():
        sys.exit(f"{module}: not a module of {', '.join(FOLDERS)}")
    work = Path(tempfile.mkdtemp(prefix="mutation-"))
    try:
        pkg = work / "sprayer_cosim"
        pkg.mkdir()
        (pkg / "__init__.py").write_text("")
        for folder in FOLDERS:
            shutil.copytree(ROOT / folder, pkg / folder, ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copytree(ROOT / "tests", work / "tests", ignore=shutil.ignore_patterns("__pycache__"))
        for extra in ("docs", "examples", "benchmarks"):  # what some tests read (the scenario reference page, ...)
            shutil.copytree(ROOT / extra, work / extra, ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copy2(ROOT / "README.md", work / "README.md")
        target = Path("sprayer_cosim") / module
        others = [str(p.relative_to(work)) for p in (pkg / module.parts[0]).rglob("*.py") if p != work / target]
        tests = ", ".join(f'"{t}"' for t in args.tests)
        deselect = ", ".join(f'"--deselect", "{d}"' for d in args.deselect)
        (work / "pyproject.toml").write_text(
            "[tool.mutmut]\n"
            f'source_paths = ["{target.parent}"]\n'
            'also_copy = ["tests", "sprayer_cosim", "docs", "examples", "benchmarks", "README.md"]\n'
            f"pytest_add_cli_args_test_selection = [{tests}]\n"
            f"pytest_add_cli_args = [{deselect}]\n"
            f"do_not_mutate = [{', '.join(repr(o).replace(chr(39), chr(34)) for o in others)}]\n"
        )
        subprocess.run([str(mutmut), "run", "--max-children", "2"], cwd=work, capture_output=True, check=False)
        out = subprocess.run([str(mutmut), "results", "--all", "true"], cwd=work, capture_output=True, text=True)
        status = collections.Counter()
        survivors = collections.Counter()
        for line in out.stdout.splitlines():
            m = re.match(r"\s*(\S+)__mutmut_\d+: (.+)", line)
            if m:
                status[m.group(2)] += 1
                if m.group(2) != "killed":
                    survivors[m.group(1).rsplit(".", 1)[-1].removeprefix("x_")] += 1
        total = sum(status.values())
        if not total:
            sys.exit(f"mutmut produced no results:\n{out.stdout[-2000:]}{out.stderr[-2000:]}")
        killed, untested = status["killed"], status["no tests"]
        print(
            f"{module} against {' '.join(args.tests)}: {total} mutants, "
            + ", ".join(f"{v} {k}" for k, v in status.items())
        )
        print(
            f"score: {100 * killed / total:.1f} % of all mutants, {100 * killed / (total - untested):.1f} % of those "
            "the tests reach"
        )
        print("not killed, by function: " + ", ".join(f"{f} {n}" for f, n in survivors.most_common()))
    finally:
        if args.keep:
            print(f"kept: {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
