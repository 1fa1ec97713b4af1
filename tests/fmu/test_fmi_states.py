"""The FMUs' state machines against the standards' tables of allowed calls (fmu/states.py), generated per cell.

For each FMI version, each function of the table and each state, a fresh
instance is brought into that state and the function is called with benign
arguments. Where the table allows the call it must not be refused for the
state; where it does not, the call must return Error and log that it is not
allowed in that state. The same table generates the C masks (masks.h), and
every entry point of the C front ends must have a row.
"""

import ctypes
import re
import shutil
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

from sprayer_cosim import fmu as sprayer_fmu
from sprayer_cosim.fmu import fmu_path
from sprayer_cosim.fmu.states import FMI3_NOT_PROVIDED, FMI3_TYPES, STATES, TABLES

MODE_NAME = {
    "instantiated": "instantiated",
    "initialization": "initialization mode",
    "step_complete": "step complete",
    "step_failed": "step failed",
    "terminated": "terminated",
    "error": "error",
}
_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


class Driver:
    """One FMU binary, loaded once; :meth:`enter` makes a fresh instance in a given state."""

    def __init__(self, version: int):
        self.version = version
        path = fmu_path(version)
        md = read_model_description(str(path))
        self.unzip = extract(str(path))
        cls = FMU3Slave if version == 3 else FMU2Slave
        self.s = cls(guid=md.guid, unzipDirectory=self.unzip, modelIdentifier="SprayerRobot", instanceName="t")
        self.log: list[tuple[int, str, str]] = []

        def logger2(env, name, status, category, message):
            self.log.append((int(status), category.decode(), message.decode()))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger2)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        self.cb = cb
        self.logger3 = lambda env, status, category, message: self.log.append(
            (int(status), category.decode(), message.decode())
        )
        self.live = False

    def enter(self, state: str) -> None:
        s = self.s
        self.close()
        if self.version == 3:
            s.instantiate(loggingOn=True, logMessage=self.logger3)
        else:
            s.instantiate(callbacks=self.cb, loggingOn=True)
        self.live, self.time = True, 0.0
        if state != "instantiated" and state != "error":
            if self.version == 3:
                s.enterInitializationMode(startTime=0.0)
            else:
                s.setupExperiment(startTime=0.0)
                s.enterInitializationMode()
        if state in ("step_complete", "step_failed", "terminated"):
            s.exitInitializationMode()
        if state == "step_failed":
            self.set_real([3], [1e308])  # a force no state can hold: the step is discarded
            with pytest.raises(FMICallException):
                s.doStep(0.0, 0.5)
        if state == "terminated":
            s.terminate()
        if state == "error":
            with pytest.raises(FMICallException):
                self.set_real([9999], [0.0])
        self.saved = s.getFMUState() if self.version == 3 else s.getFMUstate()  # allowed in every state
        self.blob = s.serializeFMUState(self.saved) if self.version == 3 else s.serializeFMUstate(self.saved)
        self.log.clear()

    def set_real(self, vrs, values):
        return self.s.setFloat64(vrs, values) if self.version == 3 else self.s.setReal(vrs, values)

    def close(self) -> None:
        if self.live:  # the raw call: FMPy's freeInstance() also unloads the library
            (self.s.fmi3FreeInstance if self.version == 3 else self.s.fmi2FreeInstance)(self.s.component)
            self.live = False


def _size2(d):
    size = ctypes.c_size_t()
    d.s.fmi2SerializedFMUstateSize(d.s.component, d.saved, ctypes.byref(size))


def _size3(d):
    size = ctypes.c_size_t()
    d.s.fmi3SerializedFMUStateSize(d.s.component, d.saved, ctypes.byref(size))


def _typed(io: str, t: str):
    """fmi3Get<T> / fmi3Set<T> on no variables (the FMU has none of that type)."""
    if io == "get":
        return lambda d: getattr(d.s, f"get{t}")([])
    return lambda d: getattr(d.s, f"set{t}")([], [])


