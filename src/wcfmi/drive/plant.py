"""The drive client as the ergometer's ``plant``: the swap changes that one component and nothing else.

:class:`DrivePlant` has the step of :mod:`wcfmi.models.base` (``step(state, inputs, h) -> (state, outputs)``)
and the connectors of :class:`~wcfmi.models.motor.MotorPlant` (plus each axis' statusword), so
:func:`wcfmi.ergometer.run` drives it unchanged through :class:`wcfmi.ergometer.DriveErgometerSetup`. It is not
a :class:`~wcfmi.models.base.Model`: a step is an exchange over the bus, and its "state" is the last feedback
(the real state lives in the drive).

Examples
--------
>>> from wcfmi import ergometer
>>> with DriveClient(BusConfig("virtual", "doc"), step=2e-3) as drive:  # doctest: +SKIP
...     run = ergometer.run(ergometer.DriveErgometerSetup(drive=drive), stop_time=2.0, step=2e-3)
"""

from __future__ import annotations

from typing import ClassVar

from wcfmi.drive.client import DriveClient
from wcfmi.drive.feedback import DriveOutputs
from wcfmi.models.base import Signal, signals
from wcfmi.models.motor import MotorInputs, MotorParams


class DrivePlant:
    """The CAN drive behind the ``MotorPlant`` connectors; ``step`` is one lockstep exchange.

    NaN and over-limit commands are not refused here but by the client's supervisor, which quick-stops the
    drive before raising (:class:`~wcfmi.errors.DriveCommandError`).
    """

    Inputs: ClassVar[type[MotorInputs]] = MotorInputs
    Outputs: ClassVar[type[DriveOutputs]] = DriveOutputs
    INPUTS: ClassVar[tuple[Signal, ...]] = signals(MotorInputs)
    OUTPUTS: ClassVar[tuple[Signal, ...]] = signals(DriveOutputs)

    def __init__(self, client: DriveClient) -> None:
        self.client = client
        self.params: MotorParams = client.params

    def initial_state(self) -> DriveOutputs:
        """The drive's feedback at the end of start-up (the drive has the state: it cannot be set from here)."""
        return self.client.feedback

    def step(self, state: DriveOutputs, inputs: MotorInputs | tuple[float, ...], h: float, t: float = 0.0,
             ) -> tuple[DriveOutputs, DriveOutputs]:
        """One exchange with the drive; the new "state" is the feedback."""
        feedback = self.client.step(inputs, h)
        return feedback, feedback

    def outputs(self, state: DriveOutputs) -> DriveOutputs:
        """The feedback is the output."""
        return state
