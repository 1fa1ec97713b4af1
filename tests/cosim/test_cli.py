"""The `cosim` command line, in-process: outputs, bad input, no partial results."""

import json

import pandas as pd
import pytest

from sprayer_cosim.cosim.cli import main
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.scenario import load_scenario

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


def test_scenarios_lists_the_built_ins_in_the_papers_order(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    order = [
        "velocity-step",
        "circle",
        "eight",
        "velocity-disturbed",
        "circle-disturbed",
        "eight-disturbed",
        "circle-feasible",
    ]
    for name in order:
        assert name in out
    assert builtin_scenarios()[:7] == order
    lines = {line.split()[0]: line for line in out.splitlines()}
    assert " 10 s " in lines["circle"] and " 6 s " in lines["velocity-step"]
    assert "its path" in lines["field"] and " 10 s " not in lines["field"]  # not the 10 s default: 343 s resolved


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
    assert sc.reference_spec == {"type": "circle", "radius": 1.0, "rate": 0.5}  # merged key by key, as --set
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


def test_an_unstable_integration_step_is_refused_before_running(tmp_path, capsys):
    """h_int above RK4's stability limit for the plant's fastest pole (near -200 1/s) would diverge: exit 2."""
    argv = ["run", "circle", "--set", "sim.h_int=0.05", "--set", "sim.record_step=0.1", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "RK4 stability limit 0.01397 s" in err and len(err.strip().splitlines()) == 1
    assert main(["review", "circle", "--set", "sim.h_int=0.05", "--set", "sim.record_step=0.1"]) == 2
    assert not list(tmp_path.iterdir())
    assert load_scenario("circle", {"sim.h_int": 0.0139}).sim.h_int == 0.0139  # just inside the limit


def test_a_diverged_run_fails_with_one_line_and_leaves_no_result(tmp_path, capsys):
    # a force no motor could balance drives the shaft speeds far beyond the motors' reach within the first step
    argv = ["run", "circle", "--set", "inputs.F_d.value=1e9", "--set", "duration=1", "--out", str(tmp_path / "out")]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "diverged at t = 0.1 s" in err and "nothing was saved" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_the_master_refuses_a_blow_up_that_validation_did_not_catch():
    import dataclasses

    from sprayer_cosim.cosim.errors import FMUError, RunDiverged
    from sprayer_cosim.cosim.sim.runner import simulate

    sc = load_scenario("circle", {"duration": 2.0, "inputs.F_d.value": 5e5})  # valid input, no motor balances it
    with pytest.raises(
        RunDiverged, match=r"at t = 0\.[1-9] s: \|(i|omega)_[LR]\| = .* over 100x what the motors can reach"
    ):
        simulate(sc)
    sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, h_int=0.05, record_step=0.1))  # past validation
    with pytest.raises(FMUError, match="above RK4's stability limit"):  # then the FMU itself refuses it
        simulate(sc)


def test_metrics_json_carries_units_and_the_batch_rows_position_summary(tmp_path):
    import numpy as np

    from sprayer_cosim.cosim.batch.workers import metric_row
    from sprayer_cosim.cosim.sim.runner import run_scenario

    result = run_scenario("circle-feasible", duration=3.0)
    m = result.metrics
    assert m["units"]["e_x"]["IAE"] == "m s" and m["units"]["e_alpha"]["ISE"] == "(rad)^2 s"
    assert m["units"]["e_v"]["rise_time"] == "s" and m["units"]["position"]["IAE"] == "m s"
    df = result.timeseries
    t, pos = df["time"].to_numpy(), np.hypot(df["e_x"], df["e_y"]).to_numpy()
    assert m["position"]["IAE"] == pytest.approx(float(np.sum(0.5 * (pos[1:] + pos[:-1]) * np.diff(t))), rel=1e-12)
    assert m["position"]["tail_s"] == 1.5 and m["position"]["end"] == pytest.approx(pos[-1])
    row = metric_row(result)
    assert row["IAE.position"] == m["position"]["IAE"] and row["position_error_tail_mean"] == m["position"]["tail_mean"]


