"""The exceptions of the cosim package."""

import contextlib
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path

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


@contextlib.contextmanager
def numerical_warnings(who: str) -> Iterator[None]:
    """NumPy's and SciPy's RuntimeWarnings (an overflow, a division by zero) said as one line at the end, not as
    a screen of their own lines: some value of the work left the range its computation holds. Other warnings pass
    as they are."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        try:
            yield
        finally:
            numerical = [w for w in caught if issubclass(w.category, RuntimeWarning)]
            for w in caught:
                if w not in numerical:
                    warnings.showwarning(w.message, w.category, w.filename, w.lineno)
            if numerical:
                first = numerical[0]
                print(
                    f"{who}: warning: {len(numerical)} numerical warning(s), the first: {first.message} "
                    f"(in {Path(first.filename).name}): some figure of this run is out of range (inf or nan)",
                    file=sys.stderr,
                )
