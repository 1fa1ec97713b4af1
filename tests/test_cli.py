"""The `cosim` command line, in-process: outputs, bad input, no partial results."""

import json

import pandas as pd
import pytest

from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.scenario import builtin_scenarios, load_scenario

DESIGN_COLUMNS = [
    "time",
    "x",
    "y",
    "alpha",
    "v",
    "omega",
    "i_L",
    "i_R",
    "omega_L",
    "omega_R",
    "m_h",
    "u_L",
    "u_R",
    "F_d",
    "T_d",
    "spray",
    "x_ref",
    "y_ref",
    "alpha_ref",
    "v_ref",
    "omega_ref",
    "e_x",
    "e_y",
    "e_alpha",
    "e_v",
    "e_omega",
    "solve_time",
    "solver_status",
]


def test_scenarios_lists_the_six(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ["velocity-step", "circle", "eight", "circle-disturbed", "eight-disturbed", "circle-feasible"]:
        assert name in out
    assert builtin_scenarios()[:6] == [
        "velocity-step",
        "circle",
        "eight",
        "circle-disturbed",
        "eight-disturbed",
        "circle-feasible",
    ]


def test_run_writes_design_outputs(tmp_path, capsys):
    assert main(["run", "circle-feasible", "--out", str(tmp_path), "--set", "duration=2", "--set", "mpc.P=12"]) == 0
    d = tmp_path / "circle-feasible"
    df = pd.read_parquet(d / "timeseries.parquet")
    assert list(df.columns[: len(DESIGN_COLUMNS)]) == DESIGN_COLUMNS
    assert len(pd.read_csv(d / "timeseries.csv")) == len(df) == 201
    metrics = json.loads((d / "metrics.json").read_text())
    assert {"e_x", "e_y", "e_alpha", "e_v", "e_omega"} <= set(metrics)
    assert {"IAE", "ISE", "ITSE", "ITAE", "rise_time", "settling_time"} <= set(metrics["e_x"])
    run = json.loads((d / "run.json").read_text())
    assert run["scenario"]["mpc"]["P"] == 12 and run["scenario"]["duration"] == 2
    assert {"versions", "seed", "wall_time_s", "scenario"} <= set(run)
    assert run["scenario"]["parameters"]["m_b"] == 30.0
    assert not list(tmp_path.glob(".*"))  # no temporary folders left


def test_user_file_with_base_and_overrides(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(
        'base = "circle"\nname = "slow-circle"\n[reference]\ntype = "circle"\nrate = 0.5\n'
        "[parameters]\nm_b = 35.0\n[mpc]\nW = [5, 5, 20]\n"
    )
    sc = load_scenario(f)
    assert sc.name == "slow-circle" and sc.parameters.m_b == 35.0 and sc.mpc.W == (5.0, 5.0, 20.0)
    assert sc.reference_spec == {"type": "circle", "rate": 0.5}
    assert sc.inputs["F_d"](5.0) == 0.0 and sc.duration == 10.0


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "no-such-scenario"], "unknown scenario 'no-such-scenario'"),
        (["run", "circle", "--set", "mpc.Ts=0"], "mpc.Ts must be a positive number"),
        (["run", "circle", "--set", "mpc.P=3"], "mpc.P must be >= mpc.m"),
        (["run", "circle", "--set", "parameters.m_b=-3"], "parameter m_b must be positive"),
        (["run", "circle", "--set", "mpc.Q=3"], "unknown key 'mpc.Q'"),
        (["run", "circle", "--set", "colour=red"], "unknown setting 'colour'"),
        (["run", "circle", "--set", "mpc.P=ten"], "mpc.P must be an integer"),
        (["run", "circle", "--set", "duration"], "--set expects key=value"),
        (["run", "circle", "--set", "inputs.F_d.type=sine"], "inputs.F_d.type must be constant, step, ramp or noise"),
        (["run", "missing.toml"], "does not exist"),
    ],
    ids=["unknown", "ts", "p-lt-m", "neg-mass", "unknown-key", "unknown-top", "type", "no-eq", "signal", "file"],
)
def test_bad_input_exits_2_with_one_line_and_no_output(argv, words, tmp_path, capsys):
    if argv[0] == "run":
        argv = [*argv, "--out", str(tmp_path / "out")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_malformed_toml_refused(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("duration = = 3\n")
    assert main(["run", str(f), "--out", str(tmp_path / "out")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_verify_json(capsys):
    assert main(["verify", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["controllability_rank"] for d in data] == [4, 9, 8]
    assert data[2]["removed_states"] == 1


def test_help_shows_examples(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "example:" in capsys.readouterr().out
