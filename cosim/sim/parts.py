"""The parts of a closed-loop run that the master loop (:mod:`cosim.sim.runner`) puts together: the plant, the
controller and the estimator a scenario names, the sensor between the plant and the controller, the guard against
a run that blew up, and the exchange order."""

from __future__ import annotations

import numpy as np

from sprayer_cosim.cosim.config.settings import Scenario
from sprayer_cosim.cosim.control.mpc import LTVMPC
from sprayer_cosim.cosim.control.protocol import Controller, Plan
from sprayer_cosim.cosim.errors import PlantInterfaceError, RunDiverged
from sprayer_cosim.cosim.sim.plant_fmu import OUTPUT_NAMES, FMUPlant

#: how far beyond what the motors can reach (stall current, no-load shaft speed) a state counts as diverged
DIVERGENCE_FACTOR = 100.0


def make_estimator(sc: Scenario):
    """The scenario's state estimator, or None for the paper's full-state feedback."""
    if sc.estimator.type == "none":
        return None
    from sprayer_cosim.cosim.control.estimation import KalmanEstimator

    m = sc.measurement
    return KalmanEstimator(sc.estimator, sc.model, sc.mpc.Ts, m.outputs, m.noise_std, sc.start, m.delay)


def make_plant(sc: Scenario) -> FMUPlant:
    """The plant FMU that scenario ``sc`` names (``[plant] fmu``), else the package's SprayerRobot.fmu."""
    if sc.plant.fmu:
        return FMUPlant(sc.plant.fmu, names=dict(sc.plant.names))
    return FMUPlant(fmi_version=sc.sim.fmi_version)


#: the scenario keys that set each FMU parameter that is not one of the physical parameters
_PARAMETER_KEYS = {"x0": "start.x", "y0": "start.y", "alpha0": "start.alpha", "h_int": "sim.h_int"}


def plant_parameters(sc: Scenario, plant: FMUPlant) -> tuple[dict[str, float], list[str]]:
    """The scenario's FMU parameters that ``plant`` has, and the names of those it lacks.

    SprayerRobot.fmu has them all. Another plant FMU may lack some: those
    keep the FMU's own values (run.json lists them), unless the scenario sets
    one, which is refused, since the run would not be the scenario.
    """
    values = sc.fmu_parameters()
    missing = [n for n in values if not plant.has(n)]
    for name in missing:
        key = _PARAMETER_KEYS.get(name, f"parameters.{name}")
        if key in sc.set_keys:
            raise PlantInterfaceError(
                f"the plant FMU {plant.path.name} has no parameter {plant.name_of(name)!r}, which {key} sets; "
                f'map it in [plant.names] ({name} = "<its name>")'
            )
    return {k: v for k, v in values.items() if k not in missing}, missing


def make_controller(sc: Scenario) -> Controller:
    """The controller that scenario ``sc`` names (``controller = "ltv-mpc" | "kanayama-pi" | "ltv-mpc-c"``)."""
    if sc.controller == "kanayama-pi":
        from sprayer_cosim.cosim.control.baseline import KanayamaPI

        return KanayamaPI(sc.mpc, sc.model, sc.mode)
    if sc.controller == "ltv-mpc-c" and sc.pil.target != "none":
        from sprayer_cosim.cosim.sim.pil import PILController

        return PILController(sc.mpc, sc.model, sc.mode, sc.reference, sc.pil.target, sc.pil.timeout)
    if sc.controller == "ltv-mpc-c":
        from sprayer_cosim.cosim.sim.mpc_c import CompiledMPC

        return CompiledMPC(sc.mpc, sc.model, sc.mode, sc.reference, sc.sim.fmi_version)
    mpc = LTVMPC(sc.mpc, sc.model, sc.mode)
    if sc.mpc.delay_compensation:
        from sprayer_cosim.cosim.control.delay import DelayCompensation

        return DelayCompensation(mpc)
    return mpc


