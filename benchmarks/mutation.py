"""Mutation scores of the project's modules against their tests, measured by mutmut (``pip install mutmut==3.10.0``).

    python benchmarks/mutation.py                       # every module of SUITES, one after the other
    python benchmarks/mutation.py models/plant.py       # one of them, with its tests from SUITES
    python benchmarks/mutation.py analysis/metrics.py tests/analysis/test_metrics.py   # any module, against given tests
    python benchmarks/mutation.py --page > docs/mutation.md                   # the equivalent mutants' page

mutmut copies the source into ``mutants/`` and imports it from there; this project's folders install as
``sprayer_cosim.<folder>`` (an editable install maps that name to the checkout), so the script first copies the
checkout into a temporary folder laid out as the installed package (``sprayer_cosim/analysis/...``), points
mutmut at the one module (or at some of its functions), runs the tests against every mutant, and prints the
counts and three scores: killed (the tests failed, hung or crashed) over all mutants, over the mutants the tests
reach, and over the mutants that are not equivalent. A mutant is equivalent when no input can tell it from the
original; ``mutation_equivalent.toml`` lists those, each with why. Every survivor that is not listed there is
printed with its change: a test to write, or a mutant to judge. A listed mutant that the tests now kill is printed
too (the list is stale).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import fnmatch
import importlib.metadata
import json
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FOLDERS = ("models", "fmu", "cosim", "analysis")
EQUIVALENT = Path(__file__).with_name("mutation_equivalent.toml")
MUTMUT = "3.10.0"  # the version whose numbering of the mutants EQUIVALENT uses
EXTRAS = ("docs", "examples", "benchmarks", "fmu")  # copied beside the tests as well: some tests read them


@dataclass(frozen=True)
class Suite:
    module: str
    tests: tuple[str, ...]
    functions: tuple[str, ...] = ()  # only these functions' mutants (fnmatch patterns on "Class.method"); all if ()
    deselect: tuple[str, ...] = ()  # tests to leave out (one that reads the module's own source, which mutmut rewrites)


#: the configuration's tests (the tracer reads the module's own source, which mutmut rewrites: left out)
CONFIG_TESTS = (
    "tests/cosim/config/test_scenario_validation.py",
    "tests/cosim/config/test_schema.py",
    "tests/cosim/config/test_settings_check.py",
    "tests/cosim/config/test_scenario_defaults.py",
)
CONFIG_TRACER = f"{CONFIG_TESTS[0]}::test_every_refusal_of_the_scenario_code_has_a_case_here"

#: What the project measures, and against which tests. Of the MPC: the condensing, which builds the QP's data each
#: step from the model, and the problem's definition (the rest, the terminal weight among it, has oracles of its own
#: in test_mpc).
SUITES = (
    Suite("models/error_model.py", ("tests/models/test_error_model.py",)),
    Suite("models/parameters.py", ("tests/models/test_parameters.py",)),
    Suite("models/plant.py", ("tests/models/test_plant.py", "tests/models/test_plant_oracles.py")),
    Suite("models/trajectories.py", ("tests/models/test_trajectories.py",)),
    Suite("models/verify.py", ("tests/models/test_verify.py", "tests/models/test_error_model.py")),
    Suite("analysis/metrics.py", ("tests/analysis/test_metrics.py",)),
    Suite("analysis/tables.py", ("tests/analysis/test_tables.py",)),
    Suite("analysis/consistency.py", ("tests/analysis/test_report_text.py",)),
    Suite("analysis/findings.py", ("tests/analysis/test_report_text.py",)),
    Suite("analysis/gaps.py", ("tests/analysis/test_report_text.py",)),
    Suite("analysis/files.py", ("tests/analysis/test_report_text.py",)),
    Suite("analysis/settings.py", ("tests/analysis/test_report_settings.py",)),
    Suite("analysis/document.py", ("tests/analysis/test_document.py",)),
    Suite("analysis/sweep.py", ("tests/analysis/test_sweep_views.py",)),
    Suite("analysis/paper_figures.py", ("tests/analysis/test_paper_figures.py",)),
    Suite("analysis/figures.py", ("tests/analysis/test_figures.py",)),
    Suite("analysis/report.py", ("tests/analysis/test_report_build.py",)),
    Suite(
        "cosim/config/validate.py",
        CONFIG_TESTS,
        deselect=(CONFIG_TRACER,),
    ),
    Suite(
        "cosim/config/spec.py",
        CONFIG_TESTS,
        deselect=(CONFIG_TRACER,),
    ),
    Suite(
        "cosim/control/mpc/condensing.py",
        (
            "tests/cosim/control/test_mpc.py",
            "tests/cosim/control/test_codegen.py::test_the_committed_qp_map_is_what_cvxpy_gives_now",
        ),
    ),
    Suite(
        "cosim/control/mpc/problem.py",
        (
            "tests/cosim/control/test_mpc.py",
            "tests/cosim/control/test_codegen.py::test_the_committed_qp_map_is_what_cvxpy_gives_now",
        ),
        functions=("condensed_problem",),
    ),
)


#: Appended to the copied tests/conftest.py. mutmut forks each mutant's run from a process that has already run
#: the tests once, so a problem that cosim/control/mpc/problem.py compiled and cached there (one per structure) would
#: be reused, and a mutant of the code that builds it would never run: every test starts from an empty cache instead.
FRESH_CACHES = """

