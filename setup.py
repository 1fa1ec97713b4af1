"""Build hook: compile SprayerRobot.fmu (FMI 2.0 and 3.0) from C source into the installed ``fmu`` package.

All metadata lives in pyproject.toml; this file only adds the FMU build to
``build_py`` so that ``pip install .`` yields a ready FMU.
"""

import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithFMU(build_py):
    def run(self):
        super().run()
        root = Path(__file__).resolve().parent
        sys.path.insert(0, str(root))
        try:
            from fmu.build import build_fmu  # standard library only
        finally:
            sys.path.pop(0)
        target = Path(self.build_lib) / "fmu"
        print(f"building SprayerRobot.fmu (FMI 2.0 and 3.0) into {target}")
        build_fmu(target)
        build_fmu(target / "fmi3", fmi_version=3)


setup(cmdclass={"build_py": BuildPyWithFMU})
