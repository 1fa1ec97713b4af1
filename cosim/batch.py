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

Results: ``DIR/rows/<index>.json`` (one finished run, written atomically
as it finishes: a constant cost per row), ``DIR/runs.parquet`` and
``DIR/summary.csv`` (the table, compacted from the rows once, at the end),
``DIR/runs/<index>/`` (time series unless ``--no-timeseries``), and
``DIR/sweep.json`` (the expanded design: a re-run with the same sweep
resumes; another sweep is refused).

A sweep's identity (``sweep.json``) is its design, its seed, its ``[set]``
table, the *content* of its fully resolved base scenario (not the base
file's path), the project's version and the FMU's instantiation token. A
re-run whose identity differs in any of these is refused with one line that
names what changed; it never resumes onto stale rows. Each row also carries
its run's key (the sweep's identity, the sample, the seed), and a row counts
as finished only under the same key. Failed rows are kept on resume, and
the status line says how many; ``retry_failed`` (``--retry-failed``) runs
them again.

One command at a time per output folder: a second is refused (a lock on
``DIR/.lock``), and the first removes what a killed batch left behind
(hidden temporary files and ``.partial`` folders) before it resumes. Where
the runs execute, and what happens when a worker dies or the output cannot
be written, is :mod:`cosim.executors`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import itertools
import json
import math
import os
import shutil
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from sprayer_cosim.analysis.files import atomic_write_text, umask_mode, unwritable_reason
from sprayer_cosim.cosim import executors
from sprayer_cosim.cosim.errors import OutputTargetError, ScenarioError
from sprayer_cosim.cosim.identity import content_hash
from sprayer_cosim.cosim.progress import Progress
from sprayer_cosim.cosim.workers import one_line

if TYPE_CHECKING:
    import pandas as pd

SWEEP_KEYS = {"name", "base", "seed", "description", "set", "grid", "montecarlo"}
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "choice": ("values",)}
ROW_FIXED = ("index", "status", "error", "wall_time_s", "seed", "run_key", "worker")
#: Columns that describe the machine, not the simulation: they differ between any two runs of a batch.
TIMING_COLUMNS = ("wall_time_s", "solve_time_median_s", "solve_time_p95_s", "worker")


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
    for i, sample in enumerate(samples):  # and so must every run: a bad grid value is refused before any run
        try:
            load_scenario(base, {**fixed, **sample})
        except ScenarioError as exc:
            values = ", ".join(f"{k} = {v!r}" for k, v in sample.items())
            raise SweepError(f"run {i} ({values}): {exc}") from None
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


# -- the batch ----------------------------------------------------------------------------------------
@dataclasses.dataclass
class BatchOutcome:
    table: pd.DataFrame
    done: int
    failed: int
    skipped: int
    wall_time_s: float
    out: Path
    kept_failed: int = 0  # failed rows of an earlier run kept on resume (not retried)


def _check_out(out: Path, identity: dict) -> None:
    """Refuse a directory that holds another sweep, naming what differs (a changed input is never resumed)."""
    ident = out / "sweep.json"
    if ident.exists():
        try:
            held = json.loads(ident.read_text())
        except (OSError, ValueError):
            raise SweepError(f"output directory {out} has an unreadable sweep.json; choose another") from None
        new = json.loads(json.dumps(identity))
        held.pop("units", None)  # the swept settings' units, for the report: not part of the identity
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
    import pandas as pd  # here: a sweep is checked (and refused) without it

    df = pd.DataFrame(sorted(rows, key=lambda r: r["index"]))
    if df.empty:
        return df
    settings = [f"setting.{k}" for k in sweep.settings]
    metrics = sorted(c for c in df.columns if c not in (*ROW_FIXED, *settings))
    for c in settings:
        if c not in df:
            df[c] = None
    tail = [c for c in ("status", "error", "wall_time_s", "seed", "worker", "run_key") if c in df]
    return df[["index", *settings, *metrics, *tail]]


def _write_tables(out: Path, rows: Iterable[Mapping], sweep: Sweep) -> pd.DataFrame:
    df = results_table(rows, sweep)
    tmp = out / f".runs.parquet.{time.monotonic_ns()}"
    df.to_parquet(tmp, index=False)
    tmp.replace(out / "runs.parquet")
    atomic_write_text(out / "summary.csv", df.to_csv(index=False))
    return df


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
            f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({one_line(exc)})"
        ) from None


def _fmu_token() -> str:
    from sprayer_cosim.fmu import instantiation_token

    return instantiation_token()


def task_key(task: dict) -> str:
    """A task's identity: the content hash of its resolved run, plus where its results go.

    The run is (the sweep's content identity, the sample's settings, its
    seed); its destination is (output folder, index, whether the time series
    is kept). Two sweeps that share a name, a scheduler or a folder, but not
    content, never share a key; so neither can receive the other's results.
    """
    where = {"out": task["out"], "index": task["index"], "timeseries": task["timeseries"]}
    return f"sprayer-run-{content_hash({'run': task['run_key'], **where})}"


