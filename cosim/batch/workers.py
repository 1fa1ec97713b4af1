"""What runs in a batch worker: one run and its row, and the worker's own setup.

- :func:`init_worker` makes a local pool worker single-threaded in its
  numerical libraries (two workers on two cores with multi-threaded OpenBLAS
  fight for the cores) and ties its life to the master's: Linux's
  parent-death signal, and a watchdog thread, end it within a second of the
  master's death, even by ``kill -9``, so nothing is written after the master
  is gone.
- :func:`run_one` runs one sample and never raises: a failed run is a row.
  Each worker keeps one FMU instance and re-initialises it per run; the
  compiled QP is reused across runs of one structure (:mod:`cosim.control.mpc`).
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import signal
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

from sprayer_cosim.cosim.errors import CosimError, ScenarioError

#: the thread-count variables of the numerical libraries, for any not loaded yet
THREAD_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS", "NUMEXPR_NUM_THREADS")
_local = threading.local()
_limits: list = []  # keeps threadpoolctl's limiter alive


@dataclasses.dataclass(frozen=True)
class Task:
    """One run of a batch: its sample, what it runs over, and where its results go."""

    index: int
    settings: dict[str, Any]  # the sample's settings (dotted keys)
    fixed: dict[str, Any]  # the sweep's [set] table
    base: str  # the base scenario: a built-in name or a file
    seed: int  # the run's seed (:func:`cosim.batch.sweep.run_seed`)
    sweep: str  # the sweep's name
    fmu: str  # the plant FMU (FMI 2.0) the worker loads
    out: str  # the batch's output folder
    timeseries: bool  # keep the run's time series in out/runs/<index>/
    run_key: str  # the run's identity: (the sweep's content, the sample, the seed)
    single_threaded: bool = False  # set the worker's numerical libraries to one thread (a Dask worker)


def single_threaded() -> None:
    """The numerical libraries of this process on one thread: the environment for libraries not loaded yet,
    threadpoolctl for those already loaded (a forked worker inherits the master's numpy)."""
    if _limits:
        return
    for name in THREAD_ENV:
        os.environ[name] = "1"
    from threadpoolctl import threadpool_limits

    _limits.append(threadpool_limits(limits=1))


def watch_parent(parent_pid: int, interval: float = 0.5) -> None:
    """End this process when ``parent_pid`` (the master) is gone."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG: the kernel kills us when our parent dies
    if os.getppid() != parent_pid:  # it died before the signal was armed
        os._exit(1)

    def watchdog() -> None:
        while True:
            time.sleep(interval)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watchdog, name="parent-watchdog", daemon=True).start()


def init_worker(parent_pid: int) -> None:
    """The local pool's initializer."""
    single_threaded()
    watch_parent(parent_pid)


def worker_plant(fmu: str, names: dict[str, str] | None = None):
    """This worker's FMU instance: loaded once, re-initialised for every run."""
    from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant

    plant = getattr(_local, "plant", None)
    if plant is None or str(plant.path) != fmu or plant.names != (names or {}):
        if plant is not None:
            plant.close()
        plant = _local.plant = FMUPlant(fmu, names=names)
    return plant


def base_row(task: Task) -> dict[str, Any]:
    return {
        "index": task.index,
        "seed": task.seed,
        "run_key": task.run_key,
        "worker": f"{os.uname().nodename}:{os.getpid()}",
        **{f"setting.{k}": v for k, v in task.settings.items()},
    }


def failed_row(task: Task, error: str) -> dict[str, Any]:
    """The row of a run that could not be run (for example: its worker died every time it ran it)."""
    return {**base_row(task), "status": "failed", "mission": "", "error": error[:300], "wall_time_s": 0.0}


def run_one(task: Task) -> dict:
    """Run one sample; return its row (never raises: a failure is a row with status 'failed')."""
    from sprayer_cosim.cosim.config.scenario import load_scenario
    from sprayer_cosim.cosim.sim.results import write_run
    from sprayer_cosim.cosim.sim.runner import simulate
    from sprayer_cosim.fmu import fmu_path

    if task.single_threaded:  # a Dask worker comes here without the local pool's initializer
        single_threaded()
    t0 = time.perf_counter()
    row = base_row(task)
    try:
        overrides = {"seed": task.seed, **task.fixed, **task.settings}
        sc = load_scenario(task.base, overrides)
        sc = dataclasses.replace(sc, name=f"{task.sweep}-{task.index}")
        if sc.plant.fmu:  # the scenario's own plant FMU
            plant = worker_plant(sc.plant.fmu, dict(sc.plant.names))
        else:
            plant = worker_plant(task.fmu if sc.sim.fmi_version == 2 else str(fmu_path(3)))
        try:
            result = simulate(sc, plant=plant)
        except CosimError:
            # the instance may be unusable after an FMU error: drop it so the next run starts fresh
            _local.plant = None
            plant.close()
            raise
        if task.timeseries:
            write_run(result, Path(task.out) / "runs", str(task.index))
        row.update(metric_row(result))
        outcome = result.meta["mission"]  # ran to its end: did it do its job (cosim/sim/outcome.py)
        row.update(status="ok", mission="ok" if outcome["ok"] else "; ".join(outcome["failed"]), error="")
    except Exception as exc:  # noqa: BLE001 - a failed run is data: record it, the batch goes on
        row.update(status="failed", mission="", error=one_line(exc))
        if not isinstance(exc, CosimError | ScenarioError):
            row["error"] += " | " + traceback.format_exc(limit=-1).strip().splitlines()[-1][:200]
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]


def metric_row(result) -> dict[str, float]:
    """The per-run metrics of a sweep row: every signal metric plus the run's maxima and controller cost.

    The position-error summary is the one ``metrics.json`` carries (:func:`analysis.metrics.position_summary`).
    """
    out: dict[str, float] = {}
    for signal_name, metrics in result.metrics.items():
        if signal_name in ("units", "position"):
            continue
        for name, value in metrics.items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                out[f"{name}.{signal_name}"] = float(value)
    pos = result.metrics["position"]
    m = result.meta
    out.update(
        {
            "IAE.position": pos["IAE"],
            "position_error_tail_mean": pos["tail_mean"],
            "position_error_tail_s": pos["tail_s"],
            "position_error_end": pos["end"],
            "max_abs_v": m["max_abs_v"],
            "max_abs_omega": m["max_abs_omega"],
            "max_abs_duty": m["max_abs_duty"],
            "solve_time_median_s": m["solve_time_median_s"],
            "solve_time_p95_s": m["solve_time_p95_s"],
            "solver_failures": float(m["solver_failures"]),
            "safe_stop_time_s": math.nan if m["safe_stop_time_s"] is None else float(m["safe_stop_time_s"]),
            "lost_since_s": math.nan if not m.get("lost") else float(m["lost"]["since_s"]),
        }
    )
    return out
