"""The dose that lands: a raster of the sprayed mass per area from a field run's record, and its metrics.

Each recording step releases the mass the tank lost over it (the FMU's m_h,
so the map holds exactly what left the tank); it lands across the swath at
the robot's pose midway through the step, spread by the nozzle's pattern:

- ``uniform``: evenly over the swath;
- ``trapezoid``: flat over the swath less ``edge`` on each side, falling
  linearly to 0 at the swath plus ``edge`` (a neighbouring pass at one swath
  fills the ramps exactly);
- ``gaussian``: a normal of standard deviation swath / 2, cut at 3 of them
  (passes one swath apart sum to within 1.4 % of even).

The cell is 5 cm (``CELL``) or finer; the pattern is sampled at a quarter of
a cell across and each step at a quarter of a cell along, and each deposit
is shared by the four cells round it (cloud in cell). The target area
is each row's band of one swath about its centreline over its length (for a
waypoint path, the band along the whole path). Standard library, numpy and
``models`` only (``analysis`` never imports ``cosim``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sprayer_cosim.models.field import FieldPlan, plan_for

CELL = 0.05  # [m]
#: ISO 16122-2's bound on a boom sprayer's distribution, and the under- and over-dose thresholds (of the target)
CV_BOUND = 0.10
UNDER, OVER = 0.8, 1.2


@dataclasses.dataclass(frozen=True)
class DoseMap:
    """Dose [L/ha] on a grid, ``dose[i, j]`` at (x0 + (j + 1/2) cell, y0 + (i + 1/2) cell); ``target``: the rows."""

    dose: np.ndarray
    target: np.ndarray
    x0: float
    y0: float
    cell: float
    mass_kg: float  # what the map holds (equal to what left the tank, less any that fell off the grid)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        ny, nx = self.dose.shape
        return (self.x0, self.x0 + nx * self.cell, self.y0, self.y0 + ny * self.cell)

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        ny, nx = self.dose.shape
        return np.meshgrid(self.x0 + (np.arange(nx) + 0.5) * self.cell, self.y0 + (np.arange(ny) + 0.5) * self.cell)


def plan_of(scenario: dict) -> FieldPlan:
    """A field run's plan, rebuilt from run.json's scenario (its [field], [spray], [path] and [mpc])."""
    omega = scenario["path"]["margin"] * scenario["mpc"]["omega_max"]
    return plan_for(scenario["field"], omega, scenario["spray"]["swath"])


def pattern(kind: str, swath: float, edge: float, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Offsets across the heading [m] and their weights (summing to 1) of one deposit."""
    half = {"uniform": swath / 2, "trapezoid": swath / 2 * (1 + edge), "gaussian": 1.5 * swath}[kind]
    n = max(int(math.ceil(2 * half / step)), 1)
    o = -half + (np.arange(n) + 0.5) * (2 * half / n)
    if kind == "uniform":
        w = np.ones(n)
    elif kind == "trapezoid":
        flat, ramp = swath / 2 * (1 - edge), swath * edge
        w = np.clip((half - np.abs(o)) / ramp, 0.0, 1.0) if ramp > 0 else (np.abs(o) <= flat).astype(float)
    else:
        w = np.exp(-0.5 * (o / (swath / 2)) ** 2)
    return o, w / w.sum()


