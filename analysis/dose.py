"""The dose that lands, and its metrics: exact at points along each pass, and a raster map to draw.

Each recording step releases the mass the tank lost over it (the FMU's m_h,
so what is counted is what left the tank), spread across the swath by the
nozzle's pattern:

- ``uniform``: evenly over the swath;
- ``trapezoid``: flat over the swath less ``edge`` on each side, falling
  linearly to 0 at the swath plus ``edge`` (a neighbouring pass at one swath
  fills the ramps exactly);
- ``gaussian``: a normal of standard deviation swath / 2, cut at 3 of them
  (passes one swath apart sum to within 1.4 % of even).

The metrics (:func:`field_metrics`) take the dose at the points of
:func:`target_lattice`, laid in each pass's own frame over what a pass can
spray (each row's band of one swath over its length, no end caps; for a
waypoint path, the band along the whole path), from :func:`dose_at`: each
step's mass over the ground it swept, between the boom's lines at its two
poses. They depend on no grid: a rotated, moved or regridded field gives the
same figures.

The map (:func:`dose_map`, the report's figure) is a raster: the cell is
5 cm (``CELL``) or finer; the pattern is sampled at a quarter of a cell
across and each step at a quarter of a cell along, and each deposit is
shared by the four cells round it (cloud in cell). Standard library, numpy,
scipy and ``models`` only (``analysis`` never imports ``cosim``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sprayer_cosim.models.field import FieldPlan, plan_for, pose_along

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


#: the target's sample spacing [m]: the points stand at the centres of a lattice laid in each pass's own frame
LATTICE = 0.05


@dataclasses.dataclass(frozen=True)
class Target:
    """Points over the target (what the passes can spray: each row's band of one swath over its length, no end
    caps; for a waypoint path, the band along its whole centreline), each standing for ``area`` [m^2] of it.

    The lattice is laid in each pass's own frame (along it from its start, across it from its centreline), so
    a rotated, moved or regridded field has the same points in its own frame: the figures taken over them do not
    depend on any grid, and no point lies on a band's edge (they sit half a spacing in)."""

    x: np.ndarray
    y: np.ndarray
    area: np.ndarray
    segment: np.ndarray  # the pass's index in the plan's rows (or the waypoint path's segments)
    across: np.ndarray  # the offset from the pass's centreline [m], to its left


def target_lattice(plan: FieldPlan, swath: float, spacing: float = LATTICE) -> Target:
    """The target's points (:class:`Target`): on an arc, each weighted by the arc's radius at its offset."""
    parts = []
    for k, seg in enumerate(plan.rows or plan.path.segments):
        n_a, n_c = max(math.ceil(seg.length / spacing), 1), max(math.ceil(swath / spacing), 1)
        along = (np.arange(n_a) + 0.5) * (seg.length / n_a)
        across = (np.arange(n_c) + 0.5) * (swath / n_c) - swath / 2
        A, C = (g.ravel() for g in np.meshgrid(along, across))
        x, y, heading = pose_along(seg, A)
        area = np.full(A.shape, seg.length / n_a * swath / n_c)
        if seg.radius > 0:  # an arc's band: the inner side shorter, the outer longer
            area = area * (1.0 - seg.turn * C / seg.radius)
        keep = area > 0  # a band wider than the arc's radius has no inner side there
        parts.append((x - C * np.sin(heading), y + C * np.cos(heading), area, np.full(A.shape, k), C, keep))
    x, y, area, segment, across = (np.concatenate([p[i][p[5]] for p in parts]) for i in range(5))
    return Target(x, y, area, segment, across)


def reach(spray: dict) -> float:
    """How far across the heading the pattern reaches [m]."""
    swath, edge = float(spray["swath"]), float(spray["edge"])
    return {"uniform": swath / 2, "trapezoid": swath / 2 * (1 + edge), "gaussian": 1.5 * swath}[spray["pattern"]]


def density(kind: str, swath: float, edge: float, c: np.ndarray) -> np.ndarray:
    """The pattern's density across the heading [1/m] at offsets ``c``; each integrates to 1 (as ``pattern``)."""
    c = np.abs(np.asarray(c, float))
    ramp = swath * edge
    if kind == "uniform" or (kind == "trapezoid" and ramp <= 0):
        return np.where(c < swath / 2, 1.0 / swath, 0.0)
    if kind == "trapezoid":
        return np.clip((swath / 2 * (1 + edge) - c) / ramp, 0.0, 1.0) / swath
    sigma = swath / 2  # gaussian, cut at 3 sigma and scaled to 1 over the cut
    scale = sigma * math.sqrt(2 * math.pi) * math.erf(3 / math.sqrt(2))
    return np.where(c < 3 * sigma, np.exp(-0.5 * (c / sigma) ** 2) / scale, 0.0)


