"""The MPC in C (fmu/c/mpc) and SprayerMPC.fmu: the same controller as cosim/control/mpc, as an FMU that others run.

Oracles: the Python LTVMPC (cvxpy + Clarabel) over whole closed loops; cvxpy's own canonical data (the
committed C map must be what cosim/control/codegen.py generates now); FMPy's and fmutool's checkers; valgrind.
"""

import math
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from sprayer_cosim.cosim.config.c_support import c_controller_refusal
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.control.protocol import ControllerBase
from sprayer_cosim.cosim.control.qp import ORACLE_SETTINGS
from sprayer_cosim.cosim.errors import FMUError, ScenarioError
from sprayer_cosim.cosim.sim.mpc_c import CompiledMPC, FMUController, controller_parameters
from sprayer_cosim.cosim.sim.runner import run_scenario, simulate
from sprayer_cosim.fmu import build, fmu_path
from sprayer_cosim.fmu.mpc_variables import BY_NAME, MEASURED
from sprayer_cosim.models.parameters import Parameters

ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.parametrize(
    "name, overrides",
    [
        ("circle-feasible", {}),
        ("velocity-step", {}),
        ("eight", {"mpc.terminal": "lqr"}),  # the terminal weight: a Riccati equation per (v_r, omega_r)
        ("velocity-step", {"mpc.terminal": "lqr"}),
        ("velocity-step", {"mpc.terminal": "lqr", "mpc.W": [10.0, 5.0]}),  # W_x != W_y: no heading in velocity mode
        ("circle-feasible", {"mpc.terminal": "lqr", "mpc.du_weight": [1.0, 0.5]}),  # the tail carries the move
        ("circle-feasible", {"mpc.du_max": 0.1, "mpc.du_bound": "soft"}),  # a QP generated for this structure
        ("paper-unbounded", {}),  # bounds other than the default: a QP generated for them too
    ],
    ids=[
        "circle-feasible",
        "velocity-step",
        "eight-lqr",
        "velocity-lqr",
        "velocity-lqr-anisotropic",
        "lqr-du-weight",
        "du-max-soft",
        "unbounded",
    ],
)
@pytest.mark.slow
def test_the_c_controller_runs_the_closed_loop_of_the_python_one(name, overrides):
    py = run_scenario(name, overrides).timeseries
    c = run_scenario(name, {**overrides, "controller": "ltv-mpc-c"})
    assert c.meta["controller"] == "LTVMPC-C"
    ts = c.timeseries
    # the two interior-point solvers stop within 1e-8 of the same optimum; measured: duties within 1.1e-5 (eight),
    # positions within 9e-7 m
    np.testing.assert_allclose(ts[["u_L", "u_R"]].to_numpy(), py[["u_L", "u_R"]].to_numpy(), atol=5e-5)
    np.testing.assert_allclose(ts[["x", "y", "alpha"]].to_numpy(), py[["x", "y", "alpha"]].to_numpy(), atol=1e-6)
    np.testing.assert_allclose(ts[["v", "omega"]].to_numpy(), py[["v", "omega"]].to_numpy(), atol=1e-5)  # 2.5e-6
    assert set(ts["solver_status"].dropna()) <= {"optimal", ""}


class _Shadowed(ControllerBase):
    """The C controller in the loop, and the Python MPC with the oracle's Clarabel on each of its measurements."""

    name = "LTVMPC-C"

    def __init__(self, sc):
        self.c = CompiledMPC(sc.mpc, sc.model, sc.mode, sc.reference, sc.sim.fmi_version)
        self.oracle = LTVMPC(sc.mpc, sc.model, sc.mode)
        # Clarabel at 1e-12 (its defaults stop within 1e-8, duties up to 4.6e-6 off)
        self.oracle.solver = self.oracle._new_solver().with_settings(**ORACLE_SETTINGS)
        self.du: list[float] = []

    def solve(self, meas, ref):
        plan = self.c.solve(meas, ref)
        self.du.append(float(np.abs(plan.u - self.oracle.solve(meas, ref).u).max()))
        return plan


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in builtin_scenarios() if not c_controller_refusal(load_scenario(n))])
def test_the_c_controllers_duties_are_the_oracles_on_every_built_in_scenario(name):
    """The issue's bar: the applied duties within 1e-6 of Clarabel's, step by step on the same measurements
    (measured: at most 1.6e-9, the circle); the C's active set solves each QP exactly."""
    sc = load_scenario(name, {"controller": "ltv-mpc-c"})
    ctl = _Shadowed(sc)
    simulate(sc, controller=ctl)
    assert len(ctl.du) == sc.n_steps and max(ctl.du) < 1e-6


