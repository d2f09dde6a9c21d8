"""Build the native FMUs: one reproducible source-code FMU ``<Name>.fmu`` per model that has a kernel.

A native FMU has the interface of the Python FMU of the same model, taken from the same place: its model
description is the Python FMU class's own (:meth:`wcfmi.fmi.slave.ModelSlave.to_xml`) with only what must differ
changed (the GUID, the generation tool, and ``<CoSimulation>``: no execution tool, the C sources listed in
``<SourceFiles>``), and the wrapper's variable table (``<Name>_fmu.c``) is generated from that description and
from the parameter class's metadata (which bounds are strict). The archive holds:

- ``modelDescription.xml``;
- ``sources/``: the shared wrapper ``fmi2_wrapper.c``, the kernel ``<name>.c`` (and any ``<name>_*.c``), the
  generated ``<Name>_fmu.c`` and ``<Name>_layout.h``, and the wcfmi headers. The FMI 2.0 headers are not
  copied: a tool that compiles the sources brings its own (fmpy's build does, from ``fmpy/c-code``), as this
  build does;
- ``resources/``: the recordings the User plays, as tables (:mod:`wcfmi.native.recording`);
- ``binaries/linux64/<Name>.so`` compiled with the system C compiler (strict C99, warnings as errors, IEEE
  arithmetic as Python's, only the ``fmi2*`` functions exported), and ``binaries/win64/<Name>.dll`` when the
  MinGW-w64 cross compiler ``x86_64-w64-mingw32-gcc`` is on PATH (Debian: ``gcc-mingw-w64-x86-64``).

Entries are sorted and time-stamped 1980-01-01, the model description is deterministic and the compiler runs in
the build folder on relative paths, so two builds of the same sources give byte-identical files.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import re
import shutil
import subprocess
import tempfile
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any
from xml.dom.minidom import parseString
from xml.etree.ElementTree import Element, SubElement, fromstring, tostring

import wcfmi
from wcfmi.errors import NativeBuildError
from wcfmi.fmi.builder import FMU_SCRIPTS, BuildProgress, BuildStep, fmu_scripts, write_archive
from wcfmi.fmi.description import GUID_NAMESPACE, Variable
from wcfmi.fmi.slave import ModelSlave
from wcfmi.native import C_SOURCES
from wcfmi.native.kernel import CFLAGS, kernel_sources
from wcfmi.native.layout import Layout, fmu_class, header, layout_of_fmu
from wcfmi.native.recording import resource_files

FMU_CFLAGS = (*CFLAGS, "-fvisibility=hidden")
"""The kernel's flags, and only the ``fmi2*`` functions exported (FMI2_Export), so that two native FMUs in one
process, or a native FMU and the host, share no symbol."""

SANITIZE = ("-O1", "-g", "-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all")
"""Extra flags of a sanitizer build (AddressSanitizer and UndefinedBehaviorSanitizer, any finding fatal)."""

MINGW = "x86_64-w64-mingw32-gcc"
"""The MinGW-w64 cross compiler that builds ``binaries/win64`` when it is on PATH."""

DEFAULT_NATIVE_OUT = Path("build") / "native"
"""Default output folder of the native FMUs (git-ignored): not the Python FMUs' ``build/fmus``, since a native
FMU has the same file name as the Python FMU of its model."""

WRAPPER = "fmi2_wrapper.c"
HEADERS = ("wcfmi_kernel.h", "wcfmi_fmu.h", "wcfmi_py.h")

_TYPES = {"Real": "WC_REAL", "Integer": "WC_INTEGER", "Boolean": "WC_BOOLEAN", "String": "WC_STRING",
          "Enumeration": "WC_INTEGER"}
"""The wrapper's type of each FMI type: an Enumeration is set and got as an Integer (its item's value)."""
_CAUSALITIES = {"parameter": "WC_PARAMETER", "input": "WC_INPUT", "output": "WC_OUTPUT"}


def fmi_headers() -> Path:
    """The folder of the FMI 2.0 headers that fmpy ships (``fmpy/c-code``)."""
    try:
        import fmpy
    except ImportError as err:
        raise NativeBuildError("building a native FMU needs fmpy's FMI headers: pip install 'wcfmi[fmi]'") from err
    folder = Path(fmpy.__file__).parent / "c-code"
    if not (folder / "fmi2Functions.h").is_file():
        raise NativeBuildError(f"no fmi2Functions.h in {folder}")
    return folder


def native_guid(name: str, version: str) -> uuid.UUID:
    """The native FMU's GUID: deterministic, and not the Python FMU's (``uuid5`` of name, version, "native")."""
    return uuid.uuid5(GUID_NAMESPACE, f"{name} {version} native")


def has_kernel(script: str | Path) -> bool:
    """Whether the model of an FMU script has a native kernel (``c/<name>.c``).

    The model name is the name of the script's one class (a thin script's FMU class), read without importing the
    script (importing them all costs seconds: scipy, python-can); a script with several classes is imported.
    """
    tree = ast.parse(Path(script).read_text(encoding="utf-8"))
    classes = [node.name for node in tree.body if isinstance(node, ast.ClassDef)]
    name = classes[0] if len(classes) == 1 else fmu_class(script).__name__
    return (C_SOURCES / f"{re.sub(r'(?<!^)(?=[A-Z])', '_', name).lower()}.c").is_file()  # as Layout.prefix


def native_scripts(folder: Path = FMU_SCRIPTS) -> list[Path]:
    """The FMU scripts of ``folder`` whose model has a kernel, sorted."""
    return [script for script in fmu_scripts(folder) if has_kernel(script)]


# --- the model description: the Python FMU's, with only what must differ changed --------------------------------

def python_description(cls: type[ModelSlave]) -> Element:
    """The model description of the Python FMU class ``cls``, as :func:`wcfmi.fmi.builder.build_fmu` writes it."""
    with tempfile.TemporaryDirectory(prefix="wcfmi_native_") as resources:
        instance = cls(instance_name="build", resources=resources)
        return fromstring(tostring(instance.to_xml(), "UTF-8"))


def native_description(cls: type[ModelSlave], sources: Sequence[str]) -> Element:
    """The Python FMU's model description with the native GUID, generation tool and ``<CoSimulation>``."""
    root = python_description(cls)
    name, version = root.get("modelName", cls.__name__), root.get("version", "")
    root.set("guid", str(native_guid(name, version)))
    root.set("generationTool", f"wcfmi {version} (native C99 FMU)")
    cosim = root.find("CoSimulation")
    if cosim is None:
        raise NativeBuildError(f"{name}: the Python FMU's model description has no <CoSimulation>")
    cosim.clear()
    for key, value in (("modelIdentifier", name), ("needsExecutionTool", "false"),
                       ("canHandleVariableCommunicationStepSize", "true"), ("canInterpolateInputs", "false"),
                       ("canBeInstantiatedOnlyOncePerProcess", "false"), ("canGetAndSetFMUstate", "true"),
                       ("canSerializeFMUstate", "true")):
        cosim.set(key, value)
    files = SubElement(cosim, "SourceFiles")
    for source in sources:
        SubElement(files, "File", {"name": source})
    return root


