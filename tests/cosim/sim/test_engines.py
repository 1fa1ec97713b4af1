"""Our FMUs and SSPs in independent co-simulation engines: libcosim (OSP), Ecos, FMPy and an FMU container.

Each engine runs in its own process (they log to stdout and load native libraries of their own). The FMU:
the same inputs, the same start heading (a parameter, so the parameter path is tested too), 20 steps of
0.1 s. The SSP that ``cosim export-ssp`` writes: each engine loads it from the file alone and applies its
parameter set, which changes the outputs (mass, heading, a constant force); 20 steps against the FMU driven
directly with the same values. The closed-loop SSP (plant and SprayerMPC.fmu): each engine runs it from the
file alone, against the Python master run in that engine's order of the data exchange.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
from sprayer_cosim.cosim.sim.runner import run_scenario
from sprayer_cosim.fmu import fmu_path

pytestmark = pytest.mark.engines

INPUTS = {"u_L": 0.8, "u_R": 0.6, "spray": 1.0}
ALPHA0 = 0.5
OUT = ("x", "y", "alpha", "v", "omega", "i_L", "m_h")

LIBCOSIM = """
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimSlave import CosimLocalSlave
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.ERROR)
path, vr = sys.argv[1], json.loads(sys.argv[2])
ex = CosimExecution.from_step_size(step_size=100_000_000)  # ns
idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name="robot"))
obs = CosimObserver.create_last_value()
ex.add_observer(observer=obs)
for name, value in json.loads(sys.argv[3]).items():
    ex.real_initial_value(slave_index=idx, variable_reference=vr[name], value=value)
ex.simulate_until(target_time=2_000_000_000)
refs = [vr[n] for n in sys.argv[4].split(",")]
print("RESULT", json.dumps(obs.last_real_values(slave_index=idx, variable_references=refs)))
"""

ECOS = """
import json, sys
from ecospy.EcosSimulationStructure import EcosSimulationStructure
from ecospy.EcosSimulation import EcosSimulation
from ecospy.EcosParameterSet import EcosParameterSet
path, inputs = sys.argv[1], json.loads(sys.argv[3])
structure = EcosSimulationStructure()
structure.add_model("robot", path)
params = EcosParameterSet()
params.add_real("robot::alpha0", inputs.pop("alpha0"))
structure.add_parameter_set("start", params)
sim = EcosSimulation(structure=structure, step_size=0.1)
sim.init(parameter_set="start")  # Ecos applies a named parameter set only when init names it
for name, value in inputs.items():
    sim.set_real(f"robot::{name}", value)
sim.step_until(2.0)  # Ecos's clock adds 0.1 per step: it stops at 1.9000000000000006, after 19 steps
t_until = sim.get_time()
sim.step(1)
print("RESULT", json.dumps([sim.get_real(f"robot::{n}") for n in sys.argv[4].split(",")] + [t_until]))
sim.terminate()
sim.free()
"""


def _need(module: str) -> None:
    if importlib.util.find_spec(module) is None:  # not imported here: Ecos needs LD_LIBRARY_PATH before it loads
        if os.environ.get("CI") == "true":
            pytest.fail(f"{module} is not installed; the test extra installs it")
        pytest.skip(f"{module} is not installed (pip install '.[test]')")


def _run(cmd: list[str]) -> list[float]:
    env = {**os.environ, "LD_LIBRARY_PATH": str(Path(sys.prefix) / "lib")}  # Ecos needs libtbb.so.12 (pip's tbb)
    proc = subprocess.run([sys.executable, "-c", *cmd], capture_output=True, text=True, env=env, timeout=120)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(lines[-1][7:])


def _engine(code: str, module: str, version: int) -> list[float]:
    _need(module)
    path = fmu_path(version)
    with FMUPlant(path) as p:
        vr = p.vr
    values = {**INPUTS, "alpha0": ALPHA0}
    return _run([code, str(path), json.dumps(vr), json.dumps(values), ",".join(OUT)])


def _fmpy(version: int, inputs_from_step: int = 0) -> list[float]:
    with FMUPlant(fmi_version=version) as p:
        p.initialize({"alpha0": ALPHA0})
        for k in range(20):
            if k == inputs_from_step:
                p.set_inputs([INPUTS["u_L"], INPUTS["u_R"], 0.0, 0.0, INPUTS["spray"]])
            p.do_step(0.1 * k, 0.1)
        return p.get_real(list(OUT))


def test_libcosim_runs_the_fmi2_fmu_with_fmpys_results():
    got = _engine(LIBCOSIM, "libcosimpy", 2)
    want = _fmpy(2)  # libcosim applies initial values before the first step
    assert got == pytest.approx(want, rel=1e-13, abs=1e-15)  # libcosim's clock is integer nanoseconds


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_ecos_runs_the_fmu_with_fmpys_results(version):
    *got, t_until = _engine(ECOS, "ecospy", version)
    # inputs set after init act from the first step; step_until(2.0) stops one step short (float clock)
    assert t_until == pytest.approx(1.9, abs=1e-12)
    assert got == _fmpy(version)


# an SSP loaded in libcosim, the robot's variables by name
LIBCOSIM_SSP = """
import json, sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.ERROR)
ex = CosimExecution.from_ssp_file(ssp_path=sys.argv[1], step_size=100_000_000)  # ns
obs = CosimObserver.create_last_value()
ex.add_observer(observer=obs)
idx = ex.slave_index_from_instance_name("robot")
vr = {v.name.decode(): v.reference for v in ex.slave_variables(slave_index=idx)}
"""

SSP_LIBCOSIM = (
    LIBCOSIM_SSP
    + """
