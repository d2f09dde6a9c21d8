"""Native FMUs: every model also as a C99 FMU that any FMI tool loads without Python.

The Python model stays the reference and the test oracle; its C twin (a *kernel*, ``c/<name>.c``, the contract
in ``c/wcfmi_kernel.h``) must equal it. Both FMUs get their interface from the same table, the Python FMU's
variable table (:meth:`wcfmi.fmi.slave.ModelSlave.variable_table`): :mod:`wcfmi.native.layout` writes from it the
C layout of each kernel's parameters, state, inputs and outputs.
"""

from pathlib import Path

C_SOURCES = Path(__file__).parent / "c"
"""The C sources of the native FMUs (kernels and the shared FMI wrapper)."""
