"""Every error wcfmi raises on purpose: one tree under :class:`WcfmiError`.

Each class also inherits the matching built-in, so ``except ValueError`` keeps working for callers that do not
know wcfmi; ``except WcfmiError`` catches them all::

    WcfmiError
    ├── StaleBuildError (ImportError)         a compiled model older than its source
    ├── BuildError (RuntimeError)             an FMU that cannot be built
    │   └── NativeBuildError                  ... its native (C) twin
    ├── DefinitionError (TypeError)           a model, FMU class or setup declared inconsistently
    ├── UnitError (KeyError)                  a unit not in wcfmi.units.UNITS
    ├── ParameterError (ValueError)           a model parameter out of its physical range
    ├── InputError (ValueError)               an input or step NaN, infinite, or time going backwards
    ├── RecordingError (ValueError)           a malformed recorded file
    ├── FmuError (ValueError)                 an FMU asked what it cannot do
    │   ├── FmuTypeError (TypeError)          ... a variable accessed as the wrong type
    │   └── UnknownVariableError (KeyError)   ... no variable of that name
    ├── SspError (ValueError)                 an invalid SSP system, every problem listed
    ├── PackageFileError (OSError)            an SSP package's file that cannot be read or written
    │   ├── MissingFileError (FileNotFoundError)
    │   ├── FolderNotEmptyError (FileExistsError)
    │   └── UnsafePathError (PermissionError)
    ├── ViewError (OSError)                   the live view cannot listen
    ├── MasterError (RuntimeError)            a system that cannot be set up or run
    │   └── StepError                         a component failed at a communication point
    └── DriveError (RuntimeError)             the CAN drive stopped on purpose
        ├── DriveTimeoutError (TimeoutError)
        ├── DriveFaultError
        ├── DriveStateError
        ├── DriveConfigError (ValueError)
        ├── DriveBusError (ConnectionError)
        └── DriveCommandError (ValueError)

:class:`Terminated` is not in the tree: a component that ends the run (FMI's Discard with ``fmi2Terminated``)
ends it normally, and no handler of failures (``except StepError``, ``except WcfmiError``) catches that.
"""

from collections.abc import Iterable
from dataclasses import dataclass


class WcfmiError(Exception):
    """Root of every error that wcfmi raises on purpose."""


class StaleBuildError(WcfmiError, ImportError):
    """A compiled module is older than its source (names both): the build must be redone."""


class BuildError(WcfmiError, RuntimeError):
    """An FMU could not be built (names the script and the reason)."""


class NativeBuildError(BuildError):
    """A native FMU could not be generated or compiled (names the FMU or file and the reason)."""


class DefinitionError(WcfmiError, TypeError):
    """A model, FMU class or setup is declared inconsistently (names the class and the field or table)."""


class UnitError(WcfmiError, KeyError):
    """A unit is not in :data:`wcfmi.units.UNITS` (names the unit)."""

    def __str__(self) -> str:  # the message, not KeyError's repr of it
        return str(self.args[0]) if self.args else ""


class FmuError(WcfmiError, ValueError):
    """An FMU is not what it should be: a model description, a variable set that may not be, a saved state."""


class FmuTypeError(FmuError, TypeError):
    """An FMU variable is accessed as the wrong type (names the value references and their types)."""


class UnknownVariableError(FmuError, KeyError):
    """No FMU variable of that name (names the FMU and the variable)."""

    def __str__(self) -> str:  # the message, not KeyError's repr of it
        return str(self.args[0]) if self.args else ""


class PackageFileError(WcfmiError, OSError):
    """A file of an SSP package cannot be read or written where asked (names the file)."""


class MissingFileError(PackageFileError, FileNotFoundError):
    """A member of an SSP package is not there (names it)."""


class FolderNotEmptyError(PackageFileError, FileExistsError):
    """An SSP archive is unpacked only into an empty folder (names the folder)."""


class UnsafePathError(PackageFileError, PermissionError):
    """An archive member would be written outside the extraction folder (names both)."""


class ParameterError(WcfmiError, ValueError):
    """A model parameter is out of its physical range (names the parameter, its value and unit)."""


class InputError(WcfmiError, ValueError):
    """An input or a time step is not acceptable: NaN, infinite, or time going backwards."""


class RecordingError(WcfmiError, ValueError):
    """A recorded file is malformed or truncated (names the file, line and column)."""


