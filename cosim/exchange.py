"""Handing the plant to other tools: an SSP package per scenario, and the FMI Cross-Check layout.

- :func:`export_ssp` writes ``<scenario>.ssp``: ``SystemStructure.ssd`` (one
  component, the FMU, its inputs and outputs exposed on the system), the
  FMU under ``resources/`` and the scenario's parameter set as an SSV file
  bound to the component. Any SSP tool (FMPy's ``fmpy.ssp`` among them)
  can then simulate the scenario's plant without our code.
- :func:`export_crosscheck` writes the FMI Cross-Check layout
  ``fmus/<fmi version>/cs/<platform>/<tool>/<version>/SprayerRobot/`` for FMI
  2.0 and 3.0: the FMU, ``SprayerRobot_in.csv`` (input signals),
  ``SprayerRobot_ref.csv`` (reference results from the Python oracle,
  ``models.plant.simulate``, not from the FMU), ``SprayerRobot_ref.opt`` and a
  ReadMe.

Everything is written into a temporary sibling and renamed into place.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from sprayer_cosim.analysis.files import umask_mode
from sprayer_cosim.cosim import __version__
from sprayer_cosim.cosim.plant_fmu import INPUT_NAMES, OUTPUT_NAMES
from sprayer_cosim.cosim.scenario import Scenario, load_scenario
from sprayer_cosim.fmu import MODEL_IDENTIFIER, fmu_path
from sprayer_cosim.fmu.build import platform_folder, platform_folder_fmi3
from sprayer_cosim.models.parameters import Parameters
from sprayer_cosim.models.plant import body_velocity, initial_state
from sprayer_cosim.models.plant import simulate as simulate_plant

TOOL = "sprayer-cosim"
NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
COMPONENT = "robot"


def _ns() -> str:
    return " ".join(f'xmlns:{k}="{v}"' for k, v in NS.items())


def ssv_text(name: str, parameters: dict[str, float], prefix: str = f"{COMPONENT}.") -> str:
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


def ssd_text(sc: Scenario, ssv: str) -> str:
    def connectors(indent: str) -> str:
        kinds = [(n, "input") for n in INPUT_NAMES] + [(n, "output") for n in OUTPUT_NAMES]
        return "\n".join(f'{indent}<ssd:Connector name="{n}" kind="{k}"><ssc:Real/></ssd:Connector>' for n, k in kinds)

    links = [
        f'      <ssd:Connection startConnector="{n}" endElement="{COMPONENT}" endConnector="{n}"/>' for n in INPUT_NAMES
    ]
    links += [
        f'      <ssd:Connection startElement="{COMPONENT}" startConnector="{n}" endConnector="{n}"/>'
        for n in OUTPUT_NAMES
    ]
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {_ns()} version="1.0" name={quoteattr(sc.name)}
    generationTool="{TOOL} {__version__}">
  <ssd:System name="SprayerRobotSystem" description={quoteattr(sc.description)}>
    <ssd:Connectors>
{connectors("      ")}
    </ssd:Connectors>
    <ssd:Elements>
      <ssd:Component name="{COMPONENT}" source="resources/{MODEL_IDENTIFIER}.fmu"
          type="application/x-fmu-sharedlibrary">
        <ssd:Connectors>
{connectors("          ")}
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/{ssv}"/>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
{chr(10).join(links)}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0.0" stopTime="{sc.duration!r}"/>
</ssd:SystemStructureDescription>
"""


def export_ssp(scenario: str | Scenario, out: str | Path, fmi_version: int = 2) -> Path:
    """Write ``out/<scenario>.ssp`` holding the FMU and the scenario's parameters; return its path."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ssv = f"{sc.name}.ssv"
    target = out / f"{sc.name}.ssp"
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=out)
    os.fchmod(fd, umask_mode(0o666))
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd_text(sc, ssv))
            zf.write(fmu_path(fmi_version), f"resources/{MODEL_IDENTIFIER}.fmu")
            zf.writestr(f"resources/{ssv}", ssv_text(sc.name, sc.fmu_parameters()))
        os.replace(tmp, target)
    except BaseException:
        os.unlink(tmp)
        raise
    return target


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
        tmp = Path(tempfile.mkdtemp(prefix=f".{MODEL_IDENTIFIER}.", dir=target.parent))
        try:
            os.chmod(tmp, umask_mode(0o777))
            shutil.copy2(fmu_path(v), tmp / f"{MODEL_IDENTIFIER}.fmu")
            (tmp / f"{MODEL_IDENTIFIER}_in.csv").write_text(_csv(inputs))
            (tmp / f"{MODEL_IDENTIFIER}_ref.csv").write_text(_csv(reference))
            (tmp / f"{MODEL_IDENTIFIER}_ref.opt").write_text(opt)
            (tmp / "ReadMe.txt").write_text(README.format(tool=TOOL, version=__version__, fmi=v))
            if target.exists():
                shutil.rmtree(target)
            os.replace(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        folders.append(target)
    return folders
