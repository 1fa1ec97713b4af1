"""A run's recording as the master loop fills it: one row per output sub-step, on the grid t = row * h."""

from __future__ import annotations

import numpy as np

from sprayer_cosim.cosim.sim.plant_fmu import OUTPUT_NAMES


class Recording:
    """The arrays of a run, allocated for its whole duration and cut to its end if it ends early.

    ``outs``: the plant's outputs; ``extras``: the outputs beyond the paper's that the plant has (the battery,
    the slip); ``ins``: the inputs set; per control instant the controller's ``solve_time``, ``status`` and
    ``slack``, what the controller saw (``measured``) and the path's progress ``s``; with an estimator its
    estimate, variances, innovations, NEES and NIS; with a sprayer its commanded flow and valve.
    """

    def __init__(self, n_rows: int, extra_names, est=None, sprayer: bool = False):
        self.n_rows = n_rows
        self.outs = np.empty((n_rows, len(OUTPUT_NAMES)))
        self.extras = np.empty((n_rows, len(extra_names)))
        self.extra_names = tuple(extra_names)
        self.ins = np.empty((n_rows, 5))
        self.solve_time = np.full(n_rows, np.nan)
        self.status = np.full(n_rows, "", dtype=object)
        self.slack = np.full(n_rows, np.nan)
        self.measured = np.full((n_rows, len(OUTPUT_NAMES)), np.nan)
        self.s = np.zeros(n_rows)
        self.est_names: tuple[str, ...] = ()
        self.estimate: dict[str, np.ndarray] = {}
        if est is not None:  # the estimate, its variances, the innovations and the NEES, at the control instants
            self.est_names = (*est.names, "v", "omega", "m_h")
            self.estimate = {
                "est": np.full((n_rows, len(self.est_names)), np.nan),
                "var": np.full((n_rows, len(est.names)), np.nan),
                "innov": np.full((n_rows, len(est.filtered)), np.nan),
                "nees": np.full(n_rows, np.nan),
                "nis": np.full(n_rows, np.nan),
            }
        self.spray: dict[str, np.ndarray] = {}
        if sprayer:  # the sprayer's record: commanded flow [L/min], valve open, flow outside the range
            self.spray = {
                "flow_cmd": np.zeros(n_rows),
                "spray_on": np.zeros(n_rows, bool),
                "spray_clipped": np.zeros(n_rows, bool),
            }

    def truncate(self, n_rows: int) -> None:
        """Keep the first ``n_rows`` rows (a run that ended early: the recording up to its end)."""
        if n_rows >= self.n_rows:
            return
        self.n_rows = n_rows
        for name in ("outs", "extras", "ins", "measured", "s", "solve_time", "status", "slack"):
            setattr(self, name, getattr(self, name)[:n_rows])
        self.estimate = {k: v[:n_rows] for k, v in self.estimate.items()}
        self.spray = {k: v[:n_rows] for k, v in self.spray.items()}

    def columns(self, est, sensor) -> dict[str, np.ndarray]:
        """The columns beyond the paper's outputs and inputs: the estimate, what the controller saw, the extra
        outputs and the sprayer's (the path's are the governor's: :func:`cosim.sim.runner.simulate`)."""
        extra: dict[str, np.ndarray] = {}
        if est is not None:
            for prefix, names in (("est", self.est_names), ("var", est.names), ("innov", est.filtered)):
                for j, name in enumerate(names):
                    extra[f"{prefix}_{name}"] = self.estimate[prefix][:, j]
            extra["est_nees"] = self.estimate["nees"]
            extra["est_nis"] = self.estimate["nis"]
        if sensor.std.any() or sensor.delay:  # what the controller saw, at the control instants
            for k, name in enumerate(OUTPUT_NAMES):
                if sensor.std[k] or sensor.delay:
                    extra[f"meas_{name}"] = self.measured[:, k]
        return extra
