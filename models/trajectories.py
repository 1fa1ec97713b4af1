"""Reference trajectories with analytic derivatives (paper eqs. 15-17).

Every built-in path is a :class:`Harmonic` trajectory: each coordinate is an
offset, a constant rate and a sum of cosines,

    x(t) = x_c + x_rate t + sum_k A_k cos(w_k t + phi_k)

whose first and second derivatives are exact. The paper's circle
(cos 2t, sin 2t), its figure-eight (cos t, sin 2t), the feasible circle, a
straight line and the arc that a constant (v, omega) set-point traces are all
of this form. Users can build any other one from TOML (``type = "harmonic"``)
or pass any object with the :class:`Trajectory` protocol.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np


class TrajectoryError(ValueError):
    """A reference trajectory is malformed."""


class Trajectory(Protocol):
    def position(self, t) -> tuple[np.ndarray, np.ndarray]: ...
    def velocity(self, t) -> tuple[np.ndarray, np.ndarray]: ...
    def acceleration(self, t) -> tuple[np.ndarray, np.ndarray]: ...


@dataclasses.dataclass(frozen=True)
class Axis:
    """One coordinate: ``offset + rate*t + sum(amp*cos(freq*t + phase))``."""

    offset: float = 0.0
    rate: float = 0.0
    terms: tuple[tuple[float, float, float], ...] = ()

    def value(self, t, order: int = 0) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if order == 0:
            out = self.offset + self.rate * t
        elif order == 1:
            out = np.full_like(t, self.rate)
        else:
            out = np.zeros_like(t)
        for amp, freq, phase in self.terms:
            arg = freq * t + phase
            if order == 0:
                out = out + amp * np.cos(arg)
            elif order == 1:
                out = out - amp * freq * np.sin(arg)
            else:
                out = out - amp * freq**2 * np.cos(arg)
        return out


@dataclasses.dataclass(frozen=True)
class Harmonic:
    """A planar trajectory whose coordinates are :class:`Axis` functions of time."""

    x: Axis
    y: Axis
    name: str = "harmonic"

    def position(self, t):
        return self.x.value(t, 0), self.y.value(t, 0)

    def velocity(self, t):
        return self.x.value(t, 1), self.y.value(t, 1)

    def acceleration(self, t):
        return self.x.value(t, 2), self.y.value(t, 2)


def circle(radius: float = 1.0, rate: float = 2.0, center=(0.0, 0.0), name: str = "circle") -> Harmonic:
    """x = c_x + R cos(rate t), y = c_y + R sin(rate t); speed R*rate."""
    return Harmonic(
        Axis(center[0], 0.0, ((radius, rate, 0.0),)),
        Axis(center[1], 0.0, ((radius, rate, -math.pi / 2),)),
        name,
    )


def paper_circle() -> Harmonic:
    """The paper's circle x = cos 2t, y = sin 2t (needs v = 2 m/s, omega = 2 rad/s)."""
    return circle(1.0, 2.0, name="paper circle")


def feasible_circle() -> Harmonic:
    """x = cos t, y = sin t: 1 m/s and 1 rad/s, inside the 1.2 bounds."""
    return circle(1.0, 1.0, name="feasible circle")


def figure_eight(a: float = 1.0, rate: float = 1.0) -> Harmonic:
    """The paper's figure-eight x = a cos(rate t), y = a sin(2 rate t)."""
    return Harmonic(
        Axis(0.0, 0.0, ((a, rate, 0.0),)),
        Axis(0.0, 0.0, ((a, 2 * rate, -math.pi / 2),)),
        "figure eight",
    )


def straight_line(speed: float = 1.0, heading: float = 0.0, start=(0.0, 0.0)) -> Harmonic:
    """Constant speed along ``heading`` [rad] from ``start``."""
    return Harmonic(
        Axis(start[0], speed * math.cos(heading)),
        Axis(start[1], speed * math.sin(heading)),
        "straight line",
    )


def velocity_arc(v: float, omega: float, start=(0.0, 0.0, 0.0)) -> Harmonic:
    """The path that a constant set-point (v, omega) traces from pose ``start``."""
    x0, y0, a0 = start
    if abs(omega) < 1e-12:
        return straight_line(v, a0, (x0, y0))
    R = v / omega
    return Harmonic(
        Axis(x0 - R * math.sin(a0), 0.0, ((R, omega, a0 - math.pi / 2),)),
        Axis(y0 + R * math.cos(a0), 0.0, ((R, omega, a0 + math.pi),)),
        "velocity arc",
    )


#: The keys of each reference type: (kind, default, unit, meaning); kind is number, pair, triple or table.
REFERENCE_KEYS: dict[str, dict[str, tuple[str, Any, str, str]]] = {
    "circle": {
        "radius": ("number", 1.0, "m", "radius of the circle"),
        "rate": ("number", 1.0, "rad/s", "angular rate along the circle (speed = radius x rate)"),
        "center": ("pair", (0.0, 0.0), "m", "centre (x, y)"),
    },
    "eight": {
        "a": ("number", 1.0, "m", "size: x = a cos(rate t), y = a sin(2 rate t)"),
        "rate": ("number", 1.0, "rad/s", "angular rate"),
    },
    "line": {
        "speed": ("number", 1.0, "m/s", "constant ground speed"),
        "heading": ("number", 0.0, "rad", "direction of travel"),
        "start": ("pair", (0.0, 0.0), "m", "where the line starts (x, y)"),
    },
    "velocity": {
        "v": ("number", 1.0, "m/s", "linear velocity set-point"),
        "omega": ("number", 0.0, "rad/s", "angular velocity set-point"),
        "start": ("triple", (0.0, 0.0, 0.0), "m, m, rad", "start pose (x, y, alpha) of the reference"),
    },
    "harmonic": {
        "x": ("table", None, "m", "x(t) = offset + rate t + sum of amp cos(freq t + phase): offset, rate, terms"),
        "y": ("table", None, "m", "y(t), as x"),
    },
}


