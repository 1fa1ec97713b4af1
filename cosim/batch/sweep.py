"""A sweep: a parameter grid or a Monte Carlo design over a base scenario, expanded into its samples.

A sweep file (TOML)::

    name = "mass-and-noise"
    base = "circle-feasible"        # a built-in scenario or a scenario file
    seed = 7                        # seeds the Monte Carlo samples and each run's sensor noise

    [set]                           # settings fixed for every run (dotted keys, as `cosim run --set`)
    duration = 6.0

    [grid]                          # EITHER a grid ...
    combine = "product"             # or "zip" (all lists the same length)
    "parameters.m_h0" = [0.0, 5.0, 10.0]
    "mpc.P" = [8, 10, 12]

    [montecarlo]                    # ... OR a Monte Carlo design
    samples = 40
    [montecarlo.settings."parameters.m_b"]
    dist = "uniform"                # uniform(low, high), normal(mean, std), choice(values)
    low = 25.0
    high = 35.0
    [montecarlo.settings."measurement.noise.x"]
    dist = "choice"
    values = [0.0, 0.01, 0.02]

The design is expanded into a list of samples (index, settings) before any
run starts and every setting is checked against the scenario schema. Each run
gets its own seed, drawn from (sweep seed, index), so results do not depend
on which worker ran what, nor on how many workers there were. The engine is
``concurrent.futures`` (local processes) or Dask distributed (``--scheduler``);
each worker process loads the FMU once and re-initialises it (``fmi2Reset``)
for every run.

Running one is :mod:`cosim.batch.run`; its output folder, :mod:`cosim.batch.store`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sprayer_cosim.cosim.config.identity import content_hash
from sprayer_cosim.cosim.errors import ScenarioError

SWEEP_KEYS = {"name", "base", "seed", "description", "set", "grid", "montecarlo"}
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "choice": ("values",)}
ROW_FIXED = ("index", "status", "mission", "error", "wall_time_s", "seed", "run_key", "worker")
#: Columns that describe the machine, not the simulation: they differ between any two runs of a batch.
TIMING_COLUMNS = ("wall_time_s", "solve_time_median_s", "solve_time_p95_s", "worker")


class SweepError(ScenarioError):
    """A malformed sweep file or design (exit status 2, nothing runs)."""


@dataclasses.dataclass(frozen=True)
class Sweep:
    name: str
    base: str
    seed: int
    fixed: dict[str, Any]
    samples: list[dict[str, Any]]  # one dict of settings per run, in index order
    description: str = ""
    design: str = "grid"
    base_content: dict = dataclasses.field(default_factory=dict)  # the fully resolved base scenario, with [set]

    @property
    def settings(self) -> list[str]:
        keys: list[str] = []
        for s in self.samples:
            keys += [k for k in s if k not in keys]
        return keys

    def identity(self, fmu_token: str = "") -> dict:
        """What makes two sweeps the same batch (stored as sweep.json).

        The base scenario counts by its resolved content, not by its file's
        path: an edited base file makes another sweep. So do another design,
        seed, project version or FMU.
        """
        from sprayer_cosim.cosim import __version__

        return {
            "name": self.name,
            "base": self.base,
            "base_content": content_hash(self.base_content),
            "design": self.design,
            "seed": self.seed,
            "set": self.fixed,
            "samples": self.samples,
            "version": __version__,
            "fmu": fmu_token,
        }


# -- the design -----------------------------------------------------------------------------------
def _scalar(key: str, value: Any) -> Any:
    if isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise SweepError(f"setting {key!r}: {value!r} is not a finite number")
        return value
    if isinstance(value, list) and (
        all(isinstance(v, int | float) for v in value) or all(isinstance(v, str) for v in value)
    ):
        return value
    raise SweepError(f"setting {key!r}: {value!r} is not a number, string, boolean or list of numbers or strings")


def grid_samples(grid: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Expand a ``[grid]`` table: the cartesian product (default) or the zip of its value lists."""
    grid = dict(grid)
    combine = grid.pop("combine", "product")
    if combine not in ("product", "zip"):
        raise SweepError(f"grid.combine must be 'product' or 'zip', got {combine!r}")
    if not grid:
        raise SweepError("grid names no setting to vary")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"grid.{key!r} must be a non-empty list of values, got {values!r}")
    keys = list(grid)
    lists = [[_scalar(k, v) for v in grid[k]] for k in keys]
    if combine == "zip":
        lengths = {len(v) for v in lists}
        if len(lengths) != 1:
            raise SweepError(f"grid.combine = 'zip' needs lists of one length, got lengths {sorted(lengths)}")
        rows = zip(*lists, strict=True)
    else:
        rows = itertools.product(*lists)
    return [dict(zip(keys, row, strict=True)) for row in rows]


