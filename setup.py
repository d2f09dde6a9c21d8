"""Build hook: compile the models' hot paths with mypyc, and the results' CSV formatter (set WCFMI_PURE=1 for a
pure-Python install).

The compiled modules are the same sources, type-checked by mypy and translated to C; every other module, and
every FMU (which carries the pure sources), runs them as plain Python. ``wcfmi._csvformat`` (C) formats result
blocks with the GIL released; it is optional: without it, or where it fails to build, :mod:`wcfmi.results`
formats in Python.
"""

import os
from fractions import Fraction
from pathlib import Path

from setuptools import Extension, setup

KERNELS = [f"src/wcfmi/models/{name}.py" for name in (
    "base", "wheelchair", "caster", "motor", "compensator", "biofeedback", "hand", "pushrim",
    "propulsion/synthetic", "propulsion/playback",
)]

K_MIN, K_MAX = -324, 292
"""The decimal exponents k = floor(log10(2^q)) of every double's binary exponent q (-1074 .. 971)."""


def pow10_table(folder: Path) -> Path:
    """Write ``wcfmi_pow10.h``: for each k, g = floor(10^-k 2^(125 - r)) + 1 (r = floor(log2(10^-k))), in two
    63-bit halves, the multipliers of the formatter's Schubfach (``src/wcfmi/_csvformat.c``)."""
    rows = []
    for k in range(K_MIN, K_MAX + 1):
        r = (-k * 913124641741) >> 38  # the formatter's floor(log2(10^-k)), exact over this range
        num, den = (10**-k, 1) if k <= 0 else (1, 10**k)
        num, den = (num << 125 - r, den) if r <= 125 else (num, den << r - 125)
        g = num // den + 1
        if not (Fraction(2) ** r <= Fraction(10) ** -k < Fraction(2) ** (r + 1) and 2**125 <= g < 2**126):
            raise SystemExit(f"setup.py: 10^{-k}: r = {r}, g = {g:#x}: not floor(log2(10^{-k})), or not of 126 bits")
        rows.append(f"    {{UINT64_C({g >> 63:#018x}), UINT64_C({g & (2**63 - 1):#018x})}}, /* k = {k} */")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "wcfmi_pow10.h"
    text = (f"/* Written by setup.py (pow10_table): do not edit. */\n#define K_MIN ({K_MIN})\n"
            f"static const uint64_t G[{K_MAX - K_MIN + 1}][2] = {{\n" + "\n".join(rows) + "\n};\n")
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)
    return path


GENERATED = Path("build") / "csvformat"
CSV_FORMAT = Extension(
    "wcfmi._csvformat", ["src/wcfmi/_csvformat.c"], include_dirs=[str(GENERATED)], optional=True,
    extra_compile_args=["/O2"] if os.name == "nt" else ["-O2"],
)

if os.environ.get("WCFMI_PURE"):
    ext_modules = []
else:
    from mypyc.build import mypycify

    pow10_table(GENERATED)
    ext_modules = [*mypycify(KERNELS, opt_level="3"), CSV_FORMAT]

setup(ext_modules=ext_modules)
