"""SprayerRobot.fmu against the Python oracle, FMI tools, and its own refusals."""

import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from fmu_rebuild import rebuild_from_sources

from sprayer_cosim import fmu as sprayer_fmu
from sprayer_cosim.cosim.errors import FMUError
from sprayer_cosim.cosim.sim.plant_fmu import OUTPUT_NAMES, FMUPlant
from sprayer_cosim.fmu import VARIABLES, fmu_path
from sprayer_cosim.fmu.build import generate_config_h, instantiation_token
from sprayer_cosim.models.parameters import SPECS, Parameters
from sprayer_cosim.models.plant import initial_state, simulate

#: the outputs that are the model's states (models.plant.STATE_NAMES), in their order: rolling without slip the
#: chassis' speeds v_c, omega_c are the outputs v, omega
STATE_OUTPUTS = ["i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha", "m_h", "SoC", "v", "omega"]
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def fmu_file(request) -> Path:
    """Every test that takes the FMU runs on both: FMI 2.0 and FMI 3.0, one core, one variable table."""
    return fmu_path(request.param)


@pytest.fixture(scope="module")
def fmu2_file() -> Path:
    return fmu_path(2)


def _version(path) -> int:
    return int(read_model_description(str(path)).fmiVersion[0])


def _binary(path) -> str:
    return "binaries/linux64/SprayerRobot.so" if _version(path) == 2 else "binaries/x86_64-linux/SprayerRobot.so"


@pytest.fixture
def plant(fmu_file):
    p = FMUPlant(fmu_file)
    yield p
    p.close()


def test_fmpy_validate_reports_no_problem(fmu_file):
    assert validate_fmu(str(fmu_file)) == []


def test_archive_carries_binary_sources_and_build_description(fmu_file):
    v = _version(fmu_file)
    with zipfile.ZipFile(fmu_file) as zf:
        names = set(zf.namelist())
        md = ET.fromstring(zf.read("modelDescription.xml"))
        build = ET.fromstring(zf.read("sources/buildDescription.xml"))
    assert _binary(fmu_file) in names
    assert {
        "sources/core.c",
        "sources/model.c",
        f"sources/fmi{v}_cs.c",
        "sources/variables.c",
        "sources/config.h",
        "sources/core.h",
        "sources/buildDescription.xml",
    } <= names
    assert f"sources/fmi{5 - v}_cs.c" not in names  # one front end per FMU
    assert build.get("fmiVersion") == "3.0"  # the FMI 3.0 build description, read by FMPy's builder
    configs = build.findall("BuildConfiguration")
    assert len(configs) == 2  # a shared library (first: what FMPy builds), then static linking with the prefix
    in_build = [f.get("name") for f in configs[0].iter("SourceFile")]
    assert in_build == [f.get("name") for f in configs[1].iter("SourceFile")]
    assert all(f"sources/{f}" in names for f in in_build) and f"fmi{v}_cs.c" in in_build
    defines = [{d.get("name"): d.get("value") for d in c.iter("PreprocessorDefinition")} for c in configs]
    if v == 3:
        assert defines == [{"FMI3_OVERRIDE_FUNCTION_PREFIX": "1"}, {}]  # the source sets FMI3_FUNCTION_PREFIX
    else:
        assert defines == [{}, {"FMI2_FUNCTION_PREFIX": "SprayerRobot_"}]
        listed = [f.get("name") for f in md.find("CoSimulation/SourceFiles")]
        assert listed == in_build


def test_model_description_and_c_header_come_from_one_table(fmu_file):
    md = read_model_description(str(fmu_file))
    by_name = {v.name: v for v in md.modelVariables}
    names = [v.name for v in md.modelVariables if v.causality != "independent"]
    assert names == [v.name for v in VARIABLES]
    if md.fmiVersion == "3.0":
        assert by_name["time"].valueReference == 0 and by_name["time"].causality == "independent"
        assert all(v.type == "Float64" for v in md.modelVariables)
    header = generate_config_h(instantiation_token())
    for v in VARIABLES:
        assert by_name[v.name].valueReference == v.vr
        assert f"VR_{v.name} = {v.vr}," in header
        assert by_name[v.name].causality == v.causality
    for s in SPECS:  # defaults come from models.parameters
        assert float(by_name[s.name].start) == s.value
    design = {
        "input": {"u_L", "u_R", "F_d", "T_d", "spray"},
        "output": {"x", "y", "alpha", "v", "omega", "i_L", "i_R", "omega_L", "omega_R", "m_h"}
        | {"SoC", "U_bat", "I_bat", "slip_L", "slip_R"},
    }
    for causality, names in design.items():
        assert {v.name for v in md.modelVariables if v.causality == causality} == names
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    assert md.coSimulation.canHandleVariableCommunicationStepSize


