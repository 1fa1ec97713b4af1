"""Generate, compile and package SprayerRobot.fmu (FMI 2.0 or 3.0 co-simulation).

Standard library only: ``pip install .`` runs this before any runtime
dependency is installed. The generated files (``config.h``, ``variables.c``,
``modelDescription.xml``, ``sources/buildDescription.xml``) all come from
:data:`fmu.variables.VARIABLES`; ``masks.h`` (which calls each state allows)
comes from :mod:`fmu.states`.

Function names: the shared library in ``binaries/`` has the standard names.
The sources are also a source-code FMU for static linking: FMI 3.0's define
``FMI3_FUNCTION_PREFIX`` themselves (a shared build passes
``FMI3_OVERRIDE_FUNCTION_PREFIX``, as FMPy's builder does); FMI 2.0's get
``-DFMI2_FUNCTION_PREFIX=SprayerRobot_`` from a static build, as the FMI 2.0
header expects. The core's own symbols carry the model identifier either way.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import platform
import re
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from sprayer_cosim.fmu import mpc_variables, states
from sprayer_cosim.fmu.variables import (
    DISPLAY_UNITS,
    INPUTS,
    MODEL_IDENTIFIER,
    OUTPUTS,
    PARAMETERS,
    STATES,
    UNITS,
    Variable,
)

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
#: the C controller's QP for the default structure (cosim/mpc_codegen.py writes it)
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
    qp_dir: Path | None = None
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
            if self.qp_dir is not None and path.name in ("mpc_qp.h", "mpc_qp.c"):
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
    starts = dict(starts or {})
    unknown = sorted(set(starts) - {v.name for v in mpc_variables.PARAMETERS})
    if unknown:
        raise BuildError(f"SprayerMPC.fmu has no parameter {unknown[0]!r}")
    parameters = tuple(
        dataclasses.replace(v, start=float(starts[v.name])) if v.name in starts else v for v in mpc_variables.PARAMETERS
    )
    return FmuSpec(
        mpc_variables.MODEL_IDENTIFIER,
        mpc_variables.INPUTS,
        mpc_variables.OUTPUTS,
        parameters,
        mpc_variables.STATES + plan,
        mpc_variables.DESCRIPTION,
        ("core.c", "serialize.c", "mpc/controller.c", "mpc/mpc.c", "mpc/ipm.c", "mpc/mpc_qp.c"),
        ("core.h", "mpc/mpc.h", "mpc/mpc_qp.h"),
        discrete=True,
        qp_dir=None if qp_dir is None else qp,
        cflags=("-funroll-loops",),
    )


def source_files(fmi_version: int = 2) -> tuple[str, ...]:
    """The plant's C files compiled into the binary, in order: the core, the model, one FMI front end, the table."""
    return PLANT.source_files(fmi_version)


def _check_version(fmi_version: int) -> None:
    if fmi_version not in FMI_VERSIONS:
        raise BuildError(f"FMI version must be 2 or 3, got {fmi_version!r}")


SOURCE_FILES = source_files(2)
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fvisibility=hidden"]
LOG_CATEGORIES = (
    ("logEvents", "instantiation, initialization, reset"),
    ("logStatusWarning", "warnings: inputs outside their range, saturated"),
    ("logStatusDiscard", "discarded steps: a state became non-finite; the FMU state is as before the step"),
    ("logStatusError", "errors: refused values and calls"),
)


class BuildError(RuntimeError):
    """The FMU could not be built."""


def _num(x: float) -> str:
    return repr(float(x))


