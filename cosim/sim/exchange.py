"""Handing the plant and its controller to other tools: an SSP package per scenario, and the FMI Cross-Check layout.

- :func:`export_ssp` writes ``<scenario>.ssp``: the closed loop by default,
  ``SystemStructure.ssd`` with the components ``robot`` (SprayerRobot.fmu)
  and ``mpc`` (SprayerMPC.fmu, the MPC in C, with delay compensation on:
  :func:`ssp_controller_config`) wired output to input by name, and
  ``signals`` (SprayerSignals.fmu, :mod:`cosim.sim.signal_source`) wired to
  the plant's inputs that the scenario drives by time functions. Every FMU
  under ``resources/`` is built with the scenario's values as its start
  values, so that it starts as the scenario on its own in any importer;
  each parameterised component also has its SSV file bound to it with the
  same values: the plant's parameters, start pose, h_int and input values
  at t = 0; the controller's [mpc] values, reference and prediction-model
  parameters. With ``plant_only`` the system is the plant alone (and its
  signal source), its outputs as connectors. libcosim, Ecos and FMPy load
  and run both (``docs/fmu.md`` says what each applies, how to call it and
  in which order each exchanges the data).

  What the engines accept shapes the file. The SSP standard allows
  connectors on the system and connections from them to a component;
  libcosim refuses a connection without a ``startElement``, so the system
  has none. It allows a component input with no connection; FMPy's
  ``simulate_ssp`` fails on one, so a component lists only its wired inputs
  and its outputs (its other inputs keep their start values). A parameter
  binding on a component holds names relative to that component
  (``alpha0``, not ``robot.alpha0``): libcosim and Ecos apply them so, as
  the standard says; FMPy applies no binding and takes a ``parameter_set``
  whose names carry the component's name (:func:`fmpy_parameter_set`).
- :func:`export_crosscheck` writes the FMI Cross-Check layout
  ``fmus/<fmi version>/cs/<platform>/<tool>/<version>/SprayerRobot/`` for FMI
  2.0 and 3.0: the FMU, ``SprayerRobot_in.csv`` (input signals),
  ``SprayerRobot_ref.csv`` (reference results from the Python oracle,
  ``models.plant.simulate``, not from the FMU), ``SprayerRobot_ref.opt`` and a
  ReadMe.

Everything is written into a temporary sibling and renamed into place.
"""

from __future__ import annotations

import dataclasses
import shutil
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from sprayer_cosim.analysis.files import atomic_path
from sprayer_cosim.cosim import __version__
from sprayer_cosim.cosim.config.c_support import closed_loop_ssp_refusal
from sprayer_cosim.cosim.config.scenario import load_scenario
from sprayer_cosim.cosim.config.settings import Scenario
from sprayer_cosim.cosim.config.tables import MPCConfig
from sprayer_cosim.cosim.errors import ScenarioError
from sprayer_cosim.cosim.sim import signal_source
from sprayer_cosim.cosim.sim.plant_fmu import INPUT_NAMES, OUTPUT_NAMES
from sprayer_cosim.fmu import MODEL_IDENTIFIER, cached_fmu, fmu_path
from sprayer_cosim.fmu import mpc_variables as controller_fmu
from sprayer_cosim.fmu.build import PLANT, platform_folder, platform_folder_fmi3
from sprayer_cosim.fmu.spec import SIGNALS_IDENTIFIER, with_starts
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import body_velocity, initial_state
from sprayer_cosim.models.plant import simulate as simulate_plant

TOOL = "sprayer-cosim"
NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",  # the step, as libcosim reads it
    "spr": "urn:sprayer-cosim:ssp",  # our annotation: the exchange order the SSP was exported for
}
#: the engines' orders an SSP is exported for: every FMU steps from the same point (libcosim, Ecos, FMPy, the
#: container's parallel mode), or one after the other with the controller first (the container's sequential mode)
ORDERS = ("jacobi", "gauss-seidel")
EXCHANGE_ANNOTATION = "org.sprayer-cosim.exchange"
COMPONENT = "robot"
CONTROLLER = "mpc"
SIGNALS = "signals"
#: the controller's outputs the closed loop lists (the duties are wired; the diagnostics are there to record)
CONTROLLER_OUTPUTS = ("u_L", "u_R", "status", "iterations", "slack_max")


