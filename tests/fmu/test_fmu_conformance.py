"""FMU conformance beyond the state table: C harnesses linked statically (valgrind, ASan/UBSan), two FMUs in
one program, the model description, the instantiation token, logging escapes and input saturation."""

import dataclasses
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from sprayer_cosim import fmu as sprayer_fmu
from sprayer_cosim.cosim.errors import FMUError
from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
from sprayer_cosim.fmu import build, fmu_path
from sprayer_cosim.fmu.build import instantiation_token, source_files, write_sources

pytestmark = pytest.mark.c

HERE = Path(__file__).resolve().parent
C_DIR = Path(sprayer_fmu.__file__).parent / "c"
SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
STRICT = ["-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Wpedantic", "-Werror"]


def _gcc():
    if not shutil.which("gcc"):
        pytest.skip("gcc is not installed")


def _compile(tmp: Path, version: int, harness: str, extra: list[str]) -> tuple[Path, str]:
    src = tmp / f"src{version}"
    token = write_sources(src, version)
    prefix = ["-DFMI2_FUNCTION_PREFIX=SprayerRobot_"] if version == 2 else []  # FMI 3.0's sources set it
    exe = tmp / f"{harness}-{'asan' if SANITIZE[0] in extra else 'plain'}"
    files = [str(src / f) for f in source_files(version)]
    cmd = ["gcc", *STRICT, *extra, *prefix, f"-I{src}", f"-I{C_DIR / f'fmi{version}'}", *files]
    subprocess.run([*cmd, str(HERE / "c" / f"{harness}.c"), "-o", str(exe), "-lm"], check=True, capture_output=True)
    return exe, token


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_conformance_cases_under_asan_and_ubsan(tmp_path, version):
    _gcc()
    exe, token = _compile(tmp_path, version, f"conformance{version}", SANITIZE)
    proc = subprocess.run([str(exe), token], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.count("ok ") >= 9 and "runtime error" not in proc.stderr  # UBSan's report


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_conformance_cases_under_valgrind(tmp_path, version):
    _gcc()
    if not shutil.which("valgrind"):
        pytest.skip("valgrind is not installed")
    exe, token = _compile(tmp_path, version, f"conformance{version}", [])
    cmd = ["valgrind", "--error-exitcode=3", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect"]
    proc = subprocess.run([*cmd, str(exe), token], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


@pytest.mark.slow
def test_two_fmus_from_this_core_link_statically_into_one_program(tmp_path):
    """FMI 2.0 section 2.1.1: prefixed entry points, and a core whose own symbols carry the model identifier."""
    _gcc()
    objects = []
    for ident in ("SprayerRobot", "SprayerRobotB"):
        src = tmp_path / ident
        token = write_sources(src, 2)
        config = (src / "config.h").read_text()
        (src / "config.h").write_text(config.replace("SprayerRobot", ident))  # another model identifier
        for f in source_files(2):
            obj = tmp_path / f"{ident}-{f}.o"
            flags = [f"-DFMI2_FUNCTION_PREFIX={ident}_", f"-I{src}", f"-I{C_DIR / 'fmi2'}"]
            subprocess.run(
                ["gcc", *STRICT, *flags, "-c", str(src / f), "-o", str(obj)], check=True, capture_output=True
            )
            objects.append(obj)
    symbols = subprocess.run(["nm", "--defined-only", *map(str, objects)], capture_output=True, text=True).stdout
    exported = {line.split()[-1] for line in symbols.splitlines() if re.match(r"^[0-9a-f]+ [TDRB] ", line)}
    assert exported and all(s.startswith(("SprayerRobot_", "SprayerRobotB_")) for s in exported), sorted(exported)
    exe = tmp_path / "twofmus"
    cmd = ["gcc", *STRICT, f"-I{C_DIR / 'fmi2'}", str(HERE / "c" / "twofmus.c"), *map(str, objects), "-o", str(exe)]
    subprocess.run([*cmd, "-lm"], check=True, capture_output=True)
    proc = subprocess.run([str(exe), token], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def _md(version: int) -> ET.Element:
    with zipfile.ZipFile(fmu_path(version)) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_model_description_declares_what_importers_need(version):
    md = _md(version)
    cs = md.find("CoSimulation")
    if version == 3:
        assert cs.get("providesDirectionalDerivatives") == "false" and "providesDirectionalDerivative" not in cs.attrib
        unknowns = md.findall("ModelStructure/Output") + md.findall("ModelStructure/InitialUnknown")
        variables = {v.get("name"): v for v in md.find("ModelVariables")}
        values = variables
    else:
        unknowns = md.findall("ModelStructure/Outputs/Unknown") + md.findall("ModelStructure/InitialUnknowns/Unknown")
        variables = {v.get("name"): v for v in md.find("ModelVariables")}
        values = {n: v.find("Real") for n, v in variables.items()}
    assert len(unknowns) == 30 and all(u.get("dependencies") == "" for u in unknowns)  # no phantom algebraic loops
    for name in ("R_a", "L_a", "m_b", "h_int"):  # positive: min is the smallest positive double, 0 is out
        assert 0 < float(values[name].get("min")) < 1e-300
    assert float(values["m_h0"].get("min")) == 0.0  # non-negative
    assert (values["u_L"].get("min"), values["u_L"].get("max")) == ("-1.0", "1.0")
    assert values["R_a"].get("unit") == "Ohm" and values["alpha"].get("displayUnit") == "deg"
    units = {u.get("name"): u for u in md.find("UnitDefinitions")}
    assert units["rad/s"].find("BaseUnit").attrib == {"s": "-1", "rad": "1"}
    assert {d.get("name") for d in units["rad/s"].findall("DisplayUnit")} == {"rpm", "deg/s"}
    assert "logStatusDiscard" in {c.get("name") for c in md.find("LogCategories")}


def test_the_token_covers_units_ranges_build_script_and_headers(monkeypatch):
    token = instantiation_token()
    monkeypatch.setitem(build.UNITS, "Ohm", {"kg": 1})
    assert instantiation_token() != token
    monkeypatch.undo()
    assert instantiation_token() == token
    changed = tuple(v if v.name != "u_L" else type(v)(**{**v.__dict__, "max": 2.0}) for v in build.PLANT.inputs)
    assert instantiation_token(dataclasses.replace(build.PLANT, inputs=changed)) != token
    real = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes", lambda p: real(p) + (b"/**/" if p.name == "fmi2Functions.h" else b""))
    assert instantiation_token() != token


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_inputs_outside_their_range_are_saturated_with_a_warning(version):
    with FMUPlant(fmi_version=version) as a, FMUPlant(fmi_version=version) as b:
        a.initialize({})
        b.initialize({})
        a.set_inputs([1.7, -3.0, 0, 0, 2.0])  # Warning: FMPy returns, the FMU saturates
        b.set_inputs([1.0, -1.0, 0, 0, 1.0])
        warned = [m for s, c, m in a.messages if s == 1 and c == "logStatusWarning"]
        assert len(warned) == 3 and "input u_L = 1.7 is outside [-1, 1]; the FMU saturates it to 1" in warned[0]
        for k in range(5):
            a.do_step(0.1 * k, 0.1)
            b.do_step(0.1 * k, 0.1)
        assert list(a.outputs()) == list(b.outputs())


def test_fmi2_messages_escape_percent_for_the_format_logger_and_hash_for_variable_references():
    with FMUPlant(fmi_version=2) as p:
        p.initialize({})
        with pytest.raises(FMUError, match="unknown log category"):
            p.call("setDebugLogging", True, ["50%#x"])
        said = [m for _, _, m in p.messages if "unknown log category" in m]
        assert said and "'50%%##x'" in said[-1]  # the FMI 2.0 logger's message is a printf format
    with FMUPlant(fmi_version=3) as p:
        p.initialize({})
        with pytest.raises(FMUError, match="unknown log category"):
            p.call("setDebugLogging", True, ["50%#x"])
        assert "'50%##x'" in [m for _, _, m in p.messages if "unknown log category" in m][-1]  # a plain string


def test_each_fmus_identity_covers_its_own_sources_only(tmp_path, monkeypatch):
    """An edit of the controller's mpc.c leaves the plant's GUID (its caches, a batch's resume) as it was."""
    from sprayer_cosim.fmu import build, spec

    copy = tmp_path / "c"
    shutil.copytree(build.C_DIR, copy)
    monkeypatch.setattr(spec, "C_DIR", copy)
    plant, controller = build.instantiation_token(), build.instantiation_token(build.controller_spec(copy / "mpc"))
    (copy / "mpc" / "mpc.c").write_text((copy / "mpc" / "mpc.c").read_text() + "\n/* an edit */\n")
    assert build.instantiation_token() == plant
    assert build.instantiation_token(build.controller_spec(copy / "mpc")) != controller
    controller = build.instantiation_token(build.controller_spec(copy / "mpc"))
    (copy / "model.c").write_text((copy / "model.c").read_text() + "\n/* an edit */\n")
    assert build.instantiation_token() != plant  # the plant's own model
    assert build.instantiation_token(build.controller_spec(copy / "mpc")) == controller
    (copy / "core.c").write_text((copy / "core.c").read_text() + "\n/* an edit */\n")
    assert build.instantiation_token() != plant  # the shared core: both
    assert build.instantiation_token(build.controller_spec(copy / "mpc")) != controller