def description_bytes(root: Element) -> bytes:
    """The model description's text, indented as the Python builder writes it."""
    text: bytes = parseString(tostring(root, "UTF-8")).toprettyxml(indent="  ", encoding="UTF-8")
    return text


# --- the wrapper's variable table: <Name>_fmu.c ----------------------------------------------------------------

def c_string(text: str) -> str:
    """A C string literal of ``text``: ASCII, with every other byte of its UTF-8 as an octal escape."""
    out = []
    for byte in text.encode("utf-8"):
        char = chr(byte)
        if char in '"\\':
            out.append("\\" + char)
        elif 32 <= byte < 127:
            out.append(char)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def _range_text(meta: dict[str, Any]) -> str:
    """The range as :class:`wcfmi.models.base.Parameters` words it in a ParameterError."""
    return " and ".join(f"{op} {meta[key]:g}" for key, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
                        if meta.get(key) is not None)


def _start(element: Element, var: Variable) -> str:
    typed = element.find(var.type)
    text = typed.get("start", "") if typed is not None else ""
    if var.type == "Boolean":
        return "1.0" if text == "true" else "0.0"
    if var.type == "String":
        return "0.0"
    return repr(float(text))


def fmu_source(layout: Layout, cls: type[ModelSlave], root: Element) -> str:
    """The text of ``<Name>_fmu.c``: the native FMU's ``wc_model`` (kernel, GUID, every variable)."""
    metas = {f.name: dict(f.metadata) for f in dataclasses.fields(cls.parameters)}
    table = cls.variable_table()
    elements = root.findall("ModelVariables/ScalarVariable")
    if [e.get("name") for e in elements] != [v.name for v in table]:
        raise NativeBuildError(f"{layout.name}: the model description and the variable table disagree")
    fields = {**{v.name: k for k, v in enumerate(layout.params)}, **{v.name: k for k, v in enumerate(layout.inputs)},
              **{v.name: k for k, v in enumerate(layout.outputs)}}
    lines = [f"/* The variable table of the native {layout.name} FMU, generated by wcfmi.native.build from its model",
             " * description (the Python FMU's): do not edit. */", '#include "wcfmi_fmu.h"', "",
             f"extern const wc_kernel {layout.prefix}_kernel;", ""]
    rows = []
    for vr, (element, var) in enumerate(zip(elements, table, strict=True)):
        # A parameter of the parameter class is checked and named as Python's; an extra one of the FMU class (a
        # table node) by its inclusive bounds.
        where = f"{cls.parameters.__name__ if var.name in metas else cls.__name__}.{var.name}"
        meta = metas.get(var.name) or ({"ge": var.min, "le": var.max, "description": var.description}
                                       if var.causality == "parameter" else {})
        choices = layout.choices.get(var.name, ()) if var.type == "Enumeration" else ()
        if choices:
            lines.append(f"static const char *const choices_{vr}[] = {{{', '.join(map(c_string, choices))}}};")
        typed = element.find(var.type)
        start_text = typed.get("start", "") if typed is not None else ""
        start = _start(element, var)
        lo = meta.get("gt") if meta.get("gt") is not None else meta.get("ge", var.min)
        hi = meta.get("lt") if meta.get("lt") is not None else meta.get("le", var.max)
        if var.type == "String":
            lo = hi = None
        unit = var.unit or str(meta.get("unit", "1"))
        note = str(meta.get("description", var.description))
        rows.append("    {" + ", ".join([
            c_string(var.name), c_string(where), _TYPES[var.type], _CAUSALITIES[var.causality],
            str(fields.get(var.name, -1)), start,
            c_string(start_text) if var.type == "String" else "NULL",
            "1" if lo is not None else "0", "1" if meta.get("gt") is not None else "0",
            "1" if hi is not None else "0", "1" if meta.get("lt") is not None else "0",
            repr(float(lo)) if lo is not None else "0.0", repr(float(hi)) if hi is not None else "0.0",
            c_string(unit), c_string(_range_text(meta) if meta else ""), c_string(note),
            f"choices_{vr}" if choices else "NULL", str(len(choices))]) + "},")
    lines += ["", "static const wc_variable variables[] = {", *rows, "};", "",
              f"static const char *const state_names[] = {{{', '.join(map(c_string, layout.state)) or 'NULL'}}};",
              "", "const wc_model wc_model_of_fmu = {",
              f"    &{layout.prefix}_kernel, {c_string(root.get('guid', ''))},",
              f"    {len(table)}, variables, state_names,", "};", ""]
    return "\n".join(lines)


