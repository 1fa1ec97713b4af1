"""The installed distribution: one import namespace that a user's own modules cannot shadow."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TOP_FOLDERS = ("models", "fmu", "cosim", "analysis")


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
        "import sprayer_cosim.cosim.runner as r, sprayer_cosim.fmu as f\n"
        "import models, sys\n"  # the user's module still wins for the bare name
        "res = r.run_scenario('velocity-step', duration=0.5)\n"
        "print(f.PACKAGED_FMU, len(res.timeseries))\n"
    )
    (user / "models.py").write_text("USER = True\n")
    proc = subprocess.run(
        [sys.executable, "-c", script],
        cwd=user,
        env={"PYTHONPATH": f"{user}:{site}", "PATH": "/usr/bin:/bin"},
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