def _oracle_segments(p, s0, segments):
    s = s0
    out = []
    for t0, t1, u in segments:
        res = simulate(p, s, (t0, t1), u, rtol=1e-12, atol=1e-12)
        s = res.y[:, -1]
        out.append(s.copy())
    return out


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_inputs_match_solve_ivp_oracle(plant, seed):
    rng = np.random.default_rng(seed)
    p = Parameters().replace(m_h0=float(rng.uniform(0.5, 10)), m_b=float(rng.uniform(20, 40)))
    start = dict(x0=rng.normal(), y0=rng.normal(), alpha0=rng.uniform(-3, 3))
    plant.initialize({**p.as_dict(), **start})
    segments, t = [], 0.0
    for _ in range(12):
        h = float(rng.choice([0.1, 0.05, 0.25, 0.1037]))  # includes a step that is not a multiple of h_int
        u = np.array(
            [rng.uniform(-1.3, 1.3), rng.uniform(-1.3, 1.3), rng.normal(0, 5), rng.normal(0, 1), rng.uniform(0, 1)]
        )
        segments.append((t, t + h, u))
        t += h
    fmu_states = []
    for t0, t1, u in segments:
        plant.set_inputs(u)
        plant.do_step(t0, t1 - t0)
        fmu_states.append(np.array(plant.get_real(STATE_OUTPUTS)))
    oracle = _oracle_segments(p, initial_state(p, start["x0"], start["y0"], start["alpha0"]), segments)
    for k, (a, b) in enumerate(zip(fmu_states, oracle, strict=True)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-9, err_msg=f"segment {k}")


def test_outputs_v_and_omega_follow_eqs_7_8(plant):
    p = Parameters()
    plant.initialize({})
    plant.set_inputs([0.9, 0.3, 0, 0, 0])
    plant.do_step(0.0, 1.0)
    y = dict(zip(OUTPUT_NAMES, plant.outputs(), strict=True))
    g = p.r_G / p.D
    assert y["v"] == pytest.approx(g * (p.L_R * y["omega_L"] + p.L_L * y["omega_R"]), rel=1e-14)
    assert y["omega"] == pytest.approx(g * (y["omega_R"] - y["omega_L"]), rel=1e-14)


def test_save_run_restore_rerun_is_identical(plant):
    plant.initialize({})
    plant.set_inputs([0.6, 0.8, 1.0, 0.2, 1.0])
    plant.do_step(0.0, 0.3)
    state = plant.get_state()
    blob = plant.serialize_state(state)
    runs = []
    for restore in ("state", "serialized"):
        if restore == "state":
            plant.set_state(state)
        else:
            s2 = plant.deserialize_state(blob)
            plant.set_state(s2)
            plant.free_state(s2)
        out = []
        for k in range(5):
            plant.do_step(0.3 + k * 0.1, 0.1)
            out.append(plant.outputs())
        runs.append(np.array(out))
    plant.set_state(state)
    first = []
    for k in range(5):
        plant.do_step(0.3 + k * 0.1, 0.1)
        first.append(plant.outputs())
    plant.free_state(state)
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], np.array(first))


def test_reset_returns_to_start(plant):
    plant.initialize({"x0": 2.0})
    plant.set_inputs([1, 1, 0, 0, 0])
    plant.do_step(0.0, 1.0)
    plant.initialize({"x0": 2.0})  # fmi2Reset under the hood
    y = dict(zip(OUTPUT_NAMES, plant.outputs(), strict=True))
    assert y["x"] == 2.0 and y["v"] == 0.0 and y["m_h"] == 10.0


