"""The co-simulation master loop: every Ts read the FMU, solve the MPC, set the inputs, step.

Time is always ``t0 + k * Ts + j * h_rec`` from integers, never accumulated.
Each communication step of Ts is split into ``Ts / record_step`` output
sub-steps with the duties held (disturbances follow their time functions at
each sub-step), so the results are recorded on a grid finer than Ts.
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sprayer_cosim.analysis.dose import field_metrics
from sprayer_cosim.analysis.metrics import run_metrics, supply_summary
from sprayer_cosim.cosim import __version__
from sprayer_cosim.cosim.brake import Brake, stopping
from sprayer_cosim.cosim.errors import PlantInterfaceError, RunDiverged, ScenarioError
from sprayer_cosim.cosim.governor import ProgressGovernor, lateral_error
from sprayer_cosim.cosim.identity import run_identity
from sprayer_cosim.cosim.mpc import LTVMPC, Plan
from sprayer_cosim.cosim.plant_fmu import OUTPUT_NAMES, FMUPlant
from sprayer_cosim.cosim.scenario import Scenario, load_scenario
from sprayer_cosim.cosim.sprayer import Sprayer
from sprayer_cosim.models.parameters import SPECS
from sprayer_cosim.models.trajectories import ReferencePoint, reference, wrap_angle

ERROR_COLUMNS = ("e_x", "e_y", "e_alpha", "e_v", "e_omega")
#: how far beyond what the motors can reach (stall current, no-load shaft speed) a state counts as diverged
DIVERGENCE_FACTOR = 100.0


@dataclasses.dataclass
class RunResult:
    """One run: the time series (docs/design.md section 6 columns), its metrics and metadata."""

    scenario: Scenario
    timeseries: pd.DataFrame
    metrics: dict[str, dict]
    meta: dict[str, Any]


Controller = Callable[[dict[str, float], Any], Any]


def make_estimator(sc: Scenario):
    """The scenario's state estimator, or None for the paper's full-state feedback."""
    if sc.estimator.type == "none":
        return None
    from sprayer_cosim.cosim.estimation import KalmanEstimator

    m = sc.measurement
    return KalmanEstimator(sc.estimator, sc.model, sc.mpc.Ts, m.outputs, m.noise_std, sc.start, m.delay)


def make_plant(sc: Scenario) -> FMUPlant:
    """The plant FMU that scenario ``sc`` names (``[plant] fmu``), else the package's SprayerRobot.fmu."""
    if sc.plant.fmu:
        return FMUPlant(sc.plant.fmu, names=dict(sc.plant.names))
    return FMUPlant(fmi_version=sc.sim.fmi_version)


#: the scenario keys that set each FMU parameter that is not one of the physical parameters
_PARAMETER_KEYS = {"x0": "start.x", "y0": "start.y", "alpha0": "start.alpha", "h_int": "sim.h_int"}


def plant_parameters(sc: Scenario, plant: FMUPlant) -> tuple[dict[str, float], list[str]]:
    """The scenario's FMU parameters that ``plant`` has, and the names of those it lacks.

    SprayerRobot.fmu has them all. Another plant FMU may lack some: those
    keep the FMU's own values (run.json lists them), unless the scenario sets
    one, which is refused, since the run would not be the scenario.
    """
    values = sc.fmu_parameters()
    missing = [n for n in values if not plant.has(n)]
    for name in missing:
        key = _PARAMETER_KEYS.get(name, f"parameters.{name}")
        if key in sc.set_keys:
            raise PlantInterfaceError(
                f"the plant FMU {plant.path.name} has no parameter {plant.name_of(name)!r}, which {key} sets; "
                f'map it in [plant.names] ({name} = "<its name>")'
            )
    return {k: v for k, v in values.items() if k not in missing}, missing


