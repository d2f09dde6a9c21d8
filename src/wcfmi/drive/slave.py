"""The base of the CAN proxy FMU: the CiA 402 drive pair over CAN behind the ``MotorPlant`` FMU's connectors.

:class:`DriveSlave` is a :class:`~wcfmi.fmi.slave.ModelSlave` whose model tables are those of
:class:`~wcfmi.models.motor.MotorPlant` (so its parameters, inputs and outputs, value references included, are
the ``MotorPlant`` FMU's, and it drops into that FMU's place), plus the bus parameters and each axis'
statusword. A step is not a model step but one lockstep exchange of a :class:`~wcfmi.drive.client.DriveClient`.

Life cycle, and why:

- ``fmi2ExitInitializationMode``: the parameters are checked (the bus ones included: a python-can interface,
  a channel, two distinct node ids), the bus is opened once and closed again (a missing adapter is an Error
  here, naming interface and channel), and with ``simulated_drive`` the simulated drive is started on it.
- The first ``fmi2DoStep`` runs the start-up interlocks (boot-up, identity, configuration with read-back,
  enable at zero command). Not earlier, because the drive cycle 0x1006, written and read back there, is the
  communication step size, which FMI 2.0 gives only in ``fmi2DoStep``; and because an axis enabled at the end
  of initialization would sit without a SYNC or a master heartbeat until the host's first step, which a host
  may delay past the drives' heartbeat consumer (100 ms): the drive would stop itself.
- Every ``fmi2DoStep``: one exchange, the step size being the drive cycle (another step size is an Error).
- Any failure: the client has quick-stopped the drive; the FMU then shuts the link down (ramp or quick stop,
  disable, PRE-OPERATIONAL, bus released), logs the cause with status Error and refuses every later step
  (pythonfmu 0.7.0 returns ``fmi2Discard`` then, see :mod:`wcfmi.fmi.slave`). Nothing is re-enabled.
- ``fmi2Terminate``, ``fmi2FreeInstance`` (the instance's finalizer) and the end of the host process: the same
  controlled shutdown, once.

The FMU state cannot be saved or restored (the state is in the drive): the model description says so.
"""

from __future__ import annotations

import math
import uuid
import weakref
from collections.abc import Mapping
from typing import Any

import can
from pythonfmu.enums import Fmi2Status

from wcfmi.drive.client import DriveClient
from wcfmi.drive.config import BusConfig, SafetyConfig
from wcfmi.drive.sim import SimulatedDrive
from wcfmi.errors import DriveBusError, DriveError, DriveStateError, ParameterError
from wcfmi.fmi.description import Variable
from wcfmi.fmi.slave import ModelSlave
from wcfmi.models.motor import MotorParams, MotorPlant

SIMULATED_SAFETY = SafetyConfig(feedback_timeout=0.05, drive_heartbeat_timeout=0.3, master_heartbeat_timeout=0.3)
"""Deadlines with the in-process simulated drive, which shares the host's GIL (as ``wcfmi run --simulated-drive``)."""

_REAL_SAFETY = SafetyConfig()

BUS_VARIABLES = (
    Variable("interface", "parameter", "String", None, "python-can interface (socketcan, pcan, kvaser, vector, "
             "virtual, udp_multicast, ...)", "virtual"),
    Variable("channel", "parameter", "String", None, "python-can channel (can0, PCAN_USBBUS1, ...); empty with "
             "simulated_drive: a fresh in-process virtual bus", ""),
    Variable("bitrate", "parameter", "Integer", None, "bit rate [bit/s] where the interface takes one; 0: the "
             "interface's default", 0, 0.0),
    Variable("node_id_L", "parameter", "Integer", None, "CANopen node id of the left axis", 1, 1.0, 127.0),
    Variable("node_id_R", "parameter", "Integer", None, "CANopen node id of the right axis", 2, 1.0, 127.0),
    Variable("simulated_drive", "parameter", "Boolean", None, "start the simulated CiA 402 drive on the bus in "
             "this process (offline end-to-end path; it receives the hand moments M_L, M_R as object 0x2100)",
             False),
    Variable("can_log", "parameter", "String", None, "BLF log of every frame on the bus (with a JSON sidecar); "
             "empty: no log", ""),
    Variable("feedback_timeout", "parameter", "Real", "s", "per-cycle deadline for both axes' feedback PDOs; 0: "
             "5 ms, or 50 ms with the simulated drive", 0.0, 0.0),
    Variable("heartbeat_timeout", "parameter", "Real", "s", "largest age of a drive's heartbeat, and the drives' "
             "consumer time of this master's heartbeat; 0: 100 ms, or 300 ms with the simulated drive", 0.0, 0.0),
)
"""The bus parameters, after the ``MotorPlant`` parameters, inputs and outputs."""

