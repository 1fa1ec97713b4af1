"""A thin, checked layer over FMPy's ``FMU2Slave`` / ``FMU3Slave`` for SprayerRobot.fmu (FMI 2.0 or 3.0).

Raw FMPy calls below, a Pythonic plant above: a status worse than Warning
raises :class:`~cosim.errors.FMUError` naming the function and carrying the
FMU's own logged message. One :class:`FMUPlant` loads the binary once and can
be re-initialised with ``fmi2Reset`` for many runs.

The three calls of every communication step (set the inputs, step, get the
outputs) go to the FMU's C functions directly, with their value references
and value arrays allocated once: FMPy's wrappers build new ctypes arrays and
lists on every call, which cost more than the FMU's own step. Their status is
checked as FMPy would.
"""

from __future__ import annotations

import atexit
import ctypes
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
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

from sprayer_cosim.cosim.config.tables import PLANT_EXTRA_OUTPUTS, PLANT_INPUTS, PLANT_OUTPUTS
from sprayer_cosim.cosim.errors import FMUError, PlantInterfaceError, did_you_mean
from sprayer_cosim.fmu import fmu_path

OUTPUT_NAMES = PLANT_OUTPUTS
INPUT_NAMES = PLANT_INPUTS

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


_DESCRIPTIONS: dict[tuple, object] = {}


def _model_description(path: Path):
    """FMPy's reading of the FMU's modelDescription.xml, once per file version and process (it is only read)."""
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _DESCRIPTIONS:
        _DESCRIPTIONS[key] = read_model_description(str(path))
    return _DESCRIPTIONS[key]


class StateSnapshots:
    """An FMU's state saved, restored and serialized (rollback), in either FMI version's names (FMI 3.0 spells
    them ``getFMUState``, FMI 2.0 ``getFMUstate``); for :class:`FMUPlant`, whose ``call`` makes the call."""

    fmi_version: int

    def call(self, function: str, *args): ...  # pragma: no cover - FMUPlant's

    def _state_call(self, fmi2_name: str, *args):
        names = {
            "getFMUstate": "getFMUState",
            "setFMUstate": "setFMUState",
            "freeFMUstate": "freeFMUState",
            "serializeFMUstate": "serializeFMUState",
            "deSerializeFMUstate": "deserializeFMUState",
        }
        return self.call(names[fmi2_name] if self.fmi_version == 3 else fmi2_name, *args)

    def get_state(self):
        """A snapshot of the FMU's state (free it with :meth:`free_state`)."""
        return self._state_call("getFMUstate")

    def set_state(self, state) -> None:
        self._state_call("setFMUstate", state)

    def free_state(self, state) -> None:
        self._state_call("freeFMUstate", state)

    def serialize_state(self, state) -> bytes:
        return bytes(self._state_call("serializeFMUstate", state))

    def deserialize_state(self, blob: bytes):
        return self._state_call("deSerializeFMUstate", blob)