@pytest.fixture(autouse=True)
def _no_problem_compiled_before_the_fork():
    from sprayer_cosim.cosim.control.mpc.problem import clear_cache

    clear_cache()
"""


#: mutmut's outcomes in which the tests noticed the mutant: they failed, hung (mutmut stops them after a time) or
#: crashed; every other outcome (survived, no tests, ...) is a mutant not killed
DETECTED = ("killed", "timeout", "segfault", "caught by type check")


def display_name(key: str) -> tuple[str, int]:
    """mutmut's key ``pkg.mod.xǁClassǁmethod__mutmut_12`` as ("Class.method", 12); ``x_func`` as ("func", n)."""
    head, number = key.rsplit("__mutmut_", 1)
    name = head.rsplit(".", 1)[-1]
    name = ".".join(p for p in name.removeprefix("x").split("ǁ") if p) if "ǁ" in name else name.removeprefix("x_")
    return name, int(number)


def equivalents() -> dict[str, dict[tuple[str, int], dict]]:
    """The equivalent mutants by module, keyed by (function, number)."""
    out: dict[str, dict[tuple[str, int], dict]] = collections.defaultdict(dict)
    for entry in tomllib.loads(EQUIVALENT.read_text())["mutant"]:
        for n in entry["numbers"]:
            out[entry["module"]][(entry["function"], n)] = entry
    return out


def page() -> str:
    """docs/mutation.md: the equivalent mutants, a line each, by module."""
    data = tomllib.loads(EQUIVALENT.read_text())
    lines = [
        "# Mutation testing: the survivors judged equivalent",
        "",
        "<!-- generated by `python benchmarks/mutation.py --page` from benchmarks/mutation_equivalent.toml -->",
        "",
        f"`python benchmarks/mutation.py` runs mutmut ({MUTMUT}, whose numbering the list below uses) over each module",
        "the project measures against its tests and prints three scores per module: killed over all mutants, over",
        "those the tests reach, and over those that are not equivalent. The README's reliability section has the",
        "figures. A survivor is either a test that is missing (then a test is added, and the survivor is gone) or an",
        "**equivalent** mutant: one that no input can tell from the original. These are the equivalent ones, a line",
        "each, with why. `--keep` keeps the mutants' folder, where `mutmut show NAME` shows each one.",
    ]
    by_module = collections.defaultdict(list)
    for entry in data["mutant"]:
        by_module[entry["module"]].append(entry)
    for module in data.get("module", {}):
        by_module.setdefault(module, [])
    for module, entries in sorted(by_module.items()):
        count = sum(len(e["numbers"]) for e in entries)
        lines += ["", f"## `{module}` ({count} equivalent)", ""]
        if module in data.get("module", {}):
            lines += [data["module"][module]["note"].strip(), ""]
        if not entries:
            continue
        lines += ["| mutant | the change | why no input can tell |", "| --- | --- | --- |"]
        for e in entries:
            numbers = ", ".join(str(n) for n in e["numbers"])
            lines.append(f"| `{e['function']}` {numbers} | {e['change']} | {e['why']} |")
    return "\n".join(lines) + "\n"