def test_version_flag(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"cosim {version('sprayer-cosim')}"


def test_light_verbs_do_not_load_the_numerical_stack():
    import subprocess
    import sys

    code = (
        "import sys; from sprayer_cosim.cosim.cli import main; main(['scenarios'])\n"
        "heavy = [m for m in ('cvxpy', 'control', 'scipy', 'matplotlib', 'pandas', 'fmpy') if m in sys.modules]\n"
        "print('heavy:', heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "circle-feasible" in out and out.strip().endswith("heavy: []")


def test_progress_is_a_live_bar_on_a_terminal_and_plain_lines_in_a_log():
    import io

    from sprayer_cosim.cosim.batch.progress import Progress

    log = io.StringIO()
    bar = Progress(2, "runs", stream=log)
    bar.update("first done")
    bar.update("second done")
    bar.close()
    assert log.getvalue() == "[1/2] first done\n[2/2] second done\n"

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty = Terminal()
    bar = Progress(2, "runs", stream=tty)
    bar.update("first done")
    bar.close()
    assert "\r" in tty.getvalue() and "1/2" in tty.getvalue() and "first done" not in tty.getvalue().splitlines()


def test_a_long_run_shows_its_simulated_time_on_a_terminal_and_nothing_in_a_log(tmp_path, monkeypatch, capsys):
    import io

    from sprayer_cosim.cosim.batch import progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty = Terminal()
    monkeypatch.setattr(progress.sys, "stderr", tty)
    assert main(["run", "circle-feasible", "--set", "duration=2", "--out", str(tmp_path / "a")]) == 0
    screen = tty.getvalue()
    assert "circle-feasible" in screen and "20/20" in screen and "t = 2.0 s" in screen and "\r" in screen
    capsys.readouterr()
    assert main(["run", "circle-feasible", "--set", "duration=2", "--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err  # a log (not a terminal): no bar and no line per step
    assert err == "" and not progress.Progress(20, "x", stream=io.StringIO(), terminal_only=True).enabled


def test_simulate_reports_every_control_step():
    from sprayer_cosim.cosim.sim.runner import simulate

    steps = []
    simulate(load_scenario("circle-feasible", {"duration": 1.0}), on_step=steps.append)
    assert steps == list(range(10))


def test_a_typo_in_a_scenario_name_gets_a_suggestion(capsys):
    assert main(["run", "circl"]) == 2
    assert "did you mean 'circle'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "h_int, status", [(1e-3, "pass"), (0.009, "warn"), (0.015, "fail")], ids=["1ms", "9ms", "15ms"]
)
def test_review_checks_the_integration_step_against_rk4s_limit(h_int, status):
    import dataclasses

    from sprayer_cosim.cosim.sim.review import integration_step

    sc = load_scenario("circle-feasible")
    sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, h_int=h_int))  # past validation for the fail case
    check = integration_step(sc)
    assert check.status == status and "RK4 is stable up to 14 ms (fastest pole -199 1/s)" in check.detail


def test_one_merge_rule_for_a_users_file_and_for_set(tmp_path):
    f = tmp_path / "bigger.toml"
    f.write_text('base = "circle"\n[reference]\nradius = 2.0\n')  # only the key that changes
    from_file = load_scenario(f)
    from_set = load_scenario("circle", {"reference.radius": 2.0})
    assert from_file.reference_spec == from_set.reference_spec == {"type": "circle", "radius": 2.0, "rate": 2.0}
    line = tmp_path / "line.toml"
    line.write_text('base = "circle"\n[reference]\ntype = "line"\nspeed = 0.5\n')  # another type: a new table
    assert load_scenario(line).reference_spec == {"type": "line", "speed": 0.5}
    switched = load_scenario("circle", {"reference.speed": 0.5, "reference.type": "line"})
    assert switched.reference_spec == {"type": "line", "speed": 0.5}


@pytest.mark.parametrize(
    "argv, words, status",
    [
        (["run", "circle", "--set", "reference.raduis=2"], "did you mean 'radius'?", 2),
        (["run", "circle", "--set", "reference.radius=big"], "reference.radius must be a finite number, got 'big'", 2),
        (["run", "circle", "--set", "reference.center=5"], "reference.center must be a list of 2 finite numbers", 2),
        (["run", "circle", "--set", "mpc.P=100000"], "mpc.P must be at most 500", 2),
        (["run", "circle", "--set", "mpc.W=[1, 2]"], "mpc.W must be 3 non-negative numbers in tracking mode", 2),
        (["run", "circle", "--set", "durration=3"], "did you mean 'duration'?", 2),
        (["run", "circle", "--set", "mpc.Pp=3"], "unknown key 'mpc.Pp'; did you mean 'mpc.P'?", 2),
        (["run", "circle", "--set", "measurement.dealy=1"], "did you mean 'measurement.delay'?", 2),
        (["run", "circle", "--set", "inputs.F_d.vlaue=1"], "did you mean 'inputs.F_d.value'?", 2),
        (["run", "circle", "--set", "mpc.W=[-1, 1, 1]"], "mpc.W must be non-negative weights (each >= 0)", 2),
        (["run", "circle", "--set", "reference.radius=-1"], "reference.radius of a circle must be a positive", 2),
        (["run", "velocity-step", "--set", "path.follow=true"], "path.follow needs a path to follow", 2),
        (["run", "circle", "--set", "duration=1e9"], "records 1e+11 samples, about 146 TiB in memory", 2),
        (["run", "circle", "--out", "FILE"], "is not a result folder", 2),
        (
            ["run", "circle", "--set", "duration=0.5", "--out", "/proc/nope"],
            "directory /proc/nope: /proc is not writ",
            2,
        ),
        (["run", "circle", "--set", "duration=0.5", "--out", "/sys/kernel"], "cannot write to the output directory", 2),
        (["report", "/sys/kernel"], "cannot write the report into /sys/kernel: /sys/kernel is not writable", 2),
        (["verify", "--ts", "0"], "--ts must be a positive, finite sample time", 2),
        (["verify", "--ts", "nan"], "--ts must be a positive, finite sample time", 2),
        (["review", "circle", "--set", "mpc.m=0"], "mpc.m must be an integer >= 1", 2),
        (["export-ssp", "circl"], "did you mean 'circle'", 2),
        (["report", "NOWHERE"], "does not exist", 2),
    ],
    ids=[
        "ref-typo",
        "ref-nan",
        "ref-pair",
        "P-huge",
        "W-short",
        "top-typo",
        "mpc-typo",
        "meas-typo",
        "input-typo",
        "W-negative",
        "radius-negative",
        "path-on-velocity",
        "duration-huge",
        "out-file",
        "out-proc",
        "out-unwritable",
        "report-unwritable",
        "ts-0",
        "ts-nan",
        "review-m",
        "ssp-name",
        "report-missing",
    ],
)
def test_bad_input_on_every_verb_is_one_line_and_exit_2(argv, words, status, tmp_path, capsys):
    (tmp_path / "FILE").write_text("")
    argv = [a.replace("FILE", str(tmp_path / "FILE")).replace("NOWHERE", str(tmp_path / "nowhere")) for a in argv]
    if argv[0] == "run" and "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    assert main(argv) == status
    err = capsys.readouterr().err
    assert words in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_a_mistyped_verb_gets_a_suggestion(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["reproduec"])
    assert exc.value.code == 2 and "did you mean 'reproduce'?" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["circl"])  # a scenario where the command goes
    assert exc.value.code == 2 and "did you mean 'cosim run circle'?" in capsys.readouterr().err


