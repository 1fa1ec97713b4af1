"""The plant in other tools' hands: FMPy's own simulate_fmu, SSP, the FMI Cross-Check layout, Modelica."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import simulate_fmu

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.control.mpc import Plan
from sprayer_cosim.cosim.sim.exchange import crosscheck_reference, export_ssp
from sprayer_cosim.cosim.sim.plant_fmu import INPUT_NAMES, OUTPUT_NAMES, FMUPlant
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.fmu import fmu_path
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import initial_state
from sprayer_cosim.models.plant import simulate as oracle

ROOT = Path(__file__).resolve().parents[3]
#: the paper's plant's states, the Modelica model's (the battery's and the chassis' own speeds are beyond it)
STATES = ("i_L", "i_R", "omega_L", "omega_R", "x", "y", "alpha", "m_h")


class Schedule:
    """An open-loop 'controller': the duties of a table, one row per control step."""

    name = "open-loop"

    def __init__(self, duties):
        self.duties, self.k = np.asarray(duties, float), 0

    def solve(self, meas, ref):
        u = self.duties[min(self.k, len(self.duties) - 1)]
        self.k += 1
        return Plan(u, np.repeat(u[:, None], 10, axis=1), "open-loop", 0.0, 0.0)


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_simulate_fmu_with_an_input_table_matches_our_master_loop(version):
    rng = np.random.default_rng(5)
    duties = np.repeat(rng.uniform(-1, 1, size=(10, 2)), 5, axis=0)  # 50 steps of 0.1 s, changes every 0.5 s
    sc = load_scenario("circle-disturbed", {"duration": 5.0, "sim.fmi_version": version, "sim.record_step": 0.1})
    ours = simulate(sc, controller=Schedule(duties)).timeseries
    # the same inputs as FMPy input table: a change at t as rows at t - 1e-9 and t (FMPy interpolates linearly)
    t_steps = np.arange(50) * 0.1
    rows = []
    for k, t in enumerate(t_steps):
        u = [duties[k, 0], duties[k, 1], sc.inputs["F_d"](t), sc.inputs["T_d"](t), sc.inputs["spray"](t)]
        if k:
            rows.append((t - 1e-9, *rows[-1][1:]))
        rows.append((t, *u))
    table = np.array(rows, dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    start = {"x0": sc.start[0], "y0": sc.start[1], "alpha0": sc.start[2]}
    res = simulate_fmu(
        str(fmu_path(version)), stop_time=5.0, output_interval=0.1, input=table, output=list(OUTPUT_NAMES),
        start_values=start, fmi_type="CoSimulation",
    )  # fmt: skip
    for n in OUTPUT_NAMES:
        np.testing.assert_allclose(res[n], ours[n].to_numpy(), rtol=1e-10, atol=1e-12, err_msg=n)


def test_ssp_package_is_valid_ssp_with_component_relative_parameters(tmp_path):
    """The schema holds; the bound names are the component's own; nothing libcosim or FMPy refuses is written;
    the scenario's force step comes from the signal source, wired to the plant.

    That engines run it and apply the parameters is tests/cosim/sim/test_engines.py's.
    """
    from fmpy.ssp.ssd import read_ssd, read_ssv

    ssp, _ = export_ssp("circle-disturbed", tmp_path, plant_only=True)
    ssd = read_ssd(str(ssp))  # validates against the SSP 1.0 schema
    assert ssd.system.connectors == []  # libcosim: component-to-component connections only
    robot, signals = ssd.system.elements
    assert (signals.name, signals.source, signals.parameterBindings) == ("signals", "resources/SprayerSignals.fmu", [])
    wires = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert wires == {("signals", "F_d", "robot", "F_d")}  # the step; the constant spray is a start value
    # every input listed is wired (FMPy's simulate_ssp fails on an unconnected input)
    assert [(c.name, c.kind) for c in robot.connectors] == [("F_d", "input")] + [(n, "output") for n in OUTPUT_NAMES]
    binding = robot.parameterBindings[0]
    assert binding.source == "resources/circle-disturbed.ssv"
    params = read_ssv(str(ssp), resource=binding.source)  # validated too
    assert params.name == "circle-disturbed"  # the name Ecos's init(parameter_set=...) takes
    values = {p.name: float(p.value) for p in params.parameters}
    sc = load_scenario("circle-disturbed")
    assert values["m_b"] == sc.parameters.m_b and values["alpha0"] == sc.start[2]  # relative to the component
    assert values["spray"] == 1.0 and values["F_d"] == 0.0  # constant spray; the step's value at t = 0
    assert set(values) == set(sc.fmu_parameters()) | {"F_d", "T_d", "spray"}


#: a user's own scenario file: another mass, horizon, weights and start pose, du_weight, the spray on, a force step
#: and a noisy torque (the signal source carries both)
OWN_ROBOT = ROOT / "examples" / "own-robot.toml"


def _start_values(fmu: Path) -> dict[str, float]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return {v.name: float(v.start) for v in md.modelVariables if v.start is not None}


@pytest.mark.parametrize("version", [2, 3])
def test_each_fmu_of_the_ssp_starts_as_the_scenario_on_its_own(tmp_path, version):
    """No importer needs the SSV: each FMU's start values are the scenario's, and it initialises and runs alone."""
    import zipfile

    from fmpy.ssp.ssd import read_ssd, read_ssv

    sc = load_scenario(OWN_ROBOT)
    ssp, notes = export_ssp(sc, tmp_path, fmi_version=version)
    assert notes == []
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(tmp_path / "ssp")
    elements = {e.name: e for e in read_ssd(str(ssp)).system.elements}
    assert set(elements) == {"robot", "mpc", "signals"}
    for name, element in elements.items():
        fmu = tmp_path / "ssp" / element.source
        starts = _start_values(fmu)
        for binding in element.parameterBindings:  # the SSV says nothing the FMU does not start with
            for p in read_ssv(str(ssp), resource=binding.source).parameters:
                assert starts[p.name] == float(p.value), (name, p.name)
        res = simulate_fmu(str(fmu), stop_time=1.0, step_size=0.1, output_interval=0.1, fmi_type="CoSimulation")
        assert np.isfinite(res[res.dtype.names[1]]).all(), name
    robot = _start_values(tmp_path / "ssp" / elements["robot"].source)
    assert (robot["m_b"], robot["x0"], robot["alpha0"], robot["spray"]) == (30.0, 1.1, 1.6, 1.0)
    mpc = _start_values(tmp_path / "ssp" / elements["mpc"].source)
    assert (mpc["mpc_P"], mpc["mpc_m"], mpc["mpc_W_x"], mpc["mpc_du_weight_L"], mpc["m_b"]) == (15, 4, 20, 0.5, 30)
    assert mpc["mpc_delay_compensation"] == 1.0  # the SSP's default
    # its inputs start at the plant's first outputs, read from the plant FMU alone (m_h 0 before, not 10 kg)
    first = simulate_fmu(str(tmp_path / "ssp" / elements["robot"].source), stop_time=0.1, step_size=0.1)[0]
    for name in ("x", "y", "alpha", "v", "omega", "i_L", "m_h"):
        assert mpc[name] == first[name], name
    assert (mpc["x"], mpc["alpha"], mpc["m_h"]) == (1.1, 1.6, sc.parameters.m_h0) and mpc["m_h"] > 0
    # the MPC alone, from its start values, plans for the scenario's reference (its duties move the robot)
    res = simulate_fmu(str(tmp_path / "ssp" / elements["mpc"].source), stop_time=0.3, step_size=0.1)
    assert res["status"][0] == 0 and abs(res["u_L"][0]) > 0.01


def test_the_controller_has_delay_compensation_unless_the_scenario_or_the_command_says_not(tmp_path):
    from fmpy.ssp.ssd import read_ssv

    from sprayer_cosim.cosim.cli import main

    def compensation(ssp: Path) -> float:
        values = {p.name: float(p.value) for p in read_ssv(str(ssp), resource="resources/mpc.ssv").parameters}
        return values["mpc_delay_compensation"]

    assert compensation(export_ssp("velocity-step", tmp_path / "a")[0]) == 1.0
    sc = load_scenario("velocity-step", {"mpc.delay_compensation": False})
    assert compensation(export_ssp(sc, tmp_path / "b")[0]) == 0.0
    assert main(["export-ssp", "velocity-step", "--no-delay-compensation", "--out", str(tmp_path / "c")]) == 0
    assert compensation(tmp_path / "c" / "velocity-step.ssp") == 0.0


def test_the_closed_loop_ssp_wires_plant_and_controller_by_name_and_binds_each_its_own_set(tmp_path):
    from fmpy.ssp.ssd import read_ssd, read_ssv

    from sprayer_cosim.fmu.mpc_variables import MEASURED

    ssp, notes = export_ssp("velocity-step", tmp_path)
    ssd = read_ssd(str(ssp))  # validates against the SSP 1.0 schema
    assert ssd.system.connectors == []  # libcosim: component-to-component connections only
    robot, mpc = ssd.system.elements
    assert (robot.name, robot.source, mpc.name, mpc.source) == (
        "robot",
        "resources/SprayerRobot.fmu",
        "mpc",
        "resources/SprayerMPC.fmu",
    )
    wires = {(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections}
    assert wires == {("robot", n, "mpc", n) for n in MEASURED} | {("mpc", n, "robot", n) for n in ("u_L", "u_R")}
    # every connector listed is wired or an output (FMPy's simulate_ssp fails on an unconnected input)
    assert {c.name for c in robot.connectors if c.kind == "input"} == {"u_L", "u_R"}
    sets = {e.name: read_ssv(str(ssp), resource=e.parameterBindings[0].source) for e in (robot, mpc)}
    assert {p.name for p in sets.values()} == {"velocity-step"}  # Ecos applies both with init(parameter_set=...)
    values = {p.name: float(p.value) for p in sets["mpc"].parameters}
    assert values["mode"] == 1.0 and values["ref_x_rate"] == 0.0 and values["mpc_Ts"] == 0.1
    assert notes == []


def test_a_scenario_the_c_controller_cannot_run_has_no_closed_loop_ssp(tmp_path, capsys):
    from sprayer_cosim.cosim.cli import main

    f = tmp_path / "corridor.toml"
    f.write_text('base = "circle-feasible"\n\n[mpc]\ncorridor = 0.2\n')
    assert main(["export-ssp", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "does not support mpc.corridor" in err and "--plant-only" in err
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
    assert main(["export-ssp", str(f), "--plant-only", "--out", str(tmp_path / "out")]) == 0


def test_ssp_of_an_unknown_scenario_is_refused(tmp_path):
    from sprayer_cosim.cosim.cli import main

    assert main(["export-ssp", "nowhere", "--out", str(tmp_path)]) == 2
    assert not list(tmp_path.iterdir())


@pytest.fixture(scope="module")
def crosscheck(tmp_path_factory):
    from sprayer_cosim.cosim.cli import main

    out = tmp_path_factory.mktemp("xc")
    assert main(["export-crosscheck", str(out)]) == 0
    return out


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_crosscheck_layout_passes_fmpy_checks_and_the_fmu_matches_the_reference(crosscheck, version):
    from fmpy.cross_check import validate_result
    from fmpy.cross_check.validate_vendor_repo import read_csv, validate_test_fmu
    from fmpy.util import read_ref_opt_file

    (d,) = (crosscheck / "fmus" / version / "cs").glob("*/sprayer-cosim/*/SprayerRobot")
    assert validate_test_fmu(str(d)) == []
    for f in ("SprayerRobot.fmu", "SprayerRobot_in.csv", "SprayerRobot_ref.csv", "SprayerRobot_ref.opt", "ReadMe.txt"):
        assert (d / f).exists(), f
    opt = read_ref_opt_file(str(d / "SprayerRobot_ref.opt"))
    inputs, reference = read_csv(str(d / "SprayerRobot_in.csv")), read_csv(str(d / "SprayerRobot_ref.csv"))
    res = simulate_fmu(
        str(d / "SprayerRobot.fmu"), start_time=opt["StartTime"], stop_time=opt["StopTime"],
        output_interval=opt["StepSize"], input=inputs, output=list(reference.dtype.names[1:]),
    )  # fmt: skip
    assert validate_result(result=res, reference=reference, t_start=opt["StartTime"], t_stop=opt["StopTime"]) is None
    for n in reference.dtype.names[1:]:  # far inside FMPy's band: RK4 at 1 ms against solve_ivp
        assert np.max(np.abs(res[n] - reference[n])) <= 1e-7 * (1 + np.max(np.abs(reference[n]))), n


def test_crosscheck_reference_comes_from_the_oracle_not_the_fmu():
    ref = crosscheck_reference()
    p = Parameters()
    res = oracle(p, initial_state(p), (0.0, 1.0), np.array([0.6, 0.8, 0, 0, 0]), rtol=1e-11, atol=1e-12)
    assert ref["omega_L"][10] == pytest.approx(res.y[2, -1], rel=1e-9)
    assert ref["time"][0] == 0.0 and ref["time"][-1] == pytest.approx(10.0) and len(ref) == 101


# -- Modelica -------------------------------------------------------------------------------------
MODELICA = ROOT / "fmu" / "modelica"


def test_modelica_model_is_valid_and_written_in_the_physical_form():
    rumoca = pytest.importorskip("rumoca")
    for f in MODELICA.glob("*.mo"):
        assert rumoca.validate_source(f.read_text(), filename=str(f)) == [], f
    whole = "\n".join(f.read_text().replace("within;", "") for f in sorted(MODELICA.glob("*.mo")))
    assert rumoca.validate_source(whole, model="SprayerRobotRun") == []
    text = (MODELICA / "SprayerRobot.mo").read_text()
    assert "Real M_L" in text and "m * der(v)" in text and "J_B * der(omega_B)" in text  # not eq. 25-26's form
    assert "b_l" not in text and "S =" not in text


def test_modelica_plant_agrees_with_the_fmu_and_the_oracle_over_segments():
    rumoca = pytest.importorskip("rumoca")
    model = rumoca.Session(roots=[str(MODELICA)]).load(str(MODELICA / "SprayerRobotRun.mo"), model="SprayerRobotRun")
    p = Parameters()
    segments = [  # (duration, u_L, u_R, F_d, T_d, spray): duties, saturation, disturbances, the tank
        (0.7, 0.6, 0.9, 0.0, 0.0, 1.0),
        (0.5, 1.3, -0.4, 5.0, 0.0, 1.0),
        (0.8, -0.2, 0.7, -10.0, 0.8, 0.0),
        (0.6, 1.0, 1.0, 0.0, -0.5, 0.5),
    ]
    s = initial_state(p)
    start = dict(zip(("i_L0", "i_R0", "omega_L0", "omega_R0", "x0", "y0", "alpha0", "m_hstart"), s[:8], strict=True))
    plant = FMUPlant()
    plant.initialize({})
    t = 0.0
    try:
        for dur, *u in segments:
            # Modelica: a run of constant inputs from where the last one ended
            args = {f"robot.{k}": float(v) for k, v in start.items()}
            args |= dict(zip(("uL", "uR", "Fd", "Td", "sp"), u, strict=True))
            run = model.with_params(**args).simulate(
                t=(0.0, dur), dt=dur / 10, config=rumoca.SimConfig(rtol=1e-12, atol=1e-14)
            )
            mo = run.to_dataframe()[[f"robot.{n}" for n in STATES]].iloc[-1].to_numpy()
            # the oracle and the FMU over the same segment
            full = oracle(p, s, (0.0, dur), np.array(u), rtol=1e-12, atol=1e-12).y[:, -1]
            ref = full[:8]
            plant.set_inputs(u)
            plant.do_step(t, dur)
            fmu = np.array(plant.get_real(list(STATES)))
            scale = np.abs(ref) + 1e-6
            assert np.max(np.abs(mo - ref) / scale) < 1e-6, (dur, u)
            assert np.max(np.abs(mo - fmu) / scale) < 1e-6, (dur, u)
            s, t = full, t + dur
            start = dict(zip(start, mo, strict=True))
    finally:
        plant.close()
    assert pd.notna(s).all()
