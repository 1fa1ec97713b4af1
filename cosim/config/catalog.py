"""The built-in scenarios as raw TOML tables (standard library only, so ``cosim scenarios`` starts fast)."""

from __future__ import annotations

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
