"""A field to spray: its rows, the headland turns between them, and the path through them (docs/field.md).

The rows are straight, parallel and equally spaced; the robot drives them as
a serpentine, row 1 first, turning in the headland at each row's end. Each
turn is a shape the robot can drive at the working speed without leaving its
bounds:

- where the spacing w is at least twice the turning radius R, a **U-turn**:
  a quarter arc of radius R, a straight of w - 2R across the headland and a
  quarter arc (a semicircle when w = 2R);
- where it is narrower (0.75 m rows against the 0.93 m a 0.5 m/s robot needs
  at 0.9 of its 1.2 rad/s), a **bulb turn** (an "omega" turn, as
  farm-guidance systems call it): the robot swings out away from the next
  row, loops round on a circle of radius R and swings in, three arcs of
  radius R tangent to each other. It keeps the working speed and needs
  sqrt(4 R^2 - (w/2 + R)^2) + R of headland, more than a U-turn's R.

Skipping rows (driving row 1, 3, 5, then back along 2, 4, 6) would also fit
wide turns into narrow rows, but doubles the headland driving of a small
field; the bulb turn was chosen because it keeps the rows in their order.

A path is a chain of straight and circular segments, tangent where they
join, parametrised by time at the working speed: the :class:`SegmentPath`
has the :class:`~models.trajectories.Trajectory` protocol, so the path
governor (``cosim/control/governor.py``) follows it as any other path. A waypoint
path (:func:`waypoint_path`) is the same chain: the polyline's corners
rounded by arcs of the turning radius.

Standard library and numpy only (``models`` imports none of our packages).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np


class FieldError(ValueError):
    """A field or a waypoint path that cannot be driven: the message names what does not fit."""


@dataclasses.dataclass(frozen=True)
class Segment:
    """A straight (``radius`` = 0) or an arc, from ``start`` at ``heading``, of ``length`` [m].

    An arc turns left when ``turn`` = +1, right when -1, at ``radius``.
    ``kind`` says what the segment is: "lead-in", "row", "turn", "run-out" or "leg".
    """

    start: tuple[float, float]
    heading: float
    length: float
    radius: float = 0.0
    turn: int = 0
    kind: str = "row"
    row: int = 0  # the row's number (1-based) for a row segment, 0 otherwise

    def end(self) -> tuple[tuple[float, float], float]:
        x, y, a = pose_along(self, self.length)
        return (float(x), float(y)), float(a)

    def frame(self, x, y):
        """(along, across) of points (floats or arrays) in a straight segment's frame: from its start, along its
        heading, and to its left."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        dx, dy = x - self.start[0], y - self.start[1]
        return dx * c + dy * s, -dx * s + dy * c


def pose_along(seg: Segment, dist):
    """(x, y, heading) at arc length ``dist`` into ``seg`` (arrays)."""
    x0, y0 = seg.start
    dist = np.asarray(dist, float)
    if seg.radius == 0.0:
        return x0 + dist * math.cos(seg.heading), y0 + dist * math.sin(seg.heading), np.full_like(dist, seg.heading)
    k = seg.turn / seg.radius
    a = seg.heading + k * dist
    return x0 + (np.sin(a) - math.sin(seg.heading)) / k, y0 - (np.cos(a) - math.cos(seg.heading)) / k, a


class SegmentPath:
    """A chain of segments driven at ``speed`` [m/s]: position, velocity and acceleration as functions of time.

    Before 0 and beyond its end the path continues straight along its first
    and last heading (the governor looks a horizon ahead).
    """

    def __init__(self, segments: Sequence[Segment], speed: float, name: str = "path"):
        if not segments:
            raise FieldError("a path needs at least one segment")
        self.segments = tuple(segments)
        self.speed = float(speed)
        self.name = name
        self.ends = np.cumsum([s.length for s in self.segments])
        self.starts = self.ends - np.array([s.length for s in self.segments])
        self.length = float(self.ends[-1])

    @property
    def duration(self) -> float:
        """The time the whole path takes at the working speed [s]."""
        return self.length / self.speed

    def _locate(self, t):
        dist = np.asarray(t, float) * self.speed
        k = np.clip(np.searchsorted(self.ends, dist, side="right"), 0, len(self.segments) - 1)
        return dist, k

    def _evaluate(self, t):
        dist, k = self._locate(t)
        shape = dist.shape
        dist, k = dist.ravel(), k.ravel()
        x, y, a, curv = (np.empty_like(dist) for _ in range(4))
        for j in np.unique(k):
            m = k == j
            seg = self.segments[j]
            local = dist[m] - self.starts[j]
            if (j == 0 and seg.radius) or (j == len(self.segments) - 1 and seg.radius):
                local = np.clip(local, 0.0, seg.length)  # an arc at an end is left straight (below)
            px, py, pa = pose_along(seg, local)
            x[m], y[m], a[m] = px, py, pa
            curv[m] = seg.turn / seg.radius if seg.radius else 0.0
            over = dist[m] - self.starts[j] - local  # beyond an end arc: straight on
            if seg.radius and np.any(over != 0):
                x[m] += over * np.cos(pa)
                y[m] += over * np.sin(pa)
                curv[m] = np.where(over != 0, 0.0, curv[m])
        return x.reshape(shape), y.reshape(shape), a.reshape(shape), curv.reshape(shape)

    def position(self, t):
        x, y, _, _ = self._evaluate(t)
        return x, y

    def velocity(self, t):
        _, _, a, _ = self._evaluate(t)
        return self.speed * np.cos(a), self.speed * np.sin(a)

    def acceleration(self, t):
        _, _, a, curv = self._evaluate(t)
        c = self.speed**2 * curv
        return -c * np.sin(a), c * np.cos(a)

    def segment_at(self, t) -> np.ndarray:
        """The index of the segment each time's point lies on (the first or last beyond the ends)."""
        return self._locate(t)[1]