def instantiation_token(spec: FmuSpec = PLANT) -> str:
    """A GUID derived from everything the FMU is made of, so a changed model or description gets a new one.

    It covers the whole variable table (units, ranges, rules, descriptions),
    the unit and state tables, the C sources and headers this FMU compiles
    (its own and the shared core and FMI front ends; not another FMU's: an
    edit of mpc.c leaves the plant's identity, its caches and a batch's
    resume as they were), and this build script and the state tables it
    generates from: the cache in :func:`fmu.fmu_path` then never hands out a
    stale FMU.
    """
    h = hashlib.sha256()
    h.update(repr((spec.identifier, spec.variables, UNITS, DISPLAY_UNITS, spec.states, LOG_CATEGORIES)).encode())
    h.update(
        repr(
            (
                sorted((k, sorted(v)) for k, v in states.FMI2.items()),
                sorted((k, sorted(v)) for k, v in states.FMI3.items()),
            )
        ).encode()
    )
    front_ends = [C_DIR / f"fmi{v}_cs.c" for v in FMI_VERSIONS]
    front_ends += sorted(p for v in FMI_VERSIONS for p in (C_DIR / f"fmi{v}").glob("*.h"))
    for path in [*front_ends, *spec.hand_written()]:  # (a controller's QP may come from elsewhere)
        name = path.relative_to(C_DIR).as_posix() if path.is_relative_to(C_DIR) else path.name
        h.update(name.encode())
        h.update(path.read_bytes())
    h.update(Path(__file__).read_bytes())
    d = h.hexdigest()
    return "{" + f"{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}" + "}"


def generate_config_h(token: str, spec: FmuSpec = PLANT) -> str:
    ident = spec.identifier
    lines = [
        "/* Generated by fmu/build.py from the FMU's variable table -- do not edit. */",
        "#ifndef CONFIG_H",
        "#define CONFIG_H",
        "",
        f"#define MODEL_IDENTIFIER {ident}",
        f"#define MODEL_FUNCTION_PREFIX {ident}_",
        f'#define MODEL_NAME "{ident}"',
        f'#define INSTANTIATION_TOKEN "{token}"',
        f"#define N_VARIABLES {len(spec.variables)}",
        f"#define N_STATES {len(spec.states)}",
    ]
    if spec.discrete:
        lines += ["#define MODEL_DISCRETE 1", "#define MODEL_WORKSPACE_TYPE MPCWork", '#include "mpc.h"']
    else:
        lines += ["#define IDX_H_INT IDX_h_int"]
    lines += ["", "/* index of each variable in the value array */", "enum {"]
    lines += [f"    IDX_{v.name} = {k}," for k, v in enumerate(spec.variables)]
    lines += ["};", "", "/* value references */", "enum {"]
    lines += [f"    VR_{v.name} = {v.vr}," for v in spec.variables]
    lines += ["};", "", "extern const VariableInfo model_variables[N_VARIABLES];", "", "#endif /* CONFIG_H */", ""]
    return "\n".join(lines)


def generate_variables_c(spec: FmuSpec = PLANT) -> str:
    causality = {"input": "CAUSALITY_INPUT", "output": "CAUSALITY_OUTPUT", "parameter": "CAUSALITY_PARAMETER"}
    rule = {"any": "RULE_ANY", "positive": "RULE_POSITIVE", "nonnegative": "RULE_NONNEGATIVE"}
    lines = [
        "/* Generated by fmu/build.py from the FMU's variable table -- do not edit. */",
        '#include "core.h"',
        "",
        "const VariableInfo model_variables[N_VARIABLES] = {",
    ]
    for v in spec.variables:
        ranged = v.causality == "input" and v.min is not None
        bounds = f"1, {_num(v.min)}, {_num(v.max)}" if ranged else "0, 0.0, 0.0"
        lines.append(
            f'    {{"{v.name}", {v.vr}u, {causality[v.causality]}, {rule[v.rule]}, {_num(v.start)}, {bounds}}},'
        )
    lines += ["};", "", "const char *const model_state_names[N_STATES] = {"]
    lines += [f'    "{name}",' for name in spec.states]
    lines += ["};", ""]
    return "\n".join(lines)


