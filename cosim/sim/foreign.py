"""A run's time series in the files other tools read: a numeric CSV and a Modelica result MAT file.

- ``timeseries.csv`` holds numbers only, at full precision (17 significant digits round-trip a float64), so that
  FMPy's ``fmpy.util.read_csv`` (the FMI cross-check reader), NumPy's ``genfromtxt`` and a spreadsheet read the
  same values as the Parquet file. A text column becomes a code, with its legend in run.json (``csv_codes``), and a
  boolean column 0 or 1.
- ``timeseries.mat`` is a MATLAB v4 file in the layout OpenModelica and Dymola write ("dsres", ``Aclass`` =
  Atrajectory, 1.1, binTrans). Block 1 holds the scenario's plant parameters as constants, block 2 the time
  series, with time as the abscissa. DyMat, OMPython's reader and Dymola's own read it, and so does
  ``scipy.io.loadmat``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


def numeric_frame(df: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, dict[str, str]]]:
    """``df`` with every column numeric, and the legend of each coded text column: {column: {code: text}}."""
    out, codes = {}, {}
    for name, col in df.items():
        if pd.api.types.is_bool_dtype(col):
            out[name] = col.astype("int8")
        elif pd.api.types.is_numeric_dtype(col):
            out[name] = col
        else:  # a text column (the solver's status): a code per distinct value, in order of first appearance
            values = pd.Series(col, dtype="string").fillna("")
            legend = list(dict.fromkeys(values))
            codes[f"{name}_code"] = {str(k): text for k, text in enumerate(legend)}
            out[f"{name}_code"] = values.map({text: k for k, text in enumerate(legend)}).astype("int32")
    return pd.DataFrame(out), codes


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """A :func:`numeric_frame` as the CSV at ``path``."""
    frame.to_csv(path, index=False, float_format="%.17g", na_rep="nan")


def _char_matrix(texts: list[str]) -> np.ndarray:
    """Strings as a MATLAB char matrix, one string per column (the ``binTrans`` layout)."""
    width = max(1, *(len(t) for t in texts))
    # contiguous: scipy's v4 writer scrambles a transposed view's characters
    return np.ascontiguousarray(np.array([list(t.ljust(width)) for t in texts], dtype="U1").T)


def write_mat(frame: pd.DataFrame, path: Path, constants: dict[str, float], descriptions: dict[str, str]) -> None:
    """A :func:`numeric_frame` (with a ``time`` column) as a Modelica result file; ``constants`` go into block 1."""
    import scipy.io

    series = [c for c in frame.columns if c != "time"]
    consts = list(constants)
    names = ["time", *consts, *series]
    info = np.zeros((4, len(names)), dtype=np.int32)
    info[:, 0] = (0, 1, 0, -1)  # the abscissa
    for k in range(len(consts)):
        info[:, 1 + k] = (1, k + 2, 0, 0)  # block 1, row k + 1 (row 0 is the time's first and last)
    for k in range(len(series)):
        info[:, 1 + len(consts) + k] = (2, k + 2, 0, -1)  # block 2, row k + 1 (row 0 is the time)
    t = frame["time"].to_numpy(float)
    data_1 = np.array([[t[0], t[-1]], *([float(constants[c])] * 2 for c in consts)], dtype=np.float64)
    data_2 = np.vstack([t, *(frame[c].to_numpy(float) for c in series)])
    scipy.io.savemat(
        str(path),
        {
            "Aclass": np.array(["Atrajectory", "1.1", "", "binTrans"], dtype="U11"),
            "name": _char_matrix(names),
            "description": _char_matrix([descriptions.get(n, "") for n in names]),
            "dataInfo": info,
            "data_1": data_1,  # binTrans: a row per variable, a column per time point
            "data_2": data_2,
        },
        format="4",
    )
