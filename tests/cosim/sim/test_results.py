"""cosim/sim/results.py: a run's result folder: never replaced silently, the umask's mode, a second writer."""

import json
import os

import pytest

from sprayer_cosim.cosim.cli import main


def test_a_folder_holding_another_run_is_never_replaced_silently(tmp_path, capsys):
    out = str(tmp_path)
    assert main(["run", "circle-feasible", "--set", "duration=1", "--out", out]) == 0
    first = json.loads((tmp_path / "circle-feasible" / "run.json").read_text())
    assert main(["run", "circle-feasible", "--set", "duration=1", "--out", out]) == 0  # the same run: replaced
    capsys.readouterr()
    assert main(["run", "circle-feasible", "--set", "duration=1", "--set", "mpc.P=12", "--out", out]) == 2
    err = capsys.readouterr().err
    assert "already holds a different run" in err and "--force" in err and len(err.strip().splitlines()) == 1
    kept = json.loads((tmp_path / "circle-feasible" / "run.json").read_text())
    assert kept["run_id"] == first["run_id"] and kept["scenario"]["mpc"]["P"] == 10
    assert main(["run", "circle-feasible", "--set", "duration=1", "--set", "mpc.P=12", "--out", out, "--force"]) == 0
    assert json.loads((tmp_path / "circle-feasible" / "run.json").read_text())["scenario"]["mpc"]["P"] == 12
    assert not list(tmp_path.glob(".*"))


def test_result_files_and_folders_get_the_umask_permissions(tmp_path):
    import stat

    old = os.umask(0o022)
    try:
        assert main(["run", "circle-feasible", "--set", "duration=1", "--out", str(tmp_path)]) == 0
    finally:
        os.umask(old)
    folder = tmp_path / "circle-feasible"
    assert stat.S_IMODE(folder.stat().st_mode) == 0o755
    for f in folder.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o644, f.name


def test_a_published_run_folder_survives_a_second_writer_of_the_same_run(tmp_path):
    from sprayer_cosim.cosim.errors import OutputExistsError
    from sprayer_cosim.cosim.sim.results import write_run
    from sprayer_cosim.cosim.sim.runner import run_scenario

    r = run_scenario("circle-feasible", duration=0.5)
    first = write_run(r, tmp_path, "7")
    stamp = (first / "run.json").stat().st_mtime_ns
    assert write_run(r, tmp_path, "7") == first  # the same run: the one in place is kept
    assert (first / "run.json").stat().st_mtime_ns == stamp and not list(tmp_path.glob(".*"))
    other = run_scenario("circle-feasible", duration=0.6)
    with pytest.raises(OutputExistsError):
        write_run(other, tmp_path, "7")
