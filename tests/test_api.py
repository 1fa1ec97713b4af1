"""The public Python API, ``import sprayer_cosim as sc``: its names stay, it loads nothing on import, the loop steps
and runs as the command line's run does, a controller of one's own closes it, and its results are reported."""

import importlib.util
import inspect
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import sprayer_cosim as sc
from sprayer_cosim.cosim.cli import main

ROOT = Path(__file__).resolve().parents[1]
PUBLIC = ["load", "run", "save", "report", "batch", "ClosedLoop", "Scenario", "Controller", "ControllerBase", "Plan"]


def _example():
    spec = importlib.util.spec_from_file_location("pure_pursuit", ROOT / "examples" / "pure_pursuit.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_public_names_stay_importable_and_documented():
    assert set(PUBLIC) <= set(sc.__all__) <= set(dir(sc))
    for name in sc.__all__:
        obj = getattr(sc, name)
        assert inspect.getdoc(obj), f"sc.{name} has no docstring"
    for name in ("load", "run", "save", "batch"):  # numpydoc sections on the functions
        doc = inspect.getdoc(getattr(sc, name))
        assert "Parameters\n----------" in doc and "Returns\n-------" in doc, name
    with pytest.raises(AttributeError, match="has no attribute 'simulate'"):
        _ = sc.simulate


def test_importing_the_package_loads_no_numerical_library():
    code = "import sys, sprayer_cosim as sc; sc.load; print(sorted(m for m in ('numpy', 'pandas') if m in sys.modules))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_a_stepped_loop_is_the_run_and_stops_when_left():
    scenario = sc.load("circle-feasible", {"duration": 1.0})
    loop = sc.ClosedLoop(scenario)
    steps = list(loop)
    assert [s.k for s in steps] == list(range(10)) and steps[-1].time == pytest.approx(1.0)
    stepped, whole = loop.result(), sc.run(scenario)
    cols = ["x", "y", "alpha", "u_L", "u_R"]
    np.testing.assert_array_equal(stepped.timeseries[cols].to_numpy(), whole.timeseries[cols].to_numpy())
    assert steps[-1].outputs["x"] == whole.timeseries["x"].iloc[-1]
    assert steps[3].duties == (whole.timeseries["u_L"].iloc[30], whole.timeseries["u_R"].iloc[30])
    with pytest.raises(RuntimeError, match="has run already"):
        next(iter(loop))
    left = sc.ClosedLoop(scenario)
    for step in left:
        if step.k == 2:
            break
    with pytest.raises(RuntimeError, match="not run to its end"):
        left.result()
    with pytest.raises(sc.ScenarioError, match="unknown scenario 'circl'"):
        sc.load("circl")
    with pytest.raises(TypeError, match="a Scenario is resolved"):
        sc.run(scenario, {"duration": 2.0})


def test_an_own_controller_closes_the_loop_is_saved_and_reported_as_ours(tmp_path, capsys):
    example = _example()
    scenario = sc.load("circle-feasible", {"name": "pursuit"})
    ctrl = example.PurePursuitPI(scenario.mpc.Ts)
    assert isinstance(ctrl, sc.Controller)
    loop = sc.ClosedLoop(scenario, controller=ctrl)
    for _ in loop:
        pass
    result = loop.result()
    assert result.meta["controller"] == "pure-pursuit-pi" and result.meta["mission"]["ok"]
    assert result.metrics["position"]["end"] < 0.02  # from 1 m off onto the circle (measured 4.9 mm)
    folder = sc.save(result, tmp_path / "runs")
    assert folder == tmp_path / "runs" / "pursuit" and (folder / "run.json").exists()
    assert main(["report", str(tmp_path / "runs")]) == 0
    page = (tmp_path / "runs" / "report.html").read_text()
    assert "pure-pursuit-pi" in page and "pursuit" in page
    md = (tmp_path / "runs" / "report.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| pursuit | pure-pursuit-pi | tracking |"))
    assert row.count("not used") == 5 and "its own" in row  # no MPC horizon, weights or terminal: its own solver


def test_a_batch_from_python_is_the_command_lines(tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "circle-feasible"\n[set]\nduration = 2.0\n[grid]\n"mpc.P" = [5, 8]\n')
    out = sc.batch(sweep, tmp_path / "b", timeseries=False)
    assert out.failed == 0 and list(out.table["mission"]) == ["ok", "ok"]
    assert list(out.table["setting.mpc.P"]) == [5, 8]