def change_of(mutmut: Path, work: Path, key: str) -> str:
    """The lines a mutant changes, from `mutmut show`, in one line."""
    diff = subprocess.run([str(mutmut), "show", key], cwd=work, capture_output=True, text=True).stdout
    changed = [
        line[1:].strip()
        for line in diff.splitlines()
        if line[:1] in "+-" and not line.startswith(("+++", "---")) and line[1:].strip()
    ]
    minus = [line for line in changed if not line.startswith("+")]
    return " | ".join(changed) if len(changed) <= 4 else f"{len(changed)} lines changed, first: {minus[:1]}"


def run_suite(suite: Suite, mutmut: Path, keep: bool) -> dict:
    module = Path(suite.module)
    work = Path(tempfile.mkdtemp(prefix="mutation-"))
    try:
        pkg = work / "sprayer_cosim"
        pkg.mkdir()
        (pkg / "__init__.py").write_text("")
        for folder in FOLDERS:
            shutil.copytree(ROOT / folder, pkg / folder, ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copytree(ROOT / "tests", work / "tests", ignore=shutil.ignore_patterns("__pycache__"))
        for extra in EXTRAS:  # what some tests read from the checkout (the scenario reference page, the C sources)
            shutil.copytree(ROOT / extra, work / extra, ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copy2(ROOT / "README.md", work / "README.md")
        with (work / "tests" / "conftest.py").open("a") as f:
            f.write(FRESH_CACHES)
        target = Path("sprayer_cosim") / module
        others = [str(p.relative_to(work)) for p in (pkg / module.parts[0]).rglob("*.py") if p != work / target]
        tests = ", ".join(f'"{t}"' for t in suite.tests)
        deselect = ", ".join(f'"--deselect", "{d}"' for d in suite.deselect)
        (work / "pyproject.toml").write_text(
            "[tool.mutmut]\n"
            f'source_paths = ["{target.parent}"]\n'
            f"also_copy = {json.dumps(['tests', 'sprayer_cosim', *EXTRAS, 'README.md'])}\n"
            f"pytest_add_cli_args_test_selection = [{tests}]\n"
            f"pytest_add_cli_args = [{deselect}]\n"
            f"do_not_mutate = [{', '.join(repr(o).replace(chr(39), chr(34)) for o in others)}]\n"
        )
        dotted = ".".join(target.with_suffix("").parts)
        patterns = [f"{dotted}.{_mangle(f)}__mutmut_*" for f in suite.functions]
        ran = subprocess.run(
            [str(mutmut), "run", "--max-children", "2", *patterns], cwd=work, capture_output=True, text=True
        )
        out = subprocess.run([str(mutmut), "results", "--all", "true"], cwd=work, capture_output=True, text=True)
        status: dict[str, str] = {}
        for line in out.stdout.splitlines():
            m = re.match(r"\s*(\S+__mutmut_\d+): (.+)", line)
            if m and (not patterns or any(fnmatch.fnmatch(m.group(1), p) for p in patterns)):
                status[m.group(1)] = m.group(2)
        if not status or set(status.values()) == {"not checked"}:  # the tests failed on the unmutated code
            sys.exit(f"{module}: mutmut checked no mutant:\n{ran.stdout[-3000:]}{ran.stderr[-2000:]}")
        known = equivalents().get(suite.module, {})
        survivors = {k: s for k, s in status.items() if s not in DETECTED}
        unsorted = {k: s for k, s in survivors.items() if display_name(k) not in known}
        killed_now = {display_name(k) for k, s in status.items() if s in DETECTED}
        stale = sorted(f"{f} {n}" for (f, n) in known if (f, n) in killed_now)
        counts = collections.Counter(status.values())
        total, killed = len(status), sum(counts[s] for s in DETECTED)
        equivalent = len(survivors) - len(unsorted)
        result = {
            "module": suite.module + (" (" + ", ".join(suite.functions) + ")" if suite.functions else ""),
            "tests": suite.tests,
            "total": total,
            "counts": dict(counts),
            "equivalent": equivalent,
            "all": 100 * killed / total,
            "reached": 100 * killed / max(1, total - counts["no tests"]),
            "non_equivalent": 100 * killed / max(1, total - equivalent),
            "unsorted": {k: (s, change_of(mutmut, work, k)) for k, s in sorted(unsorted.items(), key=_order)},
            "stale": stale,
        }
        report(result)
        return result
    finally:
        if keep:
            print(f"kept: {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


def _mangle(function: str) -> str:
    """ "Class.method" as mutmut names it (``xǁClassǁmethod``); "func" as ``x_func``."""
    if "." in function:
        cls, meth = function.split(".")
        return f"xǁ{cls}ǁ{meth}"
    return f"x_{function}"


def _order(item: tuple[str, str]) -> tuple[str, int]:
    return display_name(item[0])


def report(r: dict) -> None:
    print(f"\n## {r['module']} against {' '.join(r['tests'])}")
    print(f"{r['total']} mutants: " + ", ".join(f"{v} {k}" for k, v in r["counts"].items()))
    print(
        f"killed: {r['all']:.1f} % of all, {r['reached']:.1f} % of those the tests reach, "
        f"{r['non_equivalent']:.1f} % of the {r['total'] - r['equivalent']} not equivalent "
        f"({r['equivalent']} listed equivalent)"
    )
    if r["unsorted"]:
        print(f"not killed and not listed equivalent ({len(r['unsorted'])}):")
        for key, (state, change) in r["unsorted"].items():
            name, n = display_name(key)
            print(f"  {name} {n} [{state}]: {change}")
    if r["stale"]:
        print("listed equivalent but killed now (remove from the list): " + ", ".join(r["stale"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("module", nargs="?", help="the module to mutate, as a path in the checkout (analysis/metrics.py)")
    ap.add_argument("tests", nargs="*", help="the test files to run against each mutant (default: its suite's)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (to browse the mutants)")
    ap.add_argument("--deselect", action="append", default=[], metavar="NODEID", help="a test to leave out")
    ap.add_argument("--page", action="store_true", help="print docs/mutation.md (the equivalent mutants) and stop")
    args = ap.parse_args()
    if args.page:
        sys.stdout.write(page())
        return
    mutmut = Path(sys.executable).parent / "mutmut"
    if not mutmut.exists():
        sys.exit(f"mutmut is not installed here: pip install mutmut=={MUTMUT}")
    if (version := importlib.metadata.version("mutmut")) != MUTMUT:
        print(f"warning: mutmut {version}: {EQUIVALENT.name} numbers the mutants as mutmut {MUTMUT} does, so the "
              "score over the non-equivalent ones may not hold", file=sys.stderr)  # fmt: skip
    configured = {s.module: s for s in SUITES}
    if args.module is None:
        suites = list(SUITES)
    elif not ((ROOT / args.module).is_file() and Path(args.module).parts[0] in FOLDERS):
        ap.error(f"{args.module}: not a module of {', '.join(FOLDERS)}")
    elif args.tests:
        suites = [Suite(args.module, tuple(args.tests))]
    elif args.module in configured:
        suites = [configured[args.module]]
    else:
        ap.error(f"{args.module}: no tests configured for it in SUITES; name them after the module")
    suites = [dataclasses.replace(s, deselect=s.deselect + tuple(args.deselect)) for s in suites]  # a suite's too
    results = [run_suite(s, mutmut, args.keep) for s in suites]
    print("\n| module | its tests | mutants | killed | of those the tests reach | of those not equivalent |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in results:
        tests = ", ".join(f"`{t}`" for t in r["tests"])
        print(
            f"| `{r['module']}` | {tests} | {r['total']} | {r['all']:.1f} % | {r['reached']:.1f} % | "
            f"{r['non_equivalent']:.1f} % |"
        )


if __name__ == "__main__":
    main()
