"""Build hook: compile the models' hot paths with mypyc (set WCFMI_PURE=1 for a pure-Python install).

The compiled modules are the same sources, type-checked by mypy and translated to C; every other module, and
every FMU (which carries the pure sources), runs them as plain Python.
"""

import os

from setuptools import setup

KERNELS = [f"src/wcfmi/models/{name}.py" for name in (
    "base", "wheelchair", "caster", "motor", "compensator", "biofeedback", "hand", "pushrim",
    "propulsion/synthetic", "propulsion/playback",
)]

if os.environ.get("WCFMI_PURE"):
    ext_modules = []
else:
    from mypyc.build import mypycify

    ext_modules = mypycify(KERNELS, opt_level="3")

setup(ext_modules=ext_modules)