class ViewError(WcfmiError, OSError):
    """The live view cannot serve: its address cannot be listened on (names host, port and the reason)."""


@dataclass(frozen=True)
class Problem:
    """One problem found by a validator: the file, the line (``None`` where no line applies) and a message."""

    file: str
    line: int | None
    message: str

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        return f"{where}: {self.message}"


class SspError(WcfmiError, ValueError):
    """An SSP system is invalid: ``problems`` holds every :class:`Problem` found, not just the first."""

    def __init__(self, problems: Iterable[Problem]) -> None:
        self.problems = tuple(problems)
        count = len(self.problems)
        lines = "".join(f"\n  {problem}" for problem in self.problems)
        super().__init__(f"{count} problem{'s' if count != 1 else ''} in the SSP system:{lines}")


class DriveError(WcfmiError, RuntimeError):
    """The CAN drive was stopped on purpose (quick stop issued); ``samples`` holds every feedback sample recorded.

    ``samples`` is a structured numpy array (see :meth:`wcfmi.drive.client.DriveClient.samples`) or ``None``
    when the error came before the first cycle.
    """

    samples: object = None


class DriveTimeoutError(DriveError, TimeoutError):
    """The drive did not answer in time: feedback PDOs missed, heartbeat lost, boot-up or state change late."""


class DriveFaultError(DriveError):
    """The drive reported a fault: fault bit in the statusword or an EMCY (names the node, code and meaning)."""


class DriveStateError(DriveError):
    """The drive is in a CiA 402 state it should not be in (refused OPERATION ENABLED, unexpected quick stop)."""


class DriveConfigError(DriveError, ValueError):
    """The drive's identity, supported modes or a configuration read-back is not what was asked for."""


class DriveBusError(DriveError, ConnectionError):
    """The CAN bus is unhealthy: the receive thread (Notifier) died, or error frames exceeded the limit."""


class DriveCommandError(DriveError, ValueError):
    """A command was refused: NaN or infinite, or over the configured limit (names the signal, value, unit)."""


class MasterError(WcfmiError, RuntimeError):
    """The co-simulation master: a system cannot be set up or run (names the component and what was expected)."""


class StepError(MasterError):
    """A component failed at a communication point: which component, which variable, when, with what status.

    Attributes
    ----------
    component
        The component's instance name.
    variable
        The variable the failure is about (a non-finite input or output, or the one the FMU's message names),
        or ``None`` where nothing points at one.
    time
        Simulation time of the communication point the failed step started from [s].
    status
        The FMI status name (``Discard``, ``Error``, ``Fatal``) or ``non-finite`` for a NaN output.
    detail
        The component's own message (the last one the FMU logged), if any.
    """

    def __init__(self, component: str, variable: str | None, time: float, status: str, detail: str = "") -> None:
        self.component, self.variable, self.time, self.status, self.detail = component, variable, time, status, detail
        text = f"component {component!r} failed at t = {time:.9g} s with status {status}"
        if variable:
            text += f" (variable {variable!r})"
        if detail:
            text += f": {detail}"
        super().__init__(text)


class Terminated(Exception):  # noqa: N818 - the normal end of a run, not an error
    """A component ended the run normally (FMI 2.0: ``fmi2DoStep`` returned Discard and ``fmi2Terminated`` is true).

    ``time`` is the component's last successful time [s], at which its outputs were read; the master records
    that point and ends the run without an error (:attr:`wcfmi.master.RunInfo.ended_by`). Outside the
    :class:`WcfmiError` tree: not a failure. ``step_end``: the component completed its step and asks to end
    there (FMI 3.0: ``terminateSimulation``), so the master records the point at its own time for the step's end.
    ``flag``: what said so, in the FMI version's words (``fmi3DoStep's terminateSimulation``,
    ``fmi3UpdateDiscreteStates' terminateSimulation``, ...); by default ``fmi2Terminated``, or
    ``terminateSimulation`` for a ``step_end``.
    """

    def __init__(self, component: str, time: float, detail: str = "", *, step_end: bool = False,
                 flag: str | None = None) -> None:
        self.component, self.time, self.detail, self.step_end = component, time, detail, step_end
        self.flag = flag or ("terminateSimulation" if step_end else "fmi2Terminated")
        super().__init__(f"component {component!r} ended the run at t = {time:.9g} s ({self.flag})")
