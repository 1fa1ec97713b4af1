"""Binaries for other platforms: each FMU carries one for aarch64 Linux beside this machine's, built by Debian's
cross compiler, and each runs the C harness (instantiate, step, serialize, restore, free) under qemu-aarch64.

.ci/run installs the cross tools; under CI=true a missing one fails the test.
"""

import os
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from sprayer_cosim.fmu import build

pytestmark = pytest.mark.c
ROOT = Path(__file__).resolve().parents[2]
SYSROOT = "/usr/aarch64-linux-gnu"  # Debian's libc6-arm64-cross: the loader and libc the binaries link to
CONTROLLER = [  # the controller's interface for the harness: its 10 inputs and its outputs
    "-DHARNESS_INPUTS=1,2,3,4,5,6,7,8,9,10",
    "-DHARNESS_VALUES=0.5,0.5,5.0,5.0,0.1,0.0,1.5,0.3,0.2,10.0",
    "-DHARNESS_OUTPUTS=20,21,22,23,24",
]


TOOLS = ("aarch64-linux-gnu-gcc", "qemu-aarch64", "x86_64-w64-mingw32-gcc", "wine")


def _need() -> None:
    missing = [t for t in TOOLS if not shutil.which(t)]
    if missing:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{missing} missing; .ci/run installs the cross compilers, qemu-user and wine")
        pytest.skip(f"{missing} missing")


