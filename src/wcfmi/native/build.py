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
- ``binaries/<platform>/<Name>.<so|dll|dylib>`` for every platform of :data:`PLATFORMS` that a toolchain is here
  for (:func:`plan_platforms`): x86_64 Linux on glibc 2.17 or later, aarch64 Linux, x86_64 Windows, x86_64 and arm64
  macOS, compiled with zig's ``cc`` (the ``ziglang`` package) and, for win64, MinGW-w64's
  ``x86_64-w64-mingw32-gcc`` where it is on PATH; strict C99, warnings as errors, IEEE arithmetic as Python's,
  only the ``fmi2*`` functions exported. ``portable=False`` builds this machine's binary only, with its ``cc``
  (``zig_host``: with zig for glibc 2.17, where ziglang is installed, as ``wcfmi run --native``'s twins are).
  An FMI 2.0 FMU's ``darwin64`` binary is universal (:func:`fat_macho`: its x86_64 and arm64 slices), since FMI
  2.0 hosts on Apple silicon look for it there (fmpy does: FMPy issue 395).

The same table and kernel also give the FMI 3.0 FMU and, for a continuous model, Model Exchange
(:mod:`wcfmi.native.variants`: ``build_native_fmu(..., variant=...)``, :func:`build_all_variants`).


Entries are sorted and time-stamped 1980-01-01, the model description is deterministic and each compiler runs in
a build folder of its own on relative paths, without debug information, so two builds of the same sources give
byte-identical files.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import re
import shutil
import struct
import subprocess
import tempfile
import time
import uuid
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import partial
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
from wcfmi.native.kernel import CFLAGS, kernel_counts, kernel_sources
from wcfmi.native.layout import Layout, fmu_class, header, layout_of_fmu
from wcfmi.native.recording import resource_files
from wcfmi.native.variants import (
    TIME,
    VARIANTS,
    Local,
    add_locals,
    add_model_exchange,
    build_description,
    fmi3_description,
    locals_of,
)

FMU_CFLAGS = (*CFLAGS, "-fvisibility=hidden")
"""The kernel's flags, and only the ``fmi2*`` functions exported (FMI2_Export), so that two native FMUs in one
process, or a native FMU and the host, share no symbol."""

SANITIZE = ("-O1", "-g", "-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all")
"""Extra flags of a sanitizer build (AddressSanitizer and UndefinedBehaviorSanitizer, any finding fatal)."""

MINGW = "x86_64-w64-mingw32-gcc"
"""The MinGW-w64 cross compiler that builds ``binaries/win64`` when it is on PATH (before zig: zig's first build
for Windows compiles the whole MinGW-w64 C runtime)."""

DEFAULT_NATIVE_OUT = Path("build") / "native"
"""Default output folder of the native FMUs (git-ignored): not the Python FMUs' ``build/fmus``, since a native
FMU has the same file name as the Python FMU of its model."""

WRAPPER = "fmi2_wrapper.c"
HEADERS = ("wcfmi_kernel.h", "wcfmi_fmu.h", "wcfmi_py.h", "wcfmi_resources.h")

_TYPES = {"Real": "WC_REAL", "Integer": "WC_INTEGER", "Boolean": "WC_BOOLEAN", "String": "WC_STRING",
          "Enumeration": "WC_INTEGER"}
"""The wrapper's type of each FMI type: an Enumeration is set and got as an Integer (its item's value)."""
_CAUSALITIES = {"parameter": "WC_PARAMETER", "input": "WC_INPUT", "output": "WC_OUTPUT"}


@dataclasses.dataclass(frozen=True)
class NativeFmu:
    """One native FMU built: where, of which model and variant, what it runs as, for which platforms."""

    path: Path
    model: str
    standard: str
    """The FMI version, ``"2.0"`` or ``"3.0"``."""
    kinds: str
    """``CS`` or ``CS+ME``."""
    platforms: tuple[str, ...]

    def summary(self) -> str:
        """One line: ``Wheelchair: FMI 3.0 CS+ME x86_64-linux -> build/native/fmi3/Wheelchair.fmu``."""
        return f"{self.model}: FMI {self.standard} {self.kinds} {' '.join(self.platforms)} -> {self.path}"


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


def native_guid(name: str, version: str, variant: str = "fmi2") -> uuid.UUID:
    """The native FMU's GUID: deterministic, and not the Python FMU's.

    ``uuid5`` of name, version, "native", and the variant unless FMI 2.0 co-simulation.
    """
    return uuid.uuid5(GUID_NAMESPACE, f"{name} {version} native" + ("" if variant == "fmi2" else f" {variant}"))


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


def native_description(cls: type[ModelSlave], sources: Sequence[str], variant: str = "fmi2") -> Element:
    """The Python FMU's model description with the native GUID, generation tool and ``<CoSimulation>``."""
    root = python_description(cls)
    name, version = root.get("modelName", cls.__name__), root.get("version", "")
    root.set("guid", str(native_guid(name, version, variant)))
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


def fmu_source(layout: Layout, cls: type[ModelSlave], root: Element, extra: Sequence[Local] = ()) -> str:
    """The text of ``<Name>_fmu.c``: the native FMU's ``wc_model`` (kernel, GUID, every variable).

    ``extra``: the variables after the Python FMU's (Model Exchange's states, derivatives, event indicators, time).
    """
    metas = {f.name: dict(f.metadata) for f in dataclasses.fields(cls.parameters)}
    table = cls.variable_table()
    elements = root.findall("ModelVariables/ScalarVariable")
    if [e.get("name") for e in elements] != [v.name for v in table] + [local.name for local in extra]:
        raise NativeBuildError(f"{layout.name}: the model description and the variable table disagree")
    fields = {**{v.name: k for k, v in enumerate(layout.params)}, **{v.name: k for k, v in enumerate(layout.inputs)},
              **{v.name: k for k, v in enumerate(layout.outputs)}}
    lines = [f"/* The variable table of the native {layout.name} FMU, generated by wcfmi.native.build from its model",
             " * description (the Python FMU's): do not edit. */", '#include "wcfmi_fmu.h"', "",
             f"extern const wc_kernel {layout.prefix}_kernel;", ""]
    rows = []
    for vr, (element, var) in enumerate(zip(elements[:len(table)], table, strict=True)):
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
    rows += ["    {" + ", ".join([c_string(local.name), c_string(f"{cls.__name__}.{local.name}"), "WC_REAL", local.kind,
                                  str(local.field), "0.0", "NULL", "0", "0", "0", "0", "0.0", "0.0",
                                  c_string(local.unit or "1"), '""', c_string(local.description), "NULL", "0"]) + "},"
             for local in extra]
    lines += ["", "static const wc_variable variables[] = {", *rows, "};", "",
              f"static const char *const state_names[] = {{{', '.join(map(c_string, layout.state)) or 'NULL'}}};",
              "", "const wc_model wc_model_of_fmu = {",
              f"    &{layout.prefix}_kernel, {c_string(root.get('guid', ''))},",
              f"    {len(rows)}, variables, state_names,", "};", ""]
    return "\n".join(lines)


# --- compiling and packing -------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Platform:
    """A platform the native FMUs are built for: its ``binaries/`` folder, what it is, zig's target, the suffix.

    The FMI 2.0 names (``linux64``, ``win64``, ``darwin64``: x86_64) where FMI 2.0 has one, else the FMI 3.0
    platform tuple that FMI 2.0.4 §2.3 prescribes for every other platform (``aarch64-linux``, ``aarch64-darwin``).
    """

    folder: str
    description: str
    zig_target: str
    suffix: str
    fmi3_folder: str
    """The FMI 3.0 platform tuple (``x86_64-linux``, ...): the folder of an FMI 3.0 FMU's binary."""

    def folder_for(self, standard: str) -> str:
        """The ``binaries/`` folder of an FMI ``standard`` (``"2.0"`` or ``"3.0"``) FMU."""
        return self.fmi3_folder if standard == "3.0" else self.folder


PLATFORMS = (
    Platform("linux64", "x86_64 Linux, glibc 2.17 or later", "x86_64-linux-gnu.2.17", ".so", "x86_64-linux"),
    Platform("aarch64-linux", "aarch64 Linux, glibc 2.17 or later", "aarch64-linux-gnu.2.17", ".so", "aarch64-linux"),
    Platform("win64", "x86_64 Windows", "x86_64-windows-gnu", ".dll", "x86_64-windows"),
    Platform("darwin64", "x86_64 macOS 11 or later, with arm64 in one universal file for FMI 2.0", "x86_64-macos.11.0",
             ".dylib", "x86_64-darwin"),
    Platform("aarch64-darwin", "arm64 macOS 11 or later", "aarch64-macos.11.0", ".dylib", "aarch64-darwin"),
)
"""Every platform ``wcfmi build --native`` builds for, where a toolchain for it is here."""

HOST = PLATFORMS[0]
"""The platform of this machine's own C compiler (``cc``): x86_64 Linux."""


@dataclasses.dataclass(frozen=True)
class Toolchain:
    """A C compiler that builds one platform's shared libraries: its name, the command that runs it, its kind.

    ``windows``: it builds Windows DLLs (no ``-fPIC``); ``mingw``: it is MinGW-w64's gcc (libgcc linked in, no
    timestamp in the image: zig's linker stamps none).
    """

    name: str
    command: tuple[str, ...]
    windows: bool = False
    mingw: bool = False


CC = Toolchain("cc", ("cc",))
"""This machine's C compiler."""


@dataclasses.dataclass(frozen=True)
class PlatformPlan:
    """What a native build does for one platform: the toolchain (``None``: skipped) and why, in a few words."""

    platform: Platform
    toolchain: Toolchain | None
    note: str

    def line(self) -> str:
        """One line for ``wcfmi build --native``: ``linux64 (x86_64 Linux, ...): built with zig ...``."""
        what = f"built with {self.toolchain.name}" if self.toolchain is not None else "skipped"
        return f"{self.platform.folder} ({self.platform.description}): {what}{': ' + self.note if self.note else ''}"


def zig() -> Path | None:
    """The zig compiler of the ``ziglang`` package (PyPI), if it is installed."""
    try:
        import ziglang
    except ImportError:
        return None
    found = Path(ziglang.__file__).parent / "zig"
    return found if found.is_file() else None


def plan_platforms(portable: bool = True, *, zig_host: bool = False) -> list[PlatformPlan]:
    """The platforms a build covers and with which toolchain; the ones it skips, saying why.

    ``portable=False`` builds for this machine only, with its ``cc`` (fast, no cross compiler), or with
    ``zig_host`` its linux64 binary as the portable build makes it (zig for glibc 2.17, where ziglang is installed:
    what ``wcfmi run --native`` builds, so that its twins, and a pack of them, load on any glibc from 2.17 on, at
    the speed of the ``cc`` build, ``bench/bench_portable.py``). Otherwise every platform of :data:`PLATFORMS`:
    win64 with MinGW-w64 where it is on PATH, every other with the ``ziglang`` package's zig; without zig, linux64
    falls back to ``cc`` (the binary then needs this machine's glibc version) and the others are skipped.
    """
    zig_path = zig()
    if not portable:
        if zig_host and zig_path is not None:
            return [PlatformPlan(HOST, _zig_toolchain(zig_path, HOST), "for this machine (and glibc 2.17 on)")]
        return [PlatformPlan(HOST, CC, "for this machine only (its glibc version or later)")]
    plans = []
    for platform in PLATFORMS:
        if platform.folder == "win64" and shutil.which(MINGW) is not None:
            plans.append(PlatformPlan(platform, Toolchain(MINGW, (MINGW,), windows=True, mingw=True), ""))
        elif zig_path is not None:
            plans.append(PlatformPlan(platform, _zig_toolchain(zig_path, platform), ""))
        elif platform is HOST:
            plans.append(PlatformPlan(platform, CC, "ziglang not installed, so it needs this "
                                      "machine's glibc version or later (pip install 'wcfmi[native]')"))
        else:
            also = f" or Debian's gcc-mingw-w64-x86-64 ({MINGW})" if platform.folder == "win64" else ""
            why = f"no cross compiler: pip install 'wcfmi[native]' (ziglang){also}"
            plans.append(PlatformPlan(platform, None, why))
    return plans


def _zig_toolchain(zig_path: Path, platform: Platform) -> Toolchain:
    """Zig's ``cc`` for ``platform`` (its target, no debug information: no paths in the binary)."""
    from importlib.metadata import version

    name = f"zig {version('ziglang')} cc -target {platform.zig_target}"
    command = (str(zig_path), "cc", "-target", platform.zig_target, "-g0")
    return Toolchain(name, command, windows=platform.suffix == ".dll")


def compile_binary(sources: Path, name: str, *, toolchain: Toolchain = CC, flags: Sequence[str] = FMU_CFLAGS,
                   files: Sequence[str] | None = None) -> Path:
    """Compile the C files of ``sources`` (one FMU's; or only ``files`` of them) into the library ``sources/<name>``.

    The compiler runs in ``sources`` on relative names and the headers' folder is mapped to a fixed name, so the
    binary does not depend on where it is built (the MinGW linker derives a DLL's image base from its file name,
    and stamps the time unless told not to; zig's linkers stamp none).
    """
    files = sorted(files if files is not None else (p.name for p in sources.glob("*.c")))
    headers = fmi_headers()
    windows = toolchain.windows
    extra = ["-static-libgcc", "-Wl,--no-insert-timestamp"] if toolchain.mingw else []
    command = [*toolchain.command, *(f for f in flags if not (windows and f == "-fPIC")), "-shared", "-I.",
               f"-I{headers}", f"-ffile-prefix-map={headers}=fmi2", *files, "-o", name, *extra, "-lm"]
    done = subprocess.run(command, cwd=sources, capture_output=True, text=True, check=False)
    if done.returncode:
        raise NativeBuildError(f"{name} does not compile ({' '.join(command)}):\n{done.stderr}")
    return sources / name


def build_native_fmu(script: str | Path, out_dir: str | Path = DEFAULT_NATIVE_OUT, *, flags: Sequence[str] = FMU_CFLAGS,
                     portable: bool = True, variant: str = "fmi2", zig_host: bool = False) -> Path:
    """Build the native source-code FMU of one FMU script; return ``<out_dir>/<Name>.fmu``.

    Parameters
    ----------
    script
        A thin FMU script of ``fmus/`` whose model has a kernel ``c/<name>.c``.
    out_dir
        Folder of the ``.fmu`` (created if needed).
    flags
        C compiler flags of the binaries (e.g. ``(*FMU_CFLAGS, *SANITIZE)`` for a sanitizer build: this machine's
        binary only gets the sanitizer flags).
    portable
        Build the binaries of every platform that :func:`plan_platforms` finds a toolchain for (default), or only
        this machine's with its ``cc``.
    variant
        One of :data:`wcfmi.native.variants.VARIANTS`: ``fmi2`` (FMI 2.0 co-simulation, ``<out_dir>/<Name>.fmu``),
        ``fmi2-me`` (with Model Exchange, ``<out_dir>/me/``), ``fmi3`` (FMI 3.0, ``<out_dir>/fmi3/``).
    zig_host
        With ``portable=False``: this machine's binary built by zig for glibc 2.17 where ziglang is installed
        (:func:`plan_platforms`).
    """
    return build_variant(script, out_dir, flags=flags, portable=portable, variant=variant,
                         zig_host=zig_host).path


def build_variant(script: str | Path, out_dir: str | Path = DEFAULT_NATIVE_OUT, *, flags: Sequence[str] = FMU_CFLAGS,
                  portable: bool = True, variant: str = "fmi2", zig_host: bool = False) -> NativeFmu:
    """:func:`build_native_fmu`, saying what it built."""
    cls = fmu_class(script)
    layout = layout_of_fmu(cls)
    kernel = kernel_sources(layout)
    chosen = VARIANTS[variant]
    n_x, n_z = kernel_counts(layout) if chosen.model_exchange or chosen.standard == "3.0" else (0, 0)
    if chosen.model_exchange and not n_x:
        raise NativeBuildError(f"{layout.name}: the kernel has no Model Exchange form (its model is not continuous)")
    extra = locals_of(layout, n_x, n_z) if n_x else []
    generated = {f"{layout.name}_layout.h": header(layout)}
    c_files = sorted([chosen.wrapper, *(p.name for p in kernel), f"{layout.name}_fmu.c"])
    root = native_description(cls, c_files, variant)
    if extra:
        add_model_exchange(root, extra, n_z, c_files)
    if chosen.standard == "3.0":
        add_locals(root, [TIME])
        extra.append(TIME)
    generated[f"{layout.name}_fmu.c"] = fmu_source(layout, cls, root, extra)
    if chosen.standard == "3.0":
        files = {"modelDescription.xml": description_bytes(fmi3_description(root)),
                 "sources/buildDescription.xml": build_description(layout.name, c_files)}
    else:
        files = {"modelDescription.xml": description_bytes(root)}
    files.update(resource_files(cls))
    wrappers = sorted({WRAPPER, chosen.wrapper})
    for path in (*(C_SOURCES / w for w in wrappers), *kernel, *(C_SOURCES / h for h in HEADERS)):
        files[f"sources/{path.name}"] = path.read_bytes()
    for name, text in generated.items():
        files[f"sources/{name}"] = text.encode("utf-8")
    with tempfile.TemporaryDirectory(prefix="wcfmi_native_") as tmp:
        folder = Path(tmp)
        (folder / "sources").mkdir()
        for arcname, data in files.items():
            if arcname.startswith("sources/"):
                (folder / arcname).write_bytes(data)
        chosen_plans = [plan for plan in plan_platforms(portable, zig_host=zig_host) if plan.toolchain is not None]
        compile_one = partial(platform_binary, folder / "sources", layout.name, flags, c_files, chosen.standard)
        with ThreadPoolExecutor(max_workers=len(chosen_plans)) as pool:  # the compilers run side by side
            binaries = dict(pool.map(compile_one, chosen_plans))
        files.update(universal_darwin(binaries) if chosen.standard == "2.0" else binaries)
    platforms = tuple(plan.platform.folder_for(chosen.standard) for plan in chosen_plans)
    path = write_archive(Path(out_dir) / chosen.folder / f"{layout.name}.fmu", files)
    return NativeFmu(path, layout.name, chosen.standard, chosen.kinds(n_x > 0), platforms)


def platform_binary(sources: Path, name: str, flags: Sequence[str], files: Sequence[str], standard: str,
                    plan: PlatformPlan) -> tuple[str, bytes]:
    """Compile one platform's binary in a copy of ``sources`` of its own; its archive name and bytes."""
    toolchain = plan.toolchain if plan.toolchain is not None else CC
    own = sources.with_name(plan.platform.folder)
    shutil.copytree(sources, own)
    binary = f"{name}{plan.platform.suffix}"
    built = compile_binary(own, binary, toolchain=toolchain,
                           flags=flags if toolchain is CC else [f for f in flags if f not in SANITIZE], files=files)
    return f"binaries/{plan.platform.folder_for(standard)}/{binary}", built.read_bytes()


MACHO_SLICES = {0x01000007: 12, 0x0100000C: 14}
"""The alignment (a power of 2) of each slice of a universal Mach-O by CPU type, as Apple's ``lipo`` aligns them:
a page, 4 KiB on x86_64 (``CPU_TYPE_X86_64``), 16 KiB on arm64 (``CPU_TYPE_ARM64``)."""


def fat_macho(slices: Sequence[bytes]) -> bytes:
    """A universal ("fat") Mach-O of the 64-bit little-endian Mach-O ``slices``, in their order (zig has no lipo).

    The big-endian ``fat_header`` (magic ``0xCAFEBABE``, the number of slices), one 20-byte ``fat_arch`` per slice
    (CPU type and subtype as its own header has them, offset, size, alignment as a power of 2), then each slice at
    an offset aligned to its page (:data:`MACHO_SLICES`), the gaps zeros: the layout of ``<mach-o/fat.h>``.

    Raises
    ------
    NativeBuildError
        A slice is no 64-bit little-endian Mach-O of a CPU in :data:`MACHO_SLICES`, or two are of one CPU.
    """
    header = struct.pack(">II", 0xCAFEBABE, len(slices))
    arches, body, offset = [], [], 8 + 20 * len(slices)
    cpus = []
    for data in slices:
        magic, cpu, subtype = struct.unpack_from("<IiI", data, 0) if len(data) >= 12 else (0, 0, 0)
        if magic != 0xFEEDFACF or cpu not in MACHO_SLICES or cpu in cpus:
            raise NativeBuildError(f"a universal Mach-O slice must be one 64-bit Mach-O per CPU of "
                                   f"{sorted(MACHO_SLICES)} (magic {magic:#x}, CPU {cpu:#x})")
        cpus.append(cpu)
        align = MACHO_SLICES[cpu]
        start = -(-offset // (1 << align)) << align
        body += [b"\0" * (start - offset), data]
        arches.append(struct.pack(">iIIII", cpu, subtype, start, len(data), align))
        offset = start + len(data)
    return header + b"".join(arches) + b"".join(body)


def universal_darwin(binaries: dict[str, bytes]) -> dict[str, bytes]:
    """An FMI 2.0 FMU's binaries with its ``darwin64`` one universal: x86_64, then the ``aarch64-darwin`` arm64.

    Unchanged where either is missing. The ``aarch64-darwin`` binary stays, for hosts that follow FMI 2.0.4's
    platform tuples.
    """
    x86 = next((name for name in binaries if name.startswith("binaries/darwin64/")), None)
    arm = next((name for name in binaries if name.startswith("binaries/aarch64-darwin/")), None)
    if x86 is None or arm is None:
        return binaries
    return {**binaries, x86: fat_macho([binaries[x86], binaries[arm]])}


def build_all_native(out_dir: str | Path = DEFAULT_NATIVE_OUT, progress: BuildProgress | None = None, *,
                     scripts: Sequence[str | Path] | None = None, flags: Sequence[str] = FMU_CFLAGS,
                     portable: bool = True) -> list[Path]:
    """Build the native FMU of every model of ``fmus/`` that has a kernel (or of ``scripts``); return the paths.

    ``progress`` is called before and after each FMU, as by :func:`wcfmi.fmi.builder.build_all`. A script named
    in ``scripts`` whose model has no kernel is a :class:`~wcfmi.native.layout.NativeBuildError`. ``portable``
    as for :func:`build_native_fmu`.
    """
    return [fmu.path for fmu in build_all_variants(out_dir, progress, scripts=scripts, flags=flags, portable=portable,
                                                   variants=("fmi2",))]


def build_all_variants(out_dir: str | Path = DEFAULT_NATIVE_OUT, progress: BuildProgress | None = None, *,
                       scripts: Sequence[str | Path] | None = None, flags: Sequence[str] = FMU_CFLAGS,
                       portable: bool = True, variants: Sequence[str] = tuple(VARIANTS)) -> list[NativeFmu]:
    """:func:`build_all_native` in each of ``variants`` (``fmi2-me`` only for the continuous models): what it built.

    ``progress`` is called before and after each FMU.
    """
    chosen = [Path(s) for s in scripts] if scripts is not None else native_scripts()
    if not chosen:
        raise NativeBuildError(f"no model of {FMU_SCRIPTS} has a native kernel in {C_SOURCES}")
    todo = [(script, variant) for script in chosen for variant in variants
            if not VARIANTS[variant].model_exchange or kernel_counts(layout_of_fmu(fmu_class(script)))[0]]
    built = []
    for index, (script, variant) in enumerate(todo, 1):
        if progress is not None:
            progress(BuildStep(index, len(todo), script))
        start = time.perf_counter()
        built.append(build_variant(script, out_dir, flags=flags, portable=portable, variant=variant))
        if progress is not None:
            progress(BuildStep(index, len(todo), script, built[-1].path, time.perf_counter() - start))
    return built


def _inputs_digest(script: Path, toolchain: str) -> str:
    """A hash of what a native FMU is built from and with: C sources, script, wcfmi, recordings, ``toolchain``."""
    digest = hashlib.sha256(toolchain.encode() + b"\0")
    root = Path(wcfmi.__file__).parent
    recordings = (root / "recordings" / "data").glob("*")
    for path in sorted([*C_SOURCES.glob("*.[ch]"), script, *root.rglob("*.py"), *recordings]):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def ensure_native(scripts: Sequence[str | Path], out_dir: str | Path, progress: BuildProgress | None = None,
                  *, portable: bool = False) -> dict[str, Path]:
    """The native FMUs of ``scripts`` in ``out_dir`` (a cache), built where missing or made from other sources.

    Returns the FMU path by script stem. Each FMU has a stamp beside it, the hash of what it was built from and
    with; the binary is this machine's, x86_64 Linux, built by zig for glibc 2.17 where ziglang is installed, which
    loads on any glibc from 2.17 on and runs as fast as the ``cc`` build (``bench/bench_portable.py``), else by
    ``cc`` (:func:`plan_platforms`, ``zig_host``). ``portable``: every platform the machine can build for
    (:func:`plan_platforms`), what ``wcfmi pack`` hands to another machine.
    """
    out = Path(out_dir)
    chosen = [Path(s) for s in scripts]
    plans = plan_platforms(portable=portable, zig_host=True)
    compiler = ",".join(f"{p.platform.folder}:{p.toolchain.name}" for p in plans if p.toolchain is not None)
    digests = {script: _inputs_digest(script, compiler) for script in chosen}
    stale = [script for script in chosen if _stamped(out, script) != digests[script]]
    found: dict[str, Path] = {}
    for index, script in enumerate(stale, 1):
        if progress is not None:
            progress(BuildStep(index, len(stale), script))
        start = time.perf_counter()
        fmu = build_native_fmu(script, out, portable=portable, zig_host=True)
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

