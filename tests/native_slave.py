"""One instance of an FMU through fmpy, with its log: how the native FMU tests drive native and Python FMUs alike.

Not a test module: ``tests/test_native_*.py`` import it.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping, Sequence
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]

Value = float | int | bool | str


class Slave:
    """An instantiated FMU (extracted in ``unzipdir``) whose log messages are kept in :attr:`log`."""

    def __init__(self, unzipdir: Path, name: str = "test") -> None:
        self.md = md = read_model_description(str(unzipdir))
        self.log: list[tuple[int, str]] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        self.variables = {v.name: v for v in md.modelVariables}
        self.inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
        self.real_outputs = [v.valueReference for v in md.modelVariables
                             if v.causality == "output" and v.type == "Real"]
        self.boolean_outputs = [v.valueReference for v in md.modelVariables
                                if v.causality == "output" and v.type == "Boolean"]
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(callbacks=self._callbacks)

    def _logger(self, env: object, name: bytes, status: int, category: bytes, message: bytes) -> None:
        # The message is a printf format (FMI 2.0): the FMUs double their '%'.
        self.log.append((status, message.decode("utf-8").replace("%%", "%")))

    def set(self, values: Mapping[str, Value]) -> None:
        """Set variables by name, each with the setter of its type (an Enumeration by its item's name or value)."""
        for name, value in values.items():
            var = self.variables[name]
            if var.type == "Enumeration" and isinstance(value, str):
                value = next(int(i.value) for i in var.declaredType.items if i.name == value)
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
                      "String": self.fmu.setString, "Enumeration": self.fmu.setInteger}[var.type]
            setter([var.valueReference], [value])

    def start(self, parameters: Mapping[str, Value] | None = None) -> None:
        """Set up at t = 0, set the parameters, and end initialization."""
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(parameters or {})
        self.fmu.exitInitializationMode()

    def outputs(self) -> list[float]:
        """Every output, Real ones first then Boolean ones as 0.0/1.0 (value-reference order in each)."""
        real = list(self.fmu.getReal(self.real_outputs)) if self.real_outputs else []
        flags = self.fmu.getBoolean(self.boolean_outputs) if self.boolean_outputs else []
        return [*real, *(float(b) for b in flags)]

    def step(self, t: float, h: float, inputs: Sequence[float]) -> list[float]:
        """Set the inputs, step from t by h, and return the outputs."""
        if self.inputs:
            self.fmu.setReal(self.inputs, list(inputs))
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        return self.outputs()

    def free(self) -> None:
        """Free the instance (the library stays loaded: :meth:`unload` unloads it)."""
        self.fmu.fmi2FreeInstance(self.fmu.component)

    def unload(self) -> None:
        """Free the instance and unload the library."""
        self.fmu.freeInstance()
