"""Batches of runs: parameter grids and Monte Carlo designs, on a local process pool or a Dask cluster.

A sweep file (TOML)::

    name = "mass-and-noise"
    base = "circle-feasible"        # a built-in scenario or a scenario file
    seed = 7                        # seeds the Monte Carlo samples and each run's sensor noise

    [set]                           # settings fixed for every run (dotted keys, as `cosim run --set`)
    duration = 6.0

    [grid]                          # EITHER a grid ...
    combine = "product"             # or "zip" (all lists the same length)
    "parameters.m_h0" = [0.0, 5.0, 10.0]
    "mpc.P" = [8, 10, 12]

    [montecarlo]                    # ... OR a Monte Carlo design
    samples = 40
    [montecarlo.settings."parameters.m_b"]
    dist = "uniform"                # uniform(low, high), normal(mean, std), choice(values)
    low = 25.0
    high = 35.0
    [montecarlo.settings."measurement.noise.x"]
    dist = "choice"
    values = [0.0, 0.01, 0.02]

The design is expanded into a list of samples (index, settings) before any
run starts and every setting is checked against the scenario schema. Each run
gets its own seed, drawn from (sweep seed, index), so results do not depend
on which worker ran what, nor on how many workers there were. The engine is
``concurrent.futures`` (local processes) or Dask distributed (``--scheduler``);
each worker process loads the FMU once and re-initialises it (``fmi2Reset``)
for every run.

Results: ``DIR/rows/<index>.json`` (one finished run, written atomically),
``DIR/runs.parquet`` and ``DIR/summary.csv`` (every finished row, rewritten
atomically as runs finish), ``DIR/runs/<index>/`` (time series unless
``--no-timeseries``), and ``DIR/sweep.json`` (the expanded design: a re-run
with the same sweep resumes; another sweep is refused).

A sweep's identity (``sweep.json``) is its design, its seed, its ``[set]``
table, the *content* of its fully resolved base scenario (not the base
file's path), the project's version and the FMU's instantiation token. A
re-run whose identity differs in any of these is refused with one line that
names what changed; it never resumes onto stale rows. Failed rows are kept on
resume, not retried (delete their ``rows/<index>.json`` to re-run them).
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import itertools
import json
import math
import multiprocessing
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sprayer_cosim.analysis.files import atomic_write_text
from sprayer_cosim.cosim.errors import CosimError, ScenarioError
from sprayer_cosim.cosim.progress import Progress

SWEEP_KEYS = {"name", "base", "seed", "description", "set", "grid", "montecarlo"}
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "choice": ("values",)}
ROW_FIXED = ("index", "status", "error", "wall_time_s", "seed")
#: Columns that measure the machine, not the simulation: they differ between any two runs.
TIMING_COLUMNS = ("wall_time_s", "solve_time_median_s", "solve_time_p95_s")


class SweepError(ScenarioError):
    """A malformed sweep file or design (exit status 2, nothing runs)."""


@dataclasses.dataclass(frozen=True)
class Sweep:
    name: str
    base: str
    seed: int
    fixed: dict[str, Any]
    samples: list[dict[str, Any]]  # one dict of settings per run, in index order
    description: str = ""
    design: str = "grid"
    base_content: dict = dataclasses.field(default_factory=dict)  # the fully resolved base scenario, with [set]

    @property
    def settings(self) -> list[str]:
        keys: list[str] = []
        for s in self.samples:
            keys += [k for k in s if k not in keys]
        return keys

    def identity(self, fmu_token: str = "") -> dict:
        """What makes two sweeps the same batch (stored as sweep.json).

        The base scenario counts by its resolved content, not by its file's
        path: an edited base file makes another sweep. So do another design,
        seed, project version or FMU.
        """
        from sprayer_cosim.cosim import __version__
        from sprayer_cosim.cosim.identity import content_hash

        return {
            "name": self.name,
            "base": self.base,
            "base_content": content_hash(self.base_content),
            "design": self.design,
            "seed": self.seed,
            "set": self.fixed,
            "samples": self.samples,
            "version": __version__,
            "fmu": fmu_token,
        }


# -- the design -----------------------------------------------------------------------------------
def _scalar(key: str, value: Any) -> Any:
    if isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise SweepError(f"setting {key!r}: {value!r} is not a finite number")
        return value
    if isinstance(value, list) and (
        all(isinstance(v, int | float) for v in value) or all(isinstance(v, str) for v in value)
    ):
        return value
    raise SweepError(f"setting {key!r}: {value!r} is not a number, string, boolean or list of numbers or strings")


def grid_samples(grid: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Expand a ``[grid]`` table: the cartesian product (default) or the zip of its value lists."""
    grid = dict(grid)
    combine = grid.pop("combine", "product")
    if combine not in ("product", "zip"):
        raise SweepError(f"grid.combine must be 'product' or 'zip', got {combine!r}")
    if not grid:
        raise SweepError("grid names no setting to vary")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"grid.{key!r} must be a non-empty list of values, got {values!r}")
    keys = list(grid)
    lists = [[_scalar(k, v) for v in grid[k]] for k in keys]
    if combine == "zip":
        lengths = {len(v) for v in lists}
        if len(lengths) != 1:
            raise SweepError(f"grid.combine = 'zip' needs lists of one length, got lengths {sorted(lengths)}")
        rows = zip(*lists, strict=True)
    else:
        rows = itertools.product(*lists)
    return [dict(zip(keys, row, strict=True)) for row in rows]