@dataclasses.dataclass(frozen=True)
class Field:
    """``[field]``: straight rows, and how the robot drives them.

    Attributes
    ----------
    rows, length, spacing : the rows' count, length [m] and centre-to-centre spacing [m].
    heading : the direction of the first row's travel [rad].
    origin : where the first row starts [m] (its centreline).
    side : "left" or "right": where the next rows lie, seen along the first row's travel.
    headland : the room beyond each row's end for the turn [m].
    turn_radius : the turns' radius [m]; 0: the least the working speed allows (speed / omega).
    lead_in, run_out : straight driving before the first row and after the last [m].
    """

    rows: int = 6
    length: float = 20.0
    spacing: float = 0.75
    heading: float = 0.0
    origin: tuple[float, float] = (0.0, 0.0)
    side: str = "left"
    headland: float = 3.0
    turn_radius: float = 0.0
    lead_in: float = 1.0
    run_out: float = 1.0


@dataclasses.dataclass(frozen=True)
class FieldPlan:
    """A field's path, the turn chosen and why, and each row's place on the path."""

    path: SegmentPath
    turn: str  # "u-turn" or "bulb"
    radius: float
    reason: str
    row_spans: tuple[tuple[float, float], ...]  # each row's [start, end] in path length [m]
    headland_needed: float
    spacing: float = 0.0  # the rows' spacing [m]; 0 for a waypoint path

    @property
    def rows(self) -> list[Segment]:
        """The row segments, in driving order (none for a waypoint path)."""
        return [s for s in self.path.segments if s.kind == "row"]


def turn_radius(field: Field, speed: float, omega_max: float) -> float:
    """The turns' radius: the field's, or the least at which ``speed`` turns at ``omega_max`` [m]."""
    return field.turn_radius if field.turn_radius > 0 else speed / omega_max


def plan_field(field: Field, speed: float, omega_max: float, swath: float) -> FieldPlan:
    """The serpentine path through ``field`` at ``speed`` [m/s], turning at most at ``omega_max`` [rad/s].

    Refuses (:class:`FieldError`, one line) a field that cannot be driven:
    a turn that does not fit in the headland, or a swath wider than the
    spacing (neighbouring passes would spray each other's rows).
    """
    if field.rows < 1:
        raise FieldError(f"field.rows must be at least 1, got {field.rows}")
    if swath > field.spacing + 1e-12 and field.rows > 1:
        raise FieldError(
            f"the swath ({swath:g} m, spray.swath) is wider than the row spacing ({field.spacing:g} m, "
            "field.spacing): neighbouring passes would overlap; narrow the swath or widen the spacing"
        )
    R = turn_radius(field, speed, omega_max)
    w = field.spacing
    side = 1 if field.side == "left" else -1
    if w >= 2 * R:
        kind, need = "u-turn", R
        reason = f"the spacing {w:g} m is at least twice the turning radius {R:.3g} m: a U-turn fits"
    else:
        kind = "bulb"
        need = math.sqrt(4 * R * R - (w / 2 + R) ** 2) + R
        reason = (
            f"the spacing {w:g} m is below twice the turning radius {R:.3g} m at {speed:g} m/s: a bulb turn, "
            f"which swings out and loops round at that radius, keeps the working speed"
        )
    if field.rows > 1 and need > field.headland + 1e-9:
        raise FieldError(
            f"the {kind} at radius {R:.3g} m needs {need:.3g} m of headland beyond each row's end; the field has "
            f"{field.headland:g} m (field.headland): widen it, or lower the working speed or field.turn_radius"
        )
    segs: list[Segment] = []
    a0 = field.heading
    x0 = field.origin[0] - field.lead_in * math.cos(a0)
    y0 = field.origin[1] - field.lead_in * math.sin(a0)
    if field.lead_in > 0:
        segs.append(Segment((x0, y0), a0, field.lead_in, kind="lead-in"))
    spans = []
    pos, heading = (field.origin[0], field.origin[1]), a0
    for r in range(field.rows):
        start = sum(s.length for s in segs)
        segs.append(Segment(pos, heading, field.length, kind="row", row=r + 1))
        spans.append((start, start + field.length))
        pos, heading = segs[-1].end()
        if r < field.rows - 1:
            turn_dir = side if r % 2 == 0 else -side  # toward the next row
            for seg in _turn(pos, heading, w, R, turn_dir, kind):
                segs.append(seg)
            pos, heading = segs[-1].end()
    if field.run_out > 0:
        segs.append(Segment(pos, heading, field.run_out, kind="run-out"))
    path = SegmentPath(segs, speed, name="field")
    return FieldPlan(path, kind, R, reason, tuple(spans), need, w)


