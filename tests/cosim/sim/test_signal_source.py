"""The signal source (SprayerSignals.fmu): a scenario's input signals as an FMU, equal to the scenario's own."""

import numpy as np
import pytest
from fmpy import simulate_fmu

from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.sim.signal_source import breakpoints, driven, signal_fmu, table_value, within_step

#: every kind of signal, with times on and off the control grid
SIGNALS = {
    "inputs.F_d.type": "step",
    "inputs.F_d.time": 2.0,
    "inputs.F_d.before": 0.5,
    "inputs.F_d.value": -1.5,
    "inputs.T_d.type": "noise",
    "inputs.T_d.value": 0.1,
    "inputs.T_d.std": 0.3,
    "inputs.T_d.period": 0.2,
    "inputs.spray.type": "ramp",
    "inputs.spray.time": 1.05,
    "inputs.spray.before": 0.2,
    "inputs.spray.slope": 0.1,
    "duration": 6.0,
}
NAMES = ("F_d", "T_d", "spray")


def test_the_table_is_the_signal_at_every_instant():
    sc = load_scenario("circle-feasible", SIGNALS)
    grid = np.linspace(0.0, sc.duration, 6001)  # every ms, through the step, the ramp's start and each draw
    grid = np.concatenate([grid, [2.0 - 1e-13, 1.05, 0.2 * 7]])  # the edges themselves
    for name in NAMES:
        sig, points = sc.inputs[name], breakpoints(sc.inputs[name], sc.duration)
        got = np.array([table_value(points, t) for t in grid])
        want = np.array([sig(t) for t in grid])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15, err_msg=name)
    assert driven(sc) == NAMES
    assert driven(load_scenario("circle-feasible")) == ()


@pytest.mark.parametrize("version", [2, 3])
def test_the_fmu_outputs_the_scenarios_signals_at_each_communication_point(version):
    sc = load_scenario("circle-feasible", SIGNALS)
    res = simulate_fmu(str(signal_fmu(sc, version)), stop_time=sc.duration, step_size=0.05, output_interval=0.05)
    for name in NAMES:
        want = np.array([sc.inputs[name](t) for t in res["time"]])
        np.testing.assert_allclose(res[name], want, rtol=0, atol=1e-12, err_msg=name)
    assert np.ptp(res["T_d"]) > 0.5  # the draws are there, not a constant


def test_a_signal_that_changes_within_a_control_step_is_noted():
    notes = within_step(load_scenario("circle-feasible", SIGNALS))
    # the step at 2.0 s and the draws every 0.2 s change on the control grid; the ramp does not
    assert [n.split(" ")[0] for n in notes] == ["inputs.spray"]
    assert "set sim.record_step = 0.1" in notes[0]
    off_grid = {**SIGNALS, "inputs.F_d.time": 2.05, "inputs.T_d.period": 0.15}
    notes = within_step(load_scenario("circle-feasible", off_grid))
    assert [n.split(" ")[0] for n in notes] == ["inputs.F_d", "inputs.T_d", "inputs.spray"]
    assert within_step(load_scenario("circle-feasible", {**SIGNALS, "sim.record_step": 0.1})) == []


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validate_and_fmutool_check_the_signal_source_clean(version):
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from fmpy.validation import validate_fmu

    path = signal_fmu(load_scenario("circle-feasible", SIGNALS), version)
    assert validate_fmu(str(path)) == []
    exe = shutil.which("fmutool") or str(Path(sys.executable).parent / "fmutool")
    proc = subprocess.run([exe, "-input", str(path), "-check"], capture_output=True, text=True, timeout=120)
    said = proc.stdout + proc.stderr
    assert proc.returncode == 0 and f"compliant with FMI-{version}.0" in said, said[-2000:]
    assert f"No semantic error against the FMI-{version} standard" in said