def montecarlo_samples(design: Mapping[str, Any], seed: int) -> list[dict[str, Any]]:
    """Draw ``samples`` settings from per-setting distributions with ``numpy.random.default_rng(seed)``."""
    design = dict(design)
    n = design.pop("samples", None)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SweepError(f"montecarlo.samples must be a whole number >= 1, got {n!r}")
    settings = design.pop("settings", None)
    if design:
        raise SweepError(f"unknown key 'montecarlo.{sorted(design)[0]}'; known: samples, settings")
    if not isinstance(settings, dict) or not settings:
        raise SweepError("montecarlo.settings must name at least one setting with a distribution")
    rng = np.random.default_rng(seed)
    columns: dict[str, list[Any]] = {}
    for key in sorted(settings):  # sorted: the draw order, hence the samples, never depend on file order
        spec = settings[key]
        where = f"montecarlo.settings.{key!r}"
        if not isinstance(spec, dict) or spec.get("dist") not in DISTRIBUTIONS:
            raise SweepError(f"{where} needs dist = {' | '.join(DISTRIBUTIONS)}, got {spec!r}")
        dist = spec["dist"]
        need = DISTRIBUTIONS[dist]
        extra = sorted(set(spec) - {"dist", *need})
        missing = [k for k in need if k not in spec]
        if extra or missing:
            raise SweepError(
                f"{where}: a {dist} distribution takes {', '.join(need)}"
                + (f"; unknown {extra[0]!r}" if extra else f"; missing {missing[0]!r}")
            )
        if dist == "choice":
            values = spec["values"]
            if not isinstance(values, list) or not values:
                raise SweepError(f"{where}: values must be a non-empty list")
            picks = rng.integers(0, len(values), size=n)
            columns[key] = [_scalar(key, values[int(i)]) for i in picks]
            continue
        a, b = (spec[k] for k in need)
        if not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in (a, b)):
            raise SweepError(f"{where}: {' and '.join(need)} must be finite numbers, got {a!r}, {b!r}")
        if dist == "uniform" and not a < b:
            raise SweepError(f"{where}: uniform needs low < high, got low = {a}, high = {b}")
        if dist == "normal" and b < 0:
            raise SweepError(f"{where}: normal needs std >= 0, got {b}")
        draw = rng.uniform(a, b, size=n) if dist == "uniform" else rng.normal(a, b, size=n)
        columns[key] = [float(x) for x in draw]
    return [{k: columns[k][i] for k in sorted(columns)} for i in range(n)]


