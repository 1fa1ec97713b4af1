"""sprayer_cosim: the spraying robot's co-simulation, from Python.

The command line's verbs as functions, and the closed loop to step through::

    import sprayer_cosim as sc

    scenario = sc.load("circle-feasible", {"duration": 5.0})
    result = sc.run(scenario)                 # the whole run: a RunResult
    folder = sc.save(result, "runs")          # runs/circle-feasible/, the files `cosim run` writes
    sc.report("runs")                         # runs/report.html, as `cosim report runs`

    loop = sc.ClosedLoop(scenario, controller=MyController())
    for step in loop:                         # one control step at a time
        print(step.time, step.outputs["x"], step.duties)
    result = loop.result()

A controller of one's own implements :class:`Controller` (``name`` and ``solve(meas, ref) -> Plan``; subclass
:class:`ControllerBase` for the rest). Everything here is loaded on first use: importing the package costs nothing.
This module is the package's face (pyproject.toml maps ``sprayer_cosim`` to this folder); the parts live in
``sprayer_cosim.models``, ``.fmu``, ``.cosim`` and ``.analysis``.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sprayer_cosim.cosim.batch.run import BatchOutcome
    from sprayer_cosim.cosim.config.settings import Scenario
    from sprayer_cosim.cosim.control.protocol import Controller
    from sprayer_cosim.cosim.sim.runner import RunResult, Step

#: the public names defined elsewhere, loaded on first use: name -> module
_LAZY = {
    "Scenario": "sprayer_cosim.cosim.config.settings",
    "Controller": "sprayer_cosim.cosim.control.protocol",
    "ControllerBase": "sprayer_cosim.cosim.control.protocol",
    "Plan": "sprayer_cosim.cosim.control.protocol",
    "ReferencePoint": "sprayer_cosim.models.trajectories",
    "RunResult": "sprayer_cosim.cosim.sim.runner",
    "Step": "sprayer_cosim.cosim.sim.runner",
    "ScenarioError": "sprayer_cosim.cosim.errors",
    "CosimError": "sprayer_cosim.cosim.errors",
}

__all__ = ["load", "run", "save", "report", "batch", "ClosedLoop", *_LAZY]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'sprayer_cosim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def load(scenario: str | Path, overrides: Mapping[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    scenario : str or Path
        A built-in scenario's name (``cosim scenarios`` lists them), or a TOML file: a :class:`~pathlib.Path`, or
        a string that holds a ``/`` or ends in ``.toml`` (``"./circle"`` is a local file).
    overrides : mapping, optional
        Settings by dotted key, as ``--set`` takes them: ``{"mpc.P": 12, "duration": 5.0}``.

    Returns
    -------
    Scenario
        The resolved scenario, every setting checked.

    Raises
    ------
    ScenarioError
        A bad name, file or setting, with a one-line message.
    """
    from sprayer_cosim.cosim.config.scenario import load_scenario

    return load_scenario(scenario, overrides)


def _scenario(scenario: Scenario | str | Path, overrides: Mapping[str, Any] | None) -> Scenario:
    from sprayer_cosim.cosim.config.settings import Scenario

    if isinstance(scenario, Scenario):
        if overrides:
            raise TypeError(
                "overrides go with a scenario's name or file; a Scenario is resolved: load(name, overrides)"
            )
        return scenario
    return load(scenario, overrides)


def run(
    scenario: Scenario | str | Path,
    overrides: Mapping[str, Any] | None = None,
    *,
    controller: Controller | None = None,
    **settings: Any,
) -> RunResult:
    """Run a scenario in closed loop over the plant FMU, to its end.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A loaded scenario, or what :func:`load` takes.
    overrides : mapping, optional
        Settings by dotted key (with a name or file only).
    controller : Controller, optional
        A controller of one's own in place of the scenario's (:class:`Controller`).
    **settings
        More settings, ``__`` for the dots: ``run("circle", mpc__P=12, duration=5.0)``.

    Returns
    -------
    RunResult
        ``timeseries`` (a DataFrame), ``metrics`` and ``meta`` (run.json's); ``meta["mission"]["ok"]`` says whether
        the run did its job.
    """
    from sprayer_cosim.cosim.sim.runner import simulate

    merged = {**(overrides or {}), **{k.replace("__", "."): v for k, v in settings.items()}}
    return simulate(_scenario(scenario, merged or None), controller=controller)


