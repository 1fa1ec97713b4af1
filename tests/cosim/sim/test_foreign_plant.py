"""The master drives a plant FMU it did not build: ``[plant] fmu`` and ``[plant.names]``.

Two FMUs made from SprayerRobot.fmu by the fmu-manipulation-toolbox (a test dependency), not by us: a
container that embeds it (its parameters renamed ``sprayerrobot.<name>``), and a copy whose inputs and
outputs carry other names. Each runs a scenario as SprayerRobot.fmu itself does.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sprayer_cosim.cosim.batch.workers import metric_row
from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.config.tables import PLANT_PARAMETERS
from sprayer_cosim.cosim.errors import PlantInterfaceError, ScenarioError
from sprayer_cosim.cosim.sim.runner import run_scenario
from sprayer_cosim.fmu import fmu_path

pytestmark = pytest.mark.engines

TOOLBOX = Path(sys.executable).parent
RENAMED = {"x": "pos_x", "y": "pos_y", "alpha": "heading", "u_L": "duty_left", "u_R": "duty_right"}
COLUMNS = ["x", "y", "alpha", "v", "omega", "i_L", "m_h", "u_L", "u_R"]


def _tool(*args: str, cwd: Path) -> None:
    proc = subprocess.run([str(TOOLBOX / args[0]), *args[1:]], cwd=cwd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


@pytest.fixture(scope="module")
def container(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("container")
    (d / "SprayerRobot.fmu").write_bytes(fmu_path(2).read_bytes())
    (d / "wrapped.json").write_text('{"name": "Wrapped.fmu", "step_size": 0.01, "fmu": ["SprayerRobot.fmu"]}')
    _tool("fmucontainer", "-container", "wrapped.json", "-auto-parameter", "-fmu-directory", str(d), cwd=d)
    return d / "Wrapped.fmu"


@pytest.fixture(scope="module")
def renamed(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("renamed")
    (d / "names.csv").write_text("name;newName\n" + "".join(f"{a};{b}\n" for a, b in RENAMED.items()))
    _tool("fmutool", "-input", str(fmu_path(2)), "-rename-from-csv", "names.csv", "-output", "Renamed.fmu", cwd=d)
    return d / "Renamed.fmu"


def _scenario_file(tmp_path: Path, fmu: Path, names: dict[str, str]) -> Path:
    rows = "".join(f'{k} = "{v}"\n' for k, v in names.items())
    f = tmp_path / "mine.toml"
    f.write_text(f'base = "circle-feasible"\nduration = 2.0\n\n[plant]\nfmu = "{fmu}"\n\n[plant.names]\n{rows}')
    return f


def _same_run(scenario_file: Path) -> None:
    ours = run_scenario("circle-feasible", duration=2.0).timeseries[COLUMNS].to_numpy()
    r = run_scenario(scenario_file)
    np.testing.assert_allclose(r.timeseries[COLUMNS].to_numpy(), ours, rtol=1e-12, atol=1e-12)
    assert r.meta["fmu"] == str(load_scenario(scenario_file).plant.fmu) and r.meta["fmu_parameters_not_set"] == []


def test_a_container_of_the_fmu_runs_the_scenario_as_the_fmu_itself(container, tmp_path):
    _same_run(_scenario_file(tmp_path, container, {p: f"sprayerrobot.{p}" for p in PLANT_PARAMETERS}))


def test_a_copy_with_renamed_variables_runs_through_the_name_map(renamed, tmp_path):
    _same_run(_scenario_file(tmp_path, renamed, RENAMED))


def test_a_missing_variable_and_a_wrong_causality_are_one_line_refusals(renamed, container, tmp_path, capsys):
    f = _scenario_file(tmp_path, renamed, {})
    with pytest.raises(PlantInterfaceError, match=r"Renamed.fmu has no output 'x'; map it in \[plant.names\]"):
        run_scenario(f)
    f = _scenario_file(tmp_path, renamed, {**RENAMED, "v": "m_b"})
    with pytest.raises(PlantInterfaceError, match=r"Renamed.fmu: 'm_b' \(our 'v'\) is parameter, not an output"):
        run_scenario(f)
    f = _scenario_file(tmp_path, container, {})  # circle-feasible sets its start: the container names it otherwise
    with pytest.raises(PlantInterfaceError, match=r"has no parameter 'x0', which start.x sets; map it"):
        run_scenario(f)
    assert main(["run", str(f), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "has no parameter 'x0'" in err[0]
    assert not (tmp_path / "out").exists()  # nothing half-written


def test_the_plant_table_is_checked_before_anything_runs(tmp_path):
    with pytest.raises(ScenarioError, match=r"plant.fmu: no such file '.*nowhere.fmu'"):
        load_scenario("circle-feasible", {"plant.fmu": str(tmp_path / "nowhere.fmu")})
    with pytest.raises(ScenarioError, match=r"unknown key 'plant.names.xx'; did you mean 'plant.names.x'"):
        load_scenario("circle-feasible", {"plant.names.xx": "pos_x"})
    with pytest.raises(ScenarioError, match=r"unknown key 'plant.fmi'"):
        load_scenario("circle-feasible", {"plant.fmi": 2})


def test_a_batch_drives_the_scenarios_plant_in_its_workers(renamed, tmp_path):
    import pandas as pd

    _scenario_file(tmp_path, renamed, RENAMED)
    sweep = 'name = "foreign"\nbase = "mine.toml"\n[grid]\n"parameters.m_b" = [30.0, 35.0]\n'
    (tmp_path / "sweep.toml").write_text(sweep)
    assert main(["batch", str(tmp_path / "sweep.toml"), "--workers", "2", "--out", str(tmp_path / "b")]) == 0
    summary = pd.read_csv(tmp_path / "b" / "summary.csv")
    for m_b, iae in zip(summary["setting.parameters.m_b"], summary["IAE.position"], strict=True):
        alone = run_scenario("circle-feasible", {"duration": 2.0, "parameters.m_b": m_b})  # SprayerRobot.fmu itself
        assert iae == pytest.approx(metric_row(alone)["IAE.position"], rel=1e-12)


def test_a_plant_of_another_fmi_version_than_the_scenario_names_is_refused(renamed, tmp_path):
    from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
    from sprayer_cosim.cosim.sim.runner import simulate

    with FMUPlant(fmi_version=2) as plant:
        with pytest.raises(ScenarioError, match=r"sim.fmi_version = 3 but the plant given is FMI 2.0"):
            simulate(load_scenario("circle-feasible", {"duration": 0.2, "sim.fmi_version": 3}), plant=plant)
    f = _scenario_file(tmp_path, renamed, RENAMED)  # a scenario's own FMU: its own version decides ...
    assert len(run_scenario(load_scenario(f, {"duration": 0.2})).timeseries) == 21
    with pytest.raises(ScenarioError, match=r"sim.fmi_version = 3 but the plant given is FMI 2.0"):
        run_scenario(f, {"duration": 0.2, "sim.fmi_version": 3})  # ... unless the scenario names another