def test_the_controllers_defaults_are_mpcconfigs_and_circle_feasibles():
    """The FMU's start values are the Python defaults (its table is standard library only, so a test ties them)."""
    sc = load_scenario("circle-feasible")
    want = controller_parameters(MPCConfig(terminal="none"), Parameters(), "tracking", sc.reference)
    got = {name: BY_NAME[name].start for name in want}
    assert got == pytest.approx(want, rel=0, abs=1e-15)


def _controller(version: int = 2) -> FMUController:
    return FMUController(fmu_path(version, controller=True), "mpc", version)


def _meas(y: dict) -> list[float]:
    return [y[n] for n in MEASURED]


def test_two_instances_side_by_side_do_not_interfere():
    """No global state: two controllers with different references, stepped alternately, each as if alone."""
    sc = load_scenario("circle-feasible")
    other = load_scenario("circle-feasible", {"reference.radius": 2.0, "mpc.W": [5.0, 20.0, 1.0]})
    y = {n: 0.0 for n in MEASURED} | {"alpha": math.pi / 2, "m_h": 10.0}

    def run(ctrls, k_max=15):  # (controller, its measurement's scale): each sees its own measurements
        out = [[] for _ in ctrls]
        for k in range(k_max):
            for j, (ctl, scale) in enumerate(ctrls):
                yk = dict(y, x=0.01 * k * scale, v=0.05 * k)
                out[j].append(ctl.solve(yk).u.copy())
        return [np.array(o) for o in out]

    a, b = _controller(), FMUController(fmu_path(2, controller=True), "mpc2", 2)
    try:
        alone_a = run([(CompiledMPC(sc.mpc, sc.parameters, sc.mode, sc.reference, path=a.path), 1)])[0]
        together = run(
            [(CompiledMPC(sc.mpc, sc.parameters, sc.mode, sc.reference, path=a.path), 1), (_over(b, other), 2)]
        )
        alone_b = run([(_over(b, other), 2)])[0]
    finally:
        a.close()
        b.close()
    np.testing.assert_array_equal(together[0], alone_a)
    np.testing.assert_array_equal(together[1], alone_b)
    assert np.abs(alone_a - alone_b).max() > 1e-3  # they do differ: the test could see a mix-up


def _over(fmu: FMUController, sc, parameters: dict | None = None) -> CompiledMPC:
    """A CompiledMPC over an FMU instance of its own (not the per-thread one), initialised with ``parameters``
    (default: the scenario's)."""
    ctl = CompiledMPC.__new__(CompiledMPC)
    ctl.config, ctl.fmu, ctl.t, ctl.iterations = sc.mpc, fmu, 0.0, 0
    if parameters is None:
        parameters = controller_parameters(sc.mpc, sc.parameters, sc.mode, sc.reference)
    fmu.initialize(parameters)
    return ctl


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize(
    "name, value, said",
    [
        ("mpc_m", 11.0, "P must be >= m"),
        ("mpc_P", 12.0, "generated for P = 10, m = 5"),
        ("mpc_Ts", 0.0, "mpc_Ts must be positive"),
        ("mpc_W_y", -1.0, "W[1] must be finite and >= 0"),
        ("mpc_L_u_R", 0.0, "mpc_L_u_R must be positive"),
        ("mpc_v_max", 2.0, "v_max = 1.2"),
        ("mode", 2.0, "mode must be 0 (tracking) or 1 (velocity)"),
        ("mpc_P", 10.5, "mpc_P must be an integer"),
        ("ref_x_terms", 5.0, "at most 4"),
        ("mpc_terminal", 2.0, "terminal must be 0 (none) or 1"),
        ("mpc_du_max", 0.2, "du_max = 0 (soft: 0) built in"),
        ("mpc_du_weight_L", -1.0, "mpc_du_weight_L must be non-negative"),
        ("R_a", -4.0, "R_a must be positive"),
    ],
)
def test_bad_parameters_are_refused_at_initialization_with_the_reason(version, name, value, said):
    with _controller(version) as ctl:
        with pytest.raises(FMUError, match="exitInitializationMode") as err:
            ctl.initialize({name: value})
        assert said in str(err.value)