def dose_at(target: Target, df, spray: dict, rho: float) -> np.ndarray:
    """The dose [L/ha] at the target's points: each recording step's released mass spread over the area the
    swath swept in it, evaluated exactly at each point.

    A step's area lies between the boom's line at its start pose and at its end pose (each across its heading),
    so the steps tile the ground a path sweeps with neither gap nor overlap. Within it the mass is spread across
    by the pattern's density, and along as the step's arc of constant curvature kappa (its heading's change over
    its length) sweeps it: at offset c the ground passes at (1 - kappa c) of the centre's speed, so a turn's inner
    side gets more. A step at rest (under 0.1 mm) spreads over 0.1 mm ahead of it.
    """
    from scipy.spatial import cKDTree

    x, y, a = (np.asarray(df[c], float) for c in ("x", "y", "alpha"))
    released = np.maximum(-np.diff(np.asarray(df["m_h"], float)), 0.0)
    keep = np.flatnonzero(released > 0)
    mass = np.zeros(target.x.size)
    if not keep.size:
        return mass
    turn = np.angle(np.exp(1j * (a[1:] - a[:-1])))[keep]  # the heading's change over the step
    am = a[keep] + 0.5 * turn
    tx, ty = np.cos(am), np.sin(am)
    x0, y0, x1, y1, dm = x[keep], y[keep], x[keep + 1], y[keep + 1], released[keep]
    step = (x1 - x0) * tx + (y1 - y0) * ty  # along the heading (negative: backwards)
    still = np.abs(step) < 1e-4
    length = np.where(still, 1e-4, np.abs(step))
    kappa = np.where(still, 0.0, turn / np.where(still, 1.0, step))
    # the boom's lines at the step's ends: at rest, 0.1 mm apart along its heading
    sx, sy = np.cos(np.where(still, am, a[keep])), np.sin(np.where(still, am, a[keep]))
    ex, ey = np.cos(np.where(still, am, a[keep + 1])), np.sin(np.where(still, am, a[keep + 1]))
    sign = np.where(step < 0, -1.0, 1.0)  # backwards: the start line is ahead of the end line
    bx0, by0 = np.where(still, x0 - 0.5e-4 * tx, x0), np.where(still, y0 - 0.5e-4 * ty, y0)
    bx1, by1 = np.where(still, x0 + 0.5e-4 * tx, x1), np.where(still, y0 + 0.5e-4 * ty, y1)
    kind, swath, edge, half = spray["pattern"], float(spray["swath"]), float(spray["edge"]), reach(spray)
    cx, cy = 0.5 * (bx0 + bx1), 0.5 * (by0 + by1)  # each area's centre, and a circle that holds it
    radius = np.hypot(length / 2, half) + half * np.abs(turn) + 1e-9
    # one query per group of consecutive steps, its circle holding every step's; each candidate point is then
    # boxed in the group's frame and tested against each step of the group (the query is what costs)
    ox, oy = target.x.mean(), target.y.mean()  # near the origin: UTM-size coordinates lose no precision here
    tree = cKDTree(np.column_stack([target.x - ox, target.y - oy]))
    group = 16
    starts = np.arange(0, keep.size, group)
    sizes = np.diff(np.append(starts, keep.size))
    owner = np.repeat(np.arange(starts.size), sizes)
    gx, gy = np.add.reduceat(cx, starts) / sizes, np.add.reduceat(cy, starts) / sizes
    gr = np.maximum.reduceat(np.hypot(cx - gx[owner], cy - gy[owner]) + radius, starts)
    near = tree.query_ball_point(np.column_stack([gx - ox, gy - oy]), gr)
    counts = np.fromiter((len(n) for n in near), int, len(near))
    if not counts.sum():
        return mass
    cand = np.concatenate([np.asarray(n, int) for n in near if n])
    cg = np.repeat(np.arange(len(near)), counts)
    # the box of the group's areas (their corners: the boom's ends at both lines) in its first step's frame
    fx, fy = tx[starts], ty[starts]
    corner_a, corner_c = [], []
    for px, py, ux, uy in ((bx0, by0, sx, sy), (bx1, by1, ex, ey)):
        for side in (-half, half):
            wx, wy = px - side * uy - gx[owner], py + side * ux - gy[owner]
            corner_a.append(wx * fx[owner] + wy * fy[owner])
            corner_c.append(-wx * fy[owner] + wy * fx[owner])
    box = [
        f(g(c, axis=0), starts)
        for c in (corner_a, corner_c)
        for f, g in ((np.minimum.reduceat, np.min), (np.maximum.reduceat, np.max))
    ]
    dx, dy = target.x[cand] - gx[cg], target.y[cand] - gy[cg]
    ga, gc = dx * fx[cg] + dy * fy[cg], -dx * fy[cg] + dy * fx[cg]
    slack = 1e-9 + 1e-12 * np.abs(ga)
    inbox = (
        (ga >= box[0][cg] - slack)
        & (ga <= box[1][cg] + slack)
        & (gc >= box[2][cg] - slack)
        & (gc <= box[3][cg] + slack)
    )
    cand, cg = cand[inbox], cg[inbox]
    for begin in range(0, cand.size, 200_000):  # a bounded share of memory at a time
        pc, pg = cand[begin : begin + 200_000], cg[begin : begin + 200_000]
        reps = sizes[pg]
        pts = np.repeat(pc, reps)
        k = np.repeat(starts[pg], reps) + np.arange(reps.sum()) - np.repeat(np.cumsum(reps) - reps, reps)
        px, py = target.x[pts], target.y[pts]
        ahead = sign[k] * ((px - bx0[k]) * sx[k] + (py - by0[k]) * sy[k]) >= 0  # past the start line
        behind = sign[k] * ((px - bx1[k]) * ex[k] + (py - by1[k]) * ey[k]) < 0  # not yet at the end line
        across = -(px - cx[k]) * ty[k] + (py - cy[k]) * tx[k]
        speed = 1.0 - kappa[k] * across  # the ground's speed at that offset, of the centre's
        inside = ahead & behind & (speed > 1e-6)
        pts, k, across, speed = pts[inside], k[inside], across[inside], speed[inside]
        share = dm[k] / (length[k] * speed) * density(kind, swath, edge, across)  # kg/m^2
        mass += np.bincount(pts, weights=share, minlength=target.x.size)
    return mass / rho * 1000.0 * 10000.0  # kg/m^2 -> L/ha