def _ns() -> str:
    return " ".join(f'xmlns:{k}="{v}"' for k, v in NS.items())


def ssv_text(name: str, parameters: dict[str, float], prefix: str = "") -> str:
    """An SSV parameter set; the names are relative to the element it is bound to unless ``prefix`` says otherwise."""
    rows = "\n".join(
        f'    <ssv:Parameter name="{prefix}{k}"><ssv:Real value="{float(v)!r}"/></ssv:Parameter>'
        for k, v in parameters.items()
    )
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet {_ns()} version="1.0" name={quoteattr(name)}>
  <ssv:Parameters>
{rows}
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def _component(name: str, fmu: str, ssv: str | None, connectors: list[tuple[str, str]]) -> str:
    rows = "\n".join(
        f'          <ssd:Connector name="{n}" kind="{kind}"><ssc:Real/></ssd:Connector>' for n, kind in connectors
    )
    binding = (
        ""
        if ssv is None
        else f"""
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/{ssv}"/>
        </ssd:ParameterBindings>"""
    )
    return f"""      <ssd:Component name="{name}" source="resources/{fmu}.fmu"
          type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
{rows}
        </ssd:Connectors>{binding}
      </ssd:Component>"""


def _experiment(sc: Scenario, order: str | None, compensated: bool) -> str:
    """DefaultExperiment: start and stop; the step as OSP's FixedStepAlgorithm (SSP 1.0 has no step attribute);
    for the closed loop, our annotation of the order the SSP was exported for."""
    step = sc.mpc.Ts
    ours = (
        ""
        if order is None
        else f"""
      <ssc:Annotation type="{EXCHANGE_ANNOTATION}">
        <spr:Exchange order="{order}" stepSize="{step!r}" delayCompensation="{str(compensated).lower()}"/>
      </ssc:Annotation>"""
    )
    return f"""  <ssd:DefaultExperiment startTime="0.0" stopTime="{sc.duration!r}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm>
          <osp:FixedStepAlgorithm baseStepSize="{step!r}"/>
        </osp:Algorithm>
      </ssc:Annotation>{ours}
    </ssd:Annotations>
  </ssd:DefaultExperiment>"""


def ssd_text(
    sc: Scenario, ssv: str, controller_ssv: str | None = None, order: str = "jacobi", compensated: bool = True
) -> str:
    """The SSD: the plant alone, or (with ``controller_ssv``) the closed loop of plant and controller; either
    with the signal source wired to the plant's inputs that the scenario drives by time functions. For the
    Gauss-Seidel ``order`` the elements are listed in the order they step: the controller, the plant, the signal
    source (whose outputs after its step are at the step's end, so it steps after the plant that reads them)."""
    driven = signal_source.driven(sc)
    plant_ins = [(n, "input") for n in driven]
    wires = [(SIGNALS, n, COMPONENT, n) for n in driven]
    if controller_ssv is None:
        system = "SprayerRobotSystem"
        elements = [_component(COMPONENT, MODEL_IDENTIFIER, ssv, plant_ins + [(n, "output") for n in OUTPUT_NAMES])]
    else:
        system = "SprayerClosedLoop"
        measured = controller_fmu.MEASURED
        duties = ("u_L", "u_R")
        plant_ins = [(n, "input") for n in duties] + plant_ins
        plant = _component(COMPONENT, MODEL_IDENTIFIER, ssv, plant_ins + [(n, "output") for n in measured])
        mpc = _component(
            CONTROLLER,
            controller_fmu.MODEL_IDENTIFIER,
            controller_ssv,
            [(n, "input") for n in measured] + [(n, "output") for n in CONTROLLER_OUTPUTS],
        )
        elements = [mpc, plant] if order == "gauss-seidel" else [plant, mpc]
        wires += [(COMPONENT, n, CONTROLLER, n) for n in measured] + [(CONTROLLER, n, COMPONENT, n) for n in duties]
    if driven:
        elements.append(_component(SIGNALS, SIGNALS_IDENTIFIER, None, [(n, "output") for n in driven]))
    rows = "\n".join(
        f'      <ssd:Connection startElement="{a}" startConnector="{x}" endElement="{b}" endConnector="{y}"/>'
        for a, x, b, y in wires
    )
    connections = f"\n    <ssd:Connections>\n{rows}\n    </ssd:Connections>" if wires else ""
    body = "\n".join(elements)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {_ns()} version="1.0" name={quoteattr(sc.name)}
    generationTool="{TOOL} {__version__}">
  <ssd:System name="{system}" description={quoteattr(sc.description)}>
    <ssd:Elements>
{body}
    </ssd:Elements>{connections}
  </ssd:System>
{_experiment(sc, None if controller_ssv is None else order, compensated)}
</ssd:SystemStructureDescription>
"""


def ssp_parameters(sc: Scenario) -> tuple[dict[str, float], list[str]]:
    """The start values the SSP gives the plant, and a note per input signal that the SSP runs otherwise than
    ``cosim run``.

    The scenario's FMU parameters, and each input signal's value at t = 0
    (F_d, T_d, spray) as the input's start value; the signals that are time
    functions come from the signal source (:mod:`cosim.sim.signal_source`),
    and a note names those that change within a control step
    (:func:`cosim.sim.signal_source.within_step`). The duties stay at 0: the
    plant alone has no controller.
    """
    values = dict(sc.fmu_parameters())
    for name in signal_source.NAMES:
        values[name] = sc.inputs[name](0.0)
    return values, signal_source.within_step(sc)


def ssp_controller_config(sc: Scenario, delay_compensation: bool | None = None) -> MPCConfig:
    """The [mpc] that the SSP's controller runs: the scenario's, with delay compensation on unless the scenario
    (or ``delay_compensation``) says otherwise: an engine's exchange puts the duties a step late."""
    if delay_compensation is None:
        set_by_scenario = "mpc.delay_compensation" in sc.set_keys
        delay_compensation = sc.mpc.delay_compensation if set_by_scenario else True
    return dataclasses.replace(sc.mpc, delay_compensation=bool(delay_compensation))


