"""The SSP's step and exchange order, and the closed loop as one FMU (cosim/sim/container.py).

An SSP says its step (OSP's FixedStepAlgorithm, which libcosim reads) and the order it was exported for. A
Gauss-Seidel SSP (`cosim export-ssp --order gauss-seidel`) steps the controller first, without compensation,
and its controller holds the duties of its step: run in the container's sequential mode it is our master's
zero-delay loop exactly. The Jacobi SSP in the container's parallel mode is the master's one-step-late loop;
each run in the other mode departs, and our tools say so.
"""

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd
from test_engines import LIBCOSIM_SSP, LOOP_OUT, OWN_ROBOT, _master_run, _need, _run

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.cosim.sim.container import container_description, export_container, order_warning, ssp_exchange
from sprayer_cosim.cosim.sim.exchange import export_ssp

pytestmark = pytest.mark.engines
CASES = [("eight-disturbed", {}), (OWN_ROBOT, {}), ("velocity-step", {"mpc.du_weight": [0.5, 0.5]})]
IDS = ["eight-disturbed", "own-robot", "velocity-step-du-weight"]


RUN_CONTAINER = """
import json, sys
from fmpy import simulate_fmu
res = simulate_fmu(sys.argv[1], stop_time=float(sys.argv[2]), step_size=0.1, output_interval=0.1)
print("RESULT", json.dumps([[float(r[c]) for c in sys.argv[3].split(",")] for r in res]))
"""