@pytest.mark.parametrize("version", [2, 3])
def test_non_finite_inputs_and_a_step_other_than_ts_are_refused(version):
    with _controller(version) as ctl:
        ctl.initialize({})
        with pytest.raises(FMUError, match="must be finite"):
            ctl.set_real(["x"], [float("nan")])
    with _controller(version) as ctl:
        ctl.initialize({})
        with pytest.raises(FMUError, match="samples every mpc_Ts = 0.1 s"):
            ctl.do_step(0.0, 0.05)


def _duties(ctl: FMUController, steps: list[tuple[dict | None, dict | None]]) -> np.ndarray:
    """Drive the controller: per step, the inputs set before its outputs are read (None: not read) and those set
    after (None: none); the duties read, or NaN."""
    out = []
    for k, (before, after) in enumerate(steps):
        u = [np.nan, np.nan]
        if before is not None:
            ctl.set_inputs(_meas(before))
            u = ctl.outputs()[:2].copy()
        if after is not None:
            ctl.set_inputs(_meas(after))
        ctl.do_step(0.1 * k, 0.1)
        out.append(u)
    return np.array(out)


ROBOT = {n: 0.0 for n in MEASURED} | {"alpha": math.pi / 2, "m_h": 10.0}  # circle-feasible's start


def _at(k: int) -> dict:
    return ROBOT | {"y": 0.002 * k, "omega_L": 0.5 * k, "omega_R": 1.5 * k, "i_R": 0.5 * k}


@pytest.mark.parametrize("version", [2, 3])
def test_a_step_commits_what_the_inputs_it_steps_with_leave_and_a_read_changes_nothing(version):
    """FMI: getting a variable does not change the FMU's state. The step commits the memory (the last duty, which
    du_weight weighs) of the inputs in force at doStep, whether the outputs were read before, after other inputs,
    or not at all."""
    sc = load_scenario("circle-feasible", {"mpc.du_weight": [2.0, 2.0]})
    params = controller_parameters(sc.mpc, sc.parameters, sc.mode, sc.reference)
    with FMUController(fmu_path(version, controller=True), "mpc", version) as ctl:
        ctl.initialize(params)
        late = _duties(ctl, [(_at(0), _at(1)), (_at(1), _at(2)), (_at(2), None)])  # read, then set the next
        ctl.initialize(params)
        unread = _duties(ctl, [(None, _at(1)), (None, _at(2)), (_at(2), None)])  # the same inputs at doStep
        ctl.initialize(params)
        read_only = _duties(ctl, [(_at(0), None), (_at(1), None), (_at(2), None)])
    assert late[-1] == pytest.approx(unread[-1], abs=0)  # what was read before the last inputs changed nothing
    assert np.abs(late[-1] - read_only[-1]).max() > 1e-4  # and the inputs the steps held did


def _loop(version: int, sc, reads: int, order: str, steps: int = 40) -> np.ndarray:
    """SprayerRobot.fmu and SprayerMPC.fmu in a loop of our own through FMPy, the controller's outputs read
    ``reads`` times more at every point (a logger, a GUI, a second engine), in ``order``: ``zero-delay`` (set the
    controller's inputs, read its duties) or ``jacobi`` (read the duties, then set the inputs, as libcosim and
    Ecos do); the plant's outputs at each point."""
    from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant

    params = controller_parameters(sc.mpc, sc.parameters, sc.mode, sc.reference)
    rows = []
    with (
        FMUController(fmu_path(version, controller=True), "mpc", version) as ctl,
        FMUPlant(fmi_version=version) as plant,
    ):
        ctl.initialize(params)
        plant.initialize(sc.fmu_parameters())
        meas = dict(zip(plant.output_names, plant.outputs(), strict=True))
        ctl.set_inputs(_meas(meas))
        for k in range(steps):
            for _ in range(reads):
                ctl.outputs()
            if order == "zero-delay":
                ctl.set_inputs(_meas(meas))
            u = ctl.outputs()[:2].copy()
            for _ in range(reads):
                ctl.outputs()
            plant.set_inputs([u[0], u[1], 0.0, 0.0, 0.0])
            plant.do_step(0.1 * k, 0.1)
            meas = dict(zip(plant.output_names, plant.outputs(), strict=True))
            if order == "jacobi":
                ctl.set_inputs(_meas(meas))
                for _ in range(reads):
                    ctl.outputs()  # Ecos reads the controller again after setting its inputs
            ctl.do_step(0.1 * k, 0.1)
            rows.append(plant.outputs().copy())
    return np.array(rows)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("order", ["zero-delay", "jacobi"])