def _rk4(p, s, u, h):
    from sprayer_cosim.models.plant import rhs

    k1 = rhs(s, u, p)
    k2 = rhs(s + 0.5 * h * k1, u, p)
    k3 = rhs(s + 0.5 * h * k2, u, p)
    k4 = rhs(s + h * k3, u, p)
    return s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_step_not_a_multiple_of_h_int_takes_equal_substeps(plant):
    p = Parameters()
    plant.initialize({"h_int": 0.002})
    u = np.array([0.5, 0.7, 0.3, 0.1, 1.0])
    plant.set_inputs(u)
    plant.do_step(0.0, 0.0075)  # ceil(7.5 / 2) = 4 equal substeps of 1.875 ms
    if plant.fmi_version == 2:
        assert plant._slave.getRealStatus(2) == pytest.approx(0.0075)  # fmi2LastSuccessfulTime
    else:
        assert plant.last_successful_time == pytest.approx(0.0075)  # from fmi3DoStep
    s = initial_state(p)
    for _ in range(4):
        s = _rk4(p, s, u, 0.0075 / 4)
    np.testing.assert_allclose(plant.get_real(STATE_OUTPUTS), s, rtol=1e-12, atol=1e-15)


# -- refusals ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "params, message",
    [
        ({"m_b": -1.0}, "parameter m_b must be positive"),
        ({"L_a": 0.0}, "parameter L_a must be positive"),
        ({"r_w": -0.2}, "parameter r_w must be positive"),
        ({"h_int": 0.0}, "parameter h_int must be positive"),
        ({"m_h0": -1.0}, "parameter m_h0 must be non-negative"),
    ],
    ids=["mass", "inductance", "wheel-radius", "h_int", "tank"],
)
def test_bad_parameters_refused_at_initialisation(plant, params, message):
    with pytest.raises(FMUError, match=re.escape(message)):
        plant.initialize(params)


def test_non_finite_parameter_refused(plant):
    with pytest.raises(FMUError, match="parameter J_B must be finite"):
        plant.initialize({"J_B": float("nan")})


def test_non_finite_input_refused_and_instance_stays_failed(plant):
    plant.initialize({})
    with pytest.raises(FMUError, match="input F_d must be finite"):
        plant.set_inputs([0, 0, float("inf"), 0, 0])
    with pytest.raises(FMUError, match="fmi[23]DoStep: not allowed in state 'error'"):
        plant.do_step(0.0, 0.1)


@pytest.mark.parametrize("h_int", [0.015, 0.1], ids=["just-above", "far-above"])
def test_an_unstable_integration_step_is_refused_at_initialisation(plant, h_int):
    """RK4 is stable below 2.785 / 199.4 s for the electrical pole; the FMU computes it from its parameters."""
    with pytest.raises(FMUError, match=r"h_int = [\d.]+ s is above RK4's stability limit 0\.01397 s"):
        plant.initialize({"h_int": h_int})


def test_the_fmus_step_limit_equals_the_python_oracles(plant):
    from sprayer_cosim.models.plant import rk4_step_limit

    for params in ({}, {"L_a": 0.01, "m_b": 80.0}, {"R_a": 1.0, "R_z": 0.0}):
        limit = rk4_step_limit(Parameters.from_mapping(params)).h_max
        plant.initialize({**params, "h_int": limit * (1 - 1e-6)})  # just inside: accepted
        with pytest.raises(FMUError, match="above RK4's stability limit"):
            plant.initialize({**params, "h_int": limit * (1 + 1e-5)})  # just outside: refused


def test_state_becoming_non_finite_is_discarded_with_the_state_as_before(plant):
    plant.initialize({})
    plant.set_inputs([1, 1, 0, 0, 0])
    plant.do_step(0.0, 0.5)
    before = plant.get_real(STATE_OUTPUTS)
    plant.set_inputs([1, 1, 1e308, 0, 0])  # a force no state can hold: the states overflow within the step
    with pytest.raises(FMUError, match=r"fmi[23]DoStep.*(Discard|2).*state \w+ became non-finite"):
        plant.do_step(0.5, 0.5)
    assert plant.get_real(STATE_OUTPUTS) == before  # the step was integrated on a copy and not committed
    with pytest.raises(FMUError, match="not allowed in state 'step failed'"):
        plant.do_step(0.5, 0.5)


