"""The installed distribution: one import namespace that a user's own modules cannot shadow."""

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TOP_FOLDERS = ("models", "fmu", "cosim", "analysis")


def test_wheel_installs_under_one_namespace_beside_a_users_own_models_py(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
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