def measured_start(sc: Scenario, fmi_version: int = 2) -> dict[str, float]:
    """The plant's outputs that the controller measures, as the plant FMU gives them after its initialisation with
    the scenario's values: the start values of SprayerMPC.fmu's inputs."""
    from sprayer_cosim.cosim.sim.plant_fmu import FMUPlant
    from sprayer_cosim.fmu.mpc_variables import MEASURED

    with FMUPlant(fmi_version=fmi_version) as plant:
        plant.initialize(ssp_parameters(sc)[0])
        out = dict(zip(plant.output_names, (float(v) for v in plant.outputs()), strict=True))
    return {name: out[name] for name in MEASURED}


def export_ssp(
    scenario: str | Scenario,
    out: str | Path,
    fmi_version: int = 2,
    plant_only: bool = False,
    delay_compensation: bool | None = None,
    order: str = "jacobi",
) -> tuple[Path, list[str]]:
    """Write ``out/<scenario>.ssp``: the closed loop (or with ``plant_only`` the plant alone) set from the scenario.

    Each FMU in it is built with the scenario's values as its start values (the SSV files hold the same), so
    it runs on its own in any importer. For a Jacobi ``order`` (every FMU steps from the same point) the
    controller has delay compensation on (:func:`ssp_controller_config`); for ``"gauss-seidel"`` (one after
    the other) it steps first, without compensation, and holds the duties of its step for the plant
    (SprayerMPC.fmu's ``exchange_order`` = 1). Returns the SSP's path and the notes of :func:`ssp_parameters`. A
    scenario whose controller SprayerMPC.fmu cannot be
    (:func:`cosim.config.c_support.closed_loop_ssp_refusal`) is refused unless ``plant_only``.
    """
    from sprayer_cosim.cosim.sim.mpc_c import controller_fmu as controller_fmu_for
    from sprayer_cosim.cosim.sim.mpc_c import controller_parameters

    if order not in ORDERS:
        raise ScenarioError(f"the exchange order must be one of {', '.join(ORDERS)}, got {order!r}")
    if order == "gauss-seidel":
        if delay_compensation:
            raise ScenarioError(
                "a Gauss-Seidel SSP steps the controller before the plant: its duties act at once, with no delay "
                "to compensate; leave delay compensation off"
            )
        delay_compensation = False
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    why = None if plant_only else closed_loop_ssp_refusal(sc)
    if why:
        raise ScenarioError(f"{why}; export the plant alone with --plant-only")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ssv = f"{sc.name}.ssv" if plant_only else f"{COMPONENT}.ssv"
    controller_ssv = None if plant_only else f"{CONTROLLER}.ssv"
    target = out / f"{sc.name}.ssp"
    values, notes = ssp_parameters(sc)
    if order == "gauss-seidel" and sc.mpc.delay_compensation and not plant_only:
        notes.append("mpc.delay_compensation is off in a Gauss-Seidel SSP: its controller steps before the plant")
    # every FMU with every platform's binary that this machine builds, as the installed FMUs carry
    fmus = {MODEL_IDENTIFIER: cached_fmu(with_starts(PLANT, values), fmi_version, cross=True)}
    if controller_ssv:  # the packaged controller's QP, or one generated for the scenario's structure
        mpc = ssp_controller_config(sc, delay_compensation)
        mpc_values = controller_parameters(mpc, sc.model, sc.mode, sc.reference, order)
        # its inputs start at the plant's first outputs (an engine with no initial transfer reads the scenario's)
        starts = {**mpc_values, **measured_start(sc, fmi_version)}
        fmus[controller_fmu.MODEL_IDENTIFIER] = controller_fmu_for(mpc, fmi_version, starts=starts, cross=True)
    if signal_source.driven(sc):
        fmus[SIGNALS_IDENTIFIER] = signal_source.signal_fmu(sc, fmi_version, cross=True)
    with atomic_path(target) as tmp:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            compensated = bool(controller_ssv) and mpc.delay_compensation
            zf.writestr("SystemStructure.ssd", ssd_text(sc, ssv, controller_ssv, order, compensated))
            for identifier, path in fmus.items():
                zf.write(path, f"resources/{identifier}.fmu")
            zf.writestr(f"resources/{ssv}", ssv_text(sc.name, values))
            if controller_ssv:
                zf.writestr(f"resources/{controller_ssv}", ssv_text(sc.name, mpc_values))
    return target, notes


