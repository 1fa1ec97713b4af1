"""Executable documentation: every code block of the README and docs/ runs (or, for TOML, loads) as written.

Per page, the blocks run in order in one fresh folder that holds a copy of
``examples/``: ``sh`` blocks in bash (``set -euo pipefail``), ``python``
blocks in a fresh interpreter, ``toml`` blocks are parsed, and a block whose
first line is ``# file: NAME`` is written there for the blocks after it; a
TOML fragment without a file name is loaded as a scenario over
``circle-feasible``. ``text`` blocks are output, not code. The one block the
tests do not run is marked ``<!-- run by .ci/run -->``: it is the quick
start, which CI runs; the test checks that .ci/run holds its commands.
"""

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from sprayer_cosim.cosim.config.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"(<!-- run by \.ci/run -->\n)?```(\w*)\n(.*?)```", re.S)


def _blocks(page: Path):
    return [(bool(ci), lang, code) for ci, lang, code in BLOCK.findall(page.read_text())]


def test_every_block_is_tagged():
    for page in PAGES:
        for _, lang, code in _blocks(page):
            assert lang in ("sh", "python", "toml", "text"), f"{page.name}: a block tagged {lang!r}:\n{code[:200]}"


def test_the_quick_start_is_what_ci_runs():
    ci = (ROOT / ".ci" / "run").read_text()
    (quick,) = [code for page in PAGES for is_ci, _, code in _blocks(page) if is_ci]
    for line in quick.strip().splitlines():
        assert line.strip() in ci, f".ci/run does not run: {line}"


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_every_block_of_the_page_runs_as_written(page, tmp_path):
    blocks = [(lang, code) for is_ci, lang, code in _blocks(page) if not is_ci and lang != "text"]
    if not blocks:
        return  # a page of prose and tables
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    for lang, code in blocks:
        first = code.splitlines()[0] if code.strip() else ""
        if first.startswith("# file: "):
            (tmp_path / first[len("# file: ") :].strip()).write_text(code)
        if lang == "toml":
            tomllib.loads(code)  # valid TOML
            if not first.startswith("# file: "):  # a fragment: it must be a valid part of a scenario
                fragment = tmp_path / "fragment.toml"
                fragment.write_text('base = "circle-feasible"\n' + code)
                load_scenario(fragment)
            continue
        cmd = ["bash", "-euo", "pipefail", "-c", code] if lang == "sh" else [sys.executable, "-c", code]
        proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, (
            f"{page.name}: this block failed:\n{code}\n{proc.stdout[-2000:]}{proc.stderr[-3000:]}"
        )


def test_the_equivalent_mutants_page_is_generated_from_its_list():
    """docs/mutation.md is what `benchmarks/mutation.py --page` makes of benchmarks/mutation_equivalent.toml."""
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "mutation.py"), "--page"], capture_output=True, text=True, check=True
    ).stdout
    page = (ROOT / "docs" / "mutation.md").read_text()
    assert out == page, "regenerate it: python benchmarks/mutation.py --page > docs/mutation.md"
    data = tomllib.loads((ROOT / "benchmarks" / "mutation_equivalent.toml").read_text())
    for entry in data["mutant"]:  # every listed module is one the script measures, and every entry says why
        assert (ROOT / entry["module"]).is_file() and entry["why"] and entry["change"] and entry["numbers"]


def test_the_measured_figures_of_the_docs_are_those_of_docs_measured_json(request):
    """The README's and docs/performance.md's counts and times come from `python benchmarks/docs_figures.py`."""
    import importlib.util
    import json

    spec = importlib.util.spec_from_file_location("docs_figures", ROOT / "benchmarks" / "docs_figures.py")
    figures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(figures)
    measured = json.loads((ROOT / "docs" / "measured.json").read_text())
    for doc in figures.DOCUMENTS:
        text = doc.read_text()
        assert figures.SPAN.search(text), f"{doc.name} quotes no measured figure"
        assert figures.rewrite(text, measured) == text, f"{doc.name} is stale: run python benchmarks/docs_figures.py"
    from sprayer_cosim.cosim.batch.reproduce import reproduce_runs

    assert measured["runs"] == len(reproduce_runs())  # a run added to reproduce needs new figures
    assert measured["figures"] > measured["runs"]
    full = not request.config.args or [Path(a).resolve() for a in request.config.args] == [ROOT / "tests"]
    if full and not request.config.getoption("keyword") and not request.config.getoption("markexpr"):
        assert measured["tests"] == len(request.session.items), "the test count changed: run benchmarks/docs_figures.py"


def test_a_batch_folder_run_from_a_clone_is_ignored_by_git_and_no_source_is():
    """`cosim batch`'s default folder (batch/<sweep>) is ignored; the package's own cosim/batch/ is not."""
    ignored = ("batch/mass-grid/runs.parquet", "results/report.html")
    sources = ("cosim/batch/run.py", "tests/cosim/batch/test_store.py", "cosim/sim/results.py")
    check = ["git", "-C", str(ROOT), "check-ignore", "--no-index"]
    for path in ignored:
        assert subprocess.run([*check, path], capture_output=True).returncode == 0, f"{path} is not ignored"
    for path in sources:
        assert subprocess.run([*check, path], capture_output=True).returncode == 1, f"{path} is ignored"


def test_the_crosscheck_export_says_which_fmus_it_writes(capsys):
    from sprayer_cosim.cosim.cli import main

    with pytest.raises(SystemExit):
        main(["export-crosscheck", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "write the plant, SprayerRobot.fmu, in both FMI versions (2.0 and 3.0)" in text
    assert "both FMUs" not in (ROOT / "docs" / "usage.md").read_text()
