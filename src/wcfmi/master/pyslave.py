"""A pythonfmu FMU run in-process: its own Python slave class, called directly, without the FMU's binary.

A pythonfmu FMU is a C++ binary that embeds the host's Python and calls the slave class shipped in the FMU's
``resources`` (``slavemodule.txt`` names its module). That binary costs ≈ 4 µs per FMI call here, over the
Python method it calls: with three calls per component and step, it, not the model, bounds an ergometer step
(``bench/bench_master.py``). :class:`PythonSlaveComponent` imports the same module from the same extracted
``resources`` and calls the same methods the binary would (``setup_experiment``, ``set_real``, ``do_step``,
``get_real`` …), so the results are the FMU's, bit for bit, at a fraction of the cost. A wcfmi FMU whose
embedded sources are exactly the installed wcfmi's runs its script on the installed build instead, whose
models are compiled (:func:`_on_installed_wcfmi`; the same numbers, ``tests/test_compiled.py``).

Use it only for FMUs built with pythonfmu (:func:`is_python_fmu`), in a Python host; the FMU's binary, its
FMI status mapping and its log callback are bypassed (messages are read from the slave's log queue and
forwarded to ``logging`` the same way).
"""

from __future__ import annotations

import importlib
import inspect
import logging
import shutil
import sys
import zipfile
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from wcfmi.errors import MasterError, StepError
from wcfmi.master.component import LOG_LEVELS, STATUS_NAMES, Described, Value, extract_fmu, input_starts, nonfinite
from wcfmi.results import STRINGS


def is_python_fmu(fmu: str | Path) -> bool:
    """Whether ``fmu`` (a ``.fmu`` file or an extracted folder) was built with pythonfmu."""
    path = Path(fmu)
    if path.is_dir():
        return (path / "resources" / "slavemodule.txt").is_file()
    try:
        with zipfile.ZipFile(path) as archive:
            return "resources/slavemodule.txt" in archive.namelist()
    except (OSError, zipfile.BadZipFile):
        return False


class PythonSlaveComponent(Described):
    """A pythonfmu FMU's slave class, run in-process (module docstring).

    It has the component interface of :mod:`wcfmi.master.component`, every type as
    :class:`~wcfmi.master.component.FmuComponent` gives it.

    Parameters
    ----------
    name, fmu, parameters, workdir
        As for :class:`~wcfmi.master.component.FmuComponent`.
    """

    def __init__(self, name: str, fmu: str | Path, *, parameters: Mapping[str, Value] | None = None,
                 workdir: str | Path | None = None) -> None:
        from fmpy import read_model_description

        folder, self._tmp = extract_fmu(fmu, name, workdir)
        md: Any = read_model_description(str(folder / "modelDescription.xml"))
        super().__init__(name, md)
        inputs, outputs = self.input_variables, self.output_variables
        self._in_vrs = [v.valueReference for v in inputs]
        self._in_groups = _groups(inputs)
        self._out_groups = _groups(outputs)
        self._real = [i for i, v in enumerate(outputs) if v.type == "Real"]
        self._real_vrs = [outputs[i].valueReference for i in self._real]
        self._bool = [i for i, v in enumerate(outputs) if v.type == "Boolean"]
        self._in_real = all(t == "Real" for t in self.input_types)
        self._all_real = len(self._real) == len(outputs)
        self.parameters = dict(parameters or {})
        self.inputs: NDArray[np.float64] = input_starts(inputs, self.parameters)
        self.outputs: NDArray[np.float64] = np.zeros(len(outputs))
        self._slave = _instantiate(folder, name)
        self._queue: list[Any] = self._slave.log_queue
        # A wcfmi slave whose inputs and outputs are exactly the model's takes all three calls of a step in one.
        fused = (getattr(self._slave, "exchange", None) and list(self._slave.input_references) == self._in_vrs
                 and list(self._slave.output_references) == [v.valueReference for v in outputs]
                 and self._in_real and all(t in ("Real", "Boolean") for t in self.output_types))
        self._exchange = self._slave.exchange if fused else None

    def enter_initialization(self, start_time: float) -> None:
        """``setup_experiment``, the parameters, ``enter_initialization_mode``, the initial guesses."""
        self._slave.setup_experiment(start_time, None, None)  # pythonfmu: no stop time, no tolerance
        for key, value in self.parameters.items():
            self._set(key, value)
        self._slave.enter_initialization_mode()
        self._check(start_time, "initialization")
        self._read()

    def exit_initialization(self) -> None:
        """Send the inputs, ``exit_initialization_mode``, read the outputs."""
        self._send()
        self._slave.exit_initialization_mode()
        self._check(0.0, "initialization")
        self._read()

    def do_step(self, time: float, step: float) -> None:
        """``set_real``, ``do_step``, ``get_real``: a refused step is a StepError (Discard, or Error if logged)."""
        if self._exchange is not None:
            ok, values = self._exchange(self.inputs.tolist(), time, step)
        else:
            self._send()
            ok = self._slave.do_step(time, step)
        if self._queue:
            self._check(time, "do_step", discard=not ok)
        elif not ok:
            raise StepError(self.name, nonfinite(self.input_names, self.inputs.tolist()), time, "Discard")
        if self._exchange is None:
            self._read()
            return
        for i in self._bool:  # as get_boolean reads them
            values[i] = values[i] != 0.0
        self.outputs[:] = values

    def close(self) -> None:
        """``terminate``; remove the temporary folder (idempotent)."""
        if self._slave is not None:
            self._slave.terminate()
            self._slave = None
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def _send(self) -> None:
        slave = self._slave
        if self._in_real:
            slave.set_real(self._in_vrs, self.inputs.tolist())
            return
        for kind, positions, vrs in self._in_groups:
            values = self.inputs[positions].tolist()
            if kind == "String":
                slave.set_string(vrs, [STRINGS.text(code) for code in values])
            else:
                convert = {"Real": float, "Integer": int, "Boolean": bool}[kind]
                getattr(slave, f"set_{kind.lower()}")(vrs, [convert(v) for v in values])

    def _read(self) -> None:
        slave = self._slave
        if self._all_real:
            self.outputs[:] = slave.get_real(self._real_vrs)
            return
        out = self.outputs
        for kind, positions, vrs in self._out_groups:
            if kind == "String":
                out[positions] = [STRINGS.code(text) for text in slave.get_string(vrs)]
            else:
                out[positions] = getattr(slave, f"get_{kind.lower()}")(vrs)

    def _set(self, name: str, value: Value) -> None:
        variable = self.variables.get(name)
        if variable is None:
            raise MasterError(f"component {self.name!r} has no variable {name!r} (parameter given)")
        setter = {"Real": (self._slave.set_real, float), "Integer": (self._slave.set_integer, int),
                  "Enumeration": (self._slave.set_integer, int), "Boolean": (self._slave.set_boolean, bool)}.get(
            variable.type, (self._slave.set_string, str))
        setter[0]([variable.valueReference], [setter[1](value)])

    def _check(self, time: float, where: str, *, discard: bool = False) -> None:
        """Forward the queued messages; raise for an Error or worse, or for a refused step."""
        worst = 0
        for message in self._queue:
            status = int(message.status)
            self.logger.log(LOG_LEVELS.get(status, logging.ERROR), "%s", message.msg)
            if status >= 2:
                self.last_message = str(message.msg)
            worst = max(worst, status)
        self._queue.clear()
        if worst >= 3 or discard:
            status_name = STATUS_NAMES.get(max(worst, 2), str(worst))
            variable = nonfinite(self.input_names, self.inputs.tolist()) or self._named_variable()
            raise StepError(self.name, variable, time, status_name, f"{where}: {self.last_message}")


