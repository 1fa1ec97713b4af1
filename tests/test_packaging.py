"""The installed distribution: one import namespace that a user's own modules cannot shadow."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOP_FOLDERS = ("models", "fmu", "cosim", "analysis")


@pytest.mark.slow
def test_wheel_installs_under_one_namespace_beside_a_users_own_models_py(tmp_path):
    src = tmp_path / "src"  # a copy: setuptools would leave a build/ folder in the checkout
    skip = shutil.ignore_patterns(".git", ".venv", "build", "dist", "results", "*.egg-info", "__pycache__", "*.fmu")
    shutil.copytree(ROOT, src, ignore=skip)
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)],
        check=True,
        capture_output=True,
    )
    (wheel,) = wheels.glob("sprayer_cosim-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"sprayer_cosim"}, top  # nothing else lands on the user's path
    assert "sprayer_cosim/fmu/SprayerRobot.fmu" in names and "sprayer_cosim/fmu/fmi3/SprayerRobot.fmu" in names
    packages = {str(f.parent.relative_to(ROOT)) for top in TOP_FOLDERS for f in (ROOT / top).rglob("__init__.py")}
    for package in packages - {"cosim/api"}:  # every package of the source tree (pyproject lists them) is in it
        assert f"sprayer_cosim/{package}/__init__.py" in names, f"pyproject.toml's packages lack {package}"
    assert "sprayer_cosim/__init__.py" in names and "sprayer_cosim/cosim/api/__init__.py" not in names  # the face
    sources = {str(f.relative_to(ROOT)) for f in (ROOT / "fmu" / "c").rglob("*") if f.suffix in (".c", ".h", ".ld")}
    for source in sources:  # every C source an FMU builds from (a scenario's controller or signal source)
        assert f"sprayer_cosim/{source}" in names, f"pyproject.toml's package-data lacks {source}"
    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
        check=True,
        capture_output=True,
    )
    user = tmp_path / "user"
    user.mkdir()
    for name in TOP_FOLDERS:  # a user's own modules under the folder names of this repository
        (user / f"{name}.py").write_text(f"raise ImportError('the user module {name}.py was imported')\n")
    script = (
        "import sprayer_cosim as sc, sprayer_cosim.fmu as f\n"
        "import models, sys\n"  # the user's module still wins for the bare name
        "res = sc.run('velocity-step', duration=0.5)\n"
        "print(f.PACKAGED_FMU, len(res.timeseries))\n"
    )
    (user / "models.py").write_text("USER = True\n")
    # -S: no site module, so no .pth file runs (an editable install's finder would map the package to the source
    # tree); the environment's packages are on the path after the wheel's copy
    deps = ":".join(p for p in sys.path if p.endswith("site-packages"))
    proc = subprocess.run(
        [sys.executable, "-S", "-c", script],
        cwd=user,
        env={"PYTHONPATH": f"{user}:{site}:{deps}", "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    fmu_file, rows = proc.stdout.split()
    assert Path(fmu_file).is_relative_to(site) and int(rows) == 51


def test_the_docs_links_resolve_and_nothing_points_outside_the_repository():
    import re

    tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True).stdout.split()
    if not tracked:  # not a git checkout (an sdist): the docs are still there
        tracked = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*.md")]
    for name in tracked:
        path = ROOT / name
        if path.suffix not in (".md", ".py", ".c", ".h", ".toml") or not path.is_file():
            continue
        text = path.read_text(errors="replace")
        assert "../" + "shared" not in text, f"{name} points outside the repository"
        if path.suffix == ".md":
            for target in re.findall(r"\]\(([^)#:]+)\)", text):
                assert (path.parent / target).exists(), f"{name} links to {target}, which does not exist"
    assert "docs/design.md" in (ROOT / "README.md").read_text()


@pytest.mark.slow
def test_an_editable_install_tests_the_edited_source(tmp_path):
    """`pip install -e .` (CONTRIBUTING.md): an edit of a module is what the next import, and the tests, see."""
    src = tmp_path / "src"
    skip = shutil.ignore_patterns(".git", ".venv", "build", "dist", "results", "*.egg-info", "__pycache__", "*.fmu")
    shutil.copytree(ROOT, src, ignore=skip)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = next(venv.glob("lib/python*/site-packages"))
    deps = tmp_path / "deps"  # this environment's packages (pip among them), but not its copy of ours
    deps.mkdir()
    for folder in (Path(p) for p in sys.path if p.endswith("site-packages")):
        for entry in folder.iterdir():
            keep = not entry.name.startswith(("sprayer_cosim", "__editable__", "_sprayer")) and entry.suffix != ".pth"
            if keep and not (deps / entry.name).exists():
                (deps / entry.name).symlink_to(entry)
    (site / "zz_deps.pth").write_text(f"{deps}\n")  # after the editable install's own finder
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path)}
    proc = subprocess.run(
        [str(python), "-m", "pip", "install", "-q", "--no-deps", "-e", str(src)],
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    (src / "models" / "parameters.py").write_text(
        (src / "models" / "parameters.py").read_text() + "\nEDITED_IN_PLACE = 'yes'\n"
    )
    test = src / "tests" / "test_edited.py"
    test.write_text(
        "import sprayer_cosim.models.parameters as p\n\n\n"
        "def test_the_edit_is_seen():\n"
        f"    assert p.EDITED_IN_PLACE == 'yes' and p.__file__.startswith({str(src)!r})\n"
    )
    proc = subprocess.run(
        [str(python), "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=", str(test)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0 and "1 passed" in proc.stdout, proc.stdout + proc.stderr
