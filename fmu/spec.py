"""What each FMU is made of: the plant (SprayerRobot.fmu) and the controller (SprayerMPC.fmu), their variables,
states and C files over the shared core (:class:`FmuSpec`). Standard library only, as :mod:`fmu.build`."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from pathlib import Path

from sprayer_cosim.fmu import mpc_variables
from sprayer_cosim.fmu.variables import INPUTS, MODEL_IDENTIFIER, OUTPUTS, PARAMETERS, STATES, Variable


class BuildError(RuntimeError):
    """The FMU could not be built."""


C_DIR = Path(__file__).parent / "c"
HAND_WRITTEN = ("core.h", "core.c", "stability.c", "serialize.c", "model.c", "fmi2_cs.c", "fmi3_cs.c")
GENERATED = ("config.h", "variables.c", "masks.h")
FMI_VERSIONS = (2, 3)
#: positive parameters: the smallest positive normal double as an inclusive FMI min (0 itself is refused)
POSITIVE_MIN = 2.2250738585072014e-308
DESCRIPTION = (
    "Differential-drive pesticide-spraying robot: DC motors, chassis, kinematics and tank "
    "(Mekonen, Salau et al. 2024, corrected). Chassis parameters are ASSUMED; see the descriptions."
)
#: the C controller's QP for the default structure (cosim/control/codegen.py writes it)
MPC_QP_DIR = C_DIR / "mpc"


@dataclasses.dataclass(frozen=True)
class FmuSpec:
    """What one FMU is made of: its variables, its states and its model's C files over the shared core.

    ``model_files`` are paths under ``fmu/c`` (the FMU's ``sources/`` holds
    them flat); ``qp_dir`` is where a controller's generated QP
    (``mpc_qp.h``, ``mpc_qp.c``) is taken from.
    """

    identifier: str
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    parameters: tuple[Variable, ...]
    states: tuple[str, ...]
    description: str
    model_files: tuple[str, ...]
    headers: tuple[str, ...]
    discrete: bool = False  # a sampled model (model_setup/update/step) instead of derivatives
    #: a sampled model's workspace: its C type and the header that declares it
    workspace: tuple[str, str] = ("MPCWork", "mpc.h")
    qp_dir: Path | None = None
    #: the files of ``model_files`` and ``headers`` that are taken from ``qp_dir`` where it is given (generated)
    generated: tuple[str, ...] = ("mpc_qp.h", "mpc_qp.c")
    #: compiler flags beyond CFLAGS (the controller's loops over its small matrices gain from unrolling)
    cflags: tuple[str, ...] = ()

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.inputs + self.outputs + self.parameters

    def source_files(self, fmi_version: int = 2) -> tuple[str, ...]:
        """The C files compiled into the binary, in order: the core, the model, one FMI front end, the table."""
        _check_version(fmi_version)
        return (*(Path(f).name for f in self.model_files), f"fmi{fmi_version}_cs.c", "variables.c")

    def hand_written(self) -> list[Path]:
        """Every C source and header copied into ``sources/`` (the generated QP from ``qp_dir``)."""
        out = []
        for rel in (*self.headers, *self.model_files):
            path = C_DIR / rel
            if self.qp_dir is not None and path.name in self.generated:
                path = Path(self.qp_dir) / path.name
            out.append(path)
        return out


PLANT = FmuSpec(
    MODEL_IDENTIFIER,
    INPUTS,
    OUTPUTS,
    PARAMETERS,
    STATES,
    DESCRIPTION,
    ("core.c", "stability.c", "serialize.c", "model.c"),
    ("core.h",),
)


def controller_spec(qp_dir: str | Path | None = None, starts: dict[str, float] | None = None) -> FmuSpec:
    """SprayerMPC.fmu's spec, for the QP in ``qp_dir`` (default: the committed one, P = 10, m = 5), with
    ``starts`` (parameter name -> value: a scenario's) as the parameters' start values instead of the defaults."""
    qp = Path(qp_dir) if qp_dir is not None else MPC_QP_DIR
    header = (qp / "mpc_qp.h").read_text()
    found = re.search(r"#define MPC_P (\d+)", header)
    if not found:
        raise BuildError(f"{qp / 'mpc_qp.h'} does not define MPC_P: not a generated controller QP")
    plan = tuple(f"plan_{name}_{i}" for i in range(int(found.group(1))) for name in ("u_L", "u_R"))
    spec = FmuSpec(
        mpc_variables.MODEL_IDENTIFIER,
        mpc_variables.INPUTS,
        mpc_variables.OUTPUTS,
        mpc_variables.PARAMETERS,
        mpc_variables.STATES + plan,
        mpc_variables.DESCRIPTION,
        (
            "core.c",
            "serialize.c",
            "mpc/controller.c",
            "mpc/settings.c",
            "mpc/mpc.c",
            "mpc/linalg.c",
            "mpc/ipm.c",
            "mpc/qpas.c",
            "mpc/mpc_qp.c",
        ),
        ("core.h", "mpc/mpc.h", "mpc/linalg.h", "mpc/mpc_real.h", "mpc/mpc_qp.h"),
        discrete=True,
        qp_dir=None if qp_dir is None else qp,
        cflags=("-funroll-loops",),
    )
    return with_starts(spec, starts or {})


SIGNALS_IDENTIFIER = "SprayerSignals"
#: the signal source's outputs: the plant inputs a scenario drives by time functions, under the plant's names
SIGNAL_OUTPUTS = tuple(
    Variable(v.name, 1 + k, "output", v.unit, 0.0, f"{v.description}, as the scenario's time function")
    for k, v in enumerate(v for v in INPUTS if v.name in ("F_d", "T_d", "spray"))
)


def signals_spec(table_dir: str | Path | None = None, description: str = "") -> FmuSpec:
    """SprayerSignals.fmu's spec: the time functions in ``table_dir``'s ``signals_table.c`` (a scenario's, written
    by cosim/sim/signal_source.py; default: the committed table, every output at 0)."""
    return FmuSpec(
        SIGNALS_IDENTIFIER,
        (),
        SIGNAL_OUTPUTS,
        (),
        ("steps",),
        description or "A scenario's time-varying plant inputs (F_d, T_d, spray) as a signal source.",
        ("core.c", "serialize.c", "signals/signals.c", "signals/signals_table.c"),
        ("core.h", "signals/signals.h"),
        discrete=True,
        workspace=("SignalWork", "signals.h"),
        qp_dir=None if table_dir is None else Path(table_dir),
        generated=("signals_table.c",),
    )


def with_starts(spec: FmuSpec, starts: Mapping[str, float]) -> FmuSpec:
    """``spec`` with ``starts`` (parameter or input name -> value: a scenario's) as those variables' start values
    instead of the defaults: an FMU that starts as the scenario does in any importer, with no parameter file."""
    unknown = sorted(set(starts) - {v.name for v in (*spec.parameters, *spec.inputs)})
    if unknown:
        raise BuildError(f"{spec.identifier}.fmu has no parameter or input {unknown[0]!r}")

    def put(variables: tuple[Variable, ...]) -> tuple[Variable, ...]:
        return tuple(dataclasses.replace(v, start=float(starts[v.name])) if v.name in starts else v for v in variables)

    return dataclasses.replace(spec, inputs=put(spec.inputs), parameters=put(spec.parameters))


def source_files(fmi_version: int = 2) -> tuple[str, ...]:
    """The plant's C files compiled into the binary, in order: the core, the model, one FMI front end, the table."""
    return PLANT.source_files(fmi_version)


def _check_version(fmi_version: int) -> None:
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"FMI version must be 2 or 3, got {fmi_version!r}")


SOURCE_FILES = source_files(2)
