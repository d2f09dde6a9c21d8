"""Feedback PDOs → wheel quantities, for the live client and for a recorded BLF log alike.

:class:`FeedbackDecoder` turns the TPDO payloads of one cycle into :class:`DriveOutputs`; the client uses it on
every cycle and :func:`read_log` replays a BLF log through the same decoder, so both give the same numbers.
The log's layout and scaling are in a JSON sidecar beside it (``run.blf`` → ``run.blf.json``); a run's log is
named after its results file (:func:`log_path_for`).

Examples
--------
>>> rows = read_log("out/run.blf")  # doctest: +SKIP
>>> rows["omega_L"][-1]  # doctest: +SKIP
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import can
import numpy as np
from numpy.typing import NDArray

from wcfmi.drive.cia402 import STATUS_INTERNAL_LIMIT, SYNC_COB_ID, DriveScaling, PdoLayout, wrap_int32
from wcfmi.errors import RecordingError
from wcfmi.models.base import signal, signals
from wcfmi.models.motor import MotorOutputs

_PLANT = {s.name: s for s in signals(MotorOutputs)}


def _plant(name: str) -> Any:
    """The ``MotorPlant`` output ``name``'s own declaration (unit, description), for the drive's same output."""
    declared = _PLANT[name]
    return signal(0.0, declared.unit, declared.description)


class DriveOutputs(NamedTuple):
    """What the drive component reports: the ``MotorPlant`` outputs, then each axis' statusword.

    The plant's outputs are :class:`~wcfmi.models.motor.MotorOutputs`' fields, in their order, with the units and
    descriptions declared there (``tests/test_drive.py`` holds the order).
    """

    omega_L: float = _plant("omega_L")
    omega_R: float = _plant("omega_R")
    theta_L: float = _plant("theta_L")
    theta_R: float = _plant("theta_R")
    tau_m_L: float = _plant("tau_m_L")
    tau_m_R: float = _plant("tau_m_R")
    sat_L: float = _plant("sat_L")
    sat_R: float = _plant("sat_R")
    statusword_L: float = signal(0.0, "1", "left drive's CiA 402 statusword 0x6041 at the last SYNC")
    statusword_R: float = signal(0.0, "1", "right drive's CiA 402 statusword 0x6041 at the last SYNC")


FEEDBACK_DTYPE = np.dtype([("sync", "i8"), *((name, "f8") for name in DriveOutputs._fields)])
"""One row per cycle with feedback: the SYNC's number since start-up, then :class:`DriveOutputs`."""


class FeedbackDecoder:
    """Decodes one cycle's TPDOs of both axes; unwraps the 32-bit position counters across cycles.

    Parameters
    ----------
    tpdos
        Per side (left, right), the TPDO layouts of that axis; together they map 0x6041, 0x606C, 0x6077
        and 0x6064.
    scaling
        Drive units ↔ wheel units.
    """

    def __init__(self, tpdos: Sequence[Sequence[PdoLayout]], scaling: DriveScaling) -> None:
        self.tpdos = [list(side) for side in tpdos]
        self.scaling = scaling
        self.cob_ids = frozenset(layout.cob_id for side in self.tpdos for layout in side)
        self._codecs = [[(layout.cob_id, layout.codec, layout.entries) for layout in side] for side in self.tpdos]
        self._counts: list[int | None] = [None, None]

    def decode(self, rx: Mapping[int, bytes]) -> DriveOutputs:
        """Feedback from the payloads of one cycle, by COB-ID (all of :attr:`cob_ids` present)."""
        s = self.scaling
        sides = []
        for side, codecs in enumerate(self._codecs):
            values: dict[tuple[int, int], Any] = {}
            for cob_id, codec, entries in codecs:
                values.update(zip(entries, codec.unpack(rx[cob_id]), strict=True))
            raw = int(values[(0x6064, 0)])
            last = self._counts[side]
            counts = raw if last is None else last + wrap_int32(raw - wrap_int32(last))
            self._counts[side] = counts
            word = int(values[(0x6041, 0)])
            sides.append((s.velocity_to_wheel(int(values[(0x606C, 0)])), s.counts_to_wheel(counts),
                          s.torque_to_wheel(int(values[(0x6077, 0)])),
                          1.0 if word & STATUS_INTERNAL_LIMIT else 0.0, float(word)))
        (w_L, th_L, tq_L, sat_L, sw_L), (w_R, th_R, tq_R, sat_R, sw_R) = sides
        return DriveOutputs(w_L, w_R, th_L, th_R, tq_L, tq_R, sat_L, sat_R, sw_L, sw_R)

    def to_json(self) -> dict[str, Any]:
        """The layouts and scaling, for the log's sidecar."""
        s = self.scaling
        return {"tpdos": [[layout.to_json() for layout in side] for side in self.tpdos],
                "scaling": {"ratio": s.ratio, "rated_torque_mNm": s.rated_torque_mNm, "counts": s.counts}}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> FeedbackDecoder:
        """Inverse of :meth:`to_json` (a fresh decoder: no position history)."""
        tpdos = [[PdoLayout.from_json(layout) for layout in side] for side in data["tpdos"]]
        return cls(tpdos, DriveScaling(**data["scaling"]))


DEFAULT_LOG = Path("out") / "run.blf"
"""The CAN log of a run without ``--output``."""


def log_path_for(output: str | Path | None) -> Path:
    """The CAN log of a run: named after its results file (``run.csv`` → ``run.blf``), else :data:`DEFAULT_LOG`.

    Two runs with different outputs in one folder keep their own logs; a run that replaces a results file
    replaces its log with it (the results' policy), and says so (``CAN log: ... (replaced)``).
    """
    return Path(output).with_suffix(".blf") if output else DEFAULT_LOG


def sidecar(log_path: Path) -> Path:
    """Where the JSON sidecar of a BLF log lives: ``run.blf`` → ``run.blf.json``."""
    return log_path.with_name(log_path.name + ".json")


def read_log(path: str | Path) -> NDArray[np.void]:
    """Replay a BLF log of a drive run: one :data:`FEEDBACK_DTYPE` row per SYNC whose TPDOs all follow it.

    A SYNC's answer is the TPDOs after it in the log and stamped at or after it, the newest of each COB-ID till
    all are in, as the client takes them (a late TPDO of an earlier SYNC, handled after this one went out, is
    not). A cycle whose TPDOs are incomplete before the next SYNC (a deadline miss) gives no row.
    """
    path = Path(path)
    try:
        meta = json.loads(sidecar(path).read_text())
        decoder = FeedbackDecoder.from_json(meta)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise RecordingError(f"{sidecar(path)}: cannot read the drive log's layout and scaling: {err}") from err
    wanted = decoder.cob_ids
    rows: list[tuple[float, ...]] = []
    sync, since, rx = -1, 0.0, dict[int, bytes]()
    with can.BLFReader(str(path)) as reader:
        for msg in reader:
            if msg.is_error_frame or msg.is_remote_frame:
                continue
            if msg.arbitration_id == SYNC_COB_ID:
                sync, since, rx = sync + 1, msg.timestamp, {}
            elif msg.arbitration_id in wanted and sync >= 0 and msg.timestamp >= since:
                rx[msg.arbitration_id] = bytes(msg.data)
                if len(rx) == len(wanted):
                    rows.append((sync, *decoder.decode(rx)))
                    rx = {}
    return np.array(rows, dtype=FEEDBACK_DTYPE)