# --- compiling and packing -------------------------------------------------------------------------------------

def compile_binary(sources: Path, name: str, *, cc: str = "cc", flags: Sequence[str] = FMU_CFLAGS) -> Path:
    """Compile the C files of ``sources`` (one FMU's) into the shared library ``sources/<name>``.

    The compiler runs in ``sources`` on relative names, so the binary does not depend on where it is built (the
    MinGW linker derives a DLL's image base from its file name, and stamps the time unless told not to).
    """
    files = sorted(p.name for p in sources.glob("*.c"))
    windows = "mingw" in Path(cc).name
    command = [cc, *(f for f in flags if not (windows and f == "-fPIC")), "-shared", "-I.", f"-I{fmi_headers()}",
               *files, "-o", name, *(["-static-libgcc", "-Wl,--no-insert-timestamp"] if windows else []), "-lm"]
    done = subprocess.run(command, cwd=sources, capture_output=True, text=True, check=False)
    if done.returncode:
        raise NativeBuildError(f"{name} does not compile ({' '.join(command)}):\n{done.stderr}")
    return sources / name




def build_native_fmu(script: str | Path, out_dir: str | Path = DEFAULT_NATIVE_OUT, *, flags: Sequence[str] = FMU_CFLAGS,
                     windows: bool | None = None) -> Path:
    """Build the native source-code FMU of one FMU script; return ``<out_dir>/<Name>.fmu``.

    Parameters
    ----------
    script
        A thin FMU script of ``fmus/`` whose model has a kernel ``c/<name>.c``.
    out_dir
        Folder of the ``.fmu`` (created if needed).
    flags
        C compiler flags of the binaries (e.g. ``(*FMU_CFLAGS, *SANITIZE)`` for a sanitizer build).
    windows
        Also build ``binaries/win64`` with MinGW-w64 (default: when :data:`MINGW` is on PATH).
    """
    cls = fmu_class(script)
    layout = layout_of_fmu(cls)
    kernel = kernel_sources(layout)
    generated = {f"{layout.name}_layout.h": header(layout)}
    c_files = sorted([WRAPPER, *(p.name for p in kernel), f"{layout.name}_fmu.c"])
    root = native_description(cls, c_files)
    generated[f"{layout.name}_fmu.c"] = fmu_source(layout, cls, root)
    files = {"modelDescription.xml": description_bytes(root), **resource_files(cls)}
    for path in (C_SOURCES / WRAPPER, *kernel, *(C_SOURCES / h for h in HEADERS)):
        files[f"sources/{path.name}"] = path.read_bytes()
    for name, text in generated.items():
        files[f"sources/{name}"] = text.encode("utf-8")
    with tempfile.TemporaryDirectory(prefix="wcfmi_native_") as tmp:
        folder = Path(tmp)
        (folder / "sources").mkdir()
        for arcname, data in files.items():
            if arcname.startswith("sources/"):
                (folder / arcname).write_bytes(data)
        so = compile_binary(folder / "sources", f"{layout.name}.so", flags=flags)
        files[f"binaries/linux64/{layout.name}.so"] = so.read_bytes()
        if windows if windows is not None else shutil.which(MINGW) is not None:
            dll = compile_binary(folder / "sources", f"{layout.name}.dll", cc=MINGW,
                                 flags=[f for f in flags if f not in SANITIZE])
            files[f"binaries/win64/{layout.name}.dll"] = dll.read_bytes()
    return write_archive(Path(out_dir) / f"{layout.name}.fmu", files)


