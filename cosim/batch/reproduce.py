"""`cosim reproduce`: every paper scenario plus circle-feasible, the tables and the report."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from sprayer_cosim.analysis.metrics import step_info
from sprayer_cosim.analysis.report import build_report
from sprayer_cosim.cosim.batch import executors
from sprayer_cosim.cosim.batch.progress import Progress
from sprayer_cosim.cosim.config.catalog import builtin_scenarios
from sprayer_cosim.cosim.config.identity import run_identity
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.config.settings import Scenario
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.errors import CosimError, ScenarioError
from sprayer_cosim.cosim.sim.results import check_target, write_json, write_run
from sprayer_cosim.cosim.sim.runner import simulate
from sprayer_cosim.fmu import fmu_path
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import (
    best_acceleration,
    body_velocity,
    heaviest_for_rise,
    initial_state,
    launch_current,
    linear_model,
)
from sprayer_cosim.models.plant import simulate as simulate_plant
from sprayer_cosim.models.trajectories import figure_eight, paper_circle, reference

BASELINE = "kanayama-pi"
PAPER_V_RISE_S = 0.0723  # the paper's 10-90 % rise time of v (section 5, after Fig. 8)
ESTIMATED = "estimated"
PATH = "path"  # the paper's circle and figure-eight followed as paths (their progress governed)
#: measurement noise of the estimated run (assumed: 1 cm and 0.01 rad on the pose, 0.2 rad/s on the encoders)
ESTIMATED_SETTINGS = {
    "estimator.type": "ekf",
    "estimator.disturbance": True,
    "measurement.noise.x": 0.01,
    "measurement.noise.y": 0.01,
    "measurement.noise.alpha": 0.01,
    "measurement.noise.omega_L": 0.2,
    "measurement.noise.omega_R": 0.2,
    "seed": 2024,
}


def _full_voltage(p: Parameters) -> tuple[np.ndarray, np.ndarray]:
    """The straight launch from rest at both duties 1: time and speed over 10 s."""
    t = np.linspace(0.0, 10.0, 10001)
    res = simulate_plant(p, initial_state(p), (0.0, 10.0), np.array([1.0, 1.0, 0, 0, 0]), t_eval=t, rtol=1e-9)
    return t, body_velocity(p, res.y[2], res.y[3])[0]


def _rise_10_90(t: np.ndarray, v: np.ndarray, change: float = 1.0) -> float:
    return float(t[np.argmax(v >= 0.9 * change)] - t[np.argmax(v >= 0.1 * change)])


#: the paper's Table 1 rotor inertia 0.0025 read as kg cm^2 (the counterfactual paper-jm-kgcm2) [kg m^2]
J_M_KG_CM2 = 2.5e-7


def model_facts(p: Parameters | None = None) -> dict:
    """Figures the model computes that explain the gaps with the paper (for the report)."""
    p = p or Parameters()
    t, v = _full_voltage(p)
    info = step_info(t, v)
    poles = np.sort(linear_model(p).poles().real)
    circle = reference(paper_circle(), np.linspace(0, 10, 1001))
    eight = reference(figure_eight(), np.linspace(0, 10, 1001))
    t10, t90 = (float(t[np.argmax(v >= level)]) for level in (0.1, 0.9))
    return {
        "full_voltage_rise_time_s": t90 - t10,  # 10-90 % of a 1 m/s step, as the paper's Table 2 run
        "full_voltage_rise_to_top_speed_s": info.rise_time,
        "full_voltage_time_to_1mps_s": float(t[np.argmax(v >= 1.0)]) if np.any(v >= 1.0) else None,
        "top_speed_mps": float(v[-1]),
        "mechanical_poles": [round(float(z), 3) for z in poles[-2:]],
        "electrical_poles": [round(float(z), 1) for z in poles[:2]],
        "circle_v_demand": float(circle.v.max()),
        "circle_omega_demand": float(np.abs(circle.omega).max()),
        "eight_v_peak": float(eight.v.max()),
        "bound": MPCConfig().v_max,  # the paper's |v|, |omega| bound, as the MPC applies it
        # the best any gear and wheel can do with Table 1's motors (models.plant.best_acceleration)
        "launch_current_A": launch_current(p),
        "robot_mass_kg": p.m_b + p.m_h0,
        "best_acceleration_mps2": best_acceleration(p, p.m_b + p.m_h0),
        "paper_rise_needs_mps2": 0.8 / PAPER_V_RISE_S,
        "heaviest_for_paper_rise_kg": heaviest_for_rise(p, PAPER_V_RISE_S),
        # Table 1's J_m read as kg cm^2 on our robot, without the 5 kg chassis of the counterfactual run
        "jm_kgcm2_alone_full_voltage_rise_s": _rise_10_90(*_full_voltage(dataclasses.replace(p, J_m=J_M_KG_CM2))),
    }


def study_scenarios() -> list[str]:
    """The built-in scenarios of the paper's study (and circle-feasible): every one but the fields."""
    return [n for n in builtin_scenarios() if not load_scenario(n).field.active]


