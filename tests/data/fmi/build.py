"""Compile the C test FMUs of this folder (frame.c + one model) into ``.fmu`` archives (tests/test_fmi_types.py)."""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

HERE = Path(__file__).parent
MODELS = {"Types": "types.c", "Stair": "stair.c", "Types3": "types3.c", "Ball3": "ball3.c"}
"""FMU name (its model description ``NAME.xml``, model identifier NAME) -> its C model."""
FRAMES = {"Types3": ("frame3.c", "frame3_stubs.c"), "Ball3": ("frame3.c", "frame3_stubs.c")}
"""The FMI 3.0 models' frame (the rest are FMI 2.0, on frame.c)."""


def build(name: str, out: Path) -> Path:
    """``out/NAME.fmu``, compiled with gcc against fmpy's FMI 2.0 or 3.0 headers."""
    import fmpy

    gcc = shutil.which("gcc")
    if gcc is None:
        raise FileNotFoundError("gcc is needed to build the C test FMUs")
    headers = Path(fmpy.__file__).parent / "c-code"
    library = out / f"{name}.so"
    warnings = ["-Wall", "-Werror", "-Wno-unused-parameter", "-Wno-unused-variable", "-Wno-format-truncation"]
    subprocess.run([gcc, "-shared", "-fPIC", "-O1", *warnings, "-I", str(headers), "-I", str(HERE),
                    *(str(HERE / frame) for frame in FRAMES.get(name, ("frame.c",))), str(HERE / MODELS[name]),
                    "-lm", "-o", str(library)], check=True)
    fmu = out / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.write(HERE / f"{name}.xml", "modelDescription.xml")
        archive.write(library, f"binaries/{'x86_64-linux' if name in FRAMES else 'linux64'}/{name}.so")
    return fmu
