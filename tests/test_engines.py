"""SprayerRobot.fmu in independent co-simulation engines: libcosim (OSP) and Ecos, against FMPy's results.

Each engine runs in its own process (they log to stdout and load native libraries of their own). The same
inputs, the same start heading (a parameter, so the parameter path is tested too), 20 steps of 0.1 s.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sprayer_cosim.cosim.plant_fmu import FMUPlant
from sprayer_cosim.fmu import fmu_path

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
sim.step_until(2.0)
print("RESULT", json.dumps([sim.get_real(f"robot::{n}") for n in sys.argv[4].split(",")]))
sim.terminate()
sim.free()
"""


def _engine(code: str, module: str, version: int) -> list[float]:
    if importlib.util.find_spec(module) is None:  # not imported here: Ecos needs LD_LIBRARY_PATH before it loads
        if os.environ.get("CI") == "true":
            pytest.fail(f"{module} is not installed; the test extra installs it")
        pytest.skip(f"{module} is not installed (pip install '.[test]')")
    path = fmu_path(version)
    with FMUPlant(path) as p:
        vr = p.vr
    env = {**os.environ, "LD_LIBRARY_PATH": str(Path(sys.prefix) / "lib")}  # Ecos needs libtbb.so.12 (pip's tbb)
    values = {**INPUTS, "alpha0": ALPHA0}
    cmd = [sys.executable, "-c", code, str(path), json.dumps(vr), json.dumps(values), ",".join(OUT)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(lines[-1][7:])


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
    got = _engine(ECOS, "ecospy", version)
    # Ecos takes its first step at init: inputs set after init act from the second step on
    assert got == _fmpy(version, inputs_from_step=1)
    assert got != _fmpy(version, inputs_from_step=0)
