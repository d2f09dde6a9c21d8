"""The recordings a native ``User`` FMU carries: each of :data:`wcfmi.recordings.playback.BUNDLED` as a table.

The Python User FMU reads its SmartWheel CSV when initialization ends; the C kernel (``c/user.c``) reads, from
the FMU's ``resources/``, the same samples already parsed: ``<name>.wctable``, the 8 bytes ``WCTABLE1``, the rows
and columns as little-endian unsigned 64-bit integers, then the rows of little-endian doubles: time [s], Mz [N.m],
Fx, Fy, Fz [N] and |F| [N] (:func:`~wcfmi.recordings.playback.read_kinetics`, the exact doubles Python plays), so
that both play the same numbers. The recording's licence and notice travel beside it.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from wcfmi.fmi.slave import ModelSlave
from wcfmi.recordings.playback import BUNDLED, RECORDING_CHOICES, bundled_recording, read_kinetics

TABLE_MAGIC = b"WCTABLE1"


def recording_table(path: str | Path) -> bytes:
    """The table file of a SmartWheel recording (module docstring)."""
    time, kinetics = read_kinetics(path)
    rows = np.column_stack([time, kinetics]).astype("<f8")
    return TABLE_MAGIC + struct.pack("<QQ", *rows.shape) + rows.tobytes()


def resource_files(cls: type[ModelSlave]) -> dict[str, bytes]:
    """The ``resources/`` files of the native FMU of ``cls``, by their path in the archive.

    For a model that plays recordings (a ``recording`` parameter whose items are
    :data:`~wcfmi.recordings.playback.RECORDING_CHOICES`), the tables and licence of those it carries; none for
    the others.
    """
    if not any(v.name == "recording" and v.items == RECORDING_CHOICES for v in cls.variable_table()):
        return {}
    files = {f"resources/{name}.wctable": recording_table(bundled_recording(csv)) for name, csv in BUNDLED.items()}
    for text in ("LICENSE.txt", "NOTICE.txt"):
        files[f"resources/{text}"] = bundled_recording(text).read_bytes()
    return files
