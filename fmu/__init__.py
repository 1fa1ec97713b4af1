"""SprayerRobot.fmu: the plant as an FMI 2.0 co-simulation FMU built from C source.

:func:`fmu_path` returns the FMU that ``pip install .`` built into this
package; from a source checkout it builds one into a cache folder keyed by the
sources' hash. :func:`fmu.build.build_fmu` rebuilds it anywhere
(``cosim build-fmu``).
"""

from __future__ import annotations

import os
from pathlib import Path

from fmu.build import BuildError, build_fmu, instantiation_token
from fmu.variables import INPUTS, MODEL_IDENTIFIER, OUTPUTS, PARAMETERS, VARIABLES

PACKAGED_FMU = Path(__file__).parent / f"{MODEL_IDENTIFIER}.fmu"


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sprayer-cosim"


def fmu_path() -> Path:
    """Path to a ``SprayerRobot.fmu`` that matches these sources (built on first use if needed)."""
    token = instantiation_token()
    if PACKAGED_FMU.exists() and _packaged_token() == token:
        return PACKAGED_FMU
    target = _cache_dir() / token.strip("{}") / f"{MODEL_IDENTIFIER}.fmu"
    if not target.exists():
        build_fmu(target.parent)
    return target


def _packaged_token() -> str | None:
    import zipfile

    try:
        with zipfile.ZipFile(PACKAGED_FMU) as zf:
            text = zf.read("modelDescription.xml").decode()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None
    start = text.find('guid="')
    return text[start + 6 : text.find('"', start + 6)] if start >= 0 else None


__all__ = [
    "BuildError",
    "INPUTS",
    "MODEL_IDENTIFIER",
    "OUTPUTS",
    "PACKAGED_FMU",
    "PARAMETERS",
    "VARIABLES",
    "build_fmu",
    "fmu_path",
]