@pytest.fixture(scope="module")
def cross_built(tmp_path_factory):
    """The FMU (plant or controller, FMI 2.0 or 3.0) built with every cross binary, once per module, unzipped."""
    built = {}

    def get(version: int, which: str):
        _need()
        if (version, which) not in built:
            spec = build.PLANT if which == "plant" else build.controller_spec()
            folder = tmp_path_factory.mktemp(f"{which}{version}")
            fmu = build.build_fmu(folder, fmi_version=version, spec=spec, cross=True)
            with zipfile.ZipFile(fmu) as zf:
                zf.extractall(folder / "u")
            built[version, which] = (spec, fmu, folder / "u")
        return built[version, which]

    return get


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("which", ["plant", "controller"])
def test_the_fmu_carries_an_aarch64_binary_that_runs_under_qemu(tmp_path, cross_built, version, which):
    spec, fmu, unzipped = cross_built(version, which)
    host = build.platform_folder() if version == 2 else build.platform_folder_fmi3()
    binaries = sorted(str(p.relative_to(unzipped)) for p in (unzipped / "binaries").rglob("*") if p.is_file())
    windows = "win64" if version == 2 else "x86_64-windows"
    assert binaries == sorted(
        [f"binaries/{f}/{spec.identifier}.so" for f in (host, "aarch64-linux")]
        + [f"binaries/{windows}/{spec.identifier}.dll"]
    )
    so = unzipped / "binaries" / "aarch64-linux" / f"{spec.identifier}.so"
    machine = (
        subprocess.run(["file", "-b", str(so)], capture_output=True, text=True).stdout if shutil.which("file") else ""
    )
    assert not machine or "aarch64" in machine
    exe = tmp_path / "harness"
    source = ROOT / "tests" / "fmu" / "c" / ("harness.c" if version == 2 else "harness3.c")
    include = ROOT / "fmu" / "c" / f"fmi{version}"
    defines = CONTROLLER if which == "controller" else []
    cmd = ["aarch64-linux-gnu-gcc", "-std=c99", "-Wall", "-Werror", *defines, f"-I{include}", str(source)]
    subprocess.run([*cmd, "-o", str(exe), "-ldl"], check=True)
    guid = read_model_description(str(fmu)).guid
    proc = subprocess.run(
        ["qemu-aarch64", "-L", SYSROOT, str(exe), str(so), guid, "200"], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "200 iterations OK" in proc.stdout


def test_a_machine_without_the_cross_compiler_builds_this_machines_binary_and_says_what_it_left_out(
    tmp_path, monkeypatch
):
    for platform, (_, f2, f3, ext) in list(build.CROSS.items()):
        monkeypatch.setitem(build.CROSS, platform, ("no-such-cross-gcc", f2, f3, ext))
    built, missing = build.cross_platforms()
    assert built == [] and missing == ["aarch64-linux", "x86_64-windows"]
    fmu = build.build_fmu(tmp_path, cross=True)
    with zipfile.ZipFile(fmu) as zf:
        assert [n for n in zf.namelist() if n.startswith("binaries/")] == [
            f"binaries/{build.platform_folder()}/SprayerRobot.so"
        ]


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("which", ["plant", "controller"])
def test_the_fmu_carries_a_windows_binary_that_runs_under_wine(tmp_path, cross_built, version, which):
    spec, fmu, unzipped = cross_built(version, which)
    folder = "win64" if version == 2 else "x86_64-windows"
    dll = unzipped / "binaries" / folder / f"{spec.identifier}.dll"
    imports = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(dll)], capture_output=True, text=True).stdout
    assert {line.split(":")[1].strip() for line in imports.splitlines() if "DLL Name" in line} <= {
        "KERNEL32.dll",
        "msvcrt.dll",
    }  # Windows' own: no MinGW runtime DLL to ship beside it
    exe = tmp_path / "harness.exe"
    source = ROOT / "tests" / "fmu" / "c" / ("harness.c" if version == 2 else "harness3.c")
    include = ROOT / "fmu" / "c" / f"fmi{version}"
    defines = CONTROLLER if which == "controller" else []
    cmd = ["x86_64-w64-mingw32-gcc", "-std=c99", "-Wall", "-Werror", *defines, f"-I{include}", str(source)]
    subprocess.run([*cmd, "-o", str(exe)], check=True)
    guid = read_model_description(str(fmu)).guid
    env = {**os.environ, "WINEDEBUG": "-all"}
    proc = subprocess.run(
        ["wine", str(exe), str(dll), guid, "200"], capture_output=True, text=True, timeout=600, env=env
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "200 iterations OK" in proc.stdout


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_the_ssps_fmus_carry_every_platform_the_installed_fmus_carry_and_run_there(tmp_path, version):
    """The exported SSP's FMUs (each built with the scenario's start values) carry the binaries the install
    builds: this machine's, aarch64 Linux and Windows; the plant's aarch64 and Windows binaries each run the
    harness."""
    from sprayer_cosim.cosim.sim.exchange import export_ssp

    _need()
    built, missing = build.cross_platforms()
    assert missing == []  # .ci/run installs every cross compiler
    host = build.platform_folder() if version == 2 else build.platform_folder_fmi3()
    ssp, _ = export_ssp("eight-disturbed", tmp_path, fmi_version=version)
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(tmp_path / "ssp")
    fmus = sorted((tmp_path / "ssp" / "resources").glob("*.fmu"))
    assert [f.name for f in fmus] == ["SprayerMPC.fmu", "SprayerRobot.fmu", "SprayerSignals.fmu"]
    for fmu in fmus:
        with zipfile.ZipFile(fmu) as zf:
            folders = {Path(n).parent.name for n in zf.namelist() if n.startswith("binaries/")}
            zf.extractall(tmp_path / fmu.stem)
        assert folders == {host, *(build.CROSS[p][1 if version == 2 else 2] for p in built)}, fmu.name
    robot = tmp_path / "SprayerRobot"
    guid = read_model_description(str(tmp_path / "ssp" / "resources" / "SprayerRobot.fmu")).guid
    source = ROOT / "tests" / "fmu" / "c" / ("harness.c" if version == 2 else "harness3.c")
    include = ROOT / "fmu" / "c" / f"fmi{version}"
    exe = tmp_path / "harness"
    cmd = ["aarch64-linux-gnu-gcc", "-std=c99", "-Wall", "-Werror", f"-I{include}", str(source), "-o", str(exe)]
    subprocess.run([*cmd, "-ldl"], check=True)
    so = robot / "binaries" / "aarch64-linux" / "SprayerRobot.so"
    proc = subprocess.run(
        ["qemu-aarch64", "-L", SYSROOT, str(exe), str(so), guid, "50"], capture_output=True, text=True
    )
    assert proc.returncode == 0 and "50 iterations OK" in proc.stdout, proc.stdout + proc.stderr
    win = "win64" if version == 2 else "x86_64-windows"
    subprocess.run(
        ["x86_64-w64-mingw32-gcc", "-std=c99", f"-I{include}", str(source), "-o", str(exe) + ".exe"], check=True
    )
    env = {**os.environ, "WINEDEBUG": "-all"}
    dll = robot / "binaries" / win / "SprayerRobot.dll"
    proc = subprocess.run(["wine", str(exe) + ".exe", str(dll), guid, "50"], capture_output=True, text=True, env=env)
    assert proc.returncode == 0 and "50 iterations OK" in proc.stdout, proc.stdout + proc.stderr