def fmpy_parameter_set(ssp: str | Path):
    """The SSP's bound parameter sets as FMPy's ``simulate_ssp(parameter_set=...)`` wants them: one set.

    FMPy applies no parameter binding of the SSD; given a parameter set, it
    matches names that start with the component's name. Ours are relative to
    the component (as the standard says), so the component's name is put in
    front, and the components' sets are merged.
    """
    from fmpy.ssp.ssd import read_ssd, read_ssv

    merged = None
    for component in read_ssd(str(ssp)).system.elements:  # one set per component, its names prefixed
        if not component.parameterBindings:  # the signal source has no parameters
            continue
        params = read_ssv(str(ssp), resource=component.parameterBindings[0].source)
        for p in params.parameters:
            p.name = f"{component.name}.{p.name}"
        if merged is None:
            merged = params
        else:
            merged.parameters += params.parameters
    return merged


# -- FMI Cross-Check ---------------------------------------------------------------------------------
CROSSCHECK_STOP = 10.0
CROSSCHECK_STEP = 0.1


def crosscheck_inputs() -> tuple[np.ndarray, list[tuple[float, float, np.ndarray]]]:
    """The input table (a structured array for ``_in.csv``) and its piecewise-constant segments.

    Duties change every second through the envelope (including saturation
    beyond |1|), a disturbance force and torque switch on at 3 s and 6 s, and
    the spray valve runs from 2 s. A change at t is written as a row just
    before t and one at t, so that an importer interpolating linearly holds the
    value over each step.
    """
    times = np.arange(0.0, CROSSCHECK_STOP, 1.0)
    duty = [(0.6, 0.8), (1.0, 1.0), (1.2, 0.4), (-0.3, 0.9), (0.5, -0.5), (0.9, 0.9), (0.2, 1.0), (-1.0, -0.4),
            (0.7, 0.3), (0.0, 0.0)]  # fmt: skip
    segments = []
    for k, t0 in enumerate(times):
        u = np.array([*duty[k], -8.0 if t0 >= 3.0 else 0.0, 0.5 if t0 >= 6.0 else 0.0, 1.0 if t0 >= 2.0 else 0.0])
        segments.append((float(t0), float(min(t0 + 1.0, CROSSCHECK_STOP)), u))
    rows = []
    for k, (t0, t1, u) in enumerate(segments):
        rows.append((t0, *u))
        if k + 1 < len(segments):
            rows.append((t1 - 1e-6, *u))
        else:
            rows.append((t1, *u))
    dtype = [("time", float)] + [(n, float) for n in INPUT_NAMES]
    return np.array(rows, dtype=dtype), segments


