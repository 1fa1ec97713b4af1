"""The FMUs' descriptions: ``modelDescription.xml`` for FMI 2.0 and 3.0 and ``sources/buildDescription.xml``, all
generated from the variable tables (:mod:`fmu.variables`, :mod:`fmu.mpc_variables`). Standard library only."""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

from sprayer_cosim.fmu.spec import PLANT, POSITIVE_MIN, FmuSpec
from sprayer_cosim.fmu.variables import DISPLAY_UNITS, UNITS, Variable

LOG_CATEGORIES = (
    ("logEvents", "instantiation, initialization, reset"),
    ("logStatusWarning", "warnings: inputs outside their range, saturated"),
    ("logStatusDiscard", "discarded steps: a state became non-finite; the FMU state is as before the step"),
    ("logStatusError", "errors: refused values and calls"),
)


def _num(x: float) -> str:
    return repr(float(x))


def _scalar_variable(v: Variable) -> str:
    attrs, real = _attributes(v)
    return f"    <ScalarVariable {attrs}>\n      <Real {real}/>\n    </ScalarVariable>"


def _unit_definitions(spec: FmuSpec = PLANT) -> str:
    """The <Unit> elements with their base-unit exponents and display units (the same in FMI 2.0 and 3.0)."""
    units = []
    used = {v.unit for v in spec.variables} | {"s"}  # FMI 3.0's independent variable, time, is in s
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
