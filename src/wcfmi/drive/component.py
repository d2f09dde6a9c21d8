"""The CAN drive as a master component (:class:`wcfmi.master.component.Component`), and a simulated rig.

:class:`DriveComponent` puts a :class:`~wcfmi.drive.client.DriveClient` behind the master's interface (inputs
and outputs as float arrays, ``do_step``, ``close``); the master does not change. :func:`simulated_rig`
starts the simulated drive on a fresh ``virtual`` bus and gives its configuration: the real code path, end to
end, without hardware (``wcfmi run --plant can --simulated-drive``).

Examples
--------
>>> with simulated_rig() as bus:  # doctest: +SKIP
...     plant = DriveComponent("plant", DriveClient(bus, step=1e-3, physics_input=True))
...     plant.enter_initialization(0.0); plant.exit_initialization(); plant.do_step(0.0, 1e-3)
...     plant.close()
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from numpy.typing import NDArray

from wcfmi.drive.cia402 import state_of
from wcfmi.drive.client import BusConfig, DriveClient
from wcfmi.drive.plant import DrivePlant
from wcfmi.drive.sim import SimulatedDrive
from wcfmi.errors import DriveError, StepError
from wcfmi.models.motor import MotorParams


class DriveComponent:
    """A drive client with the master's component interface (same connectors as the ``MotorPlant`` FMU).

    Parameters
    ----------
    name
        Instance name (``plant``).
    client
        The drive client, not started: :meth:`enter_initialization` starts it (start-up interlocks included).
    """

    def __init__(self, name: str, client: DriveClient) -> None:
        self.name = name
        self.client = client
        self.input_names = tuple(s.name for s in DrivePlant.INPUTS)
        self.input_units = tuple(s.unit for s in DrivePlant.INPUTS)
        self.output_names = tuple(s.name for s in DrivePlant.OUTPUTS)
        self.output_units = tuple(s.unit for s in DrivePlant.OUTPUTS)
        self.input_types, self.output_types = ("Real",) * len(self.input_names), ("Real",) * len(self.output_names)
        self.inputs: NDArray[np.float64] = np.zeros(len(self.input_names))
        self.outputs: NDArray[np.float64] = np.zeros(len(self.output_names))
        self._time = 0.0

    def enter_initialization(self, start_time: float) -> None:
        """Start the drives: configure, read back, enable at zero command."""
        try:
            self.client.start()
        except DriveError as err:
            raise StepError(self.name, None, start_time, "Error", str(err)) from err

    def exit_initialization(self) -> None:
        """Outputs: the drives' feedback after start-up."""
        self.outputs[:] = self.client.feedback

    def do_step(self, time: float, step: float) -> None:
        """The step's first half: ``inputs`` out to the drive with a SYNC; the outputs change at :meth:`collect`.

        ``M_L``/``M_R`` go to the simulated drive only.
        """
        self._time = time
        try:
            self.client.send(self.inputs.tolist(), step)
        except DriveError as err:
            raise StepError(self.name, None, time, "Error", str(err)) from err

    def native_unit(self, offset: int) -> None:
        """None: the drive is stepped from Python (the master's component interface)."""
        return None

    def collect(self) -> None:
        """The step's second half: the outputs from the feedback of the SYNC :meth:`do_step` sent.

        The execution calls it before any component reads the outputs (after the pacer's wait when the
        consumers step first, as the plant's do in the ergometer): the drive's round trip is hidden in the wait.
        """
        try:
            self.outputs[:] = self.client.collect()
        except DriveError as err:
            raise StepError(self.name, None, self._time, "Error", str(err)) from err

    def live_status(self) -> dict[str, str | int]:
        """The supervisor's view for the live view: each axis' CiA 402 state, deadline misses, clamped commands."""
        words = (int(self.client.feedback.statusword_L), int(self.client.feedback.statusword_R))
        states = [getattr(state_of(w), "name", f"0x{w:04x}") for w in words]
        return {"drive": " / ".join(states), "deadline misses": self.client.misses, "clamped": self.client.clamped}

    def close(self) -> None:
        """Make the drives safe and release the bus (idempotent)."""
        self.client.close()


@contextmanager
def simulated_rig(params: MotorParams | None = None) -> Iterator[BusConfig]:
    """A simulated drive on a fresh in-process ``virtual`` bus, for as long as the block runs."""
    # no trailing digits: python-can's BLF writer takes those as the channel number (an unsigned short)
    config = BusConfig("virtual", f"wcfmi-sim-{uuid.uuid4().hex}")
    with SimulatedDrive(config.open(), params=params):
        yield config