#: The reference keys that must be positive (a circle of radius 0 or below, an eight of size 0, is no path).
POSITIVE_KEYS = {("circle", "radius"), ("eight", "a")}


def _finite_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and np.isfinite(x)


def _check_value(kind: str, key: str, value: Any) -> Any:
    size = {"pair": 2, "triple": 3}.get(kind)
    if kind == "number":
        if not _finite_number(value):
            raise TrajectoryError(f"reference.{key} must be a finite number, got {value!r}")
        return float(value)
    if size:
        if not isinstance(value, list | tuple) or len(value) != size or not all(_finite_number(v) for v in value):
            raise TrajectoryError(f"reference.{key} must be a list of {size} finite numbers, got {value!r}")
        return tuple(float(v) for v in value)
    if not isinstance(value, Mapping):
        raise TrajectoryError(f"reference.{key} must be a table (offset, rate, terms), got {value!r}")
    return value


def from_mapping(spec: Mapping[str, Any]) -> Harmonic:
    """Build a trajectory from a TOML-like table (see :data:`REFERENCE_KEYS` for each type's keys).

    ``type`` is one of ``circle`` (radius, rate, center), ``eight`` (a, rate),
    ``line`` (speed, heading, start), ``velocity`` (v, omega, start pose) or
    ``harmonic`` (x = {offset, rate, terms = [[amp, freq, phase], ...]}, y = {...}).
    Every key is checked: an unknown one is refused with the closest known one.
    """
    import difflib

    spec = dict(spec)
    kind = spec.pop("type", None)
    if kind not in REFERENCE_KEYS:
        raise TrajectoryError(f"reference.type must be one of {', '.join(REFERENCE_KEYS)}, got {kind!r}")
    keys = REFERENCE_KEYS[kind]
    for key in spec:
        if key not in keys:
            close = difflib.get_close_matches(key, list(keys), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            article = "an" if kind[0] in "aeiou" else "a"
            raise TrajectoryError(
                f"unknown key 'reference.{key}' for {article} {kind} reference{hint} (known: {', '.join(keys)})"
            )
    values = {k: _check_value(keys[k][0], k, v) for k, v in spec.items()}
    for key in spec:
        if (kind, key) in POSITIVE_KEYS and values[key] <= 0:
            raise TrajectoryError(f"reference.{key} of a {kind} must be a positive number [m], got {spec[key]!r}")
    if kind == "circle":
        return circle(values.get("radius", 1.0), values.get("rate", 1.0), values.get("center", (0.0, 0.0)))
    if kind == "eight":
        return figure_eight(values.get("a", 1.0), values.get("rate", 1.0))
    if kind == "line":
        return straight_line(values.get("speed", 1.0), values.get("heading", 0.0), values.get("start", (0.0, 0.0)))
    if kind == "velocity":
        return velocity_arc(values.get("v", 1.0), values.get("omega", 0.0), values.get("start", (0.0, 0.0, 0.0)))
    return Harmonic(_axis(values.get("x", {}), "x"), _axis(values.get("y", {}), "y"))


def _axis(spec: Mapping[str, Any], name: str) -> Axis:
    unknown = set(spec) - {"offset", "rate", "terms"}
    if unknown:
        raise TrajectoryError(f"reference.{name} has unknown key {sorted(unknown)[0]!r}")
    terms: Sequence = spec.get("terms", ())
    try:
        clean = tuple((float(a), float(w), float(ph)) for a, w, ph in terms)
    except (TypeError, ValueError):
        raise TrajectoryError(f"reference.{name}.terms must be a list of [amp, freq, phase]") from None
    if not all(np.isfinite(v) for term in clean for v in term):
        raise TrajectoryError(f"reference.{name}.terms must hold finite numbers")
    offset = _check_value("number", f"{name}.offset", spec.get("offset", 0.0))
    return Axis(offset, _check_value("number", f"{name}.rate", spec.get("rate", 0.0)), clean)


@dataclasses.dataclass(frozen=True)
class ReferencePoint:
    """Reference pose and velocities (arrays of the shape of ``t``)."""

    x: np.ndarray
    y: np.ndarray
    alpha: np.ndarray
    v: np.ndarray
    omega: np.ndarray


def reference(traj: Trajectory, t) -> ReferencePoint:
    """v_r, alpha_r, omega_r from eqs. 15-17 (eq. 17 without the paper's square root)."""
    x, y = traj.position(t)
    dx, dy = traj.velocity(t)
    ddx, ddy = traj.acceleration(t)
    speed2 = dx**2 + dy**2
    v = np.sqrt(speed2)
    alpha = np.arctan2(dy, dx)
    with np.errstate(invalid="ignore", divide="ignore"):
        omega = np.where(speed2 > 1e-18, (dx * ddy - dy * ddx) / np.where(speed2 > 1e-18, speed2, 1.0), 0.0)
    return ReferencePoint(np.asarray(x), np.asarray(y), np.asarray(alpha), np.asarray(v), np.asarray(omega))


def wrap_angle(a):
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def wrap_scalar(a: float) -> float:
    """:func:`wrap_angle` of one float, without numpy's per-call cost (the controller's and filter's hot path)."""
    w = (float(a) + math.pi) % (2 * math.pi) - math.pi
    return math.pi if w == -math.pi else w