def _turn(pos, heading, w: float, R: float, d: int, kind: str) -> list[Segment]:
    """The headland turn from a row's end at ``pos``, ``heading`` to the next row, ``w`` to the side ``d``."""
    out: list[Segment] = []

    def add(length, radius=0.0, turn=0):
        nonlocal pos, heading
        seg = Segment(pos, heading, length, radius, turn, kind="turn")
        out.append(seg)
        pos, heading = seg.end()

    if kind == "u-turn":
        add(R * math.pi / 2, R, d)
        if w - 2 * R > 1e-12:
            add(w - 2 * R)
        add(R * math.pi / 2, R, d)
        return out
    gamma = math.atan2(w / 2 + R, math.sqrt(max(4 * R * R - (w / 2 + R) ** 2, 0.0)))
    add(R * (math.pi / 2 - gamma), R, -d)  # swing out, away from the next row
    add(R * (2 * math.pi - 2 * gamma), R, d)  # loop round
    add(R * (math.pi / 2 - gamma), R, -d)  # swing in
    return out


def waypoint_path(points: Sequence[Sequence[float]], speed: float, radius: float) -> SegmentPath:
    """The polyline through ``points`` with each corner rounded by an arc of ``radius`` [m], at ``speed``.

    Every leg is sprayed (a waypoint path has no headland). Refuses a corner
    whose arc does not fit in its legs (each leg gives at most half of itself
    to each of its corners).
    """
    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 2:
        raise FieldError("a waypoint path needs at least 2 points, each [x, y]")
    legs = np.diff(p, axis=0)
    lengths = np.hypot(legs[:, 0], legs[:, 1])
    if np.any(lengths <= 1e-9):
        k = int(np.argmin(lengths))
        raise FieldError(f"waypoints {k + 1} and {k + 2} coincide: every leg needs a length")
    headings = np.arctan2(legs[:, 1], legs[:, 0])
    cut = np.zeros(len(p))  # how much of each leg a corner's arc takes, at its start and end
    turns = []
    for k in range(1, len(p) - 1):
        dtheta = (headings[k] - headings[k - 1] + math.pi) % (2 * math.pi) - math.pi
        t = radius * math.tan(abs(dtheta) / 2)
        room = min(lengths[k - 1], lengths[k]) / 2
        if t > room + 1e-9:
            raise FieldError(
                f"the corner at waypoint {k + 1} ({math.degrees(abs(dtheta)):.0f} deg) needs {t:.3g} m of each leg to "
                f"turn at radius {radius:.3g} m; its legs give {room:.3g} m: move the waypoints apart or turn tighter"
            )
        cut[k] = t
        turns.append(dtheta)
    segs: list[Segment] = []
    pos = (float(p[0, 0]), float(p[0, 1]))
    for k in range(len(legs)):
        straight = lengths[k] - cut[k] - cut[k + 1]
        seg = Segment(pos, float(headings[k]), float(straight), kind="leg", row=k + 1)
        segs.append(seg)
        pos, heading = seg.end()
        if k < len(turns):
            dtheta = turns[k]
            if abs(dtheta) > 1e-12:
                arc = Segment(
                    pos, heading, radius * abs(dtheta), radius, 1 if dtheta > 0 else -1, kind="leg", row=k + 1
                )
                segs.append(arc)
                pos, _ = arc.end()
    return SegmentPath(segs, speed, name="waypoints")


def plan_for(field: Mapping, omega_max: float, swath: float) -> FieldPlan:
    """The plan of a ``[field]`` table (its keys as ``FieldConfig`` names them): rows, or waypoints."""
    f = field
    if f["rows"]:
        spec = Field(
            f["rows"], f["length"], f["spacing"], f["heading"], tuple(f["origin"]), f["side"], f["headland"],
            f["turn_radius"], f["lead_in"], f["run_out"],
        )  # fmt: skip
        return plan_field(spec, f["speed"], omega_max, swath)
    radius = f["turn_radius"] or f["speed"] / omega_max
    return waypoint_plan(waypoint_path(f["waypoints"], f["speed"], radius), radius)


def waypoint_plan(path: SegmentPath, radius: float) -> FieldPlan:
    """A waypoint path as a plan: one sprayed span, its whole length; corners rounded at ``radius``."""
    reason = f"a waypoint path: its corners rounded at radius {radius:.3g} m, every leg sprayed"
    return FieldPlan(path, "corners", radius, reason, ((0.0, path.length),), 0.0)


__all__ = [
    "pose_along",
    "Field",
    "FieldError",
    "FieldPlan",
    "Segment",
    "SegmentPath",
    "plan_field",
    "plan_for",
    "waypoint_path",
    "waypoint_plan",
]