ex.simulate_until(target_time=2_000_000_000)
refs = [vr[n] for n in sys.argv[3].split(",")]
print("RESULT", json.dumps(obs.last_real_values(slave_index=idx, variable_references=refs)))
"""
)

SSP_ECOS = """
import json, sys
from ecospy.EcosSimulation import EcosSimulation
sim = EcosSimulation(ssp_path=sys.argv[1], step_size=0.1)
sim.init(parameter_set=sys.argv[2])  # the SSV's name: Ecos applies a parameter set only when init names it
sim.step(20)
print("RESULT", json.dumps([sim.get_real(f"robot::{n}") for n in sys.argv[3].split(",")]))
sim.terminate()
sim.free()
"""

SSP_FMPY = """
import json, sys
from fmpy.ssp.simulation import simulate_ssp
from sprayer_cosim.cosim.sim.exchange import fmpy_parameter_set
res = simulate_ssp(sys.argv[1], stop_time=2.0, step_size=0.1, parameter_set=fmpy_parameter_set(sys.argv[1]))
print("RESULT", json.dumps([float(res[f"robot.{n}"][-1]) for n in sys.argv[3].split(",")]))
"""

CONSTANT_FORCE = {"inputs.F_d.type": "constant", "inputs.F_d.value": 20.0}
SSP_OVERRIDES = {"parameters.m_b": 25.0, "start.alpha": 0.7, "start.x": 0.5, **CONSTANT_FORCE}


def _plant_alone(sc, version: int) -> list[float]:
    """The FMU driven directly: the scenario's parameters, its constant inputs, zero duties, 20 steps."""
    with FMUPlant(fmi_version=version) as p:
        p.initialize(sc.fmu_parameters())
        p.set_inputs([0.0, 0.0, sc.inputs["F_d"](0), sc.inputs["T_d"](0), sc.inputs["spray"](0)])
        for k in range(20):
            p.do_step(0.1 * k, 0.1)
        return p.get_real(list(OUT))


@pytest.mark.parametrize(
    "engine, module, version",
    [("libcosim", "libcosimpy", 2), ("ecos", "ecospy", 2), ("ecos", "ecospy", 3), ("fmpy", "fmpy", 2)],
    ids=["libcosim-fmi2", "ecos-fmi2", "ecos-fmi3", "fmpy-fmi2"],
)
def test_every_engine_runs_our_ssp_and_applies_its_parameters(tmp_path, engine, module, version):
    from sprayer_cosim.cosim.config.scenario import load_scenario
    from sprayer_cosim.cosim.sim.exchange import export_ssp

    _need(module)
    sc = load_scenario("circle-disturbed", SSP_OVERRIDES)  # spray on (a constant), F_d a constant 20 N
    ssp, notes = export_ssp(sc, tmp_path, fmi_version=version, plant_only=True)
    assert notes == []  # every input of this scenario is constant: the SSP holds the whole plant's setting
    code = {"libcosim": SSP_LIBCOSIM, "ecos": SSP_ECOS, "fmpy": SSP_FMPY}[engine]
    got = _run([code, str(ssp), sc.name, ",".join(OUT)])
    want = _plant_alone(sc, version)
    assert got == pytest.approx(want, rel=1e-13, abs=1e-15)  # libcosim's clock is integer nanoseconds
    unset = _plant_alone(load_scenario("circle-disturbed", CONSTANT_FORCE), version)
    moved = {n: abs(g - u) for n, g, u in zip(OUT, got, unset, strict=True)}
    assert moved["x"] > 0.1 and moved["alpha"] > 0.5  # x0 and alpha0 were applied
    # and m_b: 25 kg instead of 40 changes v after 2 s by 2.0e-3 m/s only (the rotors' inertia dominates)
    assert moved["v"] > 1e-3