def test_reading_the_controllers_outputs_more_often_does_not_change_the_run(version, order):
    """The closed loop with du_weight (the controller remembers its last duty), its outputs read 0, 1 and 3 times
    more at every communication point: bit for bit the same run (before, Ecos's second read moved it 2.7-6.0 cm)."""
    sc = load_scenario("circle-feasible", {"mpc.du_weight": [0.5, 0.5]})
    runs = [_loop(version, sc, reads, order) for reads in (0, 1, 3)]
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])
    assert np.abs(runs[0][-1, :2]).max() > 0.1  # the robot moved: the loop is closed


@pytest.mark.parametrize("version", [2, 3])
def test_under_delay_compensation_the_duties_are_the_plan_of_the_step_before(version):
    """From the second step on the duties depend on no input at their instant (the same in every exchange
    order); each is the plan made a step before from the state predicted with the duty then applied, as the
    Python MPC under the same compensation plans it."""
    from sprayer_cosim.cosim.sim.parts import make_controller
    from sprayer_cosim.models.trajectories import reference

    sc = load_scenario("circle-feasible", {"mpc.delay_compensation": True})
    params = controller_parameters(sc.mpc, sc.parameters, sc.mode, sc.reference)
    with FMUController(fmu_path(version, controller=True), "mpc", version) as ctl:
        ctl.initialize(params)
        ahead, other = [], []
        for k in range(4):  # at each instant: the duties read with other inputs, then with the step's own
            ctl.set_inputs(_meas(_at(k) | {"x": 0.01}))
            other.append(ctl.outputs()[:2].copy())
            ctl.set_inputs(_meas(_at(k)))
            ahead.append(ctl.outputs()[:2].copy())
            ctl.do_step(0.1 * k, 0.1)
    ahead, other = np.array(ahead), np.array(other)
    assert np.abs(other[0] - ahead[0]).max() > 1e-3  # the first come from the inputs read: nothing planned yet
    np.testing.assert_array_equal(other[1:], ahead[1:])
    python = make_controller(sc)
    want = [python.solve(_at(k), reference(sc.reference, k * 0.1 + np.arange(12) * 0.1)).u for k in range(4)]
    np.testing.assert_allclose(ahead, np.array(want), rtol=0, atol=1e-6)


def test_the_controller_holds_its_memory_in_the_fmu_state():
    """A restored state replays the same duties: the plan and the failure count live in the FMU state."""
    with _controller() as ctl:
        ctl.initialize({})
        y = {n: 0.0 for n in MEASURED} | {"alpha": math.pi / 2, "m_h": 10.0}
        for k in range(3):
            ctl.set_inputs(_meas(y | {"x": 0.02 * k}))
            ctl.outputs()
            ctl.do_step(0.1 * k, 0.1)
        state = ctl.get_state()
        blob = ctl.serialize_state(state)
        first = []
        for k in range(3, 6):
            ctl.set_inputs(_meas(y | {"x": 0.02 * k}))
            first.append(ctl.outputs()[:3].copy())
            ctl.do_step(0.1 * k, 0.1)
        ctl.set_state(ctl.deserialize_state(blob))
        again = []
        for k in range(3, 6):
            ctl.set_inputs(_meas(y | {"x": 0.02 * k}))
            again.append(ctl.outputs()[:3].copy())
            ctl.do_step(0.1 * k, 0.1)
        ctl.free_state(state)
    np.testing.assert_array_equal(np.array(again), np.array(first))


