"""The wcfmi co-simulation master, in libcosim's vocabulary.

An *execution* steps *components* (FMUs through fmpy, or anything with the small interface of
:mod:`wcfmi.master.component`), *observers* record, *manipulators* override inputs, a *pacer* sets the speed.

Examples
--------
>>> from wcfmi.master import FileRecorder, open_system
>>> execution, system = open_system("ssp")  # doctest: +SKIP
>>> with execution:  # doctest: +SKIP
...     info = execution.run(20.0, observers=[FileRecorder("out/ergometer.csv")])
"""

from wcfmi.errors import MasterError, StepError
from wcfmi.master.component import Component, FmuComponent, ModelComponent, Stateful, is_stateful
from wcfmi.master.execution import ALGORITHMS, Execution, RunInfo
from wcfmi.master.fmi3 import Fmi3Component
from wcfmi.master.manipulators import Fault, Manipulator, Scenario, Table
from wcfmi.master.observers import CouplingWatch, FileRecorder, Observer, Recorder, Stream
from wcfmi.master.ordering import delayed, dependency_order
from wcfmi.master.parameters import Overrides, read_parameter_set
from wcfmi.master.system import open_execution, open_system
from wcfmi.pacing import AsFastAsPossible, Pacer, RealTime

__all__ = [
    "ALGORITHMS",
    "AsFastAsPossible",
    "Component",
    "CouplingWatch",
    "Execution",
    "Fault",
    "FileRecorder",
    "Fmi3Component",
    "FmuComponent",
    "Manipulator",
    "MasterError",
    "ModelComponent",
    "Observer",
    "Overrides",
    "Pacer",
    "RealTime",
    "Recorder",
    "RunInfo",
    "Scenario",
    "Stateful",
    "StepError",
    "Stream",
    "Table",
    "delayed",
    "dependency_order",
    "is_stateful",
    "open_execution",
    "open_system",
    "read_parameter_set",
]
