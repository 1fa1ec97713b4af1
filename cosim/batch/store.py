"""A batch's output folder: its identity (``sweep.json``), one row per finished run (``rows/<index>.json``), the
table compacted from them (``runs.parquet``, ``summary.csv``), and the lock that lets one command at a time use it.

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
import fcntl
import json
import os
import shutil
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from sprayer_cosim.analysis.files import atomic_path, atomic_write_text, umask_mode
from sprayer_cosim.cosim.batch.sweep import ROW_FIXED, Sweep, SweepError
from sprayer_cosim.cosim.errors import OutputTargetError

if TYPE_CHECKING:
    import pandas as pd


def check_out(out: Path, identity: dict) -> None:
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
            changed = [k for k in new if held.get(k) != new[k]]
            if "set" in changed and "base_content" in changed:  # the resolved base holds [set]: it changes with it
                changed.remove("base_content")
            diff = [what.get(k, k) for k in changed] or ["its sweep.json"]
            raise SweepError(
                f"output directory {out} holds the results of another sweep ({', '.join(diff)} changed); "
                f"choose another --out, or delete it to start again"
            )
    elif out.exists() and ((out / "runs.parquet").exists() or (out / "rows").exists()):
        raise SweepError(f"output directory {out} holds batch results without a sweep.json; choose another")


def finished_rows(out: Path) -> dict[int, dict]:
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
    tail = [c for c in ("status", "mission", "error", "wall_time_s", "seed", "worker", "run_key") if c in df]
    return df[["index", *settings, *metrics, *tail]]


def write_tables(out: Path, rows: Iterable[Mapping], sweep: Sweep) -> pd.DataFrame:
    """``runs.parquet`` and ``summary.csv`` from the rows, each written atomically."""
    df = results_table(rows, sweep)
    with atomic_path(out / "runs.parquet") as tmp:
        df.to_parquet(tmp, index=False)
    atomic_write_text(out / "summary.csv", df.to_csv(index=False))
    return df


@contextlib.contextmanager
def locked(out: Path):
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


def remove_leftovers(out: Path) -> int:
    """Temporary files and folders of a killed batch: never results, so removed on resume."""
    leftovers = [*(out / "runs").glob(".*"), *(out / "rows").glob(".*"), *out.glob(".runs.parquet.*")]
    leftovers += [*out.glob(".summary.csv.*"), *out.glob(".sweep.json.*")]
    for path in leftovers:
        shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
    return len(leftovers)


def prepare(out: Path) -> None:
    try:
        (out / "rows").mkdir(parents=True, exist_ok=True)
        (out / "runs").mkdir(exist_ok=True)
        probe = out / "rows" / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OutputTargetError(f"cannot write to the output directory {out}: {exc.strerror}") from None


def write_row(out: Path, row: Mapping, done: int) -> None:
    """One finished run's row, atomically; an output that cannot be written stops the batch (rows kept)."""
    try:
        atomic_write_text(out / "rows" / f"{row['index']}.json", json.dumps(row) + "\n")
    except OSError as exc:
        raise OutputTargetError(
            f"cannot write the results to {out}: {exc.strerror}; the batch stopped, and the "
            f"{done} rows written so far are kept: re-run the same command to resume"
        ) from None