def save(result: RunResult, folder: str | Path, *, force: bool = False) -> Path:
    """Write a run's files (time series, metrics, run.json) into ``folder/<scenario name>/``, as ``cosim run``.

    Parameters
    ----------
    result : RunResult
        What :func:`run` or :meth:`ClosedLoop.result` returned.
    folder : str or Path
        The results folder; :func:`report` (``cosim report``) reads it.
    force : bool
        Replace a folder that holds a different run (refused otherwise).

    Returns
    -------
    Path
        The run's own folder.
    """
    from sprayer_cosim.cosim.sim.results import write_run

    return write_run(result, Path(folder), force=force)


def report(folder: str | Path) -> dict[str, Path]:
    """Build the report (tables, figures, HTML) of a results folder, as ``cosim report``.

    Returns
    -------
    dict of str to Path
        The files written: ``"html"`` is the report's page.
    """
    from sprayer_cosim.analysis.report import build_report

    return build_report(Path(folder))


def batch(sweep: str | Path, out: str | Path | None = None, *, workers: int = 1, **options: Any) -> BatchOutcome:
    """Run a sweep file's grid or Monte Carlo design, as ``cosim batch`` (re-running resumes).

    Parameters
    ----------
    sweep : str or Path
        The sweep file (docs/batch.md).
    out : str or Path, optional
        The batch's folder; by default ``batch/<sweep name>``.
    workers : int
        Local worker processes.
    **options
        :func:`cosim.batch.run.run_batch`'s own: ``scheduler``, ``timeseries``, ``retries``, ``retry_failed``.

    Returns
    -------
    BatchOutcome
        ``table`` (one row per run, its ``mission`` column "ok" or what failed), ``failed`` and the rest.
    """
    from sprayer_cosim.cosim.batch.run import run_batch
    from sprayer_cosim.cosim.batch.sweep import load_sweep

    spec = load_sweep(sweep)
    folder = Path(out) if out is not None else Path("batch") / spec.name
    return run_batch(spec, folder, workers=workers, progress=False, **options)


class ClosedLoop:
    """A closed-loop run to step through: ``for step in loop`` runs one control step per iteration.

    Parameters
    ----------
    scenario : Scenario, str or Path
        A loaded scenario, or what :func:`load` takes.
    controller : Controller, optional
        A controller of one's own (:class:`Controller`); by default the scenario's.
    overrides : mapping, optional
        Settings by dotted key (with a name or file only).

    Notes
    -----
    Each iteration yields a :class:`Step` (``k``, ``time``, the plant's ``outputs``, the ``duties`` applied and
    the controller's ``plan``). Breaking out of the loop ends the run and frees the plant; :meth:`result` is the
    whole run's, once the loop ran to its end.
    """

    def __init__(
        self,
        scenario: Scenario | str | Path,
        controller: Controller | None = None,
        overrides: Mapping[str, Any] | None = None,
    ):
        from sprayer_cosim.cosim.sim.runner import ClosedLoop as Loop

        self.scenario = _scenario(scenario, overrides)
        self._loop = Loop(self.scenario, None, controller)
        self._wall0 = time.perf_counter()
        self._state = "ready"

    def __iter__(self) -> Iterator[Step]:
        if self._state != "ready":
            raise RuntimeError("this loop has run already: make a new ClosedLoop to run again")
        self._state = "running"
        try:
            yield from self._loop.steps()
            self._state = "done"
        finally:
            if self._state != "done":
                self._state = "stopped"
            self._loop.close()

    def result(self) -> RunResult:
        """The run's :class:`RunResult`, as :func:`run` gives it (:func:`save` writes it)."""
        if self._state != "done":
            raise RuntimeError(f"the loop is {self._state}, not run to its end: iterate over it first")
        return self._loop.result(self._wall0)