def test_out_of_sequence_calls_refused(plant):
    plant.initialize({})
    with pytest.raises(FMUError, match="is not where the last step ended"):
        plant.do_step(0.5, 0.1)
    plant.initialize({})
    with pytest.raises(FMUError, match="communicationStepSize must be positive"):
        plant.do_step(0.0, -0.1)
    plant.initialize({})
    with pytest.raises(FMUError, match="parameter m_b is fixed"):
        plant.set_real(["m_b"], [31.0])
    plant.initialize({})
    with pytest.raises(FMUError, match="variable x is an output"):
        plant.set_real(["x"], [1.0])
    plant.initialize({})
    with pytest.raises(FMUError, match="unknown value reference 9999"):
        plant.get_real_vr([9999])
    plant.initialize({})
    plant.call("terminate")
    with pytest.raises(FMUError, match="fmi[23]DoStep: not allowed in state 'terminated'"):
        plant.do_step(0.0, 0.1)


# -- other importers --------------------------------------------------------------


def test_fmpy_simulate_fmu_matches_oracle(fmu_file):
    p = Parameters()
    dtype = [("time", float), ("u_L", float), ("u_R", float), ("F_d", float)]
    signals = np.array(
        [(0.0, 0.5, 0.9, 0.0), (0.9999, 0.5, 0.9, 0.0), (1.0, 1.0, -0.2, 3.0), (2.0, 1.0, -0.2, 3.0)], dtype=dtype
    )
    res = simulate_fmu(
        str(fmu_file), stop_time=2.0, output_interval=0.1, input=signals, output=STATE_OUTPUTS, fmi_type="CoSimulation"
    )
    # FMPy interpolates continuous inputs at communication points; with steps at 0.1 the inputs
    # are piecewise constant (0.5, 0.9) on [0, 1) and (1, -0.2, F_d 3) on [1, 2].
    segs = [(0.0, 1.0, np.array([0.5, 0.9, 0, 0, 0])), (1.0, 2.0, np.array([1.0, -0.2, 3.0, 0, 0]))]
    oracle = _oracle_segments(p, initial_state(p), segs)
    np.testing.assert_allclose([res[n][-1] for n in STATE_OUTPUTS], oracle[-1], rtol=1e-6, atol=1e-9)


@pytest.mark.slow
def test_fmutool_check_reports_compliant(fmu_file):
    exe = shutil.which("fmutool") or str(Path(sys.executable).parent / "fmutool")
    proc = subprocess.run([exe, "-input", str(fmu_file), "-check"], capture_output=True, text=True)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert f"compliant with FMI-{_version(fmu_file)}.0" in text
    assert "No semantic error" in text
    assert "ERROR" not in text


def _run_direct(path, inputs, h=0.1):
    p = FMUPlant(path)
    try:
        p.initialize({})
        out = []
        for k, u in enumerate(inputs):
            p.set_inputs(u)
            p.do_step(k * h, h)
            out.append(p.outputs())
        return np.array(out)
    finally:
        p.close()


