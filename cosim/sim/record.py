"""What a run's record holds besides its time series: the table of its columns, and its metadata (run.json)."""

from __future__ import annotations

import os
import platform
import sys

import numpy as np
import pandas as pd

from sprayer_cosim.cosim import __version__
from sprayer_cosim.cosim.config.settings import Scenario
from sprayer_cosim.cosim.sim.plant_fmu import OUTPUT_NAMES
from sprayer_cosim.models.parameters import SPECS
from sprayer_cosim.models.trajectories import reference, wrap_angle


def frame(t, outs, ins, traj, solve_time, status, slack, extra: dict | None = None, ref=None) -> pd.DataFrame:
    """The time series in the column order of docs/design.md section 6, built in one go.

    (Column by column, pandas would copy the frame at every insertion.) ``ref``: the reference at the
    rows, if not ``traj`` at ``t`` (path following governs it).
    """
    ref = reference(traj, t) if ref is None else ref
    cols: dict[str, np.ndarray] = {"time": t}
    cols.update({name: outs[:, k] for k, name in enumerate(OUTPUT_NAMES)})
    cols.update({name: ins[:, k] for k, name in enumerate(("u_L", "u_R", "F_d", "T_d", "spray"))})
    cols.update(x_ref=ref.x, y_ref=ref.y, alpha_ref=ref.alpha, v_ref=ref.v, omega_ref=ref.omega)
    cols["e_x"] = ref.x - cols["x"]
    cols["e_y"] = ref.y - cols["y"]
    cols["e_alpha"] = wrap_angle(ref.alpha - cols["alpha"])
    cols["e_v"] = ref.v - cols["v"]
    cols["e_omega"] = ref.omega - cols["omega"]
    cols["solve_time"] = solve_time
    cols["solver_status"] = pd.array(status, dtype="string")
    cols["slack"] = slack
    cols.update(extra or {})
    return pd.DataFrame(cols)


def parameter_table(sc: Scenario) -> list[dict]:
    """The plant's parameters as run, each with its unit and where its value came from."""
    return [
        {
            "name": spec.name,
            "value": getattr(sc.parameters, spec.name),
            "unit": spec.unit,
            "source": "set by the scenario" if f"parameters.{spec.name}" in sc.set_keys else spec.source,
            "note": spec.note,
            "description": spec.description,
        }
        for spec in SPECS
    ]


def machine() -> dict:
    return {"platform": platform.platform(), "processor": platform.machine(), "cpus": os.cpu_count()}


def versions() -> dict[str, str]:
    import clarabel
    import control
    import cvxpy
    import fmpy
    import scipy

    return {
        "sprayer-cosim": __version__,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "cvxpy": cvxpy.__version__,
        "clarabel": getattr(clarabel, "__version__", "?"),
        "control": control.__version__,
        "fmpy": fmpy.__version__,
        "pandas": pd.__version__,
    }


def lost_robot(sc: Scenario, df: pd.DataFrame, position: dict) -> dict | None:
    """Whether a tracking run lost its robot: it ends more than ``sim.lost_m`` from its reference.

    Both the last position error and its mean over the run's tail must be
    beyond the bound (one late swing out is no loss), the tail's mean must be
    more than half the error at the start, and the error must not be closing
    in over the tail (ending below 99 % of where the tail began): a robot still
    converging from far, in a run too short to see it arrive, is not lost.
    Then ``since_s`` is when the error last crossed the bound; None for a run
    that did not lose it (and for velocity mode, which tracks no pose).
    """
    bound = sc.sim.lost_m
    error = np.hypot(df["e_x"].to_numpy(), df["e_y"].to_numpy())
    t = df["time"].to_numpy()
    tail_start = error[np.searchsorted(t, t[-1] - position["tail_s"])]
    closing = error[-1] < 0.99 * tail_start
    far = position["end"] > bound and position["tail_mean"] > max(bound, error[0] / 2) and not closing
    if sc.mode != "tracking" or not bound or not far:
        return None
    within = np.flatnonzero(error <= bound)
    since = float(df["time"].iloc[within[-1] + 1]) if len(within) else 0.0
    return {"since_s": since, "error_end_m": float(position["end"]), "error_start_m": float(error[0]), "bound_m": bound}