def make_controller(sc: Scenario):
    """The controller that scenario ``sc`` names (``controller = "ltv-mpc" | "kanayama-pi" | "ltv-mpc-c"``)."""
    if sc.controller == "kanayama-pi":
        from sprayer_cosim.cosim.baseline import KanayamaPI

        return KanayamaPI(sc.mpc, sc.model, sc.mode)
    if sc.controller == "ltv-mpc-c":
        from sprayer_cosim.cosim.mpc_c import CompiledMPC

        return CompiledMPC(sc.mpc, sc.model, sc.mode, sc.reference, sc.sim.fmi_version)
    return LTVMPC(sc.mpc, sc.model, sc.mode)


class DivergenceGuard:
    """Refuses a closed loop that blew up: a non-finite output, or a current or shaft speed far beyond reach.

    The motors can draw at most their stall current U_0 / R_a and spin at most
    at their no-load speed U_0 / K_b (more only when a disturbance drives
    them); :data:`DIVERGENCE_FACTOR` times that is no physics, it is a
    numerical blow-up (an unstable integration step, for example).
    """

    def __init__(self, sc: Scenario):
        p = sc.parameters
        i_max, w_max = p.U_0 / p.R_a, p.U_0 / p.K_b
        limits = {"i_L": (i_max, "A"), "i_R": (i_max, "A"), "omega_L": (w_max, "rad/s"), "omega_R": (w_max, "rad/s")}
        self.index = np.array([OUTPUT_NAMES.index(n) for n in limits])
        self.limit = DIVERGENCE_FACTOR * np.array([lim for lim, _ in limits.values()])
        self.names = list(limits)
        self.units = [u for _, u in limits.values()]
        self.h_int = sc.sim.h_int

    def check(self, t: float, y: np.ndarray) -> None:
        bad = ~np.isfinite(y)
        if bad.any():
            name = OUTPUT_NAMES[int(np.flatnonzero(bad)[0])]
            raise RunDiverged(f"the run diverged at t = {t:.3g} s: {name} is not finite; nothing was saved")
        over = np.abs(y[self.index]) > self.limit
        if over.any():
            k = int(np.flatnonzero(over)[0])
            raise RunDiverged(
                f"the run diverged at t = {t:.3g} s: |{self.names[k]}| = {abs(y[self.index[k]]):.3g} "
                f"{self.units[k]}, over {DIVERGENCE_FACTOR:g}x what the motors can reach "
                f"({self.limit[k] / DIVERGENCE_FACTOR:.3g} {self.units[k]}); check sim.h_int = {self.h_int:g} s "
                f"and the inputs; nothing was saved"
            )


class Sensor:
    """The FMU outputs as the controller sees them: Gaussian noise from the scenario's seed, and a delay."""

    def __init__(self, sc: Scenario):
        std = sc.measurement.noise_std
        self.std = np.array([std.get(n, 0.0) for n in OUTPUT_NAMES])
        self.rng = np.random.default_rng(sc.seed)
        self.delay = sc.measurement.delay
        self._queue: list[np.ndarray] = []

    def __call__(self, y: np.ndarray) -> np.ndarray:
        m = y + self.std * self.rng.standard_normal(len(y)) if self.std.any() else np.array(y, float)
        self._queue.append(m)
        if len(self._queue) > self.delay + 1:
            self._queue.pop(0)
        return self._queue[0]


def exchange_input(exchange: str, k: int, meas: dict, meas_prev: dict | None) -> dict:
    """What the controller computes the duties of step k from, under ``sim.exchange``.

    - ``zero-delay``: the plant outputs at t_k (the Python master's own order);
    - ``one-step-late``: those of t_(k-1), and at t_0 those of t_0 (an initial
      exchange): libcosim's and Ecos's order, and an FMU container's in
      parallel mode;
    - ``one-step-late-zero-start``: the same, but the inputs start at 0, so
      the duties of the first step are 0 and those of the second come from
      zeros: FMPy's ``simulate_ssp``, whose connections all start at 0.

    docs/fmu.md ("Exchange order") shows how each was found.
    """
    if exchange == "zero-delay" or (k == 0 and exchange == "one-step-late"):
        return meas
    if k <= 1 and exchange == "one-step-late-zero-start":
        return dict.fromkeys(meas, 0.0)
    return meas_prev