@pytest.mark.parametrize("outside", [2, 3], ids=["fmi2-container", "fmi3-container"])
def test_fmucontainer_around_our_fmi2_fmu_gives_same_outputs(fmu2_file, tmp_path, outside):
    """fmu-manipulation-toolbox wraps our FMI 2.0 FMU in a container with FMI `outside` on the outside."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    shutil.copy(fmu2_file, tmp_path / "SprayerRobot.fmu")
    (tmp_path / "c.csv").write_text("rule;from_fmu;from_port;to_fmu;to_port\nFMU;SprayerRobot.fmu;;;\n")
    exe = shutil.which("fmucontainer") or str(Path(sys.executable).parent / "fmucontainer")
    cmd = [exe, "-container", "c.csv:0.1", "-fmu-directory", str(tmp_path), "-fmi", str(outside)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert (tmp_path / "c.fmu").exists(), proc.stdout + proc.stderr
    rng = np.random.default_rng(7)
    inputs = [[rng.uniform(-1, 1), rng.uniform(-1, 1), rng.normal(), rng.normal(0, 0.2), 1.0] for _ in range(30)]
    direct = _run_direct(fmu2_file, inputs)
    md = read_model_description(str(tmp_path / "c.fmu"))
    assert md.fmiVersion == f"{outside}.0"
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = extract(str(tmp_path / "c.fmu"))
    cls = FMU3Slave if outside == 3 else FMU2Slave
    s = cls(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
    get, put = ("getFloat64", "setFloat64") if outside == 3 else ("getReal", "setReal")
    s.instantiate()
    try:
        if outside == 3:
            s.enterInitializationMode(startTime=0.0)
        else:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
        s.exitInitializationMode()
        got = []
        for k, u in enumerate(inputs):
            getattr(s, put)([vr[n] for n in ("u_L", "u_R", "F_d", "T_d", "spray")], u)
            s.doStep(k * 0.1, 0.1)
            got.append(getattr(s, get)([vr[n] for n in OUTPUT_NAMES]))
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(d, ignore_errors=True)
    np.testing.assert_allclose(np.array(got), direct, rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_fmpy_rebuilds_binary_from_sources_with_identical_outputs(fmu_file, tmp_path):
    if not shutil.which("cmake"):
        pytest.skip("cmake is not installed")
    rebuilt = rebuild_from_sources(fmu_file, tmp_path / "rebuilt.fmu")
    rng = np.random.default_rng(3)
    inputs = [[rng.uniform(-1, 1), rng.uniform(-1, 1), 0.5, 0.0, 1.0] for _ in range(20)]
    np.testing.assert_array_equal(_run_direct(rebuilt, inputs), _run_direct(fmu_file, inputs))


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_build_is_atomic_and_cli_rebuilds(tmp_path, version):
    from sprayer_cosim.cosim.cli import main

    assert main(["build-fmu", "--out", str(tmp_path), "--fmi", str(version)]) == 0
    assert (tmp_path / "SprayerRobot.fmu").exists()
    assert not list(tmp_path.glob(".*partial"))
    assert validate_fmu(str(tmp_path / "SprayerRobot.fmu")) == []
    assert _version(tmp_path / "SprayerRobot.fmu") == version


def test_master_loop_gives_identical_results_on_fmi2_and_fmi3():
    from sprayer_cosim.cosim.sim.runner import run_scenario

    a = run_scenario("circle-disturbed", duration=3.0)
    b = run_scenario("circle-disturbed", {"sim.fmi_version": 3, "duration": 3.0})
    cols = [*OUTPUT_NAMES, "u_L", "u_R"]
    assert b.meta["fmu"].endswith("fmi3/SprayerRobot.fmu") or "fmi3" in b.meta["fmu"]
    np.testing.assert_allclose(b.timeseries[cols].to_numpy(), a.timeseries[cols].to_numpy(), rtol=1e-12, atol=1e-12)


def test_installed_package_carries_a_ready_fmu(tmp_path):
    """`pip install .` builds the FMU into the installed package (skipped when running from a source tree)."""
    code = (
        "import sys; from sprayer_cosim import fmu; print(fmu.PACKAGED_FMU)\n"
        "sys.exit(0 if fmu.PACKAGED_FMU.exists() and fmu.PACKAGED_FMU3.exists() else 3)"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    if "site-packages" not in proc.stdout:
        pytest.skip("the project is not installed (running from a source tree)")
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.c
@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_harness_under_valgrind_has_no_errors_or_leaks(tmp_path, version):
    valgrind = shutil.which("valgrind")
    if not valgrind or not shutil.which("gcc"):
        pytest.skip("valgrind or gcc not installed")
    fmu_file = fmu_path(version)
    md = read_model_description(str(fmu_file))
    with zipfile.ZipFile(fmu_file) as zf:
        zf.extractall(tmp_path / "u")
    so = tmp_path / "u" / _binary(fmu_file)
    exe = tmp_path / "harness"
    include = Path(sprayer_fmu.__file__).parent / "c" / f"fmi{version}"
    source = ROOT / "tests" / "fmu" / "c" / ("harness.c" if version == 2 else "harness3.c")
    subprocess.run(
        ["gcc", "-std=c99", "-Wall", "-Werror", "-I", str(include), str(source), "-o", str(exe), "-ldl"], check=True
    )
    cmd = [
        valgrind,
        "--error-exitcode=9",
        "--leak-check=full",
        "--errors-for-leak-kinds=definite,indirect",
        str(exe),
        str(so),
        md.guid,
        "1000",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "1000 iterations OK" in proc.stdout
    assert "ERROR SUMMARY: 0 errors" in proc.stderr