def _groups(variables: list[Any]) -> list[tuple[str, NDArray[np.intp], list[int]]]:
    """(pythonfmu type, positions, value references) per type among ``variables`` (Enumerations as Integers)."""
    kinds = [("Integer" if v.type == "Enumeration" else str(v.type)) for v in variables]
    groups = []
    for kind in ("Real", "Integer", "Boolean", "String"):
        positions = [i for i, k in enumerate(kinds) if k == kind]
        if positions:
            vrs = [variables[i].valueReference for i in positions]
            groups.append((kind, np.array(positions, dtype=np.intp), vrs))
    return groups


def _on_installed_wcfmi(resources: Path, module_name: str) -> ModuleType | None:
    """The FMU's script run on the installed wcfmi, if the FMU embeds exactly the installed wcfmi's sources.

    A wcfmi FMU carries the runtime part of wcfmi under a renamed package (:mod:`wcfmi.fmi.builder`). Where
    every file of it equals the installed file (imports renamed back), the script's code is the installed code:
    it then runs on the installed build, whose models are compiled (bit for bit the same numbers,
    ``tests/test_compiled.py``), instead of the pure copy. Anything else (another version, an edited checkout,
    a foreign FMU) returns None and runs the FMU's own files.
    """
    from wcfmi.fmi.embedding import PACKAGE_ROOT, rewrite_imports  # wcfmi.fmi imports pythonfmu: in-process only

    packages = [p for p in resources.glob("wcfmi_*") if p.is_dir()]
    script = resources / f"{module_name}.py"
    if len(packages) != 1 or not script.is_file():
        return None
    package = packages[0].name
    for embedded in packages[0].rglob("*"):
        if embedded.is_dir() or "__pycache__" in embedded.parts:
            continue
        installed = PACKAGE_ROOT / embedded.relative_to(packages[0])
        if not installed.is_file():
            return None
        text = installed.read_text(encoding="utf-8")
        if embedded.read_text(encoding="utf-8") != (rewrite_imports(text, package) if embedded.suffix == ".py"
                                                     else text):
            return None
    name = f"{module_name}_on_wcfmi"  # not the FMU's module name: an FMU's binary may have loaded that one
    if name in sys.modules:
        return sys.modules[name]
    source = rewrite_imports(script.read_text(encoding="utf-8"), "wcfmi", origin=package)
    module = ModuleType(name)
    module.__file__ = str(script)
    sys.modules[name] = module
    exec(compile(source, str(script), "exec"), module.__dict__)  # the FMU's own script, on wcfmi
    return module


def _instantiate(folder: Path, name: str) -> Any:
    """Import the slave module from the FMU's resources and instantiate its class, as pythonfmu's binary does."""
    resources = folder / "resources"
    module_name = (resources / "slavemodule.txt").read_text(encoding="utf-8").strip()
    module = _on_installed_wcfmi(resources, module_name)
    if module is None:
        if str(resources) not in sys.path:
            sys.path.insert(0, str(resources))
        module = importlib.import_module(module_name)
    from pythonfmu import Fmi2Slave

    classes: list[Any] = [c for _, c in inspect.getmembers(module, inspect.isclass)
                          if issubclass(c, Fmi2Slave) and c.__module__ == module.__name__]
    if len(classes) != 1:
        raise MasterError(f"component {name!r}: expected one slave class in {module_name}, found {classes}")
    return classes[0](instance_name=name, resources=str(resources), visible=False)