def _call(ctrl, exchange: str, meas_used: dict, meas: dict, ref):
    """One controller call. A controller FMU (``solve_late``) reads ``meas_used`` and then gets ``meas`` before
    its step, as an engine sets its inputs after reading its outputs; any other controller reads ``meas_used``."""
    late = getattr(ctrl, "solve_late", None)
    if exchange != "zero-delay" and late is not None:
        return late(meas_used, meas)
    return ctrl.solve(meas_used, ref)


def simulate(
    sc: Scenario, plant: FMUPlant | None = None, controller=None, on_step: Callable[[int], None] | None = None
) -> RunResult:
    """Run scenario ``sc`` in closed loop over the FMU and return the recorded result.

    ``plant`` may be an :class:`FMUPlant` to reuse (it is re-initialised, not
    freed); by default one is created and freed here. ``controller`` defaults to
    the paper's :class:`~cosim.mpc.LTVMPC`; anything with a ``solve(meas, ref)``
    returning a plan with ``u``, ``status`` and ``solve_time`` works.
    ``on_step(k)`` is called after each control step k (0 .. n_steps - 1): a progress display.
    """
    wall0 = time.perf_counter()
    traj = sc.reference
    Ts, P = sc.mpc.Ts, sc.mpc.P
    n_sub = int(round(Ts / sc.sim.record_step))
    h = Ts / n_sub
    N = sc.n_steps
    ctrl = controller or make_controller(sc)
    sensor = Sensor(sc)
    est = make_estimator(sc)
    out_index = {n: k for k, n in enumerate(OUTPUT_NAMES)}
    u_prev = None
    meas_prev = None  # what the controller read at the instant before (the one-step-late exchanges)
    own_plant = plant is None
    plant = plant or make_plant(sc)
    if plant.fmi_version != sc.sim.fmi_version and (not sc.plant.fmu or "sim.fmi_version" in sc.set_keys):
        raise ScenarioError(f"sim.fmi_version = {sc.sim.fmi_version} but the plant given is FMI {plant.fmi_version}.0")
    fmu_parameters, unset = plant_parameters(sc, plant)
    n_rows = N * n_sub + 1
    outs = np.empty((n_rows, len(OUTPUT_NAMES)))
    extras = np.empty((n_rows, len(plant.extra_names)))  # the battery and the slip, where the plant has them
    ins = np.empty((n_rows, 5))
    solve_time = np.full(n_rows, np.nan)
    status = np.full(n_rows, "", dtype=object)
    slack = np.full(n_rows, np.nan)
    failures = fallbacks = stop_steps = 0  # failed solves; steps on the fallback; steps stopped (see meta)
    safe_stop = None  # when the controller stopped the robot, if it did
    brake = None  # the safe stop's brake (cosim.brake), made when a stop needs it
    est_times: list[float] = []
    if est is not None:  # the estimate, its variances, the innovations and the NEES, at the control instants
        est_names = (*est.names, "v", "omega", "m_h")
        est_cols = {
            "est": np.full((n_rows, len(est_names)), np.nan),
            "var": np.full((n_rows, len(est.names)), np.nan),
            "innov": np.full((n_rows, len(est.filtered)), np.nan),
        }
        nees = np.full(n_rows, np.nan)
        nis = np.full(n_rows, np.nan)
    measured = np.full((n_rows, len(OUTPUT_NAMES)), np.nan)
    s_rec = np.zeros(n_rows)
    signals = [sc.inputs["F_d"], sc.inputs["T_d"], sc.inputs["spray"]]
    guard = DivergenceGuard(sc)
    sprayer = Sprayer(sc, h) if sc.field_plan is not None else None
    if sprayer is not None:  # the sprayer's record: commanded flow [L/min], valve open, flow outside the range
        spray_cols = {
            "flow_cmd": np.zeros(n_rows),
            "spray_on": np.zeros(n_rows, bool),
            "spray_clipped": np.zeros(n_rows, bool),
        }
    try:
        plant.initialize(fmu_parameters)
        u_set = None
        y = plant.outputs()
        governor = None
        if sc.path.follow:
            governor = ProgressGovernor(traj, sc.path, sc.mpc, sc.model, s_max=sc.duration + (P + 1) * Ts)
        else:  # the reference over every step's horizon, in one evaluation: row k at t_k + i Ts, i = 0..P
            grid = (np.arange(N) * Ts)[:, None] + np.arange(P + 1) * Ts
            ref_all = reference(traj, grid.ravel())
            ref_rows = [np.asarray(getattr(ref_all, f)).reshape(grid.shape) for f in ("x", "y", "alpha", "v", "omega")]
        s_path = 0.0  # the governed reference's progress along the path (path following)
        finish = sc.field_plan.path.duration if sc.field_plan is not None else None
        s_ctrl = np.zeros(N + 1)
        for k in range(N):
            t_k = k * Ts
            row = k * n_sub
            guard.check(t_k, y)
            measured[row] = sensor(y)
            if est is None:
                meas = dict(zip(OUTPUT_NAMES, measured[row], strict=True))
            else:
                y_meas = {n: measured[row][out_index[n]] for n in sc.measurement.outputs}
                t_est = time.perf_counter()
                s_ref = None
                if k and not est.ekf:  # the KF linearises along the reference, where its predicted step began
                    k0 = max(k - sc.measurement.delay - 1, 0)
                    r0 = reference(traj, k0 * Ts) if governor is None else governor.at(s_ctrl[k0])
                    s_ref = est.reference_state(r0.x, r0.y, r0.alpha, r0.v, r0.omega)
                meas = est.step(y_meas, u_prev, s_ref, spray=signals[2](max(t_k - Ts, 0.0)))
                est_times.append(time.perf_counter() - t_est)
                est_cols["est"][row] = [meas[n] for n in est_names]
                est_cols["var"][row] = np.diag(est.P)
                est_cols["innov"][row] = est.innovation
                nis[row] = est.nis
                if not sc.measurement.delay:  # NEES of the 7 physical states against the FMU's true state
                    e = np.array([y[out_index[n]] - meas[n] for n in est.names[:7]])
                    e[6] = wrap_angle(e[6])
                    nees[row] = float(e @ np.linalg.solve(est.P[:7, :7], e))
            meas_used, meas_prev = exchange_input(sc.sim.exchange, k, meas, meas_prev), meas
            if governor is None:
                plan = _call(ctrl, sc.sim.exchange, meas_used, meas, ReferencePoint(*(a[k] for a in ref_rows)))
            else:
                s_ctrl[k] = s_path
                ref_k = governor.horizon(s_path, P)  # the plan assumes the robot keeps up
                error = math.hypot(meas["x"] - float(ref_k.x[0]), meas["y"] - float(ref_k.y[0]))
                plan = _call(ctrl, sc.sim.exchange, meas_used, meas, ref_k)
            if sc.sim.exchange == "one-step-late-zero-start" and k == 0:  # the duties' start values act first
                plan = Plan(np.zeros(2), np.zeros((2, P)), "start values (zero-start exchange)", plan.solve_time, 0.0)
            u_prev = np.asarray(plan.u, float)
            solve_time[row] = plan.solve_time
            status[row] = plan.status
            slack[row] = getattr(plan, "slack_max", np.nan)
            ok = bool(getattr(plan, "ok", True))
            stop, held = bool(getattr(plan, "safe_stop", False)), bool(getattr(plan, "held", False))
            failures += not ok and not held
            fallbacks += not ok and not stop
            stop_steps += stop
            u_L, u_R = float(plan.u[0]), float(plan.u[1])
            if stop:  # brake to rest within the current bound, not coast on the back-EMF
                if safe_stop is None:
                    safe_stop = t_k
                    brake = Brake(sc.model, Ts, sc.mpc.safe_stop_current)
                u_L, u_R = (float(x) for x in brake.duties(meas))
            for j in range(n_sub):
                t = t_k + j * h
                # the valve closed while the controller is not in control (a fallback, a stop)
                if sprayer is None:
                    valve = signals[2](t) if ok else 0.0
                else:  # the valve's logic, the rate control and the nozzle, from the outputs now
                    valve, cmd, on, clip = sprayer.step(dict(zip(OUTPUT_NAMES, y, strict=True)), ok)
                    spray_cols["flow_cmd"][row + j], spray_cols["spray_on"][row + j] = cmd, on
                    spray_cols["spray_clipped"][row + j] = clip
                u = [u_L, u_R, signals[0](t), signals[1](t), valve]
                if u != u_set:  # an FMU's inputs hold their values: set them only when they change
                    plant.set_inputs(u)
                    u_set = u
                outs[row + j] = y
                if plant.extra_names:
                    extras[row + j] = plant.extras()
                ins[row + j] = u
                if governor is not None:
                    s_rec[row + j] = s_path
                    s_path = governor.advance(s_path, error, h)
                plant.do_step(t, h)
                y = plant.outputs()
            if on_step is not None:
                on_step(k)
            if finish is not None and s_path >= finish:  # a field's path driven to its end: the mission is done
                N = k + 1
                break
        guard.check(N * Ts, y)
        last = N * n_sub
        s_rec[last] = s_path
        outs[last] = y
        if plant.extra_names:
            extras[last] = plant.extras()
        ins[last] = ins[last - 1]
    finally:
        if own_plant:
            plant.close()
    if last + 1 < n_rows:  # the run ended early: the recording up to its end
        n_rows = last + 1
        outs, extras, ins, measured, s_rec = (
            outs[:n_rows],
            extras[:n_rows],
            ins[:n_rows],
            measured[:n_rows],
            s_rec[:n_rows],
        )
        solve_time, status, slack = solve_time[:n_rows], status[:n_rows], slack[:n_rows]
        if est is not None:
            est_cols = {k: v[:n_rows] for k, v in est_cols.items()}
            nees, nis = nees[:n_rows], nis[:n_rows]
        if sprayer is not None:
            spray_cols = {k: v[:n_rows] for k, v in spray_cols.items()}
    t = np.arange(n_rows) * h
    extra: dict[str, np.ndarray] = {}
    if est is not None:
        for prefix, names in (("est", est_names), ("var", est.names), ("innov", est.filtered)):
            for j, name in enumerate(names):
                extra[f"{prefix}_{name}"] = est_cols[prefix][:, j]
        extra["est_nees"] = nees
        extra["est_nis"] = nis
    if sensor.std.any() or sensor.delay:  # what the controller saw, at the control instants
        for k, name in enumerate(OUTPUT_NAMES):
            if sensor.std[k] or sensor.delay:
                extra[f"meas_{name}"] = measured[:, k]
    ref_rec = None
    if governor is not None:
        ref_rec = governor.at(s_rec)  # as the MPC was given it
        extra["path_s"] = s_rec
        extra["e_lat"] = lateral_error(ref_rec, outs[:, 0], outs[:, 1])
    extra |= {name: extras[:, k] for k, name in enumerate(plant.extra_names)}
    if sprayer is not None:
        extra |= spray_cols
    df = _frame(t, outs, ins, traj, solve_time, status, slack, extra, ref_rec)
    metrics = run_metrics(df["time"].to_numpy(), {c: df[c].to_numpy() for c in ERROR_COLUMNS})
    st = solve_time[np.isfinite(solve_time)]
    wall = time.perf_counter() - wall0
    scenario = sc.as_dict()
    meta = {
        "run_id": run_identity(scenario, plant.md.guid),
        "scenario": scenario,
        "controller": getattr(ctrl, "name", type(ctrl).__name__),
        "wall_time_s": wall,
        "simulated_time_s": float(t[-1]),  # the scenario's duration, or less where a field's mission ended first
        "realtime_factor": float(t[-1]) / wall,
        "solve_time_median_s": float(np.median(st)),
        "solve_time_p95_s": float(np.percentile(st, 95)),
        "solver_failures": int(failures),  # solves that failed (held steps of a stop are none)
        "fallback_steps": int(fallbacks),  # steps on the previous plan shifted (a failed solve, no stop)
        "safe_stop_steps": int(stop_steps),  # steps stopped: the one that stopped, and those held after it
        "safe_stop_time_s": safe_stop,
        "safe_stop": None if safe_stop is None else stopping(df["time"], df["v"], df["omega"], safe_stop),
        "lost": None if safe_stop is not None else lost_robot(sc, df, metrics["position"]),  # stopped, not lost
        "estimator_time_median_s": float(np.median(est_times)) if est_times else None,
        "max_abs_v": float(np.max(np.abs(df["v"]))),
        "max_abs_omega": float(np.max(np.abs(df["omega"]))),
        "max_abs_duty": float(np.max(np.abs(df[["u_L", "u_R"]].to_numpy()))),
        "max_slack": float(np.nanmax(slack)) if np.any(np.isfinite(slack)) else None,
        "supply": supply_summary(
            df["time"], df["u_L"], df["u_R"], df["i_L"], df["i_R"], df.get("U_bat"), df.get("SoC")
        ),
        "fmu": str(plant.path),
        "fmu_guid": plant.md.guid,
        "fmu_parameters_not_set": unset,
        "seed": sc.seed,
        "parameter_table": [
            {
                "name": spec.name,
                "value": getattr(sc.parameters, spec.name),
                "unit": spec.unit,
                "source": "set by the scenario" if f"parameters.{spec.name}" in sc.set_keys else spec.source,
                "note": spec.note,
                "description": spec.description,
            }
            for spec in SPECS
        ],
        "versions": _versions(),
        "machine": {"platform": platform.platform(), "processor": platform.machine(), "cpus": os.cpu_count()},
    }
    if sc.field_plan is not None:  # the dose that landed, and the field's metrics (analysis/dose.py)
        metrics["field"] = field_metrics(df, sc.field_plan, dataclasses.asdict(sc.spray), sc.parameters.rho)
        metrics["field"]["energy_Wh"] = meta["supply"]["energy_Wh"]
    return RunResult(sc, df, metrics, meta)


