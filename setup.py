"""Build hook: compile SprayerRobot.fmu and SprayerMPC.fmu (FMI 2.0, 3.0) into the installed ``sprayer_cosim.fmu``.

All metadata lives in pyproject.toml; this file only adds the FMU build to
``build_py`` so that ``pip install .`` yields a ready FMU.
"""

import importlib.util
import sys
import types
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent


def _source_namespace():
    """Make ``sprayer_cosim.fmu``, ``sprayer_cosim.models`` and ``sprayer_cosim.analysis`` importable from the
    source folders.

    The build needs only the standard library, these folders' modules that it
    imports (the FMU's tables, and ``analysis/files.py`` for the atomic write),
    none of their dependencies; pip runs it before any runtime dependency (or
    the project itself) is installed.
    """
    if "sprayer_cosim" not in sys.modules:
        ns = types.ModuleType("sprayer_cosim")
        ns.__path__ = []
        sys.modules["sprayer_cosim"] = ns
    for name in ("models", "analysis", "fmu"):
        full = f"sprayer_cosim.{name}"
        if full in sys.modules:
            continue
        folder = ROOT / name
        spec = importlib.util.spec_from_file_location(
            full, folder / "__init__.py", submodule_search_locations=[str(folder)]
        )
        module = importlib.util.module_from_spec(spec)
        sys.modules[full] = module
        spec.loader.exec_module(module)
    return sys.modules["sprayer_cosim.fmu"]


class BuildPyWithFMU(build_py):
    def run(self):
        super().run()
        fmu = _source_namespace()
        target = Path(self.build_lib) / "sprayer_cosim" / "fmu"
        print(f"building SprayerRobot.fmu and SprayerMPC.fmu (FMI 2.0 and 3.0) into {target}")
        built, missing = fmu.build.cross_platforms()
        print(f"  with binaries for {', '.join(['this machine', *built])}")
        for other in missing:
            print(f"  no {other} binary: its cross compiler {fmu.build.CROSS[other][0]} is not installed")
        for spec in (fmu.build.PLANT, fmu.build.controller_spec()):
            fmu.build_fmu(target, spec=spec, cross=True)
            fmu.build_fmu(target / "fmi3", fmi_version=3, spec=spec, cross=True)


setup(cmdclass={"build_py": BuildPyWithFMU})
