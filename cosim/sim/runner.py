"""The co-simulation master loop: every Ts read the FMU, solve the MPC, set the inputs, step.

Time is always ``t0 + k * Ts + j * h_rec`` from integers, never accumulated.
Each communication step of Ts is split into ``Ts / record_step`` output
sub-steps with the duties held (disturbances follow their time functions at
each sub-step), so the results are recorded on a grid finer than Ts.

:class:`ClosedLoop` is one run: its parts (:mod:`cosim.sim.parts`), its
recording (:mod:`cosim.sim.recording`) and its metadata
(:mod:`cosim.sim.record`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sprayer_cosim.analysis.dose import field_metrics
from sprayer_cosim.analysis.metrics import run_metrics, supply_summary
from sprayer_cosim.cosim.config.identity import run_identity
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.config.settings import Scenario
from sprayer_cosim.cosim.control.brake import Brake, stopping
from sprayer_cosim.cosim.control.governor import ProgressGovernor, lateral_error
from sprayer_cosim.cosim.control.protocol import Controller, Plan
from sprayer_cosim.cosim.control.sprayer import Sprayer
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.cosim.sim.outcome import mission
from sprayer_cosim.cosim.sim.parts import (
    DivergenceGuard,
    Sensor,
    call_controller,
    exchange_input,
    make_controller,
    make_estimator,
    make_plant,
    plant_parameters,
)
from sprayer_cosim.cosim.sim.plant_fmu import OUTPUT_NAMES, FMUPlant
from sprayer_cosim.cosim.sim.record import frame, lost_robot, machine, parameter_table, versions
from sprayer_cosim.cosim.sim.recording import Recording
from sprayer_cosim.models.trajectories import ReferencePoint, reference, wrap_angle

ERROR_COLUMNS = ("e_x", "e_y", "e_alpha", "e_v", "e_omega")


def _zero(t: float) -> float:
    return 0.0


@dataclasses.dataclass
class RunResult:
    """One run: the time series (docs/design.md section 6 columns), its metrics and metadata."""

    scenario: Scenario
    timeseries: pd.DataFrame
    metrics: dict[str, dict]
    meta: dict[str, Any]


@dataclasses.dataclass
class _Counts:
    """What the controller did: failed solves, steps on the fallback, steps stopped, and when it stopped."""

    failures: int = 0  # solves that failed (held steps of a stop are none)
    fallbacks: int = 0  # steps on the previous plan shifted (a failed solve, no stop)
    stop_steps: int = 0  # steps stopped: the one that stopped, and those held after it
    safe_stop: float | None = None  # when the controller stopped the robot, if it did


@dataclasses.dataclass(frozen=True)
class Step:
    """One control step of a :class:`ClosedLoop`: step ``k`` ended at ``time`` [s] with the plant's ``outputs``,
    after the ``duties`` (u_L, u_R) [-] that the controller's ``plan`` gave were applied over it."""

    k: int
    time: float
    outputs: dict[str, float]
    duties: tuple[float, float]
    plan: Plan


