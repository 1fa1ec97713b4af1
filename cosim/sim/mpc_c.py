"""``controller = "ltv-mpc-c"``: the Python master drives the MPC compiled to C, SprayerMPC.fmu.

The controller is the FMU itself, through FMPy: each call sets its inputs
(the plant outputs as the MPC sees them), reads its duties and steps it by
Ts, which commits its memory. Its reference is its own (the scenario's
trajectory, set as parameters): the C controller evaluates it at its own
time, the master's t_k. :func:`controller_parameters` maps a scenario onto
the FMU's parameters; ``cosim export-ssp`` writes the same values.

What the C controller does not have yet (:func:`cosim.config.c_support.c_unsupported`)
is refused when the scenario is read, with the setting to change.
"""

from __future__ import annotations

import contextlib
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from sprayer_cosim.cosim.config.c_support import c_unsupported
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.control.protocol import ControllerBase, Plan
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
from sprayer_cosim.fmu import fmu_path
from sprayer_cosim.fmu.mpc_variables import MEASURED, MODEL_PARAMETERS, TERMS
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.trajectories import Harmonic

#: SprayerMPC.fmu's status output, in words (fmu/c/mpc/mpc.h: MPCStatus)
STATUS = {
    0: "optimal",
    1: "max_iter: applied previous plan shifted",
    2: "numerical error: applied previous plan shifted",
    3: "safe stop",
    4: "non-finite measurement: applied previous plan shifted",
    5: "safe stop (held)",
}


class FMUController(FMUPlant):
    """SprayerMPC.fmu (or another FMU with its interface) through FMPy, with the plant's fast step calls."""

    input_names = MEASURED
    output_names = ("u_L", "u_R", "status", "iterations", "slack_max", "solve_time")
    extra_outputs = ()
    role = "controller"


def controller_parameters(
    config: MPCConfig, params: Parameters, mode: str, reference, order: str = "jacobi"
) -> dict[str, float]:
    """SprayerMPC.fmu's parameter values for a scenario's [mpc], plant parameters and reference, for an engine
    of the exchange ``order`` (jacobi, or gauss-seidel: docs/fmu.md, "The SSP says its step and its order")."""
    if not isinstance(reference, Harmonic):
        raise ScenarioError(f"the C controller needs a harmonic reference, not {type(reference).__name__}")
    W = list(config.W) + [0.0] * (3 - len(config.W))
    values = {name: float(getattr(params, name)) for name in MODEL_PARAMETERS}
    values |= {
        "mode": 0.0 if mode == "tracking" else 1.0,
        "mpc_P": float(config.P),
        "mpc_m": float(config.m),
        "mpc_Ts": config.Ts,
        "mpc_W_x": W[0],
        "mpc_W_y": W[1],
        "mpc_W_alpha": W[2],
        "mpc_L_u_L": config.L[0],
        "mpc_L_u_R": config.L[1],
        "mpc_v_max": config.v_max,
        "mpc_omega_max": config.omega_max,
        "mpc_u_max": config.u_max,
        "mpc_slack_weight": config.slack_weight,
        "mpc_safe_stop_after": float(config.safe_stop_after),
        "mpc_terminal": 1.0 if config.terminal == "lqr" else 0.0,
        "mpc_du_weight_L": config.du_weight[0],
        "mpc_du_weight_R": config.du_weight[1],
        "mpc_du_max": config.du_max,
        "mpc_du_soft": 1.0 if config.du_max > 0 and config.du_bound == "soft" else 0.0,
        "mpc_i_max": config.i_max,
        "mpc_delay_compensation": 1.0 if config.delay_compensation else 0.0,
        "exchange_order": 1.0 if order == "gauss-seidel" else 0.0,
    }
    for name, ax in (("x", reference.x), ("y", reference.y)):
        if len(ax.terms) > TERMS:
            raise ScenarioError(
                f"the C controller's reference has at most {TERMS} cosine terms per axis; {name} has {len(ax.terms)}"
            )
        values |= {f"ref_{name}_offset": ax.offset, f"ref_{name}_rate": ax.rate, f"ref_{name}_terms": len(ax.terms)}
        for k in range(TERMS):
            amp, freq, phase = ax.terms[k] if k < len(ax.terms) else (0.0, 0.0, 0.0)
            values |= {
                f"ref_{name}_amp{k + 1}": amp,
                f"ref_{name}_freq{k + 1}": freq,
                f"ref_{name}_phase{k + 1}": phase,
            }
    return {k: float(v) for k, v in values.items()}


def _qp_structure(config: MPCConfig) -> tuple:
    """What the generated QP is made of (cosim.control.mpc.structure_key without the parts C refuses)."""
    c = config
    soft = c.du_max > 0 and c.du_bound == "soft"
    return (c.P, c.m, c.v_max, c.omega_max, c.u_max, c.slack_weight, c.du_max, soft, c.i_max)