def load_sweep(path: str | Path) -> Sweep:
    """Read and expand a sweep file; every setting is checked before anything runs."""
    from sprayer_cosim.cosim.catalog import builtin_raw, read_toml
    from sprayer_cosim.cosim.scenario import _table, check_setting, load_scenario

    path = Path(path)
    raw = read_toml(path, "sweep file")
    unknown = sorted(set(raw) - SWEEP_KEYS)
    if unknown:
        raise SweepError(f"unknown key {unknown[0]!r} in sweep {path}; known: {', '.join(sorted(SWEEP_KEYS))}")
    base = raw.get("base")
    if not isinstance(base, str) or not base:
        raise SweepError(f"sweep {path} needs base = a scenario name or file")
    if not (base.endswith(".toml") or Path(base).exists()):
        base_raw = builtin_raw(base)
    else:
        base_path = Path(base) if Path(base).is_absolute() else path.parent / base
        base, base_raw = str(base_path), read_toml(base_path, "scenario file")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"seed must be a non-negative integer, got {seed!r}")
    fixed = raw.get("set", {})
    if not isinstance(fixed, dict):
        raise SweepError(f"set must be a table of dotted settings, got {fixed!r}")
    fixed = _flatten(fixed)
    if ("grid" in raw) == ("montecarlo" in raw):
        raise SweepError(f"sweep {path} needs exactly one of [grid] or [montecarlo]")
    if "grid" in raw:
        design, samples = "grid", grid_samples(_table(raw, "grid"))
    else:
        design, samples = "montecarlo", montecarlo_samples(_table(raw, "montecarlo"), seed)
    for key in [*fixed, *samples[0]]:
        check_setting(key, base_raw)
    from sprayer_cosim.cosim.identity import scenario_content

    resolved = load_scenario(base, fixed)  # the fixed part must make a valid scenario on its own
    name = raw.get("name", path.stem)
    content = scenario_content(resolved.as_dict())
    return Sweep(str(name), base, seed, fixed, samples, str(raw.get("description", "")), design, content)


def _flatten(table: Mapping, prefix: str = "") -> dict[str, Any]:
    """``{"mpc": {"P": 8}}`` and ``{"mpc.P": 8}`` both become ``{"mpc.P": 8}``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = _scalar(key, v)
    return out


def run_seed(sweep_seed: int, index: int) -> int:
    """Each run's scenario seed (sensor noise): a function of (sweep seed, index) only."""
    return int(np.random.SeedSequence([sweep_seed, index]).generate_state(1)[0])


# -- one run (in a worker) --------------------------------------------------------------------------
_local = threading.local()


def _worker_plant(fmu: str):
    """This worker's FMU instance: loaded once, re-initialised for every run."""
    from sprayer_cosim.cosim.plant_fmu import FMUPlant

    plant = getattr(_local, "plant", None)
    if plant is None or str(plant.path) != fmu:
        plant = _local.plant = FMUPlant(fmu)
    return plant


def run_one(task: dict) -> dict:
    """Run one sample; return its row (never raises: a failure is a row with status 'failed')."""
    from sprayer_cosim.cosim.results import write_run
    from sprayer_cosim.cosim.runner import simulate
    from sprayer_cosim.cosim.scenario import load_scenario
    from sprayer_cosim.fmu import fmu_path

    t0 = time.perf_counter()
    settings = task["settings"]
    row: dict[str, Any] = {
        "index": task["index"],
        "seed": task["seed"],
        **{f"setting.{k}": v for k, v in settings.items()},
    }
    try:
        overrides = {"seed": task["seed"], **task["fixed"], **settings}
        sc = load_scenario(task["base"], overrides)
        sc = dataclasses.replace(sc, name=f"{task['sweep']}-{task['index']}")
        fmu = task["fmu"] if sc.sim.fmi_version == 2 else str(fmu_path(3))
        plant = _worker_plant(fmu)
        try:
            result = simulate(sc, plant=plant)
        except CosimError:
            # the instance may be unusable after an FMU error: drop it so the next run starts fresh
            _local.plant = None
            plant.close()
            raise
        if task["timeseries"]:
            write_run(result, Path(task["out"]) / "runs", str(task["index"]))
        row.update(metric_row(result))
        row.update(status="ok", error="")
    except Exception as exc:  # noqa: BLE001 - a failed run is data: record it, the batch goes on
        row.update(status="failed", error=_one_line(exc))
        if not isinstance(exc, CosimError | ScenarioError):
            row["error"] += " | " + traceback.format_exc(limit=-1).strip().splitlines()[-1][:200]
    row["wall_time_s"] = time.perf_counter() - t0
    return row


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:300]