def build_all_native(out_dir: str | Path = DEFAULT_NATIVE_OUT, progress: BuildProgress | None = None, *,
                     scripts: Sequence[str | Path] | None = None, flags: Sequence[str] = FMU_CFLAGS,
                     windows: bool | None = None) -> list[Path]:
    """Build the native FMU of every model of ``fmus/`` that has a kernel (or of ``scripts``); return the paths.

    ``progress`` is called before and after each FMU, as by :func:`wcfmi.fmi.builder.build_all`. A script named
    in ``scripts`` whose model has no kernel is a :class:`~wcfmi.native.layout.NativeBuildError`.
    """
    chosen = [Path(s) for s in scripts] if scripts is not None else native_scripts()
    if not chosen:
        raise NativeBuildError(f"no model of {FMU_SCRIPTS} has a native kernel in {C_SOURCES}")
    built = []
    for index, script in enumerate(chosen, 1):
        if progress is not None:
            progress(BuildStep(index, len(chosen), script))
        start = time.perf_counter()
        built.append(build_native_fmu(script, out_dir, flags=flags, windows=windows))
        if progress is not None:
            progress(BuildStep(index, len(chosen), script, built[-1], time.perf_counter() - start))
    return built


def _inputs_digest(script: Path) -> str:
    """A hash of everything a native FMU is built from: C sources, script, the wcfmi it imports, recordings."""
    digest = hashlib.sha256()
    root = Path(wcfmi.__file__).parent
    recordings = (root / "recordings" / "data").glob("*")
    for path in sorted([*C_SOURCES.glob("*.[ch]"), script, *root.rglob("*.py"), *recordings]):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def ensure_native(scripts: Sequence[str | Path], out_dir: str | Path, progress: BuildProgress | None = None,
                  ) -> dict[str, Path]:
    """The native FMUs of ``scripts`` in ``out_dir`` (a cache), built where missing or made from other sources.

    Returns the FMU path by script stem. Each FMU has a stamp beside it, the hash of what it was built from; the
    binaries are for this platform only (no win64).
    """
    out = Path(out_dir)
    chosen = [Path(s) for s in scripts]
    digests = {script: _inputs_digest(script) for script in chosen}
    stale = [script for script in chosen if _stamped(out, script) != digests[script]]
    found: dict[str, Path] = {}
    for index, script in enumerate(stale, 1):
        if progress is not None:
            progress(BuildStep(index, len(stale), script))
        start = time.perf_counter()
        fmu = build_native_fmu(script, out, windows=False)
        _stamp(out, script).write_text(f"{digests[script]} {fmu.name}\n", encoding="utf-8")
        if progress is not None:
            progress(BuildStep(index, len(stale), script, fmu, time.perf_counter() - start))
    for script in chosen:
        found[script.stem] = out / _stamp(out, script).read_text(encoding="utf-8").split()[1]
    return found


def _stamp(out: Path, script: Path) -> Path:
    return out / f".{script.stem}.stamp"


def _stamped(out: Path, script: Path) -> str | None:
    """The digest that the FMU of ``script`` in ``out`` was built from, if both its stamp and the FMU are there."""
    stamp = _stamp(out, script)
    if not stamp.is_file():
        return None
    digest, _, name = stamp.read_text(encoding="utf-8").strip().partition(" ")
    return digest if (out / name).is_file() else None

