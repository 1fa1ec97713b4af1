"""The built-in scenarios as raw TOML tables (standard library only, so ``cosim scenarios`` starts fast)."""

from __future__ import annotations

import os
import tomllib
from importlib import resources
from pathlib import Path

from sprayer_cosim.cosim.errors import ScenarioError, did_you_mean

#: the paper's scenarios in the order of docs/design.md section 4; any other shipped file follows, sorted
ORDER = (
    "velocity-step",
    "circle",
    "eight",
    "velocity-disturbed",
    "circle-disturbed",
    "eight-disturbed",
    "circle-feasible",
)


def builtin_scenarios() -> list[str]:
    """Names of the shipped scenarios: the paper's first, in the paper's order, then the others."""
    folder = resources.files("sprayer_cosim.cosim.config.scenarios")
    found = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))
    return [n for n in ORDER if n in found] + [n for n in found if n not in ORDER]


def read_toml(path: Path, what: str) -> dict:
    """A TOML file as a table; a missing or malformed file is a one-line :class:`ScenarioError`."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise ScenarioError(f"{what} {path} is a directory, not a TOML file") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{what} {path} is not a text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{what} {path} is not valid TOML: {exc}") from None


def builtin_raw(name: str) -> dict:
    """The raw table of built-in scenario ``name``; an unknown name suggests the closest ones."""
    res = resources.files("sprayer_cosim.cosim.config.scenarios") / f"{name}.toml"
    if not res.is_file():
        names = builtin_scenarios()
        raise ScenarioError(f"unknown scenario {name!r}{did_you_mean(name, names, n=2)} (built-in: {', '.join(names)})")
    return tomllib.loads(res.read_text())


def is_path(ref: str | os.PathLike) -> bool:
    """The one rule for names: an argument is a file's path if it is a :class:`~pathlib.Path`, holds a ``/`` (or
    the system's separator) or ends in ``.toml``; anything else is a built-in scenario's name, whatever files the
    current folder holds (``./circle`` reaches a local file named ``circle``)."""
    if isinstance(ref, os.PathLike):
        return True
    text = str(ref)
    return "/" in text or os.sep in text or text.endswith(".toml")


def scenario_raw(
    ref: str | os.PathLike, relative_to: Path | None = None, what: str = "scenario"
) -> tuple[Path | None, dict]:
    """The raw table that ``ref`` names by :func:`is_path`'s rule: (its file, its table), or (None, the built-in's
    table). A relative path is taken from ``relative_to`` (a base from the file that names it), else from the
    current folder."""
    if not is_path(ref):
        try:
            return None, builtin_raw(str(ref))
        except ScenarioError as exc:
            if Path(str(ref)).exists():  # a local file by that name: say how to reach it
                raise ScenarioError(f"{exc}; for the file {ref}, write ./{ref}") from None
            raise
    path = Path(ref)
    if relative_to is not None and not path.is_absolute():
        path = relative_to / path
    raw = read_toml(path, f"{what} file")
    if not raw:
        raise ScenarioError(f"{what} file {path} is empty (`cosim show NAME > {path.name}` writes one to edit)")
    return path, raw