def metric_row(result) -> dict[str, float]:
    """The per-run metrics of a sweep row: every signal metric plus the run's maxima and controller cost.

    The position-error summary is the one ``metrics.json`` carries (:func:`analysis.metrics.position_summary`).
    """
    out: dict[str, float] = {}
    for signal, metrics in result.metrics.items():
        if signal in ("units", "position"):
            continue
        for name, value in metrics.items():
            if isinstance(value, int | float) and not isinstance(value, bool):
                out[f"{name}.{signal}"] = float(value)
    pos = result.metrics["position"]
    m = result.meta
    out.update(
        {
            "IAE.position": pos["IAE"],
            "position_error_tail_mean": pos["tail_mean"],
            "position_error_end": pos["end"],
            "max_abs_v": m["max_abs_v"],
            "max_abs_omega": m["max_abs_omega"],
            "max_abs_duty": m["max_abs_duty"],
            "solve_time_median_s": m["solve_time_median_s"],
            "solve_time_p95_s": m["solve_time_p95_s"],
            "solver_failures": float(m["solver_failures"]),
        }
    )
    return out


# -- the batch ----------------------------------------------------------------------------------------
@dataclasses.dataclass
class BatchOutcome:
    table: pd.DataFrame
    done: int
    failed: int
    skipped: int
    wall_time_s: float
    out: Path


def _check_out(out: Path, identity: dict) -> None:
    """Refuse a directory that holds another sweep, naming what differs (a changed input is never resumed)."""
    ident = out / "sweep.json"
    if ident.exists():
        try:
            held = json.loads(ident.read_text())
        except (OSError, ValueError):
            raise SweepError(f"output directory {out} has an unreadable sweep.json; choose another") from None
        new = json.loads(json.dumps(identity))
        if held != new:
            what = {
                "base_content": "its base scenario's content",
                "samples": "its design",
                "set": "its [set] table",
                "version": "the project's version",
                "fmu": "the FMU",
            }
            diff = [what.get(k, k) for k in new if held.get(k) != new[k]] or ["its sweep.json"]
            raise SweepError(
                f"output directory {out} holds the results of another sweep ({', '.join(diff)} changed); "
                f"choose another --out, or delete it to start again"
            )
    elif out.exists() and ((out / "runs.parquet").exists() or (out / "rows").exists()):
        raise SweepError(f"output directory {out} holds batch results without a sweep.json; choose another")


def _finished_rows(out: Path) -> dict[int, dict]:
    rows = {}
    for f in sorted((out / "rows").glob("*.json")):
        try:
            row = json.loads(f.read_text())
        except (json.JSONDecodeError, OSError):
            continue  # (cannot happen with atomic writes; a foreign file is not a finished run)
        rows[int(row["index"])] = row
    return rows


def results_table(rows: Iterable[Mapping], sweep: Sweep) -> pd.DataFrame:
    """One row per run in index order; setting columns first, then metrics, then status."""
    df = pd.DataFrame(sorted(rows, key=lambda r: r["index"]))
    if df.empty:
        return df
    settings = [f"setting.{k}" for k in sweep.settings]
    metrics = sorted(c for c in df.columns if c not in (*ROW_FIXED, *settings))
    for c in settings:
        if c not in df:
            df[c] = None
    return df[["index", *settings, *metrics, "status", "error", "wall_time_s", "seed"]]


def _write_tables(out: Path, rows: Iterable[Mapping], sweep: Sweep) -> pd.DataFrame:
    df = results_table(rows, sweep)
    tmp = out / f".runs.parquet.{time.monotonic_ns()}"
    df.to_parquet(tmp, index=False)
    tmp.replace(out / "runs.parquet")
    atomic_write_text(out / "summary.csv", df.to_csv(index=False))
    return df


Executor = Callable[[list[dict], Callable[[dict], None]], None]