def _frame(t, outs, ins, traj, solve_time, status, slack, extra: dict | None = None, ref=None) -> pd.DataFrame:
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


def _versions() -> dict[str, str]:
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
    beyond the bound (one late swing out is no loss), and the tail's mean must
    be more than half the error at the start (a robot that is closing in from
    far is not lost). Then ``since_s`` is when the error last crossed the
    bound; None for a run that did not lose it (and for velocity mode, which
    tracks no pose).
    """
    bound = sc.sim.lost_m
    error = np.hypot(df["e_x"].to_numpy(), df["e_y"].to_numpy())
    far = position["end"] > bound and position["tail_mean"] > max(bound, error[0] / 2)
    if sc.mode != "tracking" or not bound or not far:
        return None
    within = np.flatnonzero(error <= bound)
    since = float(df["time"].iloc[within[-1] + 1]) if len(within) else 0.0
    return {"since_s": since, "error_end_m": float(position["end"]), "error_start_m": float(error[0]), "bound_m": bound}


def run_scenario(
    name_or_path: str | Path | Scenario, overrides: Mapping[str, Any] | None = None, **kw: Any
) -> RunResult:
    """Load (or take) a scenario, apply overrides, run it; returns a :class:`RunResult`.

    Overrides use dotted keys (``{"mpc.P": 12}``); keyword arguments with
    ``__`` for dots work too: ``run_scenario("circle", mpc__P=12, duration=5)``.
    """
    merged = dict(overrides or {})
    merged.update({k.replace("__", "."): v for k, v in kw.items()})
    if isinstance(name_or_path, Scenario):
        if merged:
            raise TypeError(
                "run_scenario takes overrides with a scenario name or file, not with a Scenario (already resolved): "
                "load_scenario(name, overrides) resolves them"
            )
        return simulate(name_or_path)
    return simulate(load_scenario(name_or_path, merged))
