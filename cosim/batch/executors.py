"""Where a batch's runs execute: this process, a local pool of worker processes, or a Dask cluster.

An executor is ``run(tasks, on_row)``: it runs every task (by default
through :func:`cosim.batch.workers.run_one`, a batch's run; ``cosim
reproduce`` passes its own) and calls ``on_row(row)`` in the master, in
completion order. An exception from
``on_row`` (the output cannot be written: a full disk, a read-only folder)
is fatal: the executor cancels what is queued, stops its workers at once and
re-raises, so the command ends promptly with the rows written so far.

- **Local pool.** At most two tasks per worker are in flight, so a fatal
  error cancels little. When a worker dies (killed, out of memory), the pool
  is replaced and the runs that were in flight run again, one at a time; a
  run whose worker dies while it runs alone is tried up to ``retries`` more
  times, then becomes a failed row. Workers are single-threaded and end with
  the master.
- **Dask.** Each task's key carries the run's content hash and destination
  (:func:`cosim.batch.run.task_key`), so two sweeps on one scheduler never share
  a result they should not. Each future is released as soon as its row is
  written, so the scheduler never recomputes finished work after losing a
  worker. Dask retries tasks whose worker died on its own.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import dataclasses
import multiprocessing
import os
import sys
from collections.abc import Callable

from sprayer_cosim.cosim.batch.workers import failed_row, init_worker, run_one

Executor = Callable[[list, Callable[[dict], None]], None]
#: what runs one task in a worker and returns its row (it never raises: a failure is a row)
Work = Callable[[object], dict]


def in_process(work: Work | None = None) -> Executor:
    def run(tasks: list, on_row: Callable[[dict], None]) -> None:
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1):  # as the pool's workers; restored afterwards
            for task in tasks:
                on_row((work or run_one)(task))

    return run


def local_pool(workers: int, retries: int = 1, work: Work | None = None) -> Executor:
    """``workers`` local processes; a run whose worker dies is tried again up to ``retries`` times.

    When a worker dies, every run in flight is a suspect: the pool is
    replaced and the suspects run again one at a time, so a run is blamed
    (and counted) only for a death while it ran alone; the others go on.
    """

    def run(tasks: list, on_row: Callable[[dict], None]) -> None:
        do = work or run_one
        method = "fork" if sys.platform.startswith("linux") else "spawn"
        ctx = multiprocessing.get_context(method)
        pending, suspects = collections.deque(tasks), collections.deque()
        deaths: dict[int, int] = collections.Counter()
        while pending or suspects:
            pool = cf.ProcessPoolExecutor(workers, mp_context=ctx, initializer=init_worker, initargs=(os.getpid(),))
            inflight: dict[cf.Future, object] = {}
            broken = False
            try:
                while (pending or suspects or inflight) and not broken:
                    if suspects:  # a suspect runs alone
                        if not inflight:
                            task = suspects.popleft()
                            inflight[pool.submit(do, task)] = task
                    else:
                        while pending and len(inflight) < 2 * workers:
                            task = pending.popleft()
                            inflight[pool.submit(do, task)] = task
                    done, _ = cf.wait(inflight, return_when=cf.FIRST_COMPLETED)
                    for fut in done:
                        task = inflight.pop(fut)
                        try:
                            row = fut.result()
                        except cf.process.BrokenProcessPool:
                            broken = True
                            inflight[fut] = task  # dealt with below, with the others in flight
                            continue
                        on_row(row)
                if broken:
                    if len(inflight) == 1:  # it ran alone: its death is its own
                        (task,) = inflight.values()
                        deaths[task.index] += 1
                        tries = deaths[task.index]
                        if tries > retries:
                            on_row(failed_row(task, f"WorkerDied: its worker process died on {tries} tries"))
                        else:
                            suspects.appendleft(task)
                    else:
                        suspects.extend(inflight.values())
            except BaseException:
                _stop(pool)
                raise
            finally:
                pool.shutdown(wait=not broken, cancel_futures=True)

    return run


def _stop(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel what is queued and end the workers now (not after their current runs)."""
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.kill()


def dask(client, key: Callable[[object], str], work: Work | None = None) -> Executor:
    """The tasks on a Dask cluster, one future per task, each released once its row is written."""

    def run(tasks: list, on_row: Callable[[dict], None]) -> None:
        from distributed import as_completed

        tasks = [dataclasses.replace(t, single_threaded=True) for t in tasks]
        futures = {key(t): client.submit(work or run_one, t, key=key(t), pure=False) for t in tasks}
        try:
            for fut in as_completed(list(futures.values())):
                row = fut.result()
                on_row(row)
                futures.pop(fut.key, None)
                fut.release()  # no reference left: the scheduler may forget it, never recompute it
        except BaseException:
            client.cancel(list(futures.values()))
            raise

    return run
