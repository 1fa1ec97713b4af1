"""The FMI state machines as the standards tabulate them: for each function, the states it may be called in.

One source of truth: :func:`sprayer_cosim.fmu.build.generate_masks_h` writes
``masks.h`` from these tables (one ``MASK_<function>`` per row, as
Reference-FMUs keep them), and the tests call every function in every state
from the same tables, so no state is forgotten.

The states are the core's (``core.h``); their names follow the standards:

- ``instantiated``, ``initialization`` (Initialization Mode),
  ``step_complete`` (FMI 2.0 stepComplete, FMI 3.0 Step Mode),
  ``step_failed`` (after a doStep that returned Discard, with the state as
  before that call: FMI 2.0 stepFailed, FMI 3.0 Step Mode after a discard),
  ``terminated``, and ``error`` (after an Error return).
- FMI 2.0 (section 4.2.4, the co-simulation state table): in ``error`` only
  getting values and FMU states, setting an FMU state (to recover, section
  2.1.3), reset and free are allowed.
- FMI 3.0 (section 2.3.1) sends an FMU that returned Error to Terminated, so
  ``error`` allows what ``terminated`` allows. Section 2.3.2 allows
  ``fmi3Get{Type}`` in Instantiated (start values).

Functions the FMU does not provide (model exchange, clocks, directional
derivatives, ...) are callable in every state and refuse with a reason.
"""

from __future__ import annotations

STATES = ("instantiated", "initialization", "step_complete", "step_failed", "terminated", "error")
C_MODE = {
    "instantiated": "MODE_INSTANTIATED",
    "initialization": "MODE_INITIALIZATION",
    "step_complete": "MODE_STEP_COMPLETE",
    "step_failed": "MODE_STEP_FAILED",
    "terminated": "MODE_TERMINATED",
    "error": "MODE_ERROR",
}

ALL = frozenset(STATES)
_ANY_INSTANCE = frozenset(STATES)
_GET = frozenset({"initialization", "step_complete", "step_failed", "terminated", "error"})
_SET = frozenset({"instantiated", "initialization", "step_complete"})
_STATE = ALL  # Get/Set/Free/Serialize the FMU state: every state, error included (recovery)

FMI2: dict[str, frozenset[str]] = {
    "fmi2SetDebugLogging": ALL,
    "fmi2SetupExperiment": frozenset({"instantiated"}),
    "fmi2EnterInitializationMode": frozenset({"instantiated"}),
    "fmi2ExitInitializationMode": frozenset({"initialization"}),
    "fmi2Terminate": frozenset({"step_complete", "step_failed"}),
    "fmi2Reset": _ANY_INSTANCE,
    "fmi2GetReal": _GET,
    "fmi2GetInteger": _GET,
    "fmi2GetBoolean": _GET,
    "fmi2GetString": _GET,
    "fmi2SetReal": _SET,
    "fmi2SetInteger": _SET,
    "fmi2SetBoolean": _SET,
    "fmi2SetString": _SET,
    "fmi2GetFMUstate": _STATE,
    "fmi2SetFMUstate": _STATE,
    "fmi2FreeFMUstate": _STATE,
    "fmi2SerializedFMUstateSize": _STATE,
    "fmi2SerializeFMUstate": _STATE,
    "fmi2DeSerializeFMUstate": _STATE,
    "fmi2GetDirectionalDerivative": ALL,  # not provided: refused with its reason in every state
    "fmi2SetRealInputDerivatives": ALL,  # not provided (canInterpolateInputs = false)
    "fmi2GetRealOutputDerivatives": ALL,  # not provided (maxOutputDerivativeOrder = 0)
    "fmi2DoStep": frozenset({"step_complete"}),
    "fmi2CancelStep": ALL,  # steps are synchronous: never in stepInProgress, refused with its reason
    "fmi2GetStatus": frozenset({"step_complete", "step_failed", "terminated"}),
    "fmi2GetRealStatus": frozenset({"step_complete", "step_failed", "terminated"}),
    "fmi2GetIntegerStatus": frozenset({"step_complete", "step_failed", "terminated"}),
    "fmi2GetBooleanStatus": frozenset({"step_complete", "step_failed", "terminated"}),
    "fmi2GetStringStatus": frozenset({"step_complete", "step_failed", "terminated"}),
}

_GET3 = _GET | {"instantiated"}
FMI3_TYPES = ("Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Boolean", "String")
FMI3: dict[str, frozenset[str]] = {
    "fmi3SetDebugLogging": ALL,
    "fmi3EnterInitializationMode": frozenset({"instantiated"}),
    "fmi3ExitInitializationMode": frozenset({"initialization"}),
    "fmi3Terminate": frozenset({"step_complete", "step_failed"}),
    "fmi3Reset": ALL,
    "fmi3GetFloat64": _GET3,
    "fmi3SetFloat64": _SET,
    **{f"fmi3Get{t}": _GET3 for t in FMI3_TYPES},
    **{f"fmi3Set{t}": _SET for t in FMI3_TYPES},
    "fmi3GetFMUState": _STATE,
    "fmi3SetFMUState": _STATE,
    "fmi3FreeFMUState": _STATE,
    "fmi3SerializedFMUStateSize": _STATE,
    "fmi3SerializeFMUState": _STATE,
    "fmi3DeserializeFMUState": _STATE,
    "fmi3DoStep": frozenset({"step_complete"}),
}
#: FMI 3.0 functions the FMU does not provide: callable anywhere, refused with the reason
FMI3_NOT_PROVIDED = (
    "fmi3GetBinary",
    "fmi3SetBinary",
    "fmi3GetClock",
    "fmi3SetClock",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetVariableDependencies",
    "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3EnterEventMode",
    "fmi3EvaluateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3EnterStepMode",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3UpdateDiscreteStates",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
    "fmi3GetOutputDerivatives",
    "fmi3ActivateModelPartition",
)
FMI3.update({name: ALL for name in FMI3_NOT_PROVIDED})

TABLES = {2: FMI2, 3: FMI3}


def _check() -> None:
    for table in TABLES.values():
        for name, states in table.items():
            if not states <= ALL:
                raise AssertionError(f"{name}: unknown states {sorted(states - ALL)}")


_check()