@contextlib.contextmanager
def _locked(out: Path):
    """One ``cosim batch`` per output folder at a time: a second one is refused (exit 2), not interleaved."""
    lock_path = out / ".lock"
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, umask_mode(0o666))
    try:
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a POSIX lock: the forked workers do not inherit it
        except (BlockingIOError, PermissionError):
            holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
            raise SweepError(
                f"output directory {out} is in use by another cosim batch (pid {holder}); "
                f"wait for it to finish or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)  # releases the lock (so does the process's death)


def _remove_leftovers(out: Path) -> int:
    """Temporary files and folders of a killed batch: never results, so removed on resume."""
    leftovers = [*(out / "runs").glob(".*"), *(out / "rows").glob(".*"), *out.glob(".runs.parquet.*")]
    leftovers += [*out.glob(".summary.csv.*"), *out.glob(".sweep.json.*")]
    for path in leftovers:
        shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
    return len(leftovers)


def _prepare(out: Path) -> None:
    try:
        (out / "rows").mkdir(parents=True, exist_ok=True)
        (out / "runs").mkdir(exist_ok=True)
        probe = out / "rows" / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputTargetError(f"cannot write to the output directory {out}: {exc.strerror}") from None


def run_batch(
    sweep: Sweep,
    out: str | Path,
    workers: int = 1,
    scheduler: str | None = None,
    timeseries: bool = True,
    progress: bool = True,
    client=None,
    retries: int = 1,
    retry_failed: bool = False,
) -> BatchOutcome:
    """Run every sample of ``sweep`` not yet finished in ``out``; return the full table.

    ``scheduler`` (or an existing Dask ``client``) sends the runs to Dask
    distributed; otherwise ``workers`` local processes run them (``1``: this
    process). A run is finished when its row (``rows/<index>.json``) exists
    with the same run key; failed rows are kept unless ``retry_failed``. A
    local run whose worker died is tried ``retries`` more times. An output
    that cannot be written stops the batch at once (:class:`OutputTargetError`,
    the rows so far kept). The table (``runs.parquet``, ``summary.csv``) is
    written once at the end, from the rows.
    """
    from sprayer_cosim.cosim.results import json_ready
    from sprayer_cosim.fmu import fmu_path

    out = Path(out)
    if not isinstance(workers, int) or workers < 1:
        raise SweepError(f"--workers must be a whole number >= 1, got {workers!r}")
    if not isinstance(retries, int) or retries < 0:
        raise SweepError(f"--retries must be a whole number >= 0, got {retries!r}")
    fmu = str(fmu_path())
    identity = sweep.identity(_fmu_token())
    _check_out(out, identity)
    why = unwritable_reason(out)
    if why:  # before the lock (its file is the first write) and before any run
        raise OutputTargetError(f"cannot write to the output directory {out}: {why}")
    own_client = None
    if scheduler and client is None:
        client = own_client = connect(scheduler)  # before anything is written: an unreachable one writes nothing
    try:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputTargetError(f"cannot create the output directory {out}: {exc.strerror}") from None
        with _locked(out):
            _check_out(out, identity)  # again, now that no other command can change it
            _prepare(out)
            _remove_leftovers(out)
            if not (out / "sweep.json").exists():
                from sprayer_cosim.cosim.schema import unit_of

                units = {k: unit_of(k) for k in [*sweep.fixed, *sweep.settings]}
                text = json.dumps(identity | {"units": units}, indent=2)
                atomic_write_text(out / "sweep.json", text + "\n")
            sweep_key = content_hash(identity)
            tasks = []
            for i, s in enumerate(sweep.samples):
                seed = run_seed(sweep.seed, i)
                task = {
                    "index": i,
                    "settings": s,
                    "fixed": sweep.fixed,
                    "base": sweep.base,
                    "seed": seed,
                    "sweep": sweep.name,
                    "fmu": fmu,
                    "out": str(out),
                    "timeseries": timeseries,
                    "run_key": content_hash({"sweep": sweep_key, "settings": s, "seed": seed}),
                }
                tasks.append(task)
            stored = _finished_rows(out)
            rows = {i: r for i, r in stored.items() if i < len(tasks) and r.get("run_key") == tasks[i]["run_key"]}
            kept_failed = [i for i, r in rows.items() if r.get("status") != "ok"]
            if retry_failed:
                for i in kept_failed:
                    del rows[i]
                kept_failed = []
            todo = [t for t in tasks if t["index"] not in rows]
            bar = Progress(len(tasks), sweep.name, initial=len(rows), enabled=bool(progress))
            if rows:
                bar.write(
                    f"{sweep.name}: {len(rows)} of {len(tasks)} runs resumed from {out}"
                    + (f" ({len(kept_failed)} failed rows kept; --retry-failed re-runs them)" if kept_failed else "")
                )
            failed_now = 0
            t0 = time.perf_counter()

            def on_row(row: dict) -> None:
                nonlocal failed_now
                row = json_ready(row)
                try:
                    atomic_write_text(out / "rows" / f"{row['index']}.json", json.dumps(row) + "\n")
                except OSError as exc:
                    raise OutputTargetError(
                        f"cannot write the results to {out}: {exc.strerror}; the batch stopped, and the "
                        f"{len(rows)} rows written so far are kept: re-run the same command to resume"
                    ) from None
                rows[row["index"]] = row
                failed_now += row["status"] != "ok"
                bar.update(f"run {row['index']}: {row['status']} ({row['wall_time_s']:.2f} s)", f"{failed_now} failed")

            if client is not None:
                execute = executors.dask(client, task_key)
            elif workers == 1:
                execute = executors.in_process()
            else:
                execute = executors.local_pool(workers, retries)
            try:
                execute(todo, on_row)
            finally:
                bar.close()
            try:
                table = _write_tables(out, rows.values(), sweep)
            except OSError as exc:
                raise OutputTargetError(f"cannot write the table to {out}: {exc.strerror}") from None
    finally:
        if own_client is not None:
            own_client.close()
    failed = int((table["status"] != "ok").sum()) if len(table) else 0
    wall = time.perf_counter() - t0
    return BatchOutcome(table, len(todo), failed, len(tasks) - len(todo), wall, out, len(kept_failed))
