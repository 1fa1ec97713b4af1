"""Whether a run's mission succeeded: what a run must achieve beyond not erroring, said in one place.

A run can end without an error and still fail its job: the controller gave up (a safe stop), the robot ended far
from its reference (lost), or, on a field, rows were left undone, the tank ran dry, or the nozzle could not deliver
the rate asked for much of the time. ``cosim run`` exits 1 on a failed mission, the report says it at its top and
a batch's table carries it as a column.
"""

from __future__ import annotations

from typing import Any

from sprayer_cosim.cosim.config.settings import Scenario


def mission(sc: Scenario, metrics: dict[str, Any], meta: dict[str, Any], samples: int) -> dict[str, Any]:
    """The mission's outcome: ``{"ok": bool, "failed": [one phrase per failure]}``.

    Parameters
    ----------
    sc : Scenario
        The scenario that ran (its ``sim.lost_m`` and ``spray.clipped_share`` are the thresholds).
    metrics, meta : dict
        The run's metrics and metadata as :func:`cosim.sim.runner.simulate` records them.
    samples : int
        The number of recorded samples, over which the clipped share is taken.
    """
    failed: list[str] = []
    if meta.get("safe_stop_time_s") is not None:
        stop = meta.get("safe_stop") or {}
        held = (
            f", at rest {stop['time_s']:.2g} s later (drift after it {stop['drift_m']:.2g} m)"
            if stop.get("at_rest") and stop.get("drift_m") is not None
            else ", and it was not at rest at the end"
            if stop
            else ""
        )
        failed.append(
            f"a safe stop at t = {meta['safe_stop_time_s']:g} s after {sc.mpc.safe_stop_after} failed solves in a row"
            + held
        )
    lost = meta.get("lost")
    if lost:
        failed.append(
            f"the robot was lost: {lost['error_end_m']:.3g} m off its reference at the end, beyond sim.lost_m = "
            f"{lost['bound_m']:g} m since t = {lost['since_s']:g} s"
        )
    field = metrics.get("field")
    if field:
        if field["rows_completed"] < field["rows"]:
            failed.append(f"{field['rows_completed']} of {field['rows']} rows completed")
        if field["tank_dry"]:
            failed.append("the tank ran dry")
        share = field["clipped_steps"] / max(samples, 1)
        if share > sc.spray.clipped_share:
            failed.append(
                f"the nozzle's flow was clipped to its range for {100 * share:.0f} % of the run "
                f"(spray.clipped_share = {100 * sc.spray.clipped_share:g} %)"
            )
    return {"ok": not failed, "failed": failed}


def failure_line(name: str, outcome: dict[str, Any]) -> str:
    """The one line a failed mission gets: its scenario's name and every failure."""
    return f"{name}: mission failed: {'; '.join(outcome['failed'])}"


def summary_line(result: Any) -> str:
    """A run's line on the console: a field's figures first (rows, dose, CV, mission time, energy), else the
    tracking errors; the run's wall time and the controller's median step."""
    m, meta, name = result.metrics, result.meta, result.scenario.name
    timing = f"wall {meta['wall_time_s']:.2f} s, controller median {1e3 * meta['solve_time_median_s']:.2f} ms/step"
    if "field" in m:  # what a sprayer's run is judged by
        f = m["field"]
        when = f"in {f['mission_time_s']:.0f} s" if f["mission_time_s"] is not None else "(mission not finished)"
        energy = f", {f['energy_Wh']:.3g} Wh" if f.get("energy_Wh") is not None else ""
        return (
            f"{name}: {f['rows_completed']} of {f['rows']} rows {when}, dose {f['dose_mean_l_ha']:.1f} L/ha against "
            f"{f['target_l_ha']:g} (CV {100 * f['dose_cv']:.1f} %){energy}; {timing}"
        )
    return (
        f"{name}: {len(result.timeseries)} samples, {timing}, "
        f"IAE(e_x, e_y) = {m['e_x']['IAE']:.4g}, {m['e_y']['IAE']:.4g} m s"
    )
