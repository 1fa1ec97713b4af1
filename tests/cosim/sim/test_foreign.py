"""A run's files for other tools (cosim/sim/foreign.py), read back by those tools' own readers: FMPy's read_csv
for the CSV; scipy.io.loadmat, and DyMat's way of walking the Modelica layout, for the MAT file."""

import json

import numpy as np
import pandas as pd
import pytest
import scipy.io
from fmpy.util import read_csv

from sprayer_cosim.cosim.cli import main


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    assert main(["run", "field", "--set", "field.rows=1", "--out", str(out)]) == 0  # a spray_clipped column too
    return out / "field"


def _dymat(path):
    """DyMat 0.7's reading of a binTrans result file (it installs only from source, so it is restated here):
    names are the columns of ``name``; ``dataInfo``'s rows give each one's block and signed, 1-based row."""
    mat = scipy.io.loadmat(str(path), chars_as_strings=False)
    assert ["".join(r).rstrip() for r in mat["Aclass"]] == ["Atrajectory", "1.1", "", "binTrans"]
    names = ["".join(c).rstrip() for c in zip(*mat["name"], strict=True)]
    out = {}
    for i, name in enumerate(names):
        block, row = mat["dataInfo"][0][i], mat["dataInfo"][1][i]
        out[name] = np.sign(row) * mat[f"data_{max(block, 2) if row == 1 else block}"][abs(row) - 1]
    descriptions = ["".join(c).rstrip() for c in zip(*mat["description"], strict=True)]
    return out, dict(zip(names, descriptions, strict=True))


def test_fmpys_reader_reads_the_csv_as_the_parquet_holds_it_bit_for_bit(run_folder):
    parquet = pd.read_parquet(run_folder / "timeseries.parquet")
    csv = read_csv(run_folder / "timeseries.csv")
    floats = [c for c in parquet.columns if parquet[c].dtype.kind == "f"]
    assert len(csv) == len(parquet) and len(floats) > 30
    for c in floats:
        np.testing.assert_array_equal(csv[c], parquet[c].to_numpy(float), err_msg=c)
    legend = json.loads((run_folder / "run.json").read_text())["csv_codes"]["solver_status_code"]
    decoded = [legend[str(int(k))] for k in csv["solver_status_code"]]
    assert decoded == list(parquet["solver_status"].fillna(""))
    np.testing.assert_array_equal(csv["spray_clipped"], parquet["spray_clipped"].astype(int))


def test_the_mat_file_is_a_modelica_result_of_the_same_series_and_parameters(run_folder):
    parquet = pd.read_parquet(run_folder / "timeseries.parquet")
    series, descriptions = _dymat(run_folder / "timeseries.mat")
    np.testing.assert_array_equal(series["time"], parquet["time"])
    for c in ("x", "y", "v", "i_L", "m_h", "u_L", "e_y", "solve_time"):
        np.testing.assert_array_equal(series[c], parquet[c].to_numpy(float), err_msg=c)
    scenario = json.loads((run_folder / "run.json").read_text())["scenario"]
    assert series["m_b"][0] == series["m_b"][-1] == scenario["parameters"]["m_b"]  # a constant: first and last
    assert descriptions["U_0"].endswith("[V]") and descriptions["x"] == ""
