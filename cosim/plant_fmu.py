"""A thin, checked layer over FMPy's ``FMU2Slave`` / ``FMU3Slave`` for SprayerRobot.fmu (FMI 2.0 or 3.0).

Raw FMPy calls below, a Pythonic plant above: a status worse than Warning
raises :class:`~cosim.errors.FMUError` naming the function and carrying the
FMU's own logged message. One :class:`FMUPlant` loads the binary once and can
be re-initialised with ``fmi2Reset`` for many runs.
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

from sprayer_cosim.cosim.errors import FMUError
from sprayer_cosim.fmu import MODEL_IDENTIFIER, fmu_path

OUTPUT_NAMES = ("x", "y", "alpha", "v", "omega", "i_L", "i_R", "omega_L", "omega_R", "m_h")
INPUT_NAMES = ("u_L", "u_R", "F_d", "T_d", "spray")

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


class FMUPlant:
    """SprayerRobot.fmu driven through FMPy.

    Parameters
    ----------
    path : path-like, optional
        The ``.fmu``; default: the one this package built (:func:`fmu.fmu_path`).
    instance_name : str
    fmi_version : {2, 3}
        Which of the package's FMUs to load when ``path`` is not given; with a
        path, the FMU's own model description decides.
    """

    def __init__(self, path: str | Path | None = None, instance_name: str = "plant", fmi_version: int = 2):
        self.path = Path(path) if path else fmu_path(fmi_version)
        self.md = read_model_description(str(self.path))
        self.fmi_version = int(self.md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self._unzip = extract(str(self.path))
        atexit.register(shutil.rmtree, self._unzip, ignore_errors=True)
        self.messages: list[tuple[int, str, str]] = []
        self._callbacks = self._make_callbacks()
        slave_class = FMU3Slave if self.fmi_version == 3 else FMU2Slave
        self._slave = slave_class(
            guid=self.md.guid,
            unzipDirectory=self._unzip,
            modelIdentifier=MODEL_IDENTIFIER,
            instanceName=instance_name,
        )
        # the same calls under each version's names
        self._get, self._set = ("getFloat64", "setFloat64") if self.fmi_version == 3 else ("getReal", "setReal")
        self._out_vr = [self.vr[n] for n in OUTPUT_NAMES]
        self._in_vr = [self.vr[n] for n in INPUT_NAMES]
        self._instantiated = False
        self.time = 0.0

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
            logged = "; ".join(m for s, _, m in self.messages[n_before:] if s >= 2)  # Discard, Error, Fatal
            raise FMUError(f"{exc}" + (f" FMU says: {logged}" if logged else "")) from None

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
        else:
            self.call("reset")
        unknown = sorted(set(parameters) - set(self.vr))
        if unknown:
            raise FMUError(f"the FMU has no variable {unknown[0]!r}")
        if self.fmi_version == 3:
            self.call("enterInitializationMode", None, start_time)
        else:
            self.call("setupExperiment", None, start_time)
            self.call("enterInitializationMode")
        if parameters:
            self.call(self._set, [self.vr[k] for k in parameters], [float(v) for v in parameters.values()])
        self.call("exitInitializationMode")
        self.time = start_time

    def set_inputs(self, values: Sequence[float]) -> None:
        """Set u_L, u_R, F_d, T_d, spray (in that order)."""
        self.call(self._set, self._in_vr, [float(v) for v in values])

    def outputs(self) -> np.ndarray:
        """The 10 outputs in :data:`OUTPUT_NAMES` order."""
        return np.asarray(self.call(self._get, self._out_vr))

    def do_step(self, t: float, h: float) -> None:
        result = self.call("doStep", t, h)
        self.time = t + h
        if self.fmi_version == 3:  # (eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime)
            self.last_successful_time = float(result[3])

    # -- rollback (both FMI versions) ----------------------------------------------------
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

    def set_real(self, names_or_vrs: Sequence, values: Sequence[float]) -> None:
        """Set variables by name or value reference (the FMU refuses what it must)."""
        vrs = [self.vr[n] if isinstance(n, str) else int(n) for n in names_or_vrs]
        self.call(self._set, vrs, [float(v) for v in values])

    def get_real_vr(self, vrs: Sequence[int]) -> list[float]:
        return self.call(self._get, [int(v) for v in vrs])

    def get_real(self, names: Sequence[str]) -> list[float]:
        return self.call(self._get, [self.vr[n] for n in names])

    def close(self) -> None:
        """Terminate (if possible) and free the instance."""
        if self._instantiated:
            try:
                self._slave.terminate()
            except FMICallException:
                pass
            self._slave.freeInstance()
            self._instantiated = False
        shutil.rmtree(self._unzip, ignore_errors=True)

    def __enter__(self) -> FMUPlant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