def test_scenarios_the_c_controller_cannot_run_are_refused_with_the_setting_to_change():
    with pytest.raises(ScenarioError, match="W_x != W_y.*make W_x = W_y or set mpc.terminal = 'none'"):
        load_scenario("circle-feasible", {"controller": "ltv-mpc-c", "mpc.terminal": "lqr", "mpc.W": [10, 5, 10]})
    with pytest.raises(ScenarioError, match="velocity_model"):
        load_scenario("circle-feasible", {"controller": "ltv-mpc-c", "mpc.velocity_model": "current"})
    with pytest.raises(ScenarioError, match="mpc.corridor"):
        load_scenario("circle-feasible", {"controller": "ltv-mpc-c", "mpc.corridor": 0.2})
    with pytest.raises(ScenarioError, match="path following"):
        load_scenario("circle-feasible", {"controller": "ltv-mpc-c", "path.follow": True})


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validate_and_fmutool_check_are_clean(version):
    from fmpy.validation import validate_fmu

    path = fmu_path(version, controller=True)
    assert validate_fmu(str(path)) == []
    exe = shutil.which("fmutool") or str(Path(__import__("sys").executable).parent / "fmutool")
    proc = subprocess.run([exe, "-input", str(path), "-check"], capture_output=True, text=True, timeout=120)
    said = proc.stdout + proc.stderr
    assert proc.returncode == 0 and f"compliant with FMI-{version}.0" in said, said[-2000:]
    assert f"No semantic error against the FMI-{version} standard" in said


@pytest.mark.parametrize("version", [2, 3])
def test_the_fmu_carries_its_sources_and_a_build_description(tmp_path, version):
    path = fmu_path(version, controller=True)
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
        build_xml = zf.read("sources/buildDescription.xml").decode()
    spec = build.controller_spec()
    for f in spec.source_files(version):
        assert f"sources/{f}" in names and f'<SourceFile name="{f}"/>' in build_xml
    assert {"sources/mpc.h", "sources/mpc_qp.h", "sources/core.h"} <= names
    md = read_model_description(str(path))
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert outputs == {"u_L", "u_R", "status", "iterations", "slack_max", "solve_time"}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    assert inputs == list(MEASURED)  # the plant's output names: an engine connects them name to name


