"""Writing one run's results (DESIGN.md section 6) atomically.

``OUT/<scenario>/`` gets ``timeseries.parquet``, ``timeseries.csv``,
``metrics.json`` and ``run.json``. Everything is written into a temporary
sibling folder first and renamed into place, so an interrupted run leaves no
partial result folder.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from sprayer_cosim.analysis.files import atomic_write_text
from sprayer_cosim.cosim.runner import RunResult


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


def write_run(result: RunResult, out: Path, name: str | None = None) -> Path:
    """Write ``result`` into ``out/<name>/`` (name defaults to the scenario's); return that folder."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    name = name or result.scenario.name
    target = out / name
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", suffix=".partial", dir=out))
    try:
        df = result.timeseries
        df.to_parquet(tmp / "timeseries.parquet", index=False)
        df.to_csv(tmp / "timeseries.csv", index=False, float_format="%.10g")
        write_json(tmp / "metrics.json", result.metrics)
        write_json(tmp / "run.json", result.meta)
        old = None
        if target.exists():
            old = out / f".{name}.old-{os.getpid()}"
            os.replace(target, old)
        os.replace(tmp, target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return target