STATUS_VARIABLES = (
    *(Variable(f"statusword_{side}", "output", "Integer", None, f"{name} drive's CiA 402 statusword 0x6041 at "
               "the last SYNC", 0) for side, name in (("L", "left"), ("R", "right"))),
    Variable("deadline_misses", "output", "Integer", None, "feedback deadlines missed so far (the outputs of such "
             "a step are the previous ones)", 0),
)
"""Diagnostic outputs beyond the ``MotorPlant`` connectors."""


def bus_config(values: Mapping[str, Any]) -> BusConfig:
    """The bus of the FMU's parameters (``ParameterError`` naming the parameter and its value if wrong)."""
    interface, channel = str(values["interface"]), str(values["channel"])
    if interface not in can.interfaces.VALID_INTERFACES:
        raise ParameterError(f"interface = {interface!r}: not a python-can interface (one of: "
                             f"{', '.join(sorted(can.interfaces.VALID_INTERFACES))})")
    if not channel.strip():
        if not values["simulated_drive"]:
            raise ParameterError(f"channel = {channel!r}: a channel is needed (can0, PCAN_USBBUS1, ...), unless "
                                 "simulated_drive starts a simulated drive on a fresh virtual bus")
        if interface != "virtual":
            raise ParameterError(f"channel = {channel!r}: a fresh bus is made for the simulated drive only with "
                                 f"interface = 'virtual', not {interface!r}")
        channel = f"wcfmi-fmu-{uuid.uuid4().hex}"  # no trailing digits: python-can's BLF channel number
    bitrate, ids = int(values["bitrate"]), (int(values["node_id_L"]), int(values["node_id_R"]))
    if bitrate < 0:
        raise ParameterError(f"bitrate = {bitrate}: must be >= 0 (0: the interface's default)")
    for name, node_id in zip(("node_id_L", "node_id_R"), ids, strict=True):
        if not 1 <= node_id <= 127:
            raise ParameterError(f"{name} = {node_id}: a CANopen node id is 1 to 127")
    if ids[0] == ids[1]:
        raise ParameterError(f"node_id_L = node_id_R = {ids[0]}: the two axes need distinct node ids")
    return BusConfig(interface, channel, bitrate=bitrate or None, node_ids=ids)


def safety_config(values: Mapping[str, Any]) -> SafetyConfig:
    """The supervisor's deadlines: the parameters, or the defaults for a real or the simulated drive."""
    base = SIMULATED_SAFETY if values["simulated_drive"] else _REAL_SAFETY
    feedback, heartbeat = float(values["feedback_timeout"]), float(values["heartbeat_timeout"])
    for name, value in (("feedback_timeout", feedback), ("heartbeat_timeout", heartbeat)):
        if not math.isfinite(value) or value < 0.0:
            raise ParameterError(f"{name} = {value!r} s: must be >= 0 (0: the default)")
    return SafetyConfig(feedback_timeout=feedback or base.feedback_timeout,
                        drive_heartbeat_timeout=heartbeat or base.drive_heartbeat_timeout,
                        master_heartbeat_timeout=heartbeat or base.master_heartbeat_timeout)


def check_bus(config: BusConfig) -> None:
    """Open the bus once and close it: a missing adapter or a wrong channel fails here, named."""
    try:
        config.open().shutdown()
    except (can.CanError, OSError, ValueError, ImportError) as err:
        raise DriveBusError(f"cannot open the CAN bus interface = {config.interface!r}, channel = "
                            f"{config.channel!r}: {type(err).__name__}: {err}") from err


class DriveSession:
    """What one FMU instance holds on the bus: the simulated drive (optional) and the client (once started).

    It holds no reference to the FMU instance, so that the instance's finalizer can close it.
    """

    def __init__(self, config: BusConfig, params: MotorParams, safety: SafetyConfig, *, simulated: bool,
                 log: str) -> None:
        self.config, self.params, self.safety = config, params, safety
        self.simulated, self.log = simulated, log
        self.sim: SimulatedDrive | None = None
        self.client: DriveClient | None = None
        self.closed = False

    def open(self) -> None:
        """Check the bus; start the simulated drive on it when asked."""
        check_bus(self.config)
        if self.simulated:
            try:
                self.sim = SimulatedDrive(self.config.open(), node_ids=self.config.node_ids, params=self.params)
            except (can.CanError, OSError) as err:
                raise DriveBusError(f"cannot start the simulated drive on {self.config.channel!r}: {err}") from err

    def start(self, step: float) -> DriveClient:
        """The start-up interlocks, with the communication step as the drive cycle (0x1006)."""
        client = DriveClient(self.config, params=self.params, step=step, safety=self.safety,
                             physics_input=self.simulated, log_path=self.log or None)
        self.client = client
        client.start()
        return client

    def close(self) -> None:
        """The controlled shutdown (idempotent): the client's ramp/quick stop/disable, then the simulated drive."""
        if self.closed:
            return
        self.closed = True
        try:
            if self.client is not None:
                self.client.close()
        finally:
            if self.sim is not None:
                self.sim.close()