class ClosedLoop:
    """One closed-loop run of scenario ``sc`` (see :func:`simulate`); :meth:`steps` runs it a step at a time."""

    def __init__(self, sc: Scenario, plant: FMUPlant | None, controller: Controller | None):
        self.sc = sc
        self.traj = sc.reference
        Ts = sc.mpc.Ts
        self.n_sub = int(round(Ts / sc.sim.record_step))
        self.h = Ts / self.n_sub
        self.N = sc.n_steps
        self.own_controller = controller is None
        self.ctrl = controller or make_controller(sc)
        self.sensor = Sensor(sc)
        self.out_index = {n: k for k, n in enumerate(OUTPUT_NAMES)}
        self.est = make_estimator(sc)
        self.own_plant = plant is None
        self.plant = plant or make_plant(sc)
        if self.plant.fmi_version != sc.sim.fmi_version and (not sc.plant.fmu or "sim.fmi_version" in sc.set_keys):
            raise ScenarioError(
                f"sim.fmi_version = {sc.sim.fmi_version} but the plant given is FMI {self.plant.fmi_version}.0"
            )
        self.fmu_parameters, self.unset = plant_parameters(sc, self.plant)
        self.sprayer = Sprayer(sc, self.h) if sc.field_plan is not None else None
        self.rec = Recording(self.N * self.n_sub + 1, self.plant.extra_names, self.est, self.sprayer is not None)
        self.signals = [sc.inputs["F_d"], sc.inputs["T_d"], sc.inputs["spray"]]
        self.guard = DivergenceGuard(sc)
        self.counts = _Counts()
        self.brake: Brake | None = None  # the safe stop's brake (cosim.control.brake), made when a stop needs it
        self.est_times: list[float] = []
        self.governor: ProgressGovernor | None = None
        self.u_prev = None
        self.meas_prev = None  # what the controller read at the instant before (the one-step-late exchanges)
        self.u_set = None

    # -- one control step ---------------------------------------------------------------------------------------
    def _observe(self, k: int, row: int, y: np.ndarray, s_ctrl: np.ndarray) -> dict:
        """What the controller gets at step k: the sensor's outputs, or the estimator's estimate from them."""
        sc, est, rec = self.sc, self.est, self.rec
        Ts = sc.mpc.Ts
        rec.measured[row] = self.sensor(y)
        if est is None:
            return dict(zip(OUTPUT_NAMES, rec.measured[row], strict=True))
        out_index = self.out_index
        y_meas = {n: rec.measured[row][out_index[n]] for n in sc.measurement.outputs}
        t_est = time.perf_counter()
        s_ref = None
        if k and not est.ekf:  # the KF linearises along the reference, where its predicted step began
            k0 = max(k - sc.measurement.delay - 1, 0)
            r0 = reference(self.traj, k0 * Ts) if self.governor is None else self.governor.at(s_ctrl[k0])
            s_ref = est.reference_state(r0.x, r0.y, r0.alpha, r0.v, r0.omega)
        meas = est.step(y_meas, self.u_prev, s_ref, spray=self.signals[2](max(k * Ts - Ts, 0.0)))
        self.est_times.append(time.perf_counter() - t_est)
        rec.estimate["est"][row] = [meas[n] for n in rec.est_names]
        rec.estimate["var"][row] = np.diag(est.P)
        rec.estimate["innov"][row] = est.innovation
        rec.estimate["nis"][row] = est.nis
        if not sc.measurement.delay:  # NEES of the 7 physical states against the FMU's true state
            e = np.array([y[out_index[n]] - meas[n] for n in est.names[:7]])
            e[6] = wrap_angle(e[6])
            rec.estimate["nees"][row] = float(e @ np.linalg.solve(est.P[:7, :7], e))
        return meas

    def _plan(self, k: int, row: int, plan: Plan, meas: dict) -> tuple[float, float, bool]:
        """Record the plan of step k; the duties to apply (the brake's in a safe stop) and whether in control."""
        sc, rec, counts = self.sc, self.rec, self.counts
        self.u_prev = np.asarray(plan.u, float)
        rec.solve_time[row] = plan.solve_time
        rec.status[row] = plan.status
        rec.slack[row] = plan.slack_max
        ok, stop, held = bool(plan.ok), bool(plan.safe_stop), bool(plan.held)
        counts.failures += not ok and not held
        counts.fallbacks += not ok and not stop
        counts.stop_steps += stop
        u_L, u_R = float(plan.u[0]), float(plan.u[1])
        if stop:  # brake to rest within the current bound, not coast on the back-EMF
            if counts.safe_stop is None:
                counts.safe_stop = k * sc.mpc.Ts
                self.brake = Brake(sc.model, sc.mpc.Ts, sc.mpc.safe_stop_current)
            u_L, u_R = (float(x) for x in self.brake.duties(meas))
        return u_L, u_R, ok

    def _substeps(self, row: int, t_k: float, y, u_L: float, u_R: float, ok: bool, s_path: float, error: float):
        """The control step's output sub-steps, the duties held; returns the plant's outputs and the progress."""
        plant, rec, sprayer, signals = self.plant, self.rec, self.sprayer, self.signals
        if t_k == 0.0 and self.sc.sim.exchange == "one-step-late-zero-start":  # the source's wires start at 0 too
            signals = [s if s.kind == "constant" else _zero for s in signals]
        for j in range(self.n_sub):
            t = t_k + j * self.h
            # the valve closed while the controller is not in control (a fallback, a stop)
            if sprayer is None:
                valve = signals[2](t) if ok else 0.0
            else:  # the valve's logic, the rate control and the nozzle, from the outputs now
                valve, cmd, on, clip = sprayer.step(dict(zip(OUTPUT_NAMES, y, strict=True)), ok)
                rec.spray["flow_cmd"][row + j], rec.spray["spray_on"][row + j] = cmd, on
                rec.spray["spray_clipped"][row + j] = clip
            u = [u_L, u_R, signals[0](t), signals[1](t), valve]
            if u != self.u_set:  # an FMU's inputs hold their values: set them only when they change
                plant.set_inputs(u)
                self.u_set = u
            rec.outs[row + j] = y
            if plant.extra_names:
                rec.extras[row + j] = plant.extras()
            rec.ins[row + j] = u
            if self.governor is not None:
                rec.s[row + j] = s_path
                s_path = self.governor.advance(s_path, error, self.h)
            plant.do_step(t, self.h)
            y = plant.outputs()
        return y, s_path

    # -- the run --------------------------------------------------------------------------------------------------
    def run(self, on_step: Callable[[int], None] | None = None) -> None:
        for step in self.steps():
            if on_step is not None:
                on_step(step.k)

    def steps(self) -> Iterator[Step]:
        """The run, one control step at a time: each :class:`Step` after its duties were applied over Ts."""
        sc, rec = self.sc, self.rec
        Ts, P, N, n_sub = sc.mpc.Ts, sc.mpc.P, self.N, self.n_sub
        exchange = sc.sim.exchange
        self.plant.initialize(self.fmu_parameters)
        y = self.plant.outputs()
        # the steps the reference spans: the horizon, and one more under compensation (a controller of a user's
        # own may not say: then none)
        span = P + getattr(self.ctrl, "lookahead", 0)
        if sc.path.follow:
            self.governor = ProgressGovernor(self.traj, sc.path, sc.mpc, sc.model, s_max=sc.duration + (span + 1) * Ts)
        else:  # the reference over every step's horizon, in one evaluation: row k at t_k + i Ts, i = 0..span
            grid = (np.arange(N) * Ts)[:, None] + np.arange(span + 1) * Ts
            ref_all = reference(self.traj, grid.ravel())
            ref_rows = [np.asarray(getattr(ref_all, f)).reshape(grid.shape) for f in ("x", "y", "alpha", "v", "omega")]
        s_path = 0.0  # the governed reference's progress along the path (path following)
        finish = sc.field_plan.path.duration if sc.field_plan is not None else None
        s_ctrl = np.zeros(N + 1)
        error = 0.0
        for k in range(N):
            t_k = k * Ts
            row = k * n_sub
            self.guard.check(t_k, y)
            meas = self._observe(k, row, y, s_ctrl)
            (read, now), self.meas_prev = exchange_input(exchange, k, meas, self.meas_prev), meas
            if self.governor is None:
                plan = call_controller(self.ctrl, exchange, read, now, ReferencePoint(*(a[k] for a in ref_rows)))
            else:
                s_ctrl[k] = s_path
                ref_k = self.governor.horizon(s_path, span)  # the plan assumes the robot keeps up
                error = math.hypot(meas["x"] - float(ref_k.x[0]), meas["y"] - float(ref_k.y[0]))
                plan = call_controller(self.ctrl, exchange, read, now, ref_k)
            if exchange == "one-step-late-zero-start" and k == 0:  # the duties' start values act first
                plan = Plan(np.zeros(2), np.zeros((2, P)), "start values (zero-start exchange)", plan.solve_time, 0.0)
            u_L, u_R, ok = self._plan(k, row, plan, meas)
            y, s_path = self._substeps(row, t_k, y, u_L, u_R, ok, s_path, error)
            yield Step(k, t_k + Ts, dict(zip(OUTPUT_NAMES, (float(v) for v in y), strict=True)), (u_L, u_R), plan)
            if finish is not None and s_path >= finish:  # a field's path driven to its end: the mission is done
                N = k + 1
                break
        self.guard.check(N * Ts, y)
        last = N * n_sub
        rec.s[last] = s_path
        rec.outs[last] = y
        if self.plant.extra_names:
            rec.extras[last] = self.plant.extras()
        rec.ins[last] = rec.ins[last - 1]
        rec.truncate(last + 1)

    def close(self) -> None:
        if self.own_plant:
            self.plant.close()
        if self.own_controller and hasattr(self.ctrl, "close"):  # a controller with a process of its own (PIL)
            self.ctrl.close()

    def result(self, wall0: float) -> RunResult:
        """The run's time series, metrics and metadata (run.json)."""
        sc, rec, plant = self.sc, self.rec, self.plant
        t = np.arange(rec.n_rows) * self.h
        extra = rec.columns(self.est, self.sensor)
        ref_rec = None
        if self.governor is not None:
            ref_rec = self.governor.at(rec.s)  # as the MPC was given it
            extra["path_s"] = rec.s
            extra["e_lat"] = lateral_error(ref_rec, rec.outs[:, 0], rec.outs[:, 1])
        extra |= {name: rec.extras[:, k] for k, name in enumerate(plant.extra_names)}
        extra |= rec.spray
        df = frame(t, rec.outs, rec.ins, self.traj, rec.solve_time, rec.status, rec.slack, extra, ref_rec)
        metrics = run_metrics(df["time"].to_numpy(), {c: df[c].to_numpy() for c in ERROR_COLUMNS})
        st = rec.solve_time[np.isfinite(rec.solve_time)]
        wall = time.perf_counter() - wall0
        scenario = sc.as_dict()
        safe_stop, slack = self.counts.safe_stop, rec.slack
        meta = {
            "run_id": run_identity(scenario, plant.md.guid),
            "scenario": scenario,
            "controller": self.ctrl.name,
            "wall_time_s": wall,
            "simulated_time_s": float(t[-1]),  # the scenario's duration, or less where a field's mission ended first
            "realtime_factor": float(t[-1]) / wall,
            "solve_time_median_s": float(np.median(st)),
            "solve_time_p95_s": float(np.percentile(st, 95)),
            "solver_failures": int(self.counts.failures),
            "fallback_steps": int(self.counts.fallbacks),
            "safe_stop_steps": int(self.counts.stop_steps),
            "safe_stop_time_s": safe_stop,
            "safe_stop": None
            if safe_stop is None
            else stopping(df["time"], df["v"], df["omega"], safe_stop, x=df["x"], y=df["y"]),
            "lost": None if safe_stop is not None else lost_robot(sc, df, metrics["position"]),  # stopped, not lost
            "estimator_time_median_s": float(np.median(self.est_times)) if self.est_times else None,
            "max_abs_v": float(np.max(np.abs(df["v"]))),
            "max_abs_omega": float(np.max(np.abs(df["omega"]))),
            "max_abs_duty": float(np.max(np.abs(df[["u_L", "u_R"]].to_numpy()))),
            "max_slack": float(np.nanmax(slack)) if np.any(np.isfinite(slack)) else None,
            "supply": supply_summary(
                df["time"], df["u_L"], df["u_R"], df["i_L"], df["i_R"], df.get("U_bat"), df.get("SoC")
            ),
            "pil": self.ctrl.report() if self.sc.pil.target != "none" else None,  # the target's figures
            "fmu": str(plant.path),
            "fmu_guid": plant.md.guid,
            "fmu_parameters_not_set": self.unset,
            "seed": sc.seed,
            "parameter_table": parameter_table(sc),
            "versions": versions(),
            "machine": machine(),
        }
        if sc.field_plan is not None:  # the dose that landed, and the field's metrics (analysis/dose.py)
            metrics["field"] = field_metrics(df, sc.field_plan, dataclasses.asdict(sc.spray), sc.parameters.rho)
            metrics["field"]["energy_Wh"] = meta["supply"]["energy_Wh"]
        meta["mission"] = mission(sc, metrics, meta, len(df))
        return RunResult(sc, df, metrics, meta)


def simulate(
    sc: Scenario,
    plant: FMUPlant | None = None,
    controller: Controller | None = None,
    on_step: Callable[[int], None] | None = None,
) -> RunResult:
    """Run scenario ``sc`` in closed loop over the FMU and return the recorded result.

    ``plant`` may be an :class:`FMUPlant` to reuse (it is re-initialised, not
    freed); by default one is created and freed here. ``controller`` defaults to
    the one the scenario names (:func:`cosim.sim.parts.make_controller`); any
    :class:`~cosim.control.protocol.Controller` works. ``on_step(k)`` is called
    after each control step k (0 .. n_steps - 1): a progress display.
    """
    wall0 = time.perf_counter()
    loop = ClosedLoop(sc, plant, controller)
    try:
        loop.run(on_step)
    finally:
        loop.close()
    return loop.result(wall0)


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