#: the virtual patternator's bins across the passes [m], and how far from a row's ends its stretch keeps [m]
PATTERNATOR_BIN, PATTERNATOR_END = 0.10, 1.0


def transverse_cv(plan: FieldPlan, target: Target, dose: np.ndarray, reach: float) -> float | None:
    """The dose's transverse coefficient of variation, in the manner of ISO 16122-2's patternator: across the
    parallel passes, in bins of 10 cm over the width where every pass that reaches it is in the field (the first
    row's centreline to the last's, less what a pattern of half-width ``reach`` lacks beyond the outer rows: as
    a boom's outer nozzles are left out), each bin the area-weighted mean over the rows' straight stretch (their
    length less 1 m at each end, or their middle third on rows under 3 m). None without that width."""
    rows = plan.rows
    if len(rows) < 2:
        return None
    along, across = rows[0].frame(target.x, target.y)  # the first row's frame: across is the field's width
    centres = [rows[0].frame(*r.start)[1] for r in rows]
    margin = max(reach - plan.spacing / 2, 0.0)
    # the window's and the bins' edges between the lattice's columns (half a column from any point), so that no
    # point's place is decided by a rounding tie: the bins are whole columns, as near 10 cm as they fit
    columns = np.unique(target.across)  # a band's columns, the same in every row
    pitch = float(columns[-1] - columns[0]) / (columns.size - 1) if columns.size > 1 else LATTICE
    first_edge = min(centres) - columns.size * pitch / 2
    # (1e-6 of a column: coordinates of 1e7 m carry 2e-9 m of rounding, which must not move an edge by a column)
    lo = first_edge + math.ceil((min(centres) + margin - first_edge) / pitch - 1e-6) * pitch
    hi = first_edge + math.floor((max(centres) - margin - first_edge) / pitch + 1e-6) * pitch
    per_bin = max(int(round(PATTERNATOR_BIN / pitch)), 1)
    n = int(round((hi - lo) / pitch)) // per_bin
    if n < 2:
        return None
    hi = lo + n * per_bin * pitch
    length = rows[0].length
    end = PATTERNATOR_END if length >= 3 * PATTERNATOR_END else length / 3
    inside = (along >= end) & (along <= length - end) & (across >= lo) & (across < hi)
    bins = np.minimum(((across[inside] - lo) / (per_bin * pitch)).astype(int), n - 1)
    weight = np.bincount(bins, weights=target.area[inside], minlength=n)
    held = np.bincount(bins, weights=(target.area * dose)[inside], minlength=n)
    means = held[weight > 0] / weight[weight > 0]
    return float(np.std(means) / np.mean(means)) if means.size > 1 and np.mean(means) > 0 else None


