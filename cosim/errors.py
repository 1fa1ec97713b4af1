"""The exceptions of the cosim package."""

from sprayer_cosim.models.parameters import ParameterError
from sprayer_cosim.models.trajectories import TrajectoryError


class CosimError(RuntimeError):
    """Base class of cosim's runtime errors."""


class FMUError(CosimError):
    """An FMI call returned a status worse than Warning."""


class SolverError(CosimError):
    """The MPC's QP could not be solved."""


class RunDiverged(CosimError):
    """The closed loop blew up: a non-finite state, or one far beyond what the motors can reach."""


class ScenarioError(ValueError):
    """A scenario (built-in or the user's TOML) is malformed or out of range."""


class PlantInterfaceError(ScenarioError):
    """The plant FMU does not have the interface the master drives (a variable missing, or of the wrong kind)."""


class OutputExistsError(ValueError):
    """The output folder already holds a different run (pass ``force`` / ``--force`` to replace it)."""


class OutputTargetError(ValueError):
    """The output cannot be written (read-only, full disk, not a folder): nothing more can be saved."""


def did_you_mean(word: str, choices, n: int = 1, show=repr) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``choices`` to ``word`` (up to ``n`` of them), or ``""``."""
    import difflib

    close = difflib.get_close_matches(word, list(choices), n=n)
    return f"; did you mean {' or '.join(show(c) for c in close)}?" if close else ""


#: Errors that mean the user's input or output target is bad: the CLI prints one line and exits 2.
INPUT_ERRORS = (ScenarioError, ParameterError, TrajectoryError, OutputExistsError, OutputTargetError)
