"""A helper of the FMU tests (tests/fmu, tests/cosim/sim): an FMU rebuilt by FMPy's builder from its own sources.

At the top of tests/, beside conftest.py, so that any test folder imports it.
"""

import zipfile
from pathlib import Path


def rebuild_from_sources(fmu_file: Path, target: Path) -> Path:
    """``target``: ``fmu_file`` with its binary removed and built again by FMPy's builder from its ``sources/``."""
    from fmpy.build import build_platform_binary

    unzip = target.parent / f"{target.stem}-unzipped"
    with zipfile.ZipFile(fmu_file) as zf:
        zf.extractall(unzip)
    for so in (unzip / "binaries").rglob("*.so"):
        so.unlink()
    (target.parent / f"{target.stem}-build").mkdir()
    build_platform_binary(unzip, build_dir=target.parent / f"{target.stem}-build")
    with zipfile.ZipFile(target, "w") as zf:
        for f in unzip.rglob("*"):
            if f.is_file():
                zf.write(f, f.relative_to(unzip).as_posix())
    return target
