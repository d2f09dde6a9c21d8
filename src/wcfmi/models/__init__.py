"""Pure physics of the ergometer and the virtual wheelchair: no FMI, no I/O.

Every model follows the stepping contract of :mod:`wcfmi.models.base`. An install compiles the stepping
models with mypyc (``setup.py``; ``WCFMI_PURE=1`` opts out); FMUs carry and run the same sources as plain
Python. Importing :mod:`wcfmi` refuses a compiled model older than its source (a file check, so not here).
"""
