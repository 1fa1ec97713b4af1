"""Content identities: what makes two runs (or two sweeps) the same, as a short hash.

A run's identity is the hash of its fully resolved scenario (every value, not
the file it came from), the project's version and the FMU's instantiation
token. A result folder, a batch row and a Dask key all derive from it, so two
different runs never share one, and re-running the same run is recognised.
"""

from __future__ import annotations

import hashlib
import json
from typing import Any

from sprayer_cosim.cosim import __version__


def content_hash(data: Any, length: int = 16) -> str:
    """A stable hex hash of JSON-able ``data`` (keys sorted; tuples as lists)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def scenario_content(scenario_dict: dict) -> dict:
    """The parts of ``Scenario.as_dict()`` that change results (not where the file was, nor what was explicit).

    A scenario's own plant FMU (``[plant] fmu``) counts by its bytes, not only its path: another FMU at the
    same path makes another run.
    """
    content = {k: v for k, v in scenario_dict.items() if k not in ("source", "set_keys")}
    fmu = (scenario_dict.get("plant") or {}).get("fmu")
    if fmu:
        import hashlib
        from pathlib import Path

        content["plant_fmu_sha256"] = hashlib.sha256(Path(fmu).read_bytes()).hexdigest()
    return content


def run_identity(scenario_dict: dict, fmu_token: str) -> str:
    """The identity of one run: its resolved scenario, the code's version and the FMU's token."""
    return content_hash({"scenario": scenario_content(scenario_dict), "version": __version__, "fmu": fmu_token})