def _local_executor(workers: int) -> Executor:
    def run(tasks: list[dict], on_row: Callable[[dict], None]) -> None:
        if workers == 1:
            for task in tasks:
                on_row(run_one(task))
            return
        method = "fork" if sys.platform.startswith("linux") else "spawn"
        with cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context(method)) as pool:
            futures = [pool.submit(run_one, t) for t in tasks]
            for fut in cf.as_completed(futures):
                on_row(fut.result())

    return run


def connect(address: str, timeout: float = 10.0):
    """A Dask client for ``address``; an unreachable scheduler is a :class:`SweepError` after ``timeout``."""
    try:
        from distributed import Client
    except ImportError:
        raise SweepError(
            "--scheduler needs Dask: pip install 'dask[distributed]' (or, from a clone, pip install '.[distributed]')"
        ) from None
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(
            f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({_one_line(exc)})"
        ) from None


def _dask_executor(client) -> Executor:
    def run(tasks: list[dict], on_row: Callable[[dict], None]) -> None:
        from distributed import as_completed

        futures = client.map(run_one, tasks, key=[f"sprayer-run-{t['sweep']}-{t['index']}" for t in tasks], pure=False)
        for fut in as_completed(futures):
            on_row(fut.result())

    return run


def _fmu_token() -> str:
    from sprayer_cosim.fmu import instantiation_token

    return instantiation_token()


def run_batch(
    sweep: Sweep,
    out: str | Path,
    workers: int = 1,
    scheduler: str | None = None,
    timeseries: bool = True,
    progress: bool = True,
    client=None,
    table_interval_s: float = 2.0,
) -> BatchOutcome:
    """Run every sample of ``sweep`` not yet finished in ``out``; return the full table.

    ``scheduler`` (or an existing Dask ``client``) sends the runs to Dask
    distributed; otherwise ``workers`` local processes run them.
    """
    from sprayer_cosim.cosim.results import json_ready
    from sprayer_cosim.fmu import fmu_path

    out = Path(out)
    if not isinstance(workers, int) or workers < 1:
        raise SweepError(f"--workers must be a whole number >= 1, got {workers!r}")
    fmu = str(fmu_path())
    identity = sweep.identity(_fmu_token())
    _check_out(out, identity)
    own_client = None
    if scheduler and client is None:
        client = own_client = connect(scheduler)
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "rows").mkdir(exist_ok=True)
        if not (out / "sweep.json").exists():
            atomic_write_text(out / "sweep.json", json.dumps(identity, indent=2) + "\n")
        rows = _finished_rows(out)
        tasks = [
            {
                "index": i,
                "settings": s,
                "fixed": sweep.fixed,
                "base": sweep.base,
                "seed": run_seed(sweep.seed, i),
                "sweep": sweep.name,
                "fmu": fmu,
                "out": str(out),
                "timeseries": timeseries,
            }
            for i, s in enumerate(sweep.samples)
            if i not in rows
        ]
        bar = Progress(len(sweep.samples), f"{sweep.name}", initial=len(rows), enabled=bool(progress))
        if rows:
            bar.write(f"{sweep.name}: {len(rows)} of {len(sweep.samples)} runs resumed from {out}")
        failed = 0
        last_table = time.perf_counter()
        t0 = time.perf_counter()

        def on_row(row: dict) -> None:
            nonlocal last_table, failed
            row = json_ready(row)
            atomic_write_text(out / "rows" / f"{row['index']}.json", json.dumps(row) + "\n")
            rows[row["index"]] = row
            failed += row["status"] != "ok"
            bar.update(f"run {row['index']}: {row['status']} ({row['wall_time_s']:.2f} s)", f"{failed} failed")
            if time.perf_counter() - last_table > table_interval_s:
                _write_tables(out, rows.values(), sweep)
                last_table = time.perf_counter()

        executor = _dask_executor(client) if client is not None else _local_executor(workers)
        try:
            executor(tasks, on_row)
        finally:
            bar.close()
        table = _write_tables(out, rows.values(), sweep)
    finally:
        if own_client is not None:
            own_client.close()
    failed = int((table["status"] != "ok").sum()) if len(table) else 0
    return BatchOutcome(table, len(tasks), failed, len(sweep.samples) - len(tasks), time.perf_counter() - t0, out)
