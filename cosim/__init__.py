"""Co-simulation master: the paper's LTV MPC (cvxpy + Clarabel) stepping SprayerRobot.fmu through FMPy."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("sprayer-cosim")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0+unknown"

__all__ = ["__version__"]