def generate_masks_h(fmi_version: int = 2) -> str:
    """``masks.h``: for every entry point, the states it may be called in (from :mod:`fmu.states`)."""
    _check_version(fmi_version)
    lines = [
        "/* Generated by fmu/build.py from fmu/states.py (the standard's table of allowed calls) -- do not edit. */",
        "#ifndef MASKS_H",
        "#define MASKS_H",
        "",
    ]
    for name, allowed in states.TABLES[fmi_version].items():
        modes = " | ".join(states.C_MODE[m] for m in states.STATES if m in allowed) or "0"
        lines.append(f"#define MASK_{name} ({modes})")
    lines += ["", "#endif /* MASKS_H */", ""]
    return "\n".join(lines)


def _scalar_variable(v: Variable) -> str:
    attrs, real = _attributes(v)
    return f"    <ScalarVariable {attrs}>\n      <Real {real}/>\n    </ScalarVariable>"


def _unit_definitions(spec: FmuSpec = PLANT) -> str:
    """The <Unit> elements with their base-unit exponents and display units (the same in FMI 2.0 and 3.0)."""
    units = []
    used = {v.unit for v in spec.variables}
    for name, exps in UNITS.items():
        if name not in used:
            continue
        base = "".join(f' {k}="{e}"' for k, e in exps.items())
        display = "".join(
            f'\n      <DisplayUnit name="{d}" factor="{_num(f)}"/>' for d, f in DISPLAY_UNITS.get(name, {}).items()
        )
        units.append(f'    <Unit name="{name}">\n      <BaseUnit{base}/>{display}\n    </Unit>')
    return "\n".join(units)


def _middle_sections(variables: str, spec: FmuSpec = PLANT) -> str:
    """Units, log categories, default experiment and the variables: the same layout in FMI 2.0 and 3.0."""
    return f"""  <UnitDefinitions>
{_unit_definitions(spec)}
  </UnitDefinitions>
  <LogCategories>
{_log_categories()}
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.1"/>
  <ModelVariables>
{variables}
  </ModelVariables>"""


def _log_categories() -> str:
    return "\n".join(f'    <Category name="{n}" description="{d}"/>' for n, d in LOG_CATEGORIES)


def _attributes(v: Variable) -> tuple[str, str]:
    """(the variable's own attributes, its value attributes) in both versions' spelling."""
    attrs = f'name="{v.name}" valueReference="{v.vr}" causality="{v.causality}" variability="{v.variability}"'
    if v.causality == "parameter":
        attrs += ' initial="exact"'
    elif v.causality == "output":
        attrs += ' initial="calculated"'
    attrs += f" description={quoteattr(v.description)}"
    real = f'unit="{v.unit}"'
    if v.display_unit:
        real += f' displayUnit="{v.display_unit}"'
    if v.causality != "output":
        real += f' start="{_num(v.start)}"'
    low = v.min if v.min is not None else {"positive": POSITIVE_MIN, "nonnegative": 0.0}.get(v.rule)
    if low is not None:
        real += f' min="{_num(low)}"'
    if v.max is not None:
        real += f' max="{_num(v.max)}"'
    return attrs, real


def _dependencies(spec: FmuSpec, key) -> str:
    """An output's dependencies: none for the plant (its outputs are functions of its states); every input
    for a sampled controller (its outputs are computed from the inputs at the same communication point)."""
    return " ".join(str(key(v)) for v in spec.inputs) if spec.discrete else ""


def generate_model_description(token: str, spec: FmuSpec = PLANT) -> str:
    files = "\n".join(f'        <File name="{f}"/>' for f in spec.source_files(2))
    svars = "\n".join(_scalar_variable(v) for v in spec.variables)
    out_idx = [spec.variables.index(v) + 1 for v in spec.outputs]
    deps = _dependencies(spec, lambda v: spec.variables.index(v) + 1)
    outputs = "\n".join(f'      <Unknown index="{i}" dependencies="{deps}"/>' for i in out_idx)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="{spec.identifier}"
  guid="{token}"
  description="{spec.description}"
  generationTool="sprayer-cosim fmu/build.py"
  version="1"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="{spec.identifier}"
    canHandleVariableCommunicationStepSize="{str(not spec.discrete).lower()}"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
{files}
    </SourceFiles>
  </CoSimulation>
{_middle_sections(svars, spec)}
  <ModelStructure>
    <Outputs>
{outputs}
    </Outputs>
    <InitialUnknowns>
{outputs}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""