def test_export_ssp_notes_an_input_signal_that_an_engine_runs_otherwise(tmp_path, capsys):
    from sprayer_cosim.cosim.cli import main

    assert main(["export-ssp", "circle-disturbed", "--out", str(tmp_path)]) == 0  # its step is on the grid
    assert capsys.readouterr().err == ""
    ramp = ["--set", "inputs.F_d.type=ramp", "--set", "inputs.F_d.time=1.0", "--set", "inputs.F_d.slope=0.5"]
    assert main(["export-ssp", "circle-disturbed", *ramp, "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("note: inputs.F_d (ramp) changes within a control step")


# -- the closed loop: SprayerRobot.fmu and SprayerMPC.fmu in one system --------------------------------------
LOOP_LIBCOSIM = (
    LIBCOSIM_SSP
    + """
rows = []
for k in range(int(sys.argv[2])):
    ex.step()
    rows.append(obs.last_real_values(slave_index=idx, variable_references=[vr[n] for n in sys.argv[3].split(",")]))
print("RESULT", json.dumps(rows))
"""
)

LOOP_ECOS = """
import json, sys
from ecospy.EcosSimulation import EcosSimulation
sim = EcosSimulation(ssp_path=sys.argv[1], step_size=0.1)
sim.init(parameter_set=sys.argv[4])  # both components' SSVs carry the scenario's name
rows = []
for k in range(int(sys.argv[2])):
    sim.step(1)
    rows.append([sim.get_real(f"robot::{n}") for n in sys.argv[3].split(",")])
print("RESULT", json.dumps(rows))
sim.terminate()
sim.free()
"""

LOOP_FMPY = """
import json, sys
from fmpy.ssp.simulation import simulate_ssp
from sprayer_cosim.cosim.sim.exchange import fmpy_parameter_set
n = int(sys.argv[2])
res = simulate_ssp(sys.argv[1], stop_time=0.1 * n - 1e-9, step_size=0.1, parameter_set=fmpy_parameter_set(sys.argv[1]))
# a row holds the outputs after the step that starts at its time
print("RESULT", json.dumps([[float(r[f"robot.{c}"]) for c in sys.argv[3].split(",")] for r in res]))
"""

LOOP_OUT = ("x", "y", "v", "omega", "alpha")
# each engine's order of the data exchange, found by running it (docs/fmu.md, "Exchange order")
ORDER = {"libcosim": "one-step-late", "ecos": "one-step-late", "fmpy": "one-step-late-zero-start"}
ENGINES = pytest.mark.parametrize(
    "engine, module, version",
    [("libcosim", "libcosimpy", 2), ("ecos", "ecospy", 2), ("ecos", "ecospy", 3), ("fmpy", "fmpy", 2)],
    ids=["libcosim-fmi2", "ecos-fmi2", "ecos-fmi3", "fmpy-fmi2"],
)
#: a user's own scenario file: another mass, horizon, weights and start pose, du_weight, the spray on, a force step
#: and a noisy torque
OWN_ROBOT = str(Path(__file__).resolve().parents[3] / "examples" / "own-robot.toml")


def _exportable() -> list[str]:
    from sprayer_cosim.cosim.config.c_support import closed_loop_ssp_refusal
    from sprayer_cosim.cosim.config.catalog import builtin_scenarios
    from sprayer_cosim.cosim.config.scenario import load_scenario

    return [n for n in builtin_scenarios() if closed_loop_ssp_refusal(load_scenario(n)) is None]


#: (scenario, overrides): every built-in scenario the closed-loop SSP carries, and the user's
CASES = [(n, {}) for n in _exportable()] + [(OWN_ROBOT, {})]
CASE_IDS = [n for n, _ in CASES[:-1]] + ["own-robot"]
_RUNS: dict = {}


def _master_run(name: str, overrides: dict, exchange: str, compensation: bool, controller: str = "ltv-mpc-c"):
    """The Python master's run (cached): its rows of LOOP_OUT at the control instants t_1..t_N, and its end
    error (position, or |(e_v, e_omega)| in velocity mode)."""
    key = (name, repr(sorted(overrides.items())), exchange, compensation, controller)
    if key not in _RUNS:
        settings = {**overrides, "controller": controller, "sim.exchange": exchange}
        r = run_scenario(name, {**settings, "mpc.delay_compensation": compensation})
        ts = r.timeseries
        n_sub = int(round(r.scenario.mpc.Ts / r.scenario.sim.record_step))
        last = ts.iloc[-1]
        end = np.hypot(last["e_v"], last["e_omega"]) if r.scenario.mode == "velocity" else r.metrics["position"]["end"]
        _RUNS[key] = (ts[list(LOOP_OUT)].to_numpy()[n_sub::n_sub], float(end))
    return _RUNS[key]


def _master(name: str, exchange: str, controller: str = "ltv-mpc-c", overrides=None) -> tuple[np.ndarray, int]:
    """The uncompensated master's rows at t_1..t_N, and N."""
    rows, _ = _master_run(name, overrides or {}, exchange, False, controller)
    return rows, len(rows)


def _engine_loop(engine: str, ssp: Path, n: int, name: str) -> np.ndarray:
    code = {"libcosim": LOOP_LIBCOSIM, "ecos": LOOP_ECOS, "fmpy": LOOP_FMPY}[engine]
    return np.array(_run([code, str(ssp), str(n), ",".join(LOOP_OUT), name]))


@ENGINES
@pytest.mark.slow
@pytest.mark.parametrize("name, overrides", CASES, ids=CASE_IDS)
def test_every_engine_runs_the_exported_loop_as_the_master_and_tracks_as_the_zero_delay_master(
    tmp_path, engine, module, version, name, overrides
):
    """The exported SSP (delay compensation on, the disturbances from the signal source) in each engine, against
    the master in that engine's order; and how well it tracks against the paper's loop with no delay at all."""
    from sprayer_cosim.cosim.config.scenario import load_scenario
    from sprayer_cosim.cosim.sim.exchange import export_ssp

    _need(module)
    sc = load_scenario(name, overrides)
    ssp, notes = export_ssp(sc, tmp_path, fmi_version=version)
    assert notes == []
    want, end = _master_run(name, overrides, ORDER[engine], True)
    got = _engine_loop(engine, ssp, len(want), sc.name)
    assert got.shape == want.shape
    # measured: at most 4.4e-10 m (libcosim, whose clock is integer ns: eight-disturbed), 0 (Ecos, FMPy)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    _, ideal = _master_run(name, overrides, "zero-delay", False)
    if engine == "fmpy" and name == OWN_ROBOT:
        # FMPy's connections start at 0: the plant gets no duty over the first step and the controller plans its
        # second from zeros. From this user's start off the reference that costs 3.7x the ideal's end error
        # (9.2 mm against 2.5 mm; benchmarks/delay_compensation.py); a built-in scenario starts on it
        assert end < 5 * ideal
    else:  # within 2x of the ideal (or both within 1 um, m/s: converged), in the engine's own order
        assert end <= 2 * max(ideal, 1e-6), (end, ideal)
    if name == "circle-feasible" and engine != "fmpy":  # and without compensation it does not
        assert _master_run(name, overrides, ORDER[engine], False)[1] > 10 * ideal


DU_WEIGHT = {"mpc.du_weight": [0.5, 0.5]}  # the controller remembers the duty it applied last


@ENGINES
@pytest.mark.slow
@pytest.mark.parametrize(
    "name, overrides",
    [("circle-feasible", {}), ("velocity-step", {}), ("circle-feasible", DU_WEIGHT)],
    ids=["circle-feasible", "velocity-step", "circle-feasible-du-weight"],
)
def test_every_engine_runs_the_uncompensated_loop_as_the_master_in_its_exchange_order(
    tmp_path, engine, module, version, name, overrides
):
    """Ecos reads the controller's outputs again after setting its inputs, libcosim does not: with du_weight (a
    memory of the last duty) both equal the master since a read changes no state (before: Ecos up to 16 cm off
    along the run)."""
    from sprayer_cosim.cosim.config.scenario import load_scenario
    from sprayer_cosim.cosim.sim.exchange import export_ssp

    _need(module)
    ssp, notes = export_ssp(load_scenario(name, overrides), tmp_path, fmi_version=version, delay_compensation=False)
    assert notes == []
    want, n = _master(name, ORDER[engine], overrides=overrides)
    got = _engine_loop(engine, ssp, n, name)
    assert got.shape == want.shape
    # measured: 2e-12 m (libcosim, Ecos) and 0 (FMPy, its zero start emulated exactly)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    # the loop really is closed by the MPC the scenario sets: it tracks (velocity-step: v -> 1 m/s)
    if name == "velocity-step":
        assert abs(got[-1, 2] - 1.0) < 0.02 and abs(got[-1, 3] - 1.0) < 0.02
    # against the other orders the same engine differs by far more than the tolerance: the order matters
    assert np.abs(_master(name, "zero-delay", overrides=overrides)[0] - got).max() > 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("overrides", [{"mpc.du_weight": [1.0, 1.0]}, {"inputs.spray.value": 1.0}])
def test_fmpys_zero_start_is_emulated_exactly_with_du_weight_and_spray(tmp_path, overrides):
    """FMPy's MPC first steps on all-zero inputs: what it remembers (its last duty, its model's tank mass) is
    from zeros; the master's one-step-late-zero-start does the same (it differed by 2.5 cm with du_weight)."""
    from sprayer_cosim.cosim.config.scenario import load_scenario
    from sprayer_cosim.cosim.sim.exchange import export_ssp

    sc = load_scenario("circle-feasible", overrides)
    ssp, _ = export_ssp(sc, tmp_path, delay_compensation=False)
    want, _ = _master_run("circle-feasible", overrides, "one-step-late-zero-start", False)
    got = _engine_loop("fmpy", ssp, len(want), sc.name)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)  # measured: 0


@pytest.mark.parametrize(
    "exchange, compensation, atol",
    # measured (x, y, v): 2.6e-8 zero-delay; 1.8e-4 one-step-late; 7.6e-6 zero-start. The C's active set solves
    # the QP exactly, Clarabel stops within its 1e-8 of the optimum (duties apart by 6e-7), and the loop that acts a
    # step late amplifies that some 300-fold; with delay compensation (the loop no longer late) 2.6e-8 in each
    # order, 3.4e-8 zero-start
    [
        ("zero-delay", False, 1e-6),
        ("one-step-late", False, 5e-4),
        ("one-step-late-zero-start", False, 5e-4),
        ("zero-delay", True, 1e-6),
        ("one-step-late", True, 1e-6),
        ("one-step-late-zero-start", True, 1e-6),
    ],
)
def test_the_python_mpc_and_the_c_mpc_close_the_same_loop_in_every_exchange_order(exchange, compensation, atol):
    c, _ = _master_run("circle-feasible", {}, exchange, compensation)
    py, _ = _master_run("circle-feasible", {}, exchange, compensation, controller="ltv-mpc")
    np.testing.assert_allclose(c[:, :3], py[:, :3], rtol=0, atol=atol)  # x, y [m] and v [m/s]


def test_with_du_weight_the_python_mpc_remembers_what_the_c_mpc_commits_in_a_late_order():
    """In a late order an engine reads the controller, then sets its new inputs, then steps it: the FMU's step
    commits the memory of the inputs it steps with (a read changes no state), and the Python MPC's solve_late
    keeps the same memory (without it: 2.5e-3 m apart)."""
    settings = {"mpc.du_weight": [1.0, 1.0]}
    c, _ = _master_run("circle-feasible", settings, "one-step-late", False)
    py, _ = _master_run("circle-feasible", settings, "one-step-late", False, controller="ltv-mpc")
    np.testing.assert_allclose(c[:, :3], py[:, :3], rtol=0, atol=1e-6)  # measured 3.7e-8


#: the container in parallel mode (compensated, as libcosim) on every case; in sequential mode (uncompensated) on
#: two with the signal source
CONTAINER = [(False, True, "one-step-late", *c) for c in CASES] + [
    (True, False, "zero-delay", *c)
    for c, i in zip(CASES, CASE_IDS, strict=True)
    if i in ("eight-disturbed", "own-robot")
]


@pytest.mark.slow
@pytest.mark.parametrize(
    "sequential, compensation, order, name, overrides",
    CONTAINER,
    ids=[f"parallel-{i}" for i in CASE_IDS] + ["sequential-eight-disturbed", "sequential-own-robot"],
)
def test_an_fmu_container_of_the_ssps_own_fmus_runs_the_closed_loop(
    tmp_path, sequential, compensation, order, name, overrides
):
    """fmu-manipulation-toolbox's container of the FMUs the SSP holds, with no start value of its own: each FMU
    starts as the scenario on its own. In parallel mode it exchanges as libcosim does; in sequential mode (the
    plant first) the controller steps with the plant's outputs at the end of the step and its duties are read
    after that step: no master order is that (the step commits the memory of inputs a step ahead of the duties it
    then outputs), so that mode is held to our own FMPy loop of the same calls (docs/fmu.md)."""
    import zipfile

    from fmpy import simulate_fmu

    from sprayer_cosim.cosim.config.scenario import load_scenario
    from sprayer_cosim.cosim.sim.exchange import export_ssp
    from sprayer_cosim.cosim.sim.signal_source import driven
    from sprayer_cosim.fmu.mpc_variables import MEASURED

    sc = load_scenario(name, overrides)
    ssp, _ = export_ssp(sc, tmp_path / "ssp", delay_compensation=compensation)
    with zipfile.ZipFile(ssp) as zf:
        fmus = [n for n in zf.namelist() if n.endswith(".fmu")]
        for n in fmus:
            (tmp_path / Path(n).name).write_bytes(zf.read(n))
    links = [["SprayerRobot.fmu", n, "SprayerMPC.fmu", n] for n in MEASURED]
    links += [["SprayerMPC.fmu", n, "SprayerRobot.fmu", n] for n in ("u_L", "u_R")]
    links += [["SprayerSignals.fmu", n, "SprayerRobot.fmu", n] for n in driven(sc)]
    spec = {
        "name": "Loop.fmu",
        "step_size": 0.1,
        "sequential": sequential,
        "auto_link": False,
        "fmu": ["SprayerRobot.fmu", "SprayerMPC.fmu"] + (["SprayerSignals.fmu"] if driven(sc) else []),
        "link": links,
        "output": [["SprayerRobot.fmu", n, n] for n in LOOP_OUT],
    }
    assert len(fmus) == len(spec["fmu"])
    (tmp_path / "loop.json").write_text(json.dumps(spec))
    tool = Path(sys.executable).parent / "fmucontainer"
    proc = subprocess.run(
        [str(tool), "-container", "loop.json", "-fmu-directory", str(tmp_path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0 and (tmp_path / "Loop.fmu").exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    res = simulate_fmu(str(tmp_path / "Loop.fmu"), stop_time=sc.duration, step_size=0.1, output_interval=0.1)
    got = np.array([[r[n] for n in LOOP_OUT] for r in res])[1:]
    want, _ = _master_run(name, overrides, order, compensation)
    if sequential:  # the controller commits the memory of inputs a step ahead of its duties: no master order
        np.testing.assert_allclose(got[: len(want)], _sequential_loop(tmp_path, spec, len(want)), rtol=0, atol=1e-12)
        assert np.abs(got[: len(want)] - want).max() > 1e-6  # measured 7.4e-5 (eight-disturbed), 3.7e-2 (own-robot)
    else:
        np.testing.assert_allclose(got[: len(want)], want, rtol=0, atol=1e-9)


def _sequential_loop(folder: Path, spec: dict, n: int) -> np.ndarray:
    """The container's sequential mode, in our own FMPy loop of the same FMUs: one transfer of every link after
    initialisation, then at each step, in the spec's order, each FMU's inputs set from the outputs linked to them
    as they are now, then its step; LOOP_OUT after each."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmus, vrs = {}, {}
    for name in spec["fmu"]:
        md = read_model_description(str(folder / name))
        vrs[name] = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=extract(str(folder / name)),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmus[name] = fmu

    def transfer(name):
        for src, out, dst, inp in spec["link"]:
            if dst == name:
                fmus[dst].setReal([vrs[dst][inp]], fmus[src].getReal([vrs[src][out]]))

    for name in reversed(spec["fmu"]):  # the container's initial transfer: the controller sees the plant's start
        transfer(name)
    rows = []
    for k in range(n):
        for name in spec["fmu"]:
            transfer(name)
            fmus[name].doStep(currentCommunicationPoint=0.1 * k, communicationStepSize=0.1)
        robot = spec["fmu"][0]
        rows.append(fmus[robot].getReal([vrs[robot][c] for c in LOOP_OUT]))
    for fmu in fmus.values():
        fmu.terminate()
        fmu.freeInstance()
    return np.array(rows)