def test_ctrl_c_in_a_run_is_one_line_and_130_and_saves_nothing(tmp_path, monkeypatch, capsys):
    from sprayer_cosim.cosim.sim import runner

    def interrupted(*args, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "simulate", interrupted)
    assert main(["run", "circle-feasible", "--out", str(tmp_path / "out")]) == 130
    assert capsys.readouterr().err.strip() == "cosim run: interrupted"
    assert not (tmp_path / "out").exists()


def test_a_failed_compile_in_build_fmu_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CC", "false")  # a compiler that fails
    assert main(["build-fmu", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosim build-fmu: failed: compiling the FMU failed") and len(err.splitlines()) == 1
    assert not list(tmp_path.glob("*.fmu"))


def test_an_unwritable_output_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    """An existing --out that cannot be written: one line, exit 2, and the run never starts (nor the batch)."""
    from sprayer_cosim.cosim.sim import runner

    monkeypatch.setattr(runner, "simulate", lambda *a, **kw: pytest.fail("the run started"))
    assert main(["run", "circle", "--out", "/sys/kernel"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "cosim run: error: cannot write to the output directory /sys/kernel: /sys/kernel is not writable " \
        "(Permission denied)"  # fmt: skip
    sweep = tmp_path / "s.toml"
    sweep.write_text('base = "circle"\n[set]\nduration = 0.5\n[grid]\n"mpc.P" = [8, 9]\n')
    from sprayer_cosim.cosim.batch import executors

    monkeypatch.setattr(executors, "in_process", lambda: pytest.fail("the batch started"))
    assert main(["batch", str(sweep), "--out", "/sys/kernel"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosim batch: error: cannot write to the output directory /sys/kernel") and "\n" not in err


def test_a_bad_grid_value_is_refused_before_the_first_run(tmp_path, capsys):
    sweep = tmp_path / "s.toml"
    sweep.write_text('base = "circle"\n[set]\nduration = 0.5\n[grid]\n"parameters.m_b" = [30.0, -5.0]\n')
    assert main(["batch", str(sweep), "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "cosim batch: error: run 1 (parameters.m_b = -5.0): parameters: parameter m_b must be positive " \
        "(body mass), got -5.0"  # fmt: skip
    assert not (tmp_path / "b").exists()  # nothing written
    mc = tmp_path / "mc.toml"  # a Monte Carlo draw that leaves the range is refused the same way
    mc.write_text(
        'base = "circle"\nseed = 1\n[set]\nduration = 0.5\n[montecarlo]\nsamples = 20\n'
        '[montecarlo.settings."mpc.u_max"]\ndist = "normal"\nmean = 0.9\nstd = 0.2\n'
    )
    assert main(["batch", str(mc), "--out", str(tmp_path / "m")]) == 2
    assert "mpc.u_max must be in (0, 1]" in capsys.readouterr().err and not (tmp_path / "m").exists()


def test_a_refusal_loads_no_numerical_library(tmp_path):
    """Bad input is checked before cvxpy, scipy, python-control, pandas and FMPy are imported (a refusal is fast)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from sprayer_cosim.cosim.cli import main\n"
        "for argv in (['run', 'circle', '--set', 'mpc.Pp=3'], ['review', 'circle', '--set', 'duration=-1'],\n"
        "             ['export-ssp', 'circl'], ['build-fmu', '--controller', '--scenario', 'circl'],\n"
        "             ['batch', sys.argv[1]]):\n"
        "    assert main(argv) == 2, argv\n"
        "heavy = sorted(m for m in ('cvxpy', 'scipy', 'control', 'pandas', 'fmpy', 'matplotlib') if m in sys.modules)\n"
        "print(','.join(heavy))\n"
    )
    sweep = tmp_path / "typo.toml"
    sweep.write_text('base = "circle"\n[set]\nduraton = 3\n[grid]\n"mpc.P" = [8]\n')
    out = subprocess.run([sys.executable, "-c", code, str(sweep)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", out.stdout


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "circle", "--out", ""], "cosim run: error: --out must name a folder, got '' (for the current folder"),
        (["export-ssp", "circle", "--out", " "], "--out must name a folder, got ' '"),
        (["report", "FILE"], "is a file; cosim report takes the folder that cosim run, reproduce or batch wrote"),
    ],
    ids=["out-empty", "out-blank", "report-a-file"],
)
def test_an_empty_out_or_a_file_to_report_is_one_line_and_writes_nothing(argv, words, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("x")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE"]


def test_numerical_warnings_are_one_line_at_the_end(monkeypatch, capsys):
    import numpy as np

    import sprayer_cosim.cosim.cli as cli

    def overflowing(args):
        np.exp(np.array([1e308]))  # an overflow, as an absurd value makes deep in a run
        np.array([1.0]) / np.array([0.0])
        print("done")
        return 0

    monkeypatch.setattr(cli, "_cmd_show", overflowing)
    assert main(["show", "circle"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "done\n"
    assert captured.err.strip().splitlines() == [
        "cosim show: warning: 2 numerical warning(s), the first: overflow encountered in exp (in test_cli.py): some "
        "figure of this run is out of range (inf or nan)"
    ]


@pytest.mark.parametrize(
    "sets, words",
    [
        (["parameters.U_0=1e6"], "stall current U_0 / (R_a + R_z) = 2.27e+05 A is beyond sim.plausible_current = 50 A"),
        (
            ["estimator.type=kf", 'measurement.outputs=["x"]'],
            "the estimator is not observable from measurement.outputs",
        ),
    ],
    ids=["stall-current", "unobservable"],
)
def test_a_run_of_implausible_settings_runs_and_warns_in_one_line(sets, words, tmp_path, capsys):
    argv = ["run", "circle-feasible", "--set", "duration=1", "--out", str(tmp_path)]
    assert main(argv + [a for s in sets for a in ("--set", s)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cosim run: warning: ") and words in err[0], err
    raised = ["--set", "sim.plausible_current=1e6"] if "U_0" in sets[0] else []
    if raised:  # the threshold is a setting
        assert main(argv + ["--force", "--set", sets[0], *raised]) == 0
        assert capsys.readouterr().err == ""