def _float64(v: Variable) -> str:
    attrs, values = _attributes(v)
    return f"    <Float64 {attrs} {values}/>"


def generate_model_description_fmi3(token: str, spec: FmuSpec = PLANT) -> str:
    """``modelDescription.xml`` for FMI 3.0 co-simulation, from the same variable table."""
    time_var = (
        '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" '
        'description="simulation time" unit="s"/>'
    )
    fvars = "\n".join([time_var, *(_float64(v) for v in spec.variables)])
    deps = _dependencies(spec, lambda v: v.vr)
    outputs = "\n".join(f'    <Output valueReference="{v.vr}" dependencies="{deps}"/>' for v in spec.outputs)
    initial = "\n".join(f'    <InitialUnknown valueReference="{v.vr}" dependencies="{deps}"/>' for v in spec.outputs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="{spec.identifier}"
  instantiationToken="{token}"
  description="{spec.description}"
  generationTool="sprayer-cosim fmu/build.py"
  version="1"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="{spec.identifier}"
    needsExecutionTool="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"
    providesPerElementDependencies="false"
    canHandleVariableCommunicationStepSize="{str(not spec.discrete).lower()}"
    maxOutputDerivativeOrder="0"
    providesIntermediateUpdate="false"
    mightReturnEarlyFromDoStep="false"
    canReturnEarlyAfterIntermediateUpdate="false"
    hasEventMode="false"
    providesEvaluateDiscreteStates="false"/>
{_middle_sections(fvars, spec)}
  <ModelStructure>
{outputs}
{initial}
  </ModelStructure>
</fmiModelDescription>
"""


def generate_build_description(fmi_version: int = 2, spec: FmuSpec = PLANT) -> str:
    """``sources/buildDescription.xml``: a shared-library build first (tools such as FMPy use the first), then a
    static one whose entry points carry the ``SprayerRobot_`` prefix, so two FMUs can be linked into one program."""
    files = "\n".join(f'      <SourceFile name="{f}"/>' for f in spec.source_files(fmi_version))
    ident = spec.identifier
    if fmi_version == 3:  # the source defines FMI3_FUNCTION_PREFIX; a shared library overrides it
        shared = '      <PreprocessorDefinition name="FMI3_OVERRIDE_FUNCTION_PREFIX" value="1"/>\n'
        static = ""
    else:  # FMI 2.0: no prefix in a shared library; a static build defines it
        shared = ""
        static = f'      <PreprocessorDefinition name="FMI2_FUNCTION_PREFIX" value="{ident}_"/>\n'
    what = f"FMI {fmi_version}.0 co-simulation"
    shared_desc = f"{what}, shared library (standard function names)"
    static_desc = f"{what}, static linking (function names prefixed with {ident}_)"
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{ident}" description="{shared_desc}">
    <SourceFileSet language="C99">
{files}
{shared}    </SourceFileSet>
  </BuildConfiguration>
  <BuildConfiguration modelIdentifier="{ident}" description="{static_desc}">
    <SourceFileSet language="C99">
{files}
{static}    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def platform_folder() -> str:
    machine = platform.machine().lower()
    system = platform.system().lower()
    if system != "linux" or machine not in ("x86_64", "amd64", "aarch64"):
        raise BuildError(f"building the FMU binary is supported on linux64 only, not {system}/{machine}")
    return "linux64" if machine in ("x86_64", "amd64") else "aarch64-linux"


def platform_folder_fmi3() -> str:
    """FMI 3.0's platform tuple (``x86_64-linux``) for this machine."""
    return {"linux64": "x86_64-linux"}.get(platform_folder(), platform_folder())


def write_sources(dest: Path, fmi_version: int = 2, spec: FmuSpec = PLANT) -> str:
    """Write the sources of one FMI version's FMU (hand-written and generated) into ``dest``; return the token."""
    dest.mkdir(parents=True, exist_ok=True)
    token = instantiation_token(spec)
    for path in (*spec.hand_written(), C_DIR / f"fmi{fmi_version}_cs.c"):
        shutil.copy2(path, dest / path.name)
    (dest / "config.h").write_text(generate_config_h(token, spec))
    (dest / "variables.c").write_text(generate_variables_c(spec))
    (dest / "masks.h").write_text(generate_masks_h(fmi_version))
    (dest / "buildDescription.xml").write_text(generate_build_description(fmi_version, spec))
    return token


def compile_binary(
    sources: Path,
    output: Path,
    cc: str | None = None,
    extra_flags: list[str] | None = None,
    fmi_version: int = 2,
    spec: FmuSpec = PLANT,
) -> None:
    """Compile the shared library from ``sources`` with warnings as errors."""
    cc = cc or os.environ.get("CC", "gcc")
    shared = ["-DFMI3_OVERRIDE_FUNCTION_PREFIX"] if fmi_version == 3 else []  # the standard names in a library
    cmd = [cc, *CFLAGS, *spec.cflags, *shared, *(extra_flags or []), "-shared", f"-I{sources}"]
    cmd += [f"-I{C_DIR / f'fmi{fmi_version}'}"]
    cmd += [str(sources / f) for f in spec.source_files(fmi_version)] + ["-o", str(output), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError:
        raise BuildError(f"C compiler {cc!r} not found; install gcc or set CC") from None
    if proc.returncode != 0:
        said = (proc.stderr.strip().splitlines() or ["no message"])[0]
        first = f"compiling the FMU failed: {cc} exited with status {proc.returncode}: {said}"
        raise BuildError(f"{first}\n{' '.join(cmd)}\n{proc.stderr}")


def build_fmu(out_dir: str | Path, name: str | None = None, fmi_version: int = 2, spec: FmuSpec = PLANT) -> Path:
    """Build ``out_dir/SprayerRobot.fmu`` (binary, sources, model description) for FMI 2.0 or 3.0; return its path.

    ``spec`` chooses the FMU: :data:`PLANT` (default) or :func:`controller_spec` (SprayerMPC.fmu).

    The archive is written to a temporary name and renamed, so a failed
    build never leaves a partial FMU.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = name or f"{spec.identifier}.fmu"
    target = out_dir / name
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "fmu"
        token = write_sources(root / "sources", fmi_version, spec)
        if fmi_version == 2:
            md = generate_model_description(token, spec)
        else:
            md = generate_model_description_fmi3(token, spec)
        (root / "modelDescription.xml").write_text(md)
        folder = platform_folder() if fmi_version == 2 else platform_folder_fmi3()
        (root / "binaries" / folder).mkdir(parents=True)
        binary = root / "binaries" / folder / f"{spec.identifier}.so"
        compile_binary(root / "sources", binary, fmi_version=fmi_version, spec=spec)
        # a name of its own: concurrent builds of one FMU (two test or batch workers) each write theirs, then rename
        fd, tmp_name = tempfile.mkstemp(prefix=f".{name}.", suffix=".partial", dir=out_dir)
        mask = os.umask(0)
        os.umask(mask)
        os.fchmod(fd, 0o666 & ~mask)  # as an ordinary new file (mkstemp's are private)
        os.close(fd)
        partial = Path(tmp_name)
        try:
            with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
                for path in sorted(root.rglob("*")):
                    if path.is_file():
                        zf.write(path, path.relative_to(root).as_posix())
            os.replace(partial, target)
        except BaseException:
            partial.unlink(missing_ok=True)
            raise
    return target


__all__ = [
    "BuildError",
    "FmuSpec",
    "PLANT",
    "build_fmu",
    "controller_spec",
    "generate_model_description",
    "instantiation_token",
    "INPUTS",
    "OUTPUTS",
    "PARAMETERS",
]