def target_mask(plan: FieldPlan, swath: float, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """The cells whose centres lie in a row's band (a swath about its centreline, over its length)."""
    mask = np.zeros(X.shape, bool)
    if plan.rows:
        for seg in plan.rows:
            along, across = seg.frame(X, Y)
            mask |= (along >= 0) & (along <= seg.length) & (np.abs(across) <= swath / 2)
        return mask
    from scipy.spatial import cKDTree  # a waypoint path: the band along its centreline

    step = 0.005  # the centreline sampled at 5 mm: a cell's distance to it within 0.1 mm at a 5 cm band's edge
    t = np.linspace(0.0, plan.path.duration, max(int(plan.path.length / step), 2))
    px, py = plan.path.position(t)
    tree = cKDTree(np.column_stack([px, py]))
    d, _ = tree.query(np.column_stack([X.ravel(), Y.ravel()]), distance_upper_bound=swath / 2 + step)
    return (d <= swath / 2).reshape(X.shape)


def dose_map(df, plan: FieldPlan, spray: dict, rho: float, cell: float = CELL) -> DoseMap:
    """The dose [L/ha] the run put down, on a grid over the field and its headland."""
    x, y, a = (np.asarray(df[c], float) for c in ("x", "y", "alpha"))
    dm = np.maximum(-np.diff(np.asarray(df["m_h"], float)), 0.0)  # the mass each step released [kg]
    xm, ym = 0.5 * (x[1:] + x[:-1]), 0.5 * (y[1:] + y[:-1])
    am = a[:-1] + 0.5 * np.angle(np.exp(1j * (a[1:] - a[:-1])))
    keep = dm > 0
    xm, ym, am, dm = xm[keep], ym[keep], am[keep], dm[keep]
    step = cell / 4
    o, w = pattern(spray["pattern"], spray["swath"], spray["edge"], step)
    # the field's box and its headland (the whole path, and the footprint)
    t = np.linspace(0.0, plan.path.duration, 2000)
    px, py = plan.path.position(t)
    pad = float(np.max(np.abs(o))) + cell
    lo_x, hi_x = min(px.min(), x.min()) - pad, max(px.max(), x.max()) + pad
    lo_y, hi_y = min(py.min(), y.min()) - pad, max(py.max(), y.max()) + pad
    x0, y0 = math.floor(lo_x / cell) * cell, math.floor(lo_y / cell) * cell
    nx, ny = int(math.ceil((hi_x - x0) / cell)), int(math.ceil((hi_y - y0) / cell))
    # along the travel: each step split so that no deposit is more than a quarter cell from the next
    dist = np.hypot(np.diff(x), np.diff(y))[keep]
    n_along = np.maximum(np.ceil(dist / step).astype(int), 1)
    if n_along.max() > 1:
        rep = np.repeat(np.arange(len(dm)), n_along)
        frac = (np.concatenate([np.arange(n) for n in n_along]) + 0.5) / n_along[rep] - 0.5
        sx, sy = np.diff(x)[keep][rep], np.diff(y)[keep][rep]
        xm, ym, am, dm = xm[rep] + frac * sx, ym[rep] + frac * sy, am[rep], (dm / n_along)[rep]
    nxv, nyv = -np.sin(am), np.cos(am)  # across the heading, to the left
    X = xm[:, None] + o[None, :] * nxv[:, None]
    Y = ym[:, None] + o[None, :] * nyv[:, None]
    M = dm[:, None] * w[None, :]
    # cloud in cell: each deposit shared by the four cells round it, by its distance to their centres (a point
    # deposit's cell would alias: 12 or 13 steps to a cell at 4 mm a step give a 4 % ripple)
    fy, fx = (Y - y0) / cell - 0.5, (X - x0) / cell - 0.5
    i0, j0 = np.floor(fy).astype(np.int64), np.floor(fx).astype(np.int64)
    ty, tx = fy - i0, fx - j0
    mass = np.zeros(nx * ny)
    for di, wy in ((0, 1 - ty), (1, ty)):
        for dj, wx in ((0, 1 - tx), (1, tx)):
            i, j = i0 + di, j0 + dj
            inside = (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
            mass += np.bincount((i * nx + j)[inside], weights=(M * wy * wx)[inside], minlength=nx * ny)
    mass = mass.reshape(ny, nx)
    dose = mass / (cell * cell) / rho * 1000.0 * 10000.0  # kg/m^2 -> L/ha
    m = DoseMap(dose, np.zeros((ny, nx), bool), x0, y0, cell, float(mass.sum()))
    CX, CY = m.centres()
    return dataclasses.replace(m, target=target_mask(plan, spray["swath"], CX, CY))


def field_metrics(df, plan: FieldPlan, spray: dict, rho: float, dmap: DoseMap | None = None) -> dict:
    """A field run's metrics: the dose against its target, its evenness, what went astray, rows and time."""
    dmap = dmap or dose_map(df, plan, spray, rho)
    rate = float(spray["rate"])
    on = dmap.dose[dmap.target]
    cell_area = dmap.cell**2
    released = float(np.sum(np.maximum(-np.diff(np.asarray(df["m_h"], float)), 0.0)))
    on_target_kg = float(np.sum(on)) * cell_area * rho / 1000.0 / 10000.0
    rows = _rows(df, plan, dmap, rate)
    progress = np.asarray(df["path_s"], float) * plan.path.speed if "path_s" in df else None
    last_end = plan.row_spans[-1][1]
    done = np.flatnonzero(progress >= last_end) if progress is not None else np.array([], int)
    mean = float(np.mean(on)) if on.size else float("nan")
    out = {
        "target_l_ha": rate,
        "dose_mean_l_ha": mean,
        "dose_mean_ratio": mean / rate,
        "dose_cv": float(np.std(on) / mean) if on.size and mean > 0 else float("nan"),
        "cv_bound": CV_BOUND,
        "under_dosed_m2": float(np.sum(on < UNDER * rate)) * cell_area,
        "over_dosed_m2": float(np.sum(on > OVER * rate)) * cell_area,
        "target_m2": float(on.size) * cell_area,
        "released_kg": released,
        "off_target_kg": max(released - on_target_kg, 0.0),
        "rows": len(plan.row_spans),
        "rows_completed": int(sum(r["completed"] for r in rows)),
        "lateral_rms_m": float(np.sqrt(np.mean([r["lateral_rms_m"] ** 2 for r in rows]))) if rows else float("nan"),
        "lateral_max_m": float(max(r["lateral_max_m"] for r in rows)) if rows else float("nan"),
        "mission_time_s": float(np.asarray(df["time"])[done[0]]) if done.size else None,
        "tank_left_kg": float(np.asarray(df["m_h"])[-1]),
        "tank_dry": bool(np.asarray(df["m_h"])[-1] <= 0.0),
        "unsprayed_m2": float(np.sum(on < 0.5 * rate)) * cell_area,
        "clipped_steps": int(np.sum(df["spray_clipped"])) if "spray_clipped" in df else 0,
        "clipped_times_s": _spans(df, "spray_clipped"),
        "turn": plan.turn,
        "turn_radius_m": plan.radius,
        "turn_reason": plan.reason,
        "cell_m": dmap.cell,
    }
    out["per_row"] = rows
    return out


def _spans(df, column: str, most: int = 5) -> list[list[float]]:
    """The first ``most`` stretches of time [s] where a boolean column holds (where the dose deviated)."""
    if column not in df:
        return []
    on = np.asarray(df[column], bool)
    t = np.asarray(df["time"], float)
    edges = np.flatnonzero(np.diff(np.concatenate([[False], on, [False]]).astype(int)))
    return [[float(t[a]), float(t[b - 1])] for a, b in zip(edges[::2], edges[1::2], strict=True)][:most]


def _rows(df, plan: FieldPlan, dmap: DoseMap, rate: float) -> list[dict]:
    """Per row (or per waypoint path): the lateral error of the robot on it, its dose, and whether it was done."""
    x, y = np.asarray(df["x"], float), np.asarray(df["y"], float)
    X, Y = dmap.centres()
    out = []
    if not plan.rows:  # a waypoint path: one "row", its lateral error from the governor's record, its centreline's dose
        lat = np.asarray(df["e_lat"], float) if "e_lat" in df else np.zeros(1)
        centre = dmap.target & target_mask(plan, 2 * dmap.cell, X, Y)
        return [_row_entry(1, lat, dmap.dose[centre], rate)]
    for seg in plan.rows:
        along, across = seg.frame(x, y)
        here = (along >= 0) & (along <= seg.length) & (np.abs(across) < 0.5 * plan.spacing)
        A, C = seg.frame(X, Y)
        band = dmap.target & (A >= 0) & (A <= seg.length) & (np.abs(C) <= dmap.cell)  # the row's centreline
        entry = _row_entry(seg.row, across[here], dmap.dose[band], rate)
        covered = np.asarray(along[here]) if here.any() else np.zeros(0)
        entry["completed"] = bool(entry["completed"] and covered.size and covered.max() >= seg.length - 0.05)
        out.append(entry)
    return out


def _row_entry(row: int, lateral: np.ndarray, centre: np.ndarray, rate: float) -> dict:
    lateral = np.asarray(lateral, float)
    mean = float(np.mean(centre)) if centre.size else 0.0
    return {
        "row": row,
        "lateral_rms_m": float(np.sqrt(np.mean(lateral**2))) if lateral.size else float("nan"),
        "lateral_max_m": float(np.max(np.abs(lateral))) if lateral.size else float("nan"),
        "dose_mean_l_ha": mean,
        "dose_cv": float(np.std(centre) / mean) if mean > 0 else float("nan"),
        "completed": bool(centre.size and np.mean(centre >= UNDER * rate) >= 0.95),
    }