CALLS = {
    2: {
        "fmi2SetDebugLogging": lambda d: d.s.setDebugLogging(True, []),
        "fmi2SetupExperiment": lambda d: d.s.setupExperiment(startTime=0.0),
        "fmi2EnterInitializationMode": lambda d: d.s.enterInitializationMode(),
        "fmi2ExitInitializationMode": lambda d: d.s.exitInitializationMode(),
        "fmi2Terminate": lambda d: d.s.terminate(),
        "fmi2Reset": lambda d: d.s.reset(),
        "fmi2GetReal": lambda d: d.s.getReal([10]),
        "fmi2GetInteger": lambda d: d.s.getInteger([]),
        "fmi2GetBoolean": lambda d: d.s.getBoolean([]),
        "fmi2GetString": lambda d: d.s.getString([]),
        "fmi2SetReal": lambda d: d.s.setReal([1], [0.0]),
        "fmi2SetInteger": lambda d: d.s.setInteger([], []),
        "fmi2SetBoolean": lambda d: d.s.setBoolean([], []),
        "fmi2SetString": lambda d: d.s.setString([], []),
        "fmi2GetFMUstate": lambda d: d.s.getFMUstate(),
        "fmi2SetFMUstate": lambda d: d.s.setFMUstate(d.saved),
        "fmi2FreeFMUstate": lambda d: d.s.freeFMUstate(d.saved),
        "fmi2SerializedFMUstateSize": _size2,
        "fmi2SerializeFMUstate": lambda d: d.s.serializeFMUstate(d.saved),
        "fmi2DeSerializeFMUstate": lambda d: d.s.deSerializeFMUstate(d.blob),
        "fmi2GetDirectionalDerivative": lambda d: d.s.getDirectionalDerivative([10], [1], [1.0]),
        "fmi2SetRealInputDerivatives": lambda d: d.s.setRealInputDerivatives([1], [1], [0.0]),
        "fmi2GetRealOutputDerivatives": lambda d: d.s.getRealOutputDerivatives([10], [1]),
        "fmi2DoStep": lambda d: d.s.doStep(d.time, 0.1),
        "fmi2CancelStep": lambda d: d.s.cancelStep(),
        "fmi2GetStatus": lambda d: d.s.getStatus(0),  # fmi2DoStepStatus
        "fmi2GetRealStatus": lambda d: d.s.getRealStatus(2),  # fmi2LastSuccessfulTime
        "fmi2GetIntegerStatus": lambda d: d.s.getIntegerStatus(0),
        "fmi2GetBooleanStatus": lambda d: d.s.getBooleanStatus(3),  # fmi2Terminated
        "fmi2GetStringStatus": lambda d: d.s.getStringStatus(1),
    },
    3: {
        "fmi3SetDebugLogging": lambda d: d.s.setDebugLogging(True, []),
        "fmi3EnterInitializationMode": lambda d: d.s.enterInitializationMode(startTime=0.0),
        "fmi3ExitInitializationMode": lambda d: d.s.exitInitializationMode(),
        "fmi3Terminate": lambda d: d.s.terminate(),
        "fmi3Reset": lambda d: d.s.reset(),
        "fmi3GetFloat64": lambda d: d.s.getFloat64([10]),
        "fmi3SetFloat64": lambda d: d.s.setFloat64([1], [0.0]),
        **{f"fmi3Get{t}": _typed("get", t) for t in FMI3_TYPES},
        **{f"fmi3Set{t}": _typed("set", t) for t in FMI3_TYPES},
        "fmi3GetFMUState": lambda d: d.s.getFMUState(),
        "fmi3SetFMUState": lambda d: d.s.setFMUState(d.saved),
        "fmi3FreeFMUState": lambda d: d.s.freeFMUState(d.saved),
        "fmi3SerializedFMUStateSize": _size3,
        "fmi3SerializeFMUState": lambda d: d.s.serializeFMUState(d.saved),
        "fmi3DeserializeFMUState": lambda d: d.s.deserializeFMUState(d.blob),
        "fmi3DoStep": lambda d: d.s.doStep(d.time, 0.1),
    },
}
#: Allowed calls that still fail for a reason of their own (the FMU does not provide them), not the state.
NOT_PROVIDED = {
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2CancelStep",
    "fmi2GetIntegerStatus",
    "fmi2GetStringStatus",
}


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def driver(request):
    d = Driver(request.param)
    yield d
    d.close()
    d.s.freeLibrary()
    shutil.rmtree(d.unzip, ignore_errors=True)


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_every_entry_point_has_one_row_of_the_table(version):
    source = (Path(sprayer_fmu.__file__).parent / "c" / f"fmi{version}_cs.c").read_text()
    entered = set(re.findall(r"ENTER\((fmi\dGet##T|fmi\dSet##T|fmi\d\w+)\)", source))
    typed = {f"fmi3{io}{t}" for io in ("Get", "Set") for t in FMI3_TYPES} if version == 3 else set()
    entered = (entered - {"fmi3Get##T", "fmi3Set##T"}) | typed
    assert entered == set(TABLES[version])
    assert set(CALLS[version]) | (set(FMI3_NOT_PROVIDED) if version == 3 else set()) == set(TABLES[version])


@pytest.mark.parametrize("state", STATES)
def test_each_call_is_allowed_or_refused_as_the_standard_tabulates(driver, state):
    v = driver.version
    for function, call in CALLS[v].items():
        driver.enter(state)
        status = 0
        try:
            call(driver)
        except FMICallException as exc:
            status = exc.status
        refused = f"{function}: not allowed in state '{MODE_NAME[state]}'"
        said = [m for _, _, m in driver.log]
        if state in TABLES[v][function]:
            assert not any("not allowed in state" in m for m in said), (function, state, said)
            if function not in NOT_PROVIDED and not (function.endswith("Terminate") and state == "step_failed"):
                assert status <= 2, (function, state, status, said)  # OK, Warning or Discard (step_failed's doStep)
        else:
            assert status == 3 and refused in said, (function, state, status, said)  # fmi2Error / fmi3Error
    driver.close()


def test_an_fmu_in_error_recovers_by_setting_a_saved_state(driver):
    """FMI 2.0 section 2.1.3 / FMI 3.0 section 2.3.1: after Error, restoring an FMU state is allowed."""
    d = driver
    d.enter("step_complete")
    s = d.s
    good = s.getFMUState() if d.version == 3 else s.getFMUstate()
    with pytest.raises(FMICallException):
        d.set_real([3], [float("nan")])  # refused: the instance is in error
    (s.setFMUState if d.version == 3 else s.setFMUstate)(good)
    s.doStep(0.0, 0.1)  # stepping again from the restored state
    y = s.getFloat64([13]) if d.version == 3 else s.getReal([13])
    assert y[0] == 0.0  # at rest, no input: still at rest, and it stepped without an error
    d.close()


def test_fmi3_values_can_be_read_in_instantiated():
    d = Driver(3)
    try:
        d.enter("instantiated")
        d.s.setFloat64([140], [2.5])  # x0
        assert d.s.getFloat64([10, 140]) == [2.5, 2.5]  # the start values, including the output x
        d.s.enterInitializationMode(startTime=0.0)  # the instance is not in error afterwards
        d.s.exitInitializationMode()
    finally:
        d.close()
        d.s.freeLibrary()
        shutil.rmtree(d.unzip, ignore_errors=True)