class DivergenceGuard:
    """Refuses a closed loop that blew up: a non-finite output, or a current or shaft speed far beyond reach.

    The motors can draw at most their stall current U_0 / R_a and spin at most
    at their no-load speed U_0 / K_b (more only when a disturbance drives
    them); :data:`DIVERGENCE_FACTOR` times that is no physics, it is a
    numerical blow-up (an unstable integration step, for example).
    """

    def __init__(self, sc: Scenario):
        p = sc.parameters
        i_max, w_max = p.U_0 / p.R_a, p.U_0 / p.K_b
        limits = {"i_L": (i_max, "A"), "i_R": (i_max, "A"), "omega_L": (w_max, "rad/s"), "omega_R": (w_max, "rad/s")}
        self.index = np.array([OUTPUT_NAMES.index(n) for n in limits])
        self.limit = DIVERGENCE_FACTOR * np.array([lim for lim, _ in limits.values()])
        self.names = list(limits)
        self.units = [u for _, u in limits.values()]
        self.h_int = sc.sim.h_int

    def check(self, t: float, y: np.ndarray) -> None:
        bad = ~np.isfinite(y)
        if bad.any():
            name = OUTPUT_NAMES[int(np.flatnonzero(bad)[0])]
            raise RunDiverged(f"the run diverged at t = {t:.3g} s: {name} is not finite; nothing was saved")
        over = np.abs(y[self.index]) > self.limit
        if over.any():
            k = int(np.flatnonzero(over)[0])
            raise RunDiverged(
                f"the run diverged at t = {t:.3g} s: |{self.names[k]}| = {abs(y[self.index[k]]):.3g} "
                f"{self.units[k]}, over {DIVERGENCE_FACTOR:g}x what the motors can reach "
                f"({self.limit[k] / DIVERGENCE_FACTOR:.3g} {self.units[k]}); check sim.h_int = {self.h_int:g} s "
                f"and the inputs; nothing was saved"
            )


class Sensor:
    """The FMU outputs as the controller sees them: Gaussian noise from the scenario's seed, and a delay."""

    def __init__(self, sc: Scenario):
        std = sc.measurement.noise_std
        self.std = np.array([std.get(n, 0.0) for n in OUTPUT_NAMES])
        self.rng = np.random.default_rng(sc.seed)
        self.delay = sc.measurement.delay
        self._queue: list[np.ndarray] = []

    def __call__(self, y: np.ndarray) -> np.ndarray:
        m = y + self.std * self.rng.standard_normal(len(y)) if self.std.any() else np.array(y, float)
        self._queue.append(m)
        if len(self._queue) > self.delay + 1:
            self._queue.pop(0)
        return self._queue[0]


def exchange_input(exchange: str, k: int, meas: dict, meas_prev: dict | None) -> tuple[dict, dict]:
    """What the controller holds as its inputs at step k under ``sim.exchange``: when its outputs (the duties of
    step k) are read, and when it steps.

    - ``zero-delay``: the plant outputs at t_k both times (the Python master's own order);
    - ``one-step-late``: those of t_(k-1) when read, and at t_0 those of t_0 (an initial exchange); those of
      t_k when it steps: libcosim's and Ecos's order, and an FMU container's in parallel mode;
    - ``one-step-late-zero-start``: the same, but the inputs start at 0: at t_0 the controller steps on zeros
      (and the plant's duties of the first step are their start values, 0), and at t_1 its duties come from
      zeros: FMPy's ``simulate_ssp``, whose connections all start at 0 and which sets a component's inputs
      just before its step.

    docs/fmu.md ("Exchange order") shows how each was found.
    """
    if exchange == "zero-delay" or (k == 0 and exchange == "one-step-late"):
        return meas, meas
    if exchange == "one-step-late-zero-start" and k <= 1:
        zeros = dict.fromkeys(meas, 0.0)
        return zeros, zeros if k == 0 else meas
    return meas_prev, meas


def call_controller(ctrl: Controller, exchange: str, read: dict, now: dict, ref) -> Plan:
    """One controller call: under a late exchange the controller reads ``read`` and then holds ``now`` when it
    steps, as an engine sets its inputs after reading its outputs (:meth:`Controller.solve_late`)."""
    if exchange != "zero-delay":
        return ctrl.solve_late(read, now, ref)
    return ctrl.solve(read, ref)