def _container_rows(fmu: Path, duration: float, n: int) -> np.ndarray:
    """The container run by FMPy in a process of its own (a container's runtime library stays out of this one)."""
    rows = _run([RUN_CONTAINER, str(fmu), repr(duration), ",".join(LOOP_OUT)])
    return np.array(rows)[1 : n + 1]


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides", CASES, ids=IDS)
def test_a_gauss_seidel_ssp_in_the_containers_sequential_mode_is_the_zero_delay_master(tmp_path, name, overrides):
    _need("fmu_manipulation_toolbox")
    sc = load_scenario(name, overrides)
    ssp, _ = export_ssp(sc, tmp_path, order="gauss-seidel")
    fmu, notes = export_container(ssp, tmp_path)
    assert notes == [] and container_description(ssp, "x")["sequential"] is True
    want, _ = _master_run(name, overrides, "zero-delay", False)
    np.testing.assert_allclose(_container_rows(fmu, sc.duration, len(want)), want, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_the_jacobi_ssps_container_is_the_one_step_late_master_and_each_order_run_otherwise_departs(tmp_path):
    _need("fmu_manipulation_toolbox")
    name = "eight-disturbed"
    sc = load_scenario(name)
    jacobi, _ = export_ssp(sc, tmp_path / "j")
    parallel, notes = export_container(jacobi, tmp_path / "j")
    assert notes == []
    want, _ = _master_run(name, {}, "one-step-late", True)
    np.testing.assert_allclose(_container_rows(parallel, sc.duration, len(want)), want, rtol=0, atol=1e-9)
    # the same SSPs in the other scheduling: a warning that names the fix, and another loop
    wrong, notes = export_container(jacobi, tmp_path / "jw", sequential=True)
    assert len(notes) == 1 and "exported for the jacobi order and runs here in the gauss-seidel" in notes[0]
    assert "cosim export-ssp --order gauss-seidel" in notes[0]
    assert np.abs(_container_rows(wrong, sc.duration, len(want)) - want).max() > 1e-3
    gs, _ = export_ssp(sc, tmp_path / "g", order="gauss-seidel")
    _, notes = export_container(gs, tmp_path / "gw", sequential=False)
    assert "exported for the gauss-seidel order" in notes[0] and "a step late" in notes[0]


def test_the_ssp_says_its_step_stop_and_order_and_stays_schema_valid(tmp_path):
    sc = load_scenario("circle-feasible", {"mpc.Ts": 0.05, "duration": 3.0})
    for order, compensated in (("jacobi", True), ("gauss-seidel", False)):
        ssp, _ = export_ssp(sc, tmp_path / order, order=order)
        read_ssd(str(ssp))  # validates against the SSP 1.0 schema
        assert ssp_exchange(ssp) == {"step": 0.05, "stop": 3.0, "order": order, "delay_compensation": compensated}
        with zipfile.ZipFile(ssp) as zf:
            ssd = zf.read("SystemStructure.ssd").decode()
            ssv = zf.read("resources/mpc.ssv").decode()
        first = ssd.index('name="mpc"') < ssd.index('name="robot"')
        assert first == (order == "gauss-seidel")  # the controller steps first in a Gauss-Seidel order
        assert f'name="exchange_order"><ssv:Real value="{float(order == "gauss-seidel")!r}"' in ssv
    plant, _ = export_ssp(sc, tmp_path / "plant", plant_only=True)
    assert ssp_exchange(plant) == {"step": 0.05, "stop": 3.0, "order": None, "delay_compensation": None}
    assert order_warning(plant, sequential=True) is None


def test_a_gauss_seidel_ssp_refuses_delay_compensation_and_notes_the_scenarios():
    with pytest.raises(ScenarioError, match="no delay to compensate; leave delay compensation off"):
        export_ssp("circle-feasible", "/nonexistent", order="gauss-seidel", delay_compensation=True)
    with pytest.raises(ScenarioError, match="must be one of jacobi, gauss-seidel, got 'parallel'"):
        export_ssp("circle-feasible", "/nonexistent", order="parallel")


def test_a_gauss_seidel_export_notes_the_scenarios_compensation_it_leaves_off(tmp_path):
    sc = load_scenario("circle-feasible", {"mpc.delay_compensation": True, "duration": 1.0})
    _, notes = export_ssp(sc, tmp_path, order="gauss-seidel")
    assert notes == ["mpc.delay_compensation is off in a Gauss-Seidel SSP: its controller steps before the plant"]


@pytest.mark.slow
def test_libcosim_runs_the_ssp_with_no_step_argument_at_the_ssps_step(tmp_path):
    """Without a step libcosim segfaulted; it now takes the FixedStepAlgorithm's, and runs as with 0.1 s given."""
    _need("libcosimpy")
    ssp, _ = export_ssp("circle-feasible", tmp_path)
    code = LIBCOSIM_SSP.replace(", step_size=100_000_000", "") + (
        "\nrows = []\nfor k in range(int(sys.argv[2])):\n    ex.step()\n"
        "    rows.append(obs.last_real_values(slave_index=idx, variable_references=[vr[n] for n in "
        "sys.argv[3].split(',')]))\nprint('RESULT', json.dumps(rows))\n"
    )
    assert "step_size" not in code.split("from_ssp_file")[1].split("\n")[0]
    rows = np.array(_run([code, str(ssp), "30", ",".join(LOOP_OUT)]))
    want, _ = _master_run("circle-feasible", {}, "one-step-late", True)
    np.testing.assert_allclose(rows, want[:30], rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "value, why",
    [(2.0, "parameter exchange_order must be in [0, 1], got 2"), (0.5, "parameter exchange_order must be an integer")],
)
def test_the_controller_refuses_an_exchange_order_but_0_or_1(value, why):
    from fmpy import simulate_fmu as run

    from sprayer_cosim.fmu import fmu_path

    said = []
    with pytest.raises(Exception, match="fmi2ExitInitializationMode failed"):
        run(
            str(fmu_path(2, controller=True)),
            stop_time=0.2,
            step_size=0.1,
            start_values={"exchange_order": value},
            debug_logging=True,
            logger=lambda *a: said.append(a[-1].decode()),
        )
    assert any(why in s for s in said), said


def test_export_ssp_order_and_container_from_the_command_line(tmp_path):
    cmd = [sys.executable, "-m", "sprayer_cosim.cosim.cli", "export-ssp", "circle-feasible", "--out", str(tmp_path)]
    bad = subprocess.run([*cmd, "--order", "parallel"], capture_output=True, text=True)
    assert bad.returncode == 2 and "invalid choice: 'parallel'" in bad.stderr
    proc = subprocess.run([*cmd, "--order", "gauss-seidel", "--set", "duration=1"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert ssp_exchange(tmp_path / "circle-feasible.ssp")["order"] == "gauss-seidel"
    assert json.loads(json.dumps(container_description(tmp_path / "circle-feasible.ssp", "c.fmu")))["sequential"]