class DriveSlave(ModelSlave):
    """An FMU of the CAN drive pair with the ``MotorPlant`` FMU's variables (subclass it in a thin script)."""

    model = MotorPlant
    parameters = MotorParams
    boolean_outputs = frozenset({"sat_L", "sat_R"})
    step_size = 1e-3

    @classmethod
    def extra_variables(cls) -> tuple[Variable, ...]:
        """The bus parameters and the diagnostic outputs (statuswords, deadline misses)."""
        return (*BUS_VARIABLES, *STATUS_VARIABLES)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._session: DriveSession | None = None
        self._client: DriveClient | None = None
        self._terminated = False
        self._status_vrs = [self._vr[v.name] for v in STATUS_VARIABLES[:2]]
        self._misses_vr = self._vr["deadline_misses"]

    def to_xml(self, model_options: Mapping[str, str] | None = None) -> Any:
        """The model description: no FMU state (it lives in the drive), a fixed step (the drive cycle)."""
        return super().to_xml({"canGetAndSetFMUstate": "false", "canSerializeFMUstate": "false",
                               "canHandleVariableCommunicationStepSize": "false", **(model_options or {})})

    # --- initialization: parameters and bus checked, simulated drive started -----------------------------

    def exit_initialization_mode(self) -> None:
        """Check the parameters and the bus; start the simulated drive if asked (the drive is enabled later)."""
        super().exit_initialization_mode()
        if self._failure is not None:
            return
        try:
            values = {v.name: self.value(v.name) for v in BUS_VARIABLES}
            motor = MotorParams(**self.parameter_values())  # type: ignore[arg-type]
            session = DriveSession(bus_config(values), motor, safety_config(values),
                                   simulated=bool(values["simulated_drive"]), log=str(values["can_log"]))
            self._session = session
            weakref.finalize(self, session.close)  # fmi2FreeInstance, or the host exiting without it
            session.open()
        except Exception as err:
            self._model = None
            self._shutdown()
            self._fail("initialization failed", err)

    # --- the step: one lockstep exchange ---------------------------------------------------------------

    def do_step(self, current_time: float, step_size: float) -> bool:
        """One exchange with the drive (the first one after the start-up interlocks); False on any failure."""
        try:
            refusal = self._refusal(current_time)
            if refusal is not None:
                self._report(Fmi2Status.error, refusal)
                return False
            client = self._client or self._start(step_size)
            inputs = self._values[self._inputs.start:self._inputs.stop]
            feedback = client.step(inputs, step_size)  # type: ignore[arg-type]  # input slots hold floats
        except DriveError as err:
            self._stop(f"the drive was stopped at t = {current_time!r} s", err)
            return False
        except Exception as err:
            self._stop(f"exception at t = {current_time!r} s", err)
            return False
        self._time = current_time + step_size
        self._write_feedback(feedback)
        self._values[self._misses_vr] = client.misses
        return True

    def _refusal(self, current_time: float) -> str | None:
        if self._failure is not None:
            return (f"step refused at t = {current_time!r} s: the instance is in the error state after "
                    f"{self._failure}; the drive is not re-enabled automatically: free the instance")
        if self._terminated:
            return f"step refused at t = {current_time!r} s: the instance was terminated"
        if self._session is None or self._model is None:
            return "step refused: initialization has not ended"
        return None

    def _start(self, step_size: float) -> DriveClient:
        if self._session is None:
            raise DriveStateError("the drive is started by the first step after initialization, not before")
        self._client = client = self._session.start(step_size)
        self._write_feedback(client.feedback)
        return client

    def _write_feedback(self, feedback: tuple[float, ...]) -> None:
        n = len(MotorPlant.OUTPUTS)
        self._write_outputs(tuple(feedback[:n]))
        for vr, word in zip(self._status_vrs, feedback[n:], strict=True):
            self._values[vr] = int(word)

    def _stop(self, where: str, err: BaseException) -> None:
        """After a failure: the controlled shutdown first, then the error state and its log message."""
        self._shutdown()
        self._fail(where, err)

    def _shutdown(self) -> None:
        session, self._session = self._session, None
        if session is not None:
            try:
                session.close()
            except Exception as err:
                self._report(Fmi2Status.error, f"the shutdown of the drive was incomplete: {type(err).__name__}: "
                             f"{err}")

    def terminate(self) -> None:
        """The controlled shutdown: ramp to zero, quick stop, disable, PRE-OPERATIONAL; the bus released."""
        self._terminated = True
        self._shutdown()

    # --- no FMU state: it lives in the drive ---------------------------------------------------------------

    def _get_fmu_state(self) -> dict[str, Any]:
        """Refused: the drive's state cannot be saved."""
        self._report(Fmi2Status.error, "the FMU state cannot be saved: the state is in the drive")
        return {"error": "the state of a CAN drive cannot be saved"}

    def _set_fmu_state(self, state: Mapping[str, Any]) -> None:
        """Refused: the drive's state cannot be restored."""
        self._fail("set_fmu_state", DriveError("the state of a CAN drive cannot be restored"))
