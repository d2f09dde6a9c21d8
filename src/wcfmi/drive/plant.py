"""The drive client as the ergometer's ``plant``: the swap changes that one component and nothing else.

:class:`DrivePlant` has the stepping contract of :mod:`wcfmi.models.base` and the connectors of
:class:`~wcfmi.models.motor.MotorPlant` (plus each axis' statusword), so :func:`wcfmi.ergometer.run` drives
it unchanged through :class:`DriveErgometerSetup`. Its "state" is the last feedback: the real state lives
in the drive.

Examples
--------
>>> from wcfmi import ergometer
>>> with DriveClient(BusConfig("virtual", "doc"), step=2e-3) as drive:  # doctest: +SKIP
...     run = ergometer.run(DriveErgometerSetup(drive=drive), stop_time=2.0, step=2e-3)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from wcfmi.drive.client import DriveClient
from wcfmi.drive.feedback import DriveOutputs
from wcfmi.ergometer import ErgometerSetup
from wcfmi.models.base import Model
from wcfmi.models.motor import MotorInputs, MotorParams


class DrivePlant(Model[MotorParams, DriveOutputs, MotorInputs, DriveOutputs]):
    """The CAN drive behind the ``MotorPlant`` connectors; ``step`` is one lockstep exchange.

    NaN and over-limit commands are not refused here but by the client's supervisor, which quick-stops the
    drive before raising (:class:`~wcfmi.errors.DriveCommandError`).
    """

    State = DriveOutputs
    Inputs = MotorInputs
    Outputs = DriveOutputs

    def __init__(self, client: DriveClient) -> None:
        super().__init__(client.params)
        self.client = client

    def initial_state(self, **values: float) -> DriveOutputs:
        """The drive's feedback at the end of start-up (``values`` are not accepted: the drive has the state)."""
        if values:
            raise TypeError("DrivePlant.initial_state: the drive's state cannot be set from the master")
        return self.client.feedback

    def step(self, state: DriveOutputs, inputs: MotorInputs | tuple[float, ...], h: float,
             ) -> tuple[DriveOutputs, DriveOutputs]:
        """One exchange with the drive; the new "state" is the feedback."""
        feedback = self.client.step(inputs, h)
        return feedback, feedback

    def advance(self, state: DriveOutputs, inputs: MotorInputs, h: float) -> DriveOutputs:
        """Same as :meth:`step`, for the contract."""
        return self.client.step(inputs, h)

    def outputs(self, state: DriveOutputs) -> DriveOutputs:
        """The feedback is the output."""
        return state


@dataclass(frozen=True)
class DriveErgometerSetup(ErgometerSetup):
    """:class:`~wcfmi.ergometer.ErgometerSetup` with the started ``drive`` in the ``plant``'s place."""

    drive: Any = None

    def models(self) -> dict[str, Model[Any, Any, Any, Any]]:
        """The same components, the plant being :class:`DrivePlant` of :attr:`drive`."""
        if not isinstance(self.drive, DriveClient):
            raise TypeError(f"DriveErgometerSetup.drive = {self.drive!r}: must be a started DriveClient")
        models = super().models()
        models["plant"] = DrivePlant(self.drive)
        return models
