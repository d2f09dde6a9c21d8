"""The C++ block formatter of results CSV files (``_csvformat.cpp``): see :func:`wcfmi.results.format_rows`."""

import numpy as np
from numpy.typing import NDArray

def format_block(rows: NDArray[np.float64], integral: NDArray[np.bool_] | None = None, /) -> bytes | None:
    """CSV lines of a C-contiguous 2-D float64 block, each value as ``repr`` writes it, the GIL released.

    The columns where ``integral`` is true are written as integers where whole; None when such a value is 2**63
    or more (``int()`` of it is left to Python).
    """


def write_block(fd: int, rows: NDArray[np.float64], integral: NDArray[np.bool_] | None = None, /) -> bool | None:
    """:func:`format_block`'s lines written to the file descriptor ``fd`` (True), the GIL released throughout.

    None, with nothing written, where :func:`format_block` gives None.
    """
