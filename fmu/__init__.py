"""SprayerRobot.fmu (the plant) and SprayerMPC.fmu (its MPC): FMI 2.0 and 3.0 co-simulation FMUs from C source.

:func:`fmu_path` returns the FMU that ``pip install .`` built into this
package; from a source checkout it builds one into a cache folder keyed by the
sources' hash. :func:`fmu.build.build_fmu` rebuilds it anywhere
(``cosim build-fmu``, ``cosim build-fmu --controller``).
"""

from __future__ import annotations

import os
from pathlib import Path

from sprayer_cosim.fmu.build import PLANT, BuildError, FmuSpec, build_fmu, controller_spec, instantiation_token
from sprayer_cosim.fmu.variables import INPUTS, MODEL_IDENTIFIER, OUTPUTS, PARAMETERS, VARIABLES

PACKAGED_FMU = Path(__file__).parent / f"{MODEL_IDENTIFIER}.fmu"  # FMI 2.0
PACKAGED_FMU3 = Path(__file__).parent / "fmi3" / f"{MODEL_IDENTIFIER}.fmu"  # FMI 3.0


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sprayer-cosim"


def fmu_path(fmi_version: int = 2, controller: bool = False) -> Path:
    """Path to a ``SprayerRobot.fmu`` (or, with ``controller``, ``SprayerMPC.fmu``), FMI 2.0 or 3.0, that matches
    these sources (built on first use if needed)."""
    spec = controller_spec() if controller else PLANT
    packaged = PACKAGED_FMU.parent if fmi_version == 2 else PACKAGED_FMU3.parent
    packaged = packaged / f"{spec.identifier}.fmu"
    if packaged.exists() and _packaged_token(packaged) == instantiation_token(spec):
        return packaged
    return cached_fmu(spec, fmi_version)


def cached_fmu(spec: FmuSpec, fmi_version: int = 2, cross: bool = False) -> Path:
    """The FMU that ``spec`` makes (another QP, a scenario's start values, a signal table), built into the cache
    folder under its instantiation token on first use (gcc needed); with ``cross``, with a binary for every
    platform whose cross compiler this machine has, as the installed FMUs (an exported SSP's FMUs)."""
    folder = f"fmi{fmi_version}-cross" if cross else f"fmi{fmi_version}"
    target = _cache_dir() / instantiation_token(spec).strip("{}") / folder / f"{spec.identifier}.fmu"
    if not target.exists():
        build_fmu(target.parent, fmi_version=fmi_version, spec=spec, cross=cross)
    return target


def _packaged_token(path: Path = PACKAGED_FMU) -> str | None:
    import re
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            text = zf.read("modelDescription.xml").decode()
    except (OSError, KeyError, zipfile.BadZipFile):
        return None
    m = re.search(r'(?:guid|instantiationToken)="([^"]+)"', text)
    return m.group(1) if m else None


__all__ = [
    "BuildError",
    "INPUTS",
    "MODEL_IDENTIFIER",
    "OUTPUTS",
    "PACKAGED_FMU",
    "PACKAGED_FMU3",
    "PARAMETERS",
    "VARIABLES",
    "build_fmu",
    "cached_fmu",
    "fmu_path",
]
