"""The exceptions of the cosim package."""

from sprayer_cosim.models.parameters import ParameterError
from sprayer_cosim.models.trajectories import TrajectoryError


class CosimError(RuntimeError):
    """Base class of cosim's runtime errors."""


class FMUError(CosimError):
    """An FMI call returned a status worse than Warning."""


class SolverError(CosimError):
    """The MPC's QP could not be solved."""


class ScenarioError(ValueError):
    """A scenario (built-in or the user's TOML) is malformed or out of range."""


#: Errors that mean the user's input is bad: the CLI prints one line and exits 2.
INPUT_ERRORS = (ScenarioError, ParameterError, TrajectoryError)