@pytest.mark.c
@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_1000_instantiate_run_free_cycles_under_valgrind(tmp_path, version):
    valgrind = shutil.which("valgrind")
    if not valgrind or not shutil.which("gcc"):
        pytest.skip("valgrind or gcc not installed")
    path = fmu_path(version, controller=True)
    md = read_model_description(str(path))
    with zipfile.ZipFile(path) as zf:
        zf.extractall(tmp_path / "u")
    folder = build.platform_folder() if version == 2 else build.platform_folder_fmi3()  # this machine's binary
    so = tmp_path / "u" / "binaries" / folder / "SprayerMPC.so"
    assert so.exists()
    exe = tmp_path / "harness"
    include = ROOT / "fmu" / "c" / f"fmi{version}"
    source = ROOT / "tests" / "fmu" / "c" / ("harness.c" if version == 2 else "harness3.c")
    # the controller's interface: its 10 inputs (a plausible measurement) and its deterministic outputs
    defines = [
        "-DHARNESS_INPUTS=1,2,3,4,5,6,7,8,9,10",
        "-DHARNESS_VALUES=0.5,0.5,5.0,5.0,0.1,0.0,1.5,0.3,0.2,10.0",
        "-DHARNESS_OUTPUTS=20,21,22,23,24",
    ]
    cmd = ["gcc", "-std=c99", "-Wall", "-Werror", *defines, "-I", str(include), str(source), "-o", str(exe), "-ldl"]
    subprocess.run(cmd, check=True)
    cmd = [valgrind, "--error-exitcode=9", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect"]
    proc = subprocess.run([*cmd, str(exe), str(so), md.guid, "1000"], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "1000 iterations OK" in proc.stdout
    assert "ERROR SUMMARY: 0 errors" in proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_rebuilds_the_controller_from_its_sources_and_it_runs_the_same_loop(tmp_path, version):
    """The sources and the build description inside are enough: FMPy's builder (cmake) makes a binary that
    closes the loop as the packaged one does."""
    if not shutil.which("cmake"):
        pytest.skip("cmake is not installed")
    from fmu_rebuild import rebuild_from_sources

    packaged = fmu_path(version, controller=True)
    rebuilt = rebuild_from_sources(packaged, tmp_path / "SprayerMPC.fmu")
    sc = load_scenario("circle-feasible", {"duration": 2.0, "sim.fmi_version": version})
    runs = []
    for path in (packaged, rebuilt):
        ctl = CompiledMPC(sc.mpc, sc.parameters, sc.mode, sc.reference, fmi_version=version, path=path)
        from sprayer_cosim.cosim.sim.runner import simulate

        runs.append(simulate(sc, controller=ctl).timeseries[["x", "y", "u_L", "u_R"]].to_numpy())
    np.testing.assert_allclose(runs[1], runs[0], rtol=0, atol=1e-12)  # the same C, another compiler invocation


@pytest.mark.slow
def test_cosim_build_fmu_controller_for_a_scenario_sets_its_start_values(tmp_path, capsys):
    from sprayer_cosim.cosim.cli import main

    assert main(["build-fmu", "--controller", "--scenario", "velocity-step", "--out", str(tmp_path)]) == 0
    path = Path(capsys.readouterr().out.strip())
    assert path == tmp_path / "SprayerMPC.fmu" and not list(tmp_path.glob(".*partial"))
    md = read_model_description(str(path))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    sc = load_scenario("velocity-step")
    assert start == pytest.approx(controller_parameters(sc.mpc, sc.parameters, sc.mode, sc.reference), abs=0)
    assert start["mode"] == 1.0 and start["ref_x_rate"] == 0.0
    inputs = {v.name: float(v.start) for v in md.modelVariables if v.causality == "input"}
    assert inputs["m_h"] == sc.parameters.m_h0 and inputs["x"] == sc.start[0]  # the plant's first outputs
    # run with no parameter set: the start values alone close velocity-step's loop
    ctl = _over(FMUController(path, "mpc", 2), sc, parameters={})
    from sprayer_cosim.cosim.sim.runner import simulate

    got = simulate(sc, controller=ctl).timeseries
    want = run_scenario("velocity-step", {"controller": "ltv-mpc-c"}).timeseries
    np.testing.assert_array_equal(got[["v", "omega"]].to_numpy(), want[["v", "omega"]].to_numpy())
    ctl.fmu.close()
    assert main(["build-fmu", "--scenario", "velocity-step", "--out", str(tmp_path)]) == 2
    assert "add --controller" in capsys.readouterr().err


@pytest.mark.parametrize(
    "mode, overrides",
    [
        ("tracking", {"terminal": "lqr", "W": (10.0, 5.0, 10.0)}),
        ("tracking", {"terminal": "lqr", "W": (10.0, 10.0, 3.0)}),
        ("tracking", {"terminal": "none", "W": (10.0, 5.0, 10.0)}),
        ("velocity", {"terminal": "lqr", "W": (10.0, 5.0)}),
        ("velocity", {"terminal": "none", "W": (3.0, 5.0)}),
    ],
)
def test_the_c_controllers_own_refusal_is_the_one_python_decides(mode, overrides):
    """cosim/config/c_support.py decides what the C controller runs; SprayerMPC.fmu's own check (mpc.c's
    mpc_check, at initialisation) refuses exactly that, so neither side offers what the other refuses."""
    import dataclasses

    from sprayer_cosim.cosim.config.c_support import c_unsupported
    from sprayer_cosim.cosim.config.tables import MPCConfig
    from sprayer_cosim.cosim.errors import CosimError
    from sprayer_cosim.cosim.sim.mpc_c import FMUController, controller_parameters
    from sprayer_cosim.fmu import fmu_path

    config = dataclasses.replace(MPCConfig(), **overrides)
    sc = load_scenario("velocity-step" if mode == "velocity" else "circle-feasible")
    values = controller_parameters(config, sc.parameters, mode, sc.reference)
    fmu = FMUController(fmu_path(2, controller=True), "mpc")
    try:
        try:
            fmu.initialize(values)
            refused = None
        except CosimError as exc:
            refused = str(exc)
    finally:
        fmu.close()
    assert (refused is None) == (c_unsupported(config, mode) is None), refused
