"""Running a sweep: every sample not yet finished in the output folder, on this process, a local process pool or
a Dask cluster (:mod:`cosim.batch.executors`), each run's row written as it finishes (:mod:`cosim.batch.store`).

Each run gets its own seed, drawn from (sweep seed, index), so results do not
depend on which worker ran what, nor on how many workers there were. Each
worker process loads the FMU once and re-initialises it (``fmi2Reset``) for
every run. A run is a :class:`~cosim.batch.workers.Task`.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING

from sprayer_cosim.analysis.files import atomic_write_text, unwritable_reason
from sprayer_cosim.cosim.batch import executors, store
from sprayer_cosim.cosim.batch.progress import Progress
from sprayer_cosim.cosim.batch.sweep import Sweep, SweepError, run_seed
from sprayer_cosim.cosim.batch.workers import Task, one_line
from sprayer_cosim.cosim.config.identity import content_hash
from sprayer_cosim.cosim.errors import OutputTargetError

if TYPE_CHECKING:
    import pandas as pd


@dataclasses.dataclass
class BatchOutcome:
    table: pd.DataFrame
    done: int
    failed: int
    skipped: int
    wall_time_s: float
    out: Path
    kept_failed: int = 0  # failed rows of an earlier run kept on resume (not retried)

    @property
    def missed_missions(self) -> pd.DataFrame:
        """The rows that ran to their end but failed their mission (a safe stop, a lost robot, rows undone...)."""
        t = self.table
        if not len(t) or "mission" not in t:
            return t.iloc[0:0]
        return t[(t["status"] == "ok") & (t["mission"].fillna("ok") != "ok")]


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


def task_key(task: Task) -> str:
    """A task's identity: the content hash of its resolved run, plus where its results go.

    The run is (the sweep's content identity, the sample's settings, its
    seed); its destination is (output folder, index, whether the time series
    is kept). Two sweeps that share a name, a scheduler or a folder, but not
    content, never share a key; so neither can receive the other's results.
    """
    where = {"out": task.out, "index": task.index, "timeseries": task.timeseries}
    return f"sprayer-run-{content_hash({'run': task.run_key, **where})}"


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
    from sprayer_cosim.cosim.sim.results import json_ready
    from sprayer_cosim.fmu import fmu_path

    out = Path(out)
    if not isinstance(workers, int) or workers < 1:
        raise SweepError(f"--workers must be a whole number >= 1, got {workers!r}")
    if not isinstance(retries, int) or retries < 0:
        raise SweepError(f"--retries must be a whole number >= 0, got {retries!r}")
    fmu = str(fmu_path())
    identity = sweep.identity(_fmu_token())
    store.check_out(out, identity)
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
        with store.locked(out):
            store.check_out(out, identity)  # again, now that no other command can change it
            store.prepare(out)
            store.remove_leftovers(out)
            if not (out / "sweep.json").exists():
                from sprayer_cosim.cosim.config.schema import unit_of

                units = {k: unit_of(k) for k in [*sweep.fixed, *sweep.settings]}
                text = json.dumps(identity | {"units": units}, indent=2)
                atomic_write_text(out / "sweep.json", text + "\n")
            sweep_key = content_hash(identity)
            tasks = []
            for i, s in enumerate(sweep.samples):
                seed = run_seed(sweep.seed, i)
                run_key = content_hash({"sweep": sweep_key, "settings": s, "seed": seed})
                tasks.append(Task(i, s, sweep.fixed, sweep.base, seed, sweep.name, fmu, str(out), timeseries, run_key))
            stored = store.finished_rows(out)
            rows = {i: r for i, r in stored.items() if i < len(tasks) and r.get("run_key") == tasks[i].run_key}
            kept_failed = [i for i, r in rows.items() if r.get("status") != "ok"]
            if retry_failed:
                for i in kept_failed:
                    del rows[i]
                kept_failed = []
            todo = [t for t in tasks if t.index not in rows]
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
                store.write_row(out, row, len(rows))
                rows[row["index"]] = row
                failed_now += row["status"] != "ok"
                said = "mission failed" if row["status"] == "ok" and row.get("mission", "ok") != "ok" else row["status"]
                bar.update(f"run {row['index']}: {said} ({row['wall_time_s']:.2f} s)", f"{failed_now} failed")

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
                table = store.write_tables(out, rows.values(), sweep)
            except OSError as exc:
                raise OutputTargetError(f"cannot write the table to {out}: {exc.strerror}") from None
    finally:
        if own_client is not None:
            own_client.close()
    failed = int((table["status"] != "ok").sum()) if len(table) else 0
    wall = time.perf_counter() - t0
    return BatchOutcome(table, len(todo), failed, len(tasks) - len(todo), wall, out, len(kept_failed))