def crosscheck_reference(p: Parameters | None = None) -> np.ndarray:
    """The reference outputs on the step grid from the Python oracle (solve_ivp, rtol 1e-11), not the FMU."""
    p = p or Parameters()
    _, segments = crosscheck_inputs()
    grid = np.round(np.arange(0.0, CROSSCHECK_STOP + CROSSCHECK_STEP / 2, CROSSCHECK_STEP), 10)
    s = initial_state(p)
    states = [s]
    for t0, t1, u in segments:
        t_eval = grid[(grid > t0 + 1e-9) & (grid <= t1 + 1e-9)]
        res = simulate_plant(p, s, (t0, t1), u, t_eval=t_eval, rtol=1e-11, atol=1e-12)
        states += list(res.y.T)
        s = res.y[:, -1]
    S = np.array(states)  # columns: i_L, i_R, omega_L, omega_R, x, y, alpha, m_h
    v, omega = body_velocity(p, S[:, 2], S[:, 3])
    cols = {"x": S[:, 4], "y": S[:, 5], "alpha": S[:, 6], "v": v, "omega": omega, "i_L": S[:, 0], "i_R": S[:, 1]}
    cols |= {"omega_L": S[:, 2], "omega_R": S[:, 3], "m_h": S[:, 7]}
    out = np.empty(len(grid), dtype=[("time", float)] + [(n, float) for n in OUTPUT_NAMES])
    out["time"] = grid
    for n in OUTPUT_NAMES:
        out[n] = cols[n]
    return out


def _csv(table: np.ndarray) -> str:
    names = table.dtype.names
    lines = [",".join(f'"{n}"' if n != "time" else n for n in names)]
    lines += [",".join(repr(float(row[n])) for n in names) for row in table]
    return "\n".join(lines) + "\n"


README = """SprayerRobot: differential-drive pesticide-spraying robot (DC motors, chassis, kinematics, tank).
Exported by {tool} {version} as an FMI {fmi}.0 co-simulation FMU from its own C source.

Inputs: u_L, u_R (motor duties, saturated to [-1, 1]), F_d [N], T_d [N.m], spray [1].
SprayerRobot_in.csv changes the duties every second (a change at t is written as a row at t - 1e-6 and one at t, so
linear interpolation holds each value over its steps); F_d = -8 N from 3 s, T_d = 0.5 N.m from 6 s, spray from 2 s.
SprayerRobot_ref.csv was computed by the project's Python oracle (scipy solve_ivp, DOP853, rtol 1e-11) on the
same piecewise-constant inputs, not by the FMU. The FMU integrates with fixed-step RK4 (h_int = 1 ms); it agrees
with the reference to about 1e-9 relative. Parameters are at their defaults; chassis values are ASSUMED (see the
variable descriptions). Simulate with a communication step of 0.1 s (SprayerRobot_ref.opt).
"""


def export_crosscheck(out: str | Path, versions: tuple[int, ...] = (2, 3)) -> list[Path]:
    """Write the FMI Cross-Check folders for each FMI version under ``out/fmus/``; return the model folders."""
    out = Path(out)
    inputs, _ = crosscheck_inputs()
    reference = crosscheck_reference()
    opt = f"StartTime, 0.0\nStopTime, {CROSSCHECK_STOP}\nStepSize, {CROSSCHECK_STEP}\nRelTol, 1e-6\n"
    folders = []
    for v in versions:
        platform = platform_folder() if v == 2 else platform_folder_fmi3()
        target = out / "fmus" / f"{v}.0" / "cs" / platform / TOOL / __version__ / MODEL_IDENTIFIER
        target.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(target, folder=True) as tmp:
            shutil.copy2(fmu_path(v), tmp / f"{MODEL_IDENTIFIER}.fmu")
            (tmp / f"{MODEL_IDENTIFIER}_in.csv").write_text(_csv(inputs))
            (tmp / f"{MODEL_IDENTIFIER}_ref.csv").write_text(_csv(reference))
            (tmp / f"{MODEL_IDENTIFIER}_ref.opt").write_text(opt)
            (tmp / "ReadMe.txt").write_text(README.format(tool=TOOL, version=__version__, fmi=v))
        folders.append(target)
    return folders
