"""Writing one run's results (docs/design.md section 6) atomically.

``OUT/<scenario>/`` gets ``timeseries.parquet``, ``timeseries.csv`` and
``timeseries.mat`` (for other tools: :mod:`cosim.sim.foreign`), ``metrics.json``
and ``run.json``. Everything is written into a temporary
sibling folder first and renamed into place, so an interrupted run leaves no
partial result folder. A folder that already holds a *different* run (another
``run_id`` in its run.json) is never replaced unless ``force`` is given;
re-running the same run replaces it. Folders and files get the permissions
of the user's umask, like any other file they create.
"""

from __future__ import annotations

import errno
import json
import math
import os
from pathlib import Path
from typing import Any

from sprayer_cosim.analysis.files import atomic_write_text, temporary_sibling, unwritable_reason
from sprayer_cosim.cosim.errors import OutputExistsError, OutputTargetError
from sprayer_cosim.cosim.sim.foreign import numeric_frame, write_csv, write_mat
from sprayer_cosim.cosim.sim.runner import RunResult
from sprayer_cosim.models.parameters import SPECS


def json_ready(obj: Any) -> Any:
    """JSON-ready: NaN/inf become null, tuples lists, numpy scalars Python numbers."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, str):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON to ``path`` atomically (a temporary sibling, then a rename)."""
    atomic_write_text(Path(path), json.dumps(json_ready(data), indent=2) + "\n")


def stored_run_id(folder: Path) -> str | None:
    """The ``run_id`` in ``folder/run.json``, or None where there is no readable one."""
    try:
        return json.loads((Path(folder) / "run.json").read_text()).get("run_id")
    except (OSError, ValueError, AttributeError):
        return None


def check_target(out: Path, name: str, run_id: str, force: bool = False) -> None:
    """Refuse to replace ``out/<name>`` when it holds something other than the run ``run_id``.

    Raises :class:`OutputExistsError` (exit status 2 on the command line)
    naming the folder, unless ``force``, and :class:`OutputTargetError` where
    nothing can be written there. Call it before running, so that a refusal
    costs nothing.
    """
    out = Path(out)
    if os.path.lexists(out) and not out.is_dir():
        raise OutputExistsError(f"{out} is not a result folder (it is a file); choose another --out")
    why = unwritable_reason(out)
    if why:
        raise OutputTargetError(f"cannot write to the output directory {out}: {why}")
    target = out / name
    if force or not os.path.lexists(target):
        return
    if not target.is_dir():
        raise OutputExistsError(f"{target} exists and is not a result folder; choose another --out")
    held = stored_run_id(target)
    if held != run_id:
        what = f"a different run (run_id {held})" if held else "files that are not a run of this version"
        raise OutputExistsError(f"{target} already holds {what}; pass --force to replace it, or choose another --out")


def write_run(result: RunResult, out: Path, name: str | None = None, force: bool = False) -> Path:
    """Write ``result`` into ``out/<name>/`` (name defaults to the scenario's); return that folder.

    An existing ``out/<name>`` that holds a different run is refused
    (:class:`OutputExistsError`) unless ``force``. The folder is published
    by one rename of a uniquely named temporary folder, which cannot
    collide: when two writers meet, the one that finds the same run already
    in place keeps it and discards its own copy.
    """
    out = Path(out)
    name = name or result.scenario.name
    run_id = result.meta["run_id"]
    check_target(out, name, run_id, force)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputTargetError(f"cannot create the output directory {out}: {exc.strerror}") from None
    target = out / name
    with temporary_sibling(target, folder=True, suffix=".partial") as tmp:  # gone once renamed into place
        df = result.timeseries
        df.to_parquet(tmp / "timeseries.parquet", index=False)
        frame, codes = numeric_frame(df)  # numbers only, for the CSV and the MAT file (cosim/sim/foreign.py)
        write_csv(frame, tmp / "timeseries.csv")
        specs = {s.name: s for s in SPECS}
        write_mat(
            frame,
            tmp / "timeseries.mat",
            result.scenario.parameters.as_dict(),
            {n: f"{s.description} [{s.unit}]" for n, s in specs.items()},
        )
        write_json(tmp / "metrics.json", result.metrics)
        write_json(tmp / "run.json", {**result.meta, "csv_codes": codes})
        _publish(tmp, target, run_id, force)
    return target


def _publish(tmp: Path, target: Path, run_id: str, force: bool) -> None:
    """Rename ``tmp`` to ``target``; an existing target is kept (same run), set aside (force) or refused."""
    for _ in range(8):  # another writer may publish or remove the target between our tries
        try:
            os.rename(tmp, target)  # atomic; fails while target is a non-empty folder
            return
        except OSError as exc:
            if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise
        if stored_run_id(target) == run_id:
            return  # the same run is in place already: keep it, discard ours
        check_target(target.parent, target.name, run_id, force)  # refuses unless force
        with temporary_sibling(target, folder=True, suffix=".old") as aside:  # removed with what it holds
            try:
                os.replace(target, aside / "run")
            except FileNotFoundError:
                pass  # removed meanwhile: try the rename again
    raise OSError(errno.EBUSY, f"{target} keeps changing under another writer")