def field_metrics(df, plan: FieldPlan, spray: dict, rho: float) -> dict:
    """A field run's metrics: the dose against its target, its evenness, what went astray, rows and time."""
    target = target_lattice(plan, float(spray["swath"]))
    on, w = dose_at(target, df, spray, rho), target.area
    rate = float(spray["rate"])
    released = float(np.sum(np.maximum(-np.diff(np.asarray(df["m_h"], float)), 0.0)))
    on_target_kg = float(np.sum(on * w)) * rho / 1000.0 / 10000.0
    rows = _rows(df, plan, target, on, rate)
    progress = np.asarray(df["path_s"], float) * plan.path.speed if "path_s" in df else None
    last_end = plan.row_spans[-1][1]
    done = np.flatnonzero(progress >= last_end) if progress is not None else np.array([], int)
    area = float(w.sum())
    mean = float(np.sum(w * on) / area) if on.size else float("nan")
    spread = float(np.sqrt(np.sum(w * (on - mean) ** 2) / area)) if on.size else float("nan")
    out = {
        "target_l_ha": rate,
        "dose_mean_l_ha": mean,
        "dose_mean_ratio": mean / rate,
        "dose_cv": spread / mean if on.size and mean > 0 else float("nan"),
        "cv_bound": CV_BOUND,
        "under_dosed_m2": float(np.sum(w[on < UNDER * rate])),
        "over_dosed_m2": float(np.sum(w[on > OVER * rate])),
        "target_m2": area,
        "released_kg": released,
        "off_target_kg": max(released - on_target_kg, 0.0),
        "rows": len(plan.row_spans),
        "rows_completed": int(sum(r["completed"] for r in rows)),
        "lateral_rms_m": float(np.sqrt(np.mean([r["lateral_rms_m"] ** 2 for r in rows]))) if rows else float("nan"),
        "lateral_max_m": float(max(r["lateral_max_m"] for r in rows)) if rows else float("nan"),
        "mission_time_s": float(np.asarray(df["time"])[done[0]]) if done.size else None,
        "tank_left_kg": float(np.asarray(df["m_h"])[-1]),
        "tank_dry": bool(np.asarray(df["m_h"])[-1] <= 0.0),
        "unsprayed_m2": float(np.sum(w[on < 0.5 * rate])),
        "clipped_steps": int(np.sum(df["spray_clipped"])) if "spray_clipped" in df else 0,
        "clipped_times_s": _spans(df, "spray_clipped"),
        "turn": plan.turn,
        "turn_radius_m": plan.radius,
        "turn_reason": plan.reason,
        "lattice_m": LATTICE,
        "transverse_cv": transverse_cv(plan, target, on, reach(spray)),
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


def _rows(df, plan: FieldPlan, target: Target, dose: np.ndarray, rate: float) -> list[dict]:
    """Per row (or per waypoint path): the lateral error of the robot on it, the dose along its centre (the
    lattice's points within 1.5 spacings of its centreline), and whether it was done."""
    x, y = np.asarray(df["x"], float), np.asarray(df["y"], float)
    centre = np.abs(target.across) <= 1.5 * LATTICE
    if not plan.rows:  # a waypoint path: one "row", its lateral error from the governor's record
        lat = np.asarray(df["e_lat"], float) if "e_lat" in df else np.zeros(1)
        return [_row_entry(1, lat, dose[centre], rate)]
    out = []
    for k, seg in enumerate(plan.rows):
        along, across = seg.frame(x, y)
        here = (along >= 0) & (along <= seg.length) & (np.abs(across) < 0.5 * plan.spacing)
        entry = _row_entry(seg.row, across[here], dose[centre & (target.segment == k)], rate)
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