def reproduce_specs() -> list[tuple[str, str, dict]]:
    """Every run of `cosim reproduce`, in order: (result folder name, built-in scenario, overrides)."""
    # every scenario runs with the MPC, then with the classical baseline. The fields (`cosim run field`) are the
    # robot's job, not the paper's study: they are not part of it
    names = study_scenarios()
    specs = [(n, n, {}) for n in names]
    specs += [(f"{n}.{BASELINE}", n, {"controller": BASELINE}) for n in names]
    # beyond the paper: the same disturbed circle with a noisy pose-plus-encoder measurement, an EKF with
    # disturbance states, and the offset-free target (the report compares it with the full-state MPC)
    specs.append((f"circle-disturbed.{ESTIMATED}", "circle-disturbed", ESTIMATED_SETTINGS))
    # eq. 21's one-step velocity lag against the lag-free pose predictions, on the feasible circle
    specs += [
        (f"circle-feasible.{vm}", "circle-feasible", {"mpc.velocity_model": vm}) for vm in ("current", "trapezoid")
    ]
    # over 20 s: the time it takes to come onto the path from the paper's start, and then some
    specs += [(f"{n}.{PATH}", n, {"path.follow": True, "duration": 20.0}) for n in ("circle", "eight")]
    return specs


def reproduce_runs() -> list[tuple[str, Scenario]]:
    """Every run of `cosim reproduce`, in order: (result folder name, validated scenario)."""
    return [(name, load_scenario(base, overrides)) for name, base, overrides in reproduce_specs()]


@dataclasses.dataclass(frozen=True)
class Reproduction:
    """One run of `cosim reproduce`, as a task for a batch's executors (:mod:`cosim.batch.executors`)."""

    index: int
    name: str  # its result folder, out/<name>/
    base: str
    settings: dict
    out: str
    force: bool
    seed: int = 0
    run_key: str = ""
    single_threaded: bool = False


def run_reproduction(task: Reproduction) -> dict:
    """Run one reproduction and write it to out/<name>/; its row (never raises: a failure is a row)."""
    from sprayer_cosim.cosim.batch.workers import base_row, one_line, worker_plant
    from sprayer_cosim.fmu import fmu_path

    row = base_row(task) | {"name": task.name}
    try:
        result = simulate(load_scenario(task.base, task.settings), plant=worker_plant(str(fmu_path())))
        write_run(result, Path(task.out), task.name, force=task.force)
        row.update(status="ok", error="", wall_time_s=result.meta["wall_time_s"])
        row["solve_time_median_s"] = result.meta["solve_time_median_s"]
    except Exception as exc:  # noqa: BLE001 - reported by the master, which stops the reproduction
        row.update(status="failed", error=one_line(exc), wall_time_s=0.0)
    return row


def reproduce(out: Path, progress: bool = True, force: bool = False, workers: int = 1) -> dict[str, Path]:
    """Run all built-in scenarios into ``out``, then write the tables and the report.

    Every scenario is validated, and every target folder checked (a folder
    holding a different run is refused unless ``force``), before any run starts.
    The runs go through a batch's executors: this process, or ``workers`` local
    processes (each loads the FMU once and resets it between runs); a run that
    fails stops the reproduction (a :class:`~cosim.errors.CosimError` naming it).
    """
    out = Path(out)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ScenarioError(f"--workers must be a whole number >= 1, got {workers!r}")
    specs = reproduce_specs()
    runs = reproduce_runs()  # every scenario validated, and every target folder checked, before any run
    from fmpy import read_model_description

    guid = read_model_description(str(fmu_path())).guid
    for name, sc in runs:
        check_target(out, name, run_identity(sc.as_dict(), guid), force)
    tasks = [Reproduction(i, name, base, over, str(out), force) for i, (name, base, over) in enumerate(specs)]
    t0 = time.perf_counter()
    bar = Progress(len(runs) + 1, "reproduce", enabled=progress)

    def on_row(row: dict) -> None:
        if row["status"] != "ok":
            raise CosimError(f"reproduce: {row['name']} failed: {row['error']}")
        bar.update(
            f"{row['name']:<29} wall {row['wall_time_s']:.2f} s, "
            f"controller median {1e3 * row['solve_time_median_s']:.2f} ms/step",
            row["name"],
        )

    try:
        if workers == 1:
            execute = executors.in_process(run_reproduction)
        else:
            execute = executors.local_pool(workers, work=run_reproduction)
        execute(tasks, on_row)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "model_facts.json", model_facts())  # atomic, like every result file
        paths = build_report(out)
        bar.update(f"report: {paths['html']} ({time.perf_counter() - t0:.1f} s in all)", "report")
    finally:
        bar.close()
    return paths