def montecarlo_samples(design: Mapping[str, Any], seed: int) -> list[dict[str, Any]]:
    """Draw ``samples`` settings from per-setting distributions with ``numpy.random.default_rng(seed)``."""
    design = dict(design)
    n = design.pop("samples", None)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SweepError(f"montecarlo.samples must be a whole number >= 1, got {n!r}")
    settings = design.pop("settings", None)
    if design:
        raise SweepError(f"unknown key 'montecarlo.{sorted(design)[0]}'; known: samples, settings")
    if not isinstance(settings, dict) or not settings:
        raise SweepError("montecarlo.settings must name at least one setting with a distribution")
    rng = np.random.default_rng(seed)
    columns: dict[str, list[Any]] = {}
    for key in sorted(settings):  # sorted: the draw order, hence the samples, never depend on file order
        spec = settings[key]
        where = f"montecarlo.settings.{key!r}"
        if not isinstance(spec, dict) or spec.get("dist") not in DISTRIBUTIONS:
            raise SweepError(f"{where} needs dist = {' | '.join(DISTRIBUTIONS)}, got {spec!r}")
        dist = spec["dist"]
        need = DISTRIBUTIONS[dist]
        extra = sorted(set(spec) - {"dist", *need})
        missing = [k for k in need if k not in spec]
        if extra or missing:
            raise SweepError(
                f"{where}: a {dist} distribution takes {', '.join(need)}"
                + (f"; unknown {extra[0]!r}" if extra else f"; missing {missing[0]!r}")
            )
        if dist == "choice":
            values = spec["values"]
            if not isinstance(values, list) or not values:
                raise SweepError(f"{where}: values must be a non-empty list")
            picks = rng.integers(0, len(values), size=n)
            columns[key] = [_scalar(key, values[int(i)]) for i in picks]
            continue
        a, b = (spec[k] for k in need)
        if not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in (a, b)):
            raise SweepError(f"{where}: {' and '.join(need)} must be finite numbers, got {a!r}, {b!r}")
        if dist == "uniform" and not a < b:
            raise SweepError(f"{where}: uniform needs low < high, got low = {a}, high = {b}")
        if dist == "normal" and b < 0:
            raise SweepError(f"{where}: normal needs std >= 0, got {b}")
        draw = rng.uniform(a, b, size=n) if dist == "uniform" else rng.normal(a, b, size=n)
        columns[key] = [float(x) for x in draw]
    return [{k: columns[k][i] for k in sorted(columns)} for i in range(n)]


def load_sweep(path: str | Path) -> Sweep:
    """Read and expand a sweep file; every setting is checked before anything runs."""
    from sprayer_cosim.cosim.config.catalog import read_toml, scenario_raw
    from sprayer_cosim.cosim.config.scenario import check_setting, load_scenario
    from sprayer_cosim.cosim.config.validate import table_in

    path = Path(path)
    raw = read_toml(path, "sweep file")
    unknown = sorted(set(raw) - SWEEP_KEYS)
    if unknown:
        raise SweepError(f"unknown key {unknown[0]!r} in sweep {path}; known: {', '.join(sorted(SWEEP_KEYS))}")
    base = raw.get("base")
    if not isinstance(base, str) or not base:
        raise SweepError(f"sweep {path} needs base = a scenario name or file")
    base_path, base_raw = scenario_raw(base, path.parent, "base scenario")  # a name, or a file from the sweep's
    if base_path is not None:
        base = str(base_path.absolute())  # a path by the naming rule wherever it is read again (it holds a '/')
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"seed must be a non-negative integer, got {seed!r}")
    fixed = raw.get("set", {})
    if not isinstance(fixed, dict):
        raise SweepError(f"set must be a table of dotted settings, got {fixed!r}")
    fixed = _flatten(fixed)
    if ("grid" in raw) == ("montecarlo" in raw):
        raise SweepError(f"sweep {path} needs exactly one of [grid] or [montecarlo]")
    if "grid" in raw:
        design, samples = "grid", grid_samples(table_in(raw, "grid"))
    else:
        design, samples = "montecarlo", montecarlo_samples(table_in(raw, "montecarlo"), seed)
    both = sorted(set(fixed) & set(samples[0]))
    if both:
        raise SweepError(f"sweep {path}: {both[0]} is in [set] and in [{design}]; give it in one of them")
    for key in [*fixed, *samples[0]]:
        check_setting(key, base_raw)
    from sprayer_cosim.cosim.config.identity import scenario_content

    runs = []
    for i, sample in enumerate(samples):  # every run must be a valid scenario: a bad value is refused before any run
        try:
            runs.append(load_scenario(base, {**fixed, **sample}))
        except ScenarioError as exc:
            values = ", ".join(f"{k} = {v!r}" for k, v in sample.items())
            raise SweepError(f"run {i} ({values}): {exc}") from None
    try:  # the base with [set], where that is a scenario on its own; else (a noise whose std the design draws) run 0
        resolved = load_scenario(base, fixed)
    except ScenarioError:
        resolved = runs[0]
    name = raw.get("name", path.stem)
    content = scenario_content(resolved.as_dict())
    return Sweep(str(name), base, seed, fixed, samples, str(raw.get("description", "")), design, content)


def _flatten(table: Mapping, prefix: str = "") -> dict[str, Any]:
    """``{"mpc": {"P": 8}}`` and ``{"mpc.P": 8}`` both become ``{"mpc.P": 8}``."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = _scalar(key, v)
    return out


def run_seed(sweep_seed: int, index: int) -> int:
    """Each run's scenario seed (sensor noise): a function of (sweep seed, index) only."""
    return int(np.random.SeedSequence([sweep_seed, index]).generate_state(1)[0])