class FMUPlant(StateSnapshots):
    """SprayerRobot.fmu driven through FMPy (or, by a subclass, another FMU with the inputs and outputs it names).

    Parameters
    ----------
    path : path-like, optional
        The ``.fmu``; default: the one this package built (:func:`fmu.fmu_path`).
    instance_name : str
    fmi_version : {2, 3}
        Which of the package's FMUs to load when ``path`` is not given; with a
        path, the FMU's own model description decides.
    names : mapping, optional
        Our variable names (SprayerRobot.fmu's) to the FMU's, for an FMU that
        names them otherwise. Any co-simulation FMU with the plant's inputs
        and outputs (as real variables of those causalities) can be driven;
        the interface is checked here, on load.
    """

    #: the variables a communication step sets and reads, in our names and in this order
    input_names: tuple[str, ...] = INPUT_NAMES
    output_names: tuple[str, ...] = OUTPUT_NAMES
    #: outputs beyond :attr:`output_names` that :meth:`extras` reads where the FMU has them (a foreign plant need not)
    extra_outputs: tuple[str, ...] = PLANT_EXTRA_OUTPUTS
    role = "plant"

    def __init__(
        self,
        path: str | Path | None = None,
        instance_name: str = "plant",
        fmi_version: int = 2,
        names: Mapping[str, str] | None = None,
    ):
        self.path = Path(path) if path else fmu_path(fmi_version)
        self.md = _model_description(self.path)
        if self.md.coSimulation is None:
            raise PlantInterfaceError(f"the {self.role} FMU {self.path.name} does not support co-simulation")
        self.fmi_version = int(self.md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.names = dict(names or {})
        self._check_interface()
        self.extra_names = tuple(n for n in self.extra_outputs if self.has(n))
        self._extra_vr = [self.vr[self.name_of(n)] for n in self.extra_names]
        self._unzip = extract(str(self.path), include=lambda name: not name.startswith(("sources/", "documentation/")))
        atexit.register(shutil.rmtree, self._unzip, ignore_errors=True)
        self.messages: list[tuple[int, str, str]] = []
        self._callbacks = self._make_callbacks()
        slave_class = FMU3Slave if self.fmi_version == 3 else FMU2Slave
        self._slave = slave_class(
            guid=self.md.guid,
            unzipDirectory=self._unzip,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        # the same calls under each version's names
        self._get, self._set = ("getFloat64", "setFloat64") if self.fmi_version == 3 else ("getReal", "setReal")
        self._out_vr = [self.vr[self.name_of(n)] for n in self.output_names]
        self._in_vr = [self.vr[self.name_of(n)] for n in self.input_names]
        self._instantiated = False
        self._fast: tuple | None = None  # the raw calls of a communication step, bound after instantiation
        self.time = 0.0

    def name_of(self, name: str) -> str:
        """The FMU's name for our variable ``name``."""
        return self.names.get(name, name)

    def has(self, name: str) -> bool:
        """Whether the FMU has our variable ``name`` (under its own name)."""
        return self.name_of(name) in self.vr

    def _check_interface(self) -> None:
        """Every input and output the master uses exists, as a real variable of that causality."""
        variables = {v.name: v for v in self.md.modelVariables}
        for kind, names in (("output", self.output_names), ("input", self.input_names)):
            for ours in names:
                theirs = self.name_of(ours)
                ref = f"{theirs!r}" + (f" (our {ours!r})" if theirs != ours else "")
                var = variables.get(theirs)
                if var is None:
                    same_kind = [n for n, v in variables.items() if v.causality == kind]
                    hint = "" if ours in self.names else f'; map it in [plant.names] ({ours} = "<its name>")'
                    known = did_you_mean(theirs, same_kind)
                    raise PlantInterfaceError(f"the {self.role} FMU {self.path.name} has no {kind} {ref}{known}{hint}")
                if var.causality != kind:
                    raise PlantInterfaceError(
                        f"the {self.role} FMU {self.path.name}: {ref} is {var.causality or 'local'}, not an {kind}"
                    )
                if var.type not in ("Real", "Float64"):
                    raise PlantInterfaceError(
                        f"the {self.role} FMU {self.path.name}: {ref} is of type {var.type}, not a real number"
                    )

    def _bind_step_calls(self) -> None:
        """The raw C functions of set-inputs, do-step and get-outputs, with arrays allocated once."""
        f = self._slave._functions
        v3 = self.fmi_version == 3
        prefix = "fmi3" if v3 else "fmi2"
        vr_type = ctypes.c_uint32
        out_vr = (vr_type * len(self._out_vr))(*self._out_vr)
        in_vr = (vr_type * len(self._in_vr))(*self._in_vr)
        self._out_buf = np.zeros(len(self._out_vr))
        self._in_buf = np.zeros(len(self._in_vr))
        dbl = ctypes.POINTER(ctypes.c_double)
        out_ptr, in_ptr = self._out_buf.ctypes.data_as(dbl), self._in_buf.ctypes.data_as(dbl)
        comp = self._slave.component
        self._fast_names = tuple(prefix + n for n in (("GetFloat64", "SetFloat64") if v3 else ("GetReal", "SetReal")))
        self._fast_names += (prefix + "DoStep",)
        get, set_, step = (f[n] for n in self._fast_names)
        n_out, n_in = len(self._out_vr), len(self._in_vr)
        if v3:
            flags = [ctypes.c_bool() for _ in range(3)]
            self._last_time = ctypes.c_double()
            refs = [ctypes.byref(b) for b in flags] + [ctypes.byref(self._last_time)]
            self._fast = (
                lambda: get(comp, out_vr, n_out, out_ptr, n_out),
                lambda: set_(comp, in_vr, n_in, in_ptr, n_in),
                lambda t, h: step(comp, t, h, True, *refs),
            )
        else:
            self._fast = (
                lambda: get(comp, out_vr, n_out, out_ptr),
                lambda: set_(comp, in_vr, n_in, in_ptr),
                lambda t, h: step(comp, t, h, 1),
            )

    def _error(self, exc: FMICallException, n_before: int) -> FMUError:
        """The failed call as an FMUError, with what the FMU logged since message ``n_before``."""
        logged = "; ".join(m for s, _, m in self.messages[n_before:] if s >= 2)  # Discard, Error, Fatal
        return FMUError(f"{exc}" + (f" FMU says: {logged}" if logged else ""))

    def _fast_call(self, which: int, *args) -> None:
        """One of the bound step calls (0: get outputs, 1: set inputs, 2: do step), its status checked as FMPy's."""
        n_before = len(self.messages)
        status = self._fast[which](*args)
        if status > 1:  # worse than Warning
            raise self._error(FMICallException(function=self._fast_names[which], status=status), n_before)

    def _log(self, status, category, message) -> None:
        self.messages.append((int(status), (category or b"").decode(), (message or b"").decode()))

    def _make_callbacks(self) -> fmi2CallbackFunctions:
        def logger(env, instance, status, category, message):
            self._log(status, category, message)

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        return cb

    # -- checked raw calls ------------------------------------------------------
    def call(self, function: str, *args):
        """Call an ``FMU2Slave`` method; raise :class:`FMUError` with the FMU's message on failure."""
        n_before = len(self.messages)
        try:
            return getattr(self._slave, function)(*args)
        except FMICallException as exc:
            raise self._error(exc, n_before) from None

    # -- Pythonic layer -------------------------------------------------------------
    def initialize(self, parameters: Mapping[str, float], start_time: float = 0.0) -> None:
        """(Re)start the FMU with ``parameters`` (any parameter names of the FMU)."""
        if not self._instantiated:
            # logging on, so that a refusal says why; the FMU logs nothing when it is off (as both standards ask)
            if self.fmi_version == 3:
                self.call("instantiate", False, True, False, False, lambda env, st, cat, msg: self._log(st, cat, msg))
            else:
                self.call("instantiate", False, self._callbacks, True)
            self.call("setDebugLogging", False, ["logEvents"])  # keep warnings, discards and errors only
            self._instantiated = True
            self._bind_step_calls()
        else:
            self.call("reset")
        unknown = sorted(n for n in parameters if not self.has(n))
        if unknown:
            raise FMUError(f"the FMU has no variable {self.name_of(unknown[0])!r}")
        if self.fmi_version == 3:
            self.call("enterInitializationMode", None, start_time)
        else:
            self.call("setupExperiment", None, start_time)
            self.call("enterInitializationMode")
        if parameters:
            vrs = [self.vr[self.name_of(k)] for k in parameters]
            self.call(self._set, vrs, [float(v) for v in parameters.values()])
        self.call("exitInitializationMode")
        self.time = start_time

    def set_inputs(self, values: Sequence[float]) -> None:
        """Set the inputs, :attr:`input_names` in order (the plant's: u_L, u_R, F_d, T_d, spray)."""
        if self._fast is None:
            self.call(self._set, self._in_vr, [float(v) for v in values])
            return
        self._in_buf[:] = values
        self._fast_call(1)

    def outputs(self) -> np.ndarray:
        """The outputs in :attr:`output_names` order (the plant's 10: :data:`OUTPUT_NAMES`)."""
        if self._fast is None:
            return np.asarray(self.call(self._get, self._out_vr))
        self._fast_call(0)
        return self._out_buf.copy()

    def extras(self) -> np.ndarray:
        """The outputs in :attr:`extra_names` order (the battery's and the slip's, where the FMU has them)."""
        return np.asarray(self.call(self._get, self._extra_vr)) if self._extra_vr else np.empty(0)

    def do_step(self, t: float, h: float) -> None:
        if self._fast is None:
            result = self.call("doStep", t, h)
            if self.fmi_version == 3:  # (eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime)
                self.last_successful_time = float(result[3])
        else:
            self._fast_call(2, t, h)
            if self.fmi_version == 3:
                self.last_successful_time = self._last_time.value
        self.time = t + h

    def set_real(self, names_or_vrs: Sequence, values: Sequence[float]) -> None:
        """Set variables by name or value reference (the FMU refuses what it must)."""
        vrs = [self.vr[self.name_of(n)] if isinstance(n, str) else int(n) for n in names_or_vrs]
        self.call(self._set, vrs, [float(v) for v in values])

    def get_real_vr(self, vrs: Sequence[int]) -> list[float]:
        return self.call(self._get, [int(v) for v in vrs])

    def get_real(self, names: Sequence[str]) -> list[float]:
        return self.call(self._get, [self.vr[self.name_of(n)] for n in names])

    def close(self) -> None:
        """Terminate (if possible) and free the instance."""
        if self._instantiated:
            try:
                self._slave.terminate()
            except FMICallException:
                pass
            self._slave.freeInstance()
            self._instantiated = False
            self._fast = None
        shutil.rmtree(self._unzip, ignore_errors=True)

    def __enter__(self) -> FMUPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