def is_default_qp(config: MPCConfig) -> bool:
    """Whether ``config``'s QP is the committed one (fmu/c/mpc/mpc_qp.c: P = 10, m = 5, the paper's bounds)."""
    return _qp_structure(config) == _qp_structure(MPCConfig())


@contextlib.contextmanager
def generated_qp(config: MPCConfig):
    """The folder of ``config``'s generated QP (``mpc_qp.h``, ``mpc_qp.c``), for the span of the ``with``; None for
    the committed one."""
    if is_default_qp(config):
        yield None
        return
    from sprayer_cosim.cosim.control.codegen import write

    with tempfile.TemporaryDirectory() as tmp:
        yield write(tmp, config)[0].parent


def plan_of(out, P: int, t0: float) -> Plan:
    """The :class:`Plan` of the C controller's answer ``out`` = (u_L, u_R, status, iterations, slack_max, ...):
    the duties, the first stage of a sequence it does not expose, its status in words, the call's time from ``t0``."""
    code = int(out[2])
    seq = np.full((2, P), np.nan)
    seq[:, 0] = out[:2]
    slack = float(out[4]) if code == 0 else float("nan")
    stop = code in (3, 5)
    u = np.array(out[:2], float)
    return Plan(u, seq, STATUS[code], time.perf_counter() - t0, slack, code == 0, stop, code == 5)


def controller_fmu(
    config: MPCConfig, fmi_version: int = 2, out: str | Path | None = None, starts=None, cross: bool = False
) -> Path:
    """A SprayerMPC.fmu whose QP is ``config``'s: the packaged one for the default structure (P = 10, m = 5, the
    paper's bounds), else one generated from cvxpy and compiled (cached by its sources' hash; gcc needed).

    ``starts`` (parameter name -> value) become its start values; with ``out`` the FMU is built there, else into
    the cache; ``cross`` adds every platform's binary this machine can build (as the installed FMUs carry).
    """
    from sprayer_cosim.fmu import cached_fmu
    from sprayer_cosim.fmu.build import build_fmu, controller_spec

    if is_default_qp(config) and out is None and not starts:
        return fmu_path(fmi_version, controller=True)
    with generated_qp(config) as qp_dir:
        spec = controller_spec(qp_dir, starts)
        if out is not None:
            return build_fmu(out, fmi_version=fmi_version, spec=spec, cross=cross)
        return cached_fmu(spec, fmi_version, cross)


_CACHE = threading.local()  # per thread: one loaded controller FMU per file, re-initialised for every run


def _loaded(path: Path, fmi_version: int) -> FMUController:
    if not hasattr(_CACHE, "fmus"):
        _CACHE.fmus = {}
    key = (str(path), fmi_version)
    if key not in _CACHE.fmus:
        _CACHE.fmus[key] = FMUController(path, "mpc", fmi_version)
    return _CACHE.fmus[key]


class CompiledMPC(ControllerBase):
    """The C MPC (SprayerMPC.fmu) with :class:`cosim.control.mpc.LTVMPC`'s ``solve(meas, ref)``.

    ``ref`` is not used: the FMU evaluates the scenario's reference itself.
    """

    name = "LTVMPC-C"

    def __init__(
        self,
        config: MPCConfig,
        params: Parameters,
        mode: str,
        reference,
        fmi_version: int = 2,
        path: str | Path | None = None,
    ):
        why = c_unsupported(config, mode)
        if why:
            raise ScenarioError(f"controller = 'ltv-mpc-c' does not support {why}")
        self.config = config
        self.fmu = _loaded(Path(path) if path else controller_fmu(config, fmi_version), fmi_version)
        self.fmu.initialize(controller_parameters(config, params, mode, reference))
        self.t = 0.0
        self.iterations = 0

    def solve(self, meas, ref=None) -> Plan:
        """The duties at the controller's time from ``meas`` (the master's zero-delay order)."""
        return self.solve_late(meas, meas)

    def solve_late(self, meas, now, ref=None) -> Plan:
        """The duties from ``meas``; then ``now`` is set before the step, as an engine that reads the outputs
        before it sets the inputs does (the FMU commits the solve from the inputs it steps with)."""
        t0 = time.perf_counter()
        self.fmu.set_inputs([meas[n] for n in MEASURED])
        out = self.fmu.outputs()
        if now is not meas:
            self.fmu.set_inputs([now[n] for n in MEASURED])
        self.fmu.do_step(self.t, self.config.Ts)
        self.t += self.config.Ts
        self.iterations = int(out[3])
        return plan_of(out, self.config.P, t0)
