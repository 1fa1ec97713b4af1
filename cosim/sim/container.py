"""The closed loop as one FMU: an fmu-manipulation-toolbox container of an exported SSP's FMUs.

:func:`container_description` reads the SSP that :func:`cosim.sim.exchange.export_ssp` wrote and gives
``fmucontainer``'s JSON: the SSP's FMUs in the order its elements list them, every connection as a link, every
plant output and the controller's diagnostics exposed, the SSP's step, and the scheduling the SSP was exported
for (its ``org.sprayer-cosim.exchange`` annotation): parallel for a Jacobi SSP, sequential for a Gauss-Seidel
one. :func:`export_container` builds the container (the toolbox is the ``interop`` extra). Run in the other
order, a loop's duties act a step early or late: both say so (:func:`order_warning`).

fmucontainer run on the SSP itself exposes no outputs and leaves the controller's unwired inputs without their
start values (it logs them as errors); the links here are the SSP's own, and an FMU's unconnected inputs keep
the start values it was built with.
"""

from __future__ import annotations

import io
import json
import logging
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from sprayer_cosim.analysis.files import atomic_path
from sprayer_cosim.cosim.errors import CosimError, ScenarioError
from sprayer_cosim.cosim.sim.exchange import COMPONENT, CONTROLLER, EXCHANGE_ANNOTATION, NS


def ssp_exchange(ssp: str | Path) -> dict:
    """What the SSP says of its run: ``step`` (OSP's FixedStepAlgorithm), ``stop``, and for a closed loop
    ``order`` (jacobi or gauss-seidel) and ``delay_compensation`` (None where it says nothing)."""
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    ssd, ssc, osp, spr = (f"{{{NS[k]}}}" for k in ("ssd", "ssc", "osp", "spr"))
    experiment = root.find(f"{ssd}DefaultExperiment")
    out: dict = {"step": None, "stop": None, "order": None, "delay_compensation": None}
    if experiment is None:
        return out
    out["stop"] = float(experiment.get("stopTime")) if experiment.get("stopTime") else None
    for annotation in experiment.iter(f"{ssc}Annotation"):
        step = annotation.find(f"{osp}Algorithm/{osp}FixedStepAlgorithm")
        if step is not None:
            out["step"] = float(step.get("baseStepSize"))
        exchange = annotation.find(f"{spr}Exchange")
        if annotation.get("type") == EXCHANGE_ANNOTATION and exchange is not None:
            out["order"] = exchange.get("order")
            out["delay_compensation"] = exchange.get("delayCompensation") == "true"
    return out


def order_warning(ssp: str | Path, sequential: bool) -> str | None:
    """Why running ``ssp`` in this scheduling (sequential: Gauss-Seidel; else Jacobi) changes its loop, or None."""
    order = ssp_exchange(ssp)["order"]
    engine = "gauss-seidel" if sequential else "jacobi"
    if order is None or order == engine:
        return None
    fix = "cosim export-ssp --order " + engine
    return (
        f"{Path(ssp).name} was exported for the {order} order and runs here in the {engine} order: its controller's "
        f"duties then act {'a step early' if order == 'jacobi' else 'a step late'} and the loop is not the "
        f"scenario's; export it for this order ({fix})"
    )


def _outputs(zf: zipfile.ZipFile, source: str) -> list[str]:
    """Every output of the FMU at ``source`` in the SSP, in its model description's order (FMI 2.0 or 3.0)."""
    with zipfile.ZipFile(io.BytesIO(zf.read(source))) as fmu:
        md = ET.fromstring(fmu.read("modelDescription.xml"))
    return [v.get("name") for v in md.iter() if v.get("causality") == "output"]


def container_description(ssp: str | Path, name: str, sequential: bool | None = None) -> dict:
    """fmucontainer's JSON for the SSP's FMUs (their file names: the SSP's ``resources/<identifier>.fmu``)."""
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
        ssd = f"{{{NS['ssd']}}}"
        sources = {c.get("name"): c.get("source") for c in root.iter(f"{ssd}Component")}
        exposed = {n: _outputs(zf, sources[n]) for n in (COMPONENT, CONTROLLER) if n in sources}
    files = {n: Path(source).name for n, source in sources.items()}
    if COMPONENT not in files:
        raise ScenarioError(f"{Path(ssp).name} has no component {COMPONENT!r}: not an SSP that cosim export-ssp wrote")
    links = [
        [files[c.get("startElement")], c.get("startConnector"), files[c.get("endElement")], c.get("endConnector")]
        for c in root.iter(f"{ssd}Connection")
    ]
    run = ssp_exchange(ssp)
    outputs = [[files[COMPONENT], n, n] for n in exposed[COMPONENT]]  # the plant's under their own names
    outputs += [[files[CONTROLLER], n, f"{CONTROLLER}_{n}"] for n in exposed.get(CONTROLLER, [])]
    return {
        "name": name,
        "step_size": run["step"] or 0.1,
        "sequential": run["order"] == "gauss-seidel" if sequential is None else sequential,
        "auto_link": False,
        "auto_input": False,
        "auto_output": False,
        "fmu": list(files.values()),
        "link": links,
        "output": outputs,
    }


def export_container(ssp: str | Path, out: str | Path, sequential: bool | None = None) -> tuple[Path, list[str]]:
    """Write ``out/<ssp's name>.fmu``: the container of the SSP's closed loop (FMI 2.0) in the order the SSP was
    exported for (or ``sequential`` where given), and the notes (:func:`order_warning`)."""
    try:
        from fmu_manipulation_toolbox.assembly import Assembly
    except ImportError as e:
        raise CosimError("a container needs fmu-manipulation-toolbox: pip install 'sprayer-cosim[interop]'") from e
    ssp, out = Path(ssp), Path(out)
    name = f"{ssp.stem}.fmu"
    spec = container_description(ssp, name, sequential)
    notes = [w] if (w := order_warning(ssp, spec["sequential"])) else []
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        with zipfile.ZipFile(ssp) as zf:
            for member in zf.namelist():
                if member.startswith("resources/") and member.endswith(".fmu"):
                    (work / Path(member).name).write_bytes(zf.read(member))
        (work / "container.json").write_text(json.dumps(spec, indent=2))
        toolbox = logging.getLogger("fmu_manipulation_toolbox")
        # its notes on unwired inputs (logged as errors) and the loop's order: the module's docstring answers them
        level, toolbox.level = toolbox.level, logging.CRITICAL
        try:
            Assembly(str(work / "container.json"), fmu_directory=work).make_fmu()
        except Exception as e:  # the toolbox's own errors (FMUContainerError, AssemblyError) name the problem
            raise CosimError(f"fmucontainer could not build the container of {ssp.name}: {e}") from e
        finally:
            toolbox.setLevel(level)
        if not (work / name).exists():
            raise CosimError(f"fmucontainer wrote no {name} for {ssp.name} (its log says why)")
        with atomic_path(out / name) as target:
            shutil.copy2(work / name, target)
        with atomic_path(out / f"{ssp.stem}.container.json") as target:
            target.write_text(json.dumps(spec, indent=2) + "\n")
    return out / name, notes
