"""python-control checks of the models: ranks, minimal realisation, poles, DC gain."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np

from sprayer_cosim.models.error_model import augmented_statespace
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import linear_model


@dataclasses.dataclass(frozen=True)
class ModelCheck:
    """The structural facts of one linear model."""

    name: str
    n_states: int
    controllability_rank: int
    observability_rank: int
    minimal_states: int
    poles: list[complex]
    dc_gain: list[list[float]] | None

    @property
    def removed_states(self) -> int:
        return self.n_states - self.minimal_states

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["poles"] = [[float(np.real(z)), float(np.imag(z))] for z in self.poles]
        d["removed_states"] = self.removed_states
        return d


def _rank(M: np.ndarray) -> int:
    # Scale-aware tolerance: the currents and the pose differ by orders of magnitude.
    return int(np.linalg.matrix_rank(M, tol=max(M.shape) * np.finfo(float).eps * np.linalg.norm(M, 2) * 10))


def check(sys: control.StateSpace, name: str) -> ModelCheck:
    """Controllability/observability ranks, ``control.minreal`` size, poles and DC gain of ``sys``."""
    n = sys.nstates
    ctrb_rank = _rank(control.ctrb(sys.A, sys.B))
    obsv_rank = _rank(control.obsv(sys.A, sys.C))
    minimal = control.minreal(sys, tol=1e-9, verbose=False)
    poles = list(np.sort_complex(sys.poles()))
    integrating = any(abs(z - (1.0 if sys.isdtime() else 0.0)) < 1e-9 for z in poles)
    gain = None if integrating else np.atleast_2d(sys.dcgain()).tolist()
    return ModelCheck(name, n, ctrb_rank, obsv_rank, minimal.nstates, poles, gain)


def standard_checks(p: Parameters | None = None, Ts: float = 0.1) -> list[ModelCheck]:
    """The three models of issue 2: eq. 9, and eq. 21 at a moving and at a stationary reference."""
    p = p or Parameters()
    return [
        check(linear_model(p), "dynamic model (eq. 9), continuous"),
        check(augmented_statespace(p, Ts, v_r=1.0, alpha_r=math.pi / 4), "augmented (eq. 21), v_r = 1 m/s"),
        check(augmented_statespace(p, Ts, v_r=0.0, alpha_r=0.0), "augmented (eq. 21), v_r = 0"),
    ]


def format_table(checks: list[ModelCheck]) -> str:
    """A plain-text table of the checks."""
    head = f"{'model':<40} {'n':>2} {'ctrb':>4} {'obsv':>4} {'minreal':>7} {'removed':>7}"
    lines = [head, "-" * len(head)]
    for c in checks:
        lines.append(
            f"{c.name:<40} {c.n_states:>2} {c.controllability_rank:>4} {c.observability_rank:>4} "
            f"{c.minimal_states:>7} {c.removed_states:>7}"
        )
    lines.append("")
    for c in checks:
        poles = ", ".join(_fmt_pole(z) for z in c.poles)
        lines.append(f"{c.name}: poles {poles}")
        if c.dc_gain is not None:
            lines.append(f"{'':>4}DC gain {np.array2string(np.array(c.dc_gain), precision=4)}")
        else:
            lines.append(f"{'':>4}DC gain: infinite (integrating poles)")
    return "\n".join(lines)


def _fmt_pole(z: complex) -> str:
    if abs(np.imag(z)) < 1e-12:
        return f"{np.real(z):.4g}"
    return f"{np.real(z):.4g}{np.imag(z):+.4g}j"
