"""The native FMUs' binaries for every platform (issue 21, item 4), checked here on x86_64 Linux.

- The Linux binaries (x86_64 and aarch64) need no glibc symbol version above 2.17 (read from their ``.gnu.version_r``
  with ``readelf``).
- A plain C host (``data/native/portable_host.c``) steps every FMU's binaries with the same inputs: natively the
  x86_64 Linux ones, under wine the Windows DLLs, under qemu-user the aarch64 Linux ones; every output of every step
  equals the x86_64 Linux one within 1e-12 relative (the platforms' libm may round exp, pow or hypot otherwise).
- The macOS binaries cannot run here (no macOS loader on Linux): their Mach-O headers are read instead, for the
  CPU, the kind (a dylib) and the exported symbols, every ``fmi2*`` function of the FMI 2.0 headers and nothing else.
- ``wcfmi build --native`` says per platform what it built and what it skipped (that two builds of every
  platform's binaries are byte-identical is tests/test_native_fmu.py's test_builds_are_reproducible).

Each check skips, saying which tool to install, where its tool is absent (CI's ``.ci/run`` installs Debian's wine64,
qemu-user and libc6-arm64-cross). The FMUs are the session's ``portable_native_fmus``; the wine prefix (about 20 s
to make) is kept in ``~/.cache/wcfmi/wine`` for later sessions.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import needs

needs("fmpy")

from fmpy import extract, read_model_description  # noqa: E402

from wcfmi.native import build  # noqa: E402
from wcfmi.native.build import (  # noqa: E402
    CC,
    MINGW,
    PLATFORMS,
    fmi_headers,
    plan_platforms,
    zig,
)

HOST = Path(__file__).parent / "data" / "native" / "portable_host.c"
STEPS = 2000
RTOL = 1e-12
FOLDERS = {platform.folder: platform for platform in PLATFORMS}


def fmi2_functions() -> set[str]:
    """Every function of the FMI 2.0 interface, from the headers' ``FMI2_Export fmi2XTYPE fmi2X;`` lines."""
    text = (fmi_headers() / "fmi2Functions.h").read_text(encoding="utf-8")
    return set(re.findall(r"^\s*FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);", text, flags=re.MULTILINE))


@pytest.fixture(scope="module")
def unzipped(portable_native_fmus: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every native FMU extracted, by model name."""
    out = tmp_path_factory.mktemp("portable_unzipped")
    return {name: Path(extract(str(fmu), unzipdir=str(out / name))) for name, fmu in portable_native_fmus.items()}


def binary(folder: Path, platform: str) -> Path:
    """The binary of ``platform`` of the extracted FMU ``folder``, or a skip saying why it was not built."""
    path = folder / "binaries" / platform / f"{folder.name}{FOLDERS[platform].suffix}"
    if not path.is_file():
        reason = next(plan.note for plan in plan_platforms() if plan.platform.folder == platform)
        pytest.skip(f"no {platform} binary was built: {reason}")
    return path


# --- what the build says and does ----------------------------------------------------------------------------------

def test_the_build_says_what_it_built_and_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    """One line per platform; without zig nor MinGW, linux64 falls back to cc and every other platform is skipped."""
    lines = [plan.line() for plan in plan_platforms()]
    assert [line.split(" ", 1)[0] for line in lines] == [p.folder for p in PLATFORMS]
    assert all(": built with " in line or ": skipped: " in line for line in lines)
    monkeypatch.setattr(build, "zig", lambda: None)
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    bare = plan_platforms()
    assert [plan.toolchain for plan in bare] == [CC, None, None, None, None]
    assert "needs this machine's glibc" in bare[0].line()
    assert bare[2].line() == ("win64 (x86_64 Windows): skipped: no cross compiler: pip install 'wcfmi[native]' "
                              f"(ziglang) or Debian's gcc-mingw-w64-x86-64 ({MINGW})")
    assert [plan.platform.folder for plan in plan_platforms(portable=False)] == ["linux64"]


def test_the_cli_reports_every_platform(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """``wcfmi build --native`` ends with the plan's lines (what each platform's binaries were built with)."""
    from wcfmi.cli import main

    monkeypatch.setattr(build, "build_all_variants", lambda *args, **kwargs: [])  # the lines, not the build
    assert main(["build", "--native", "--out", str(tmp_path)]) == 0
    assert capsys.readouterr().err.splitlines() == [plan.line() for plan in plan_platforms()]


# --- the glibc floor -----------------------------------------------------------------------------------------------

def glibc_versions(so: Path, readelf: str) -> set[tuple[int, ...]]:
    """The glibc symbol versions a shared object needs (its ``.gnu.version_r``: ``Name: GLIBC_2.17``)."""
    shown = subprocess.run([readelf, "-V", "-W", str(so)], capture_output=True, text=True, check=True).stdout
    needed = shown.partition(".gnu.version_r")[2]
    return {tuple(map(int, v.split("."))) for v in re.findall(r"Name: GLIBC_([0-9.]+)", needed)}


@pytest.mark.parametrize("platform", ["linux64", "aarch64-linux"])
def test_the_linux_binaries_need_glibc_2_17_at_most(unzipped: dict[str, Path], platform: str) -> None:
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("no readelf (Debian: binutils)")
    for name, folder in unzipped.items():
        versions = glibc_versions(binary(folder, platform), readelf)
        assert versions, f"{name}: no versioned glibc symbol at all"
        assert max(versions) <= (2, 17), f"{name} ({platform}) needs GLIBC_{'.'.join(map(str, max(versions)))}"


def test_the_twins_of_wcfmi_run_native_need_glibc_2_17_at_most(tmp_path: Path) -> None:
    """Item 3: ``wcfmi run --native``'s twins (``ensure_native``, which a pack carries) needed this machine's glibc
    (``hypot@GLIBC_2.35``, built by ``cc``); built by zig as linux64 is, they load on 2.17."""
    readelf = shutil.which("readelf")
    if readelf is None or zig() is None:
        pytest.skip("no readelf (Debian: binutils) or no ziglang (pip install 'wcfmi[native]')")
    scripts = build.native_scripts()
    built = build.ensure_native(scripts, tmp_path)
    for script in scripts:
        fmu = built[script.stem]
        folder = Path(extract(str(fmu), unzipdir=str(tmp_path / script.stem)))
        versions = glibc_versions(folder / "binaries" / "linux64" / f"{fmu.stem}.so", readelf)
        assert versions and max(versions) <= (2, 17), f"{script.stem} needs {max(versions)}"
        assert sorted(p.name for p in (folder / "binaries").iterdir()) == ["linux64"]


# --- the same numbers on every platform that runs here --------------------------------------------------------------

def host_arguments(folder: Path, library: str) -> list[str]:
    """``LIB GUID IN_VRS OUT_VRS`` of one FMU for the host: its Real inputs and outputs."""
    md = read_model_description(str(folder))

    def refs(causality: str) -> str:
        vrs = [str(v.valueReference) for v in md.modelVariables if v.causality == causality and v.type == "Real"]
        return ",".join(vrs) or "-"

    return [library, md.guid, refs("input"), refs("output")]


def parse(output: str) -> dict[tuple[int, int], np.ndarray[Any, Any]]:
    """The host's lines ``FMU STEP BITS...`` as the outputs (doubles) by (FMU, step)."""
    rows = {}
    for line in output.splitlines():
        fmu, step, *bits = line.split()
        rows[int(fmu), int(step)] = np.array([struct.unpack(">d", bytes.fromhex(b))[0] for b in bits])
    return rows


def compile_host(tmp: Path, platform: str) -> Path:
    """The host compiled for ``platform``: this machine's cc, MinGW-w64 or zig for Windows, zig for aarch64."""
    headers = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", f"-I{fmi_headers()}"]
    zig_path = zig()
    if platform == "linux64":
        command, out = ["cc", *headers, str(HOST), "-ldl"], tmp / "host"
    elif platform == "win64" and shutil.which(MINGW):
        command, out = [MINGW, *headers, str(HOST)], tmp / "host.exe"
    elif zig_path is not None:
        target, out = FOLDERS[platform].zig_target, tmp / ("host.exe" if platform == "win64" else "host_aarch64")
        command = [str(zig_path), "cc", "-target", target, "-g0", *headers, str(HOST)]
        command += [] if platform == "win64" else ["-ldl"]
    else:
        pytest.skip(f"no C compiler for a {platform} host: pip install 'wcfmi[native]' (ziglang)")
    subprocess.run([*command, "-o", str(out)], check=True, capture_output=True)
    return out


def wine_prefix() -> Path:
    """wine's prefix for these tests, kept between sessions (making one takes about 20 s)."""
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "wcfmi" / "wine"


def runner(platform: str) -> tuple[list[str], dict[str, str]]:
    """The command prefix that runs a ``platform`` program here, and its environment, or a skip saying why not."""
    if platform == "linux64":
        return [], dict(os.environ)
    if platform == "aarch64-linux":
        qemu = shutil.which("qemu-aarch64")
        if qemu is None or not Path("/usr/aarch64-linux-gnu/lib/ld-linux-aarch64.so.1").is_file():
            pytest.skip("no qemu-aarch64 or no aarch64 glibc (Debian: qemu-user, libc6-arm64-cross)")
        return [qemu, "-L", "/usr/aarch64-linux-gnu"], dict(os.environ)
    wine = shutil.which("wine") or shutil.which("wine64", path="/usr/lib/wine")  # Debian's wine64 alone
    if wine is None:
        pytest.skip("no wine (Debian: wine64)")
    # No Mono nor Gecko (nothing to install at run time), no window, no debug chatter.
    return [wine], {**os.environ, "WINEPREFIX": str(wine_prefix()), "WINEDEBUG": "-all",
                    "WINEDLLOVERRIDES": "mscoree,mshtml=", "DISPLAY": ""}


def run_host(unzipped: dict[str, Path], platform: str, tmp: Path) -> dict[tuple[int, int], np.ndarray[Any, Any]]:
    """Every FMU's ``platform`` binary stepped by the host for that platform, in one process."""
    prefix, env = runner(platform)
    host = compile_host(tmp, platform)
    args = [str(STEPS)]
    for folder in unzipped.values():
        library = binary(folder, platform)
        args += host_arguments(folder, f"Z:{library}".replace("/", "\\") if platform == "win64" else str(library))
    done = subprocess.run([*prefix, str(host), *args], capture_output=True, text=True, env=env, timeout=600,
                          check=False)
    assert done.returncode == 0, f"{platform} host: {done.stderr[-2000:]}"
    return parse(done.stdout.replace("\r", ""))


@pytest.fixture(scope="module")
def reference(unzipped: dict[str, Path], tmp_path_factory: pytest.TempPathFactory,
              ) -> dict[tuple[int, int], np.ndarray[Any, Any]]:
    """The x86_64 Linux binaries' outputs, stepped natively."""
    return run_host(unzipped, "linux64", tmp_path_factory.mktemp("host_linux64"))


@pytest.mark.parametrize("platform", ["win64", "aarch64-linux"])
def test_every_platform_gives_the_x86_64_linux_results(unzipped: dict[str, Path], platform: str, tmp_path: Path,
                                                       reference: dict[tuple[int, int], np.ndarray[Any, Any]]) -> None:
    """Windows DLLs under wine, aarch64 binaries under qemu-user: every output of every step within 1e-12."""
    results = run_host(unzipped, platform, tmp_path)
    assert results.keys() == reference.keys() and len(reference) == STEPS * len(unzipped)
    names = list(unzipped)
    for (fmu, step), expected in reference.items():
        got = results[fmu, step]
        assert np.isfinite(expected).all()
        worst = np.abs(got - expected) <= RTOL * np.maximum(np.abs(got), np.abs(expected))
        assert worst.all(), f"{names[fmu]} on {platform}, step {step}: {got} against {expected} (x86_64 Linux)"


# --- the macOS binaries: read, not run ------------------------------------------------------------------------------

MH_MAGIC_64, MH_DYLIB, FAT_MAGIC = 0xFEEDFACF, 6, 0xCAFEBABE
LC_DYLD_INFO_ONLY, LC_DYLD_EXPORTS_TRIE, LC_BUILD_VERSION = 0x80000022, 0x80000033, 0x32
CPU = {"darwin64": 0x01000007, "aarch64-darwin": 0x0100000C}
"""Mach-O CPU types: x86_64 and arm64 (``CPU_ARCH_ABI64 | CPU_TYPE_X86`` / ``CPU_TYPE_ARM``)."""
LINKER_SYMBOLS = {"_mh_dylib_header", "__dso_handle"}
"""What zig's Mach-O linker exports of its own in every dylib (macOS binds by library: no clash between FMUs)."""


def uleb128(data: bytes, at: int) -> tuple[int, int]:
    """The unsigned LEB128 number at ``at`` and the offset after it."""
    value = shift = 0
    while True:
        byte = data[at]
        at += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, at


def export_trie(data: bytes, start: int, node: int = 0, prefix: str = "") -> set[str]:
    """The names in dyld's export trie at ``start`` (what ``dlsym`` finds): a terminal node is a name."""
    terminal, at = uleb128(data, start + node)
    names = {prefix} if terminal else set()
    at += terminal
    children = data[at]
    at += 1
    for _ in range(children):
        end = data.index(b"\0", at)
        edge = data[at:end].decode()
        child, at = uleb128(data, end + 1)
        names |= export_trie(data, start, child, prefix + edge)
    return names


def macho_exports(data: bytes) -> tuple[int, int, tuple[int, int], set[str]]:
    """A 64-bit Mach-O's CPU type, file type, oldest macOS (major, minor) and exported symbols (its export trie,
    C names without the ``_``)."""
    magic, cputype, _, filetype, ncmds, _, _, _ = struct.unpack_from("<IiiIIIII", data, 0)
    if magic != MH_MAGIC_64:
        raise ValueError(f"not a 64-bit little-endian Mach-O (magic {magic:#x})")
    offset, symbols, oldest = 32, set(), (0, 0)
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, offset)
        if cmd == LC_BUILD_VERSION:  # platform, minos (xxxx.yy.zz nibbles), sdk, ...
            minos = struct.unpack_from("<I", data, offset + 12)[0]
            oldest = (minos >> 16, (minos >> 8) & 0xFF)
        if cmd == LC_DYLD_INFO_ONLY:  # rebase, bind, weak bind, lazy bind, export: (offset, size) each
            trie, trie_size = struct.unpack_from("<II", data, offset + 40)
        elif cmd == LC_DYLD_EXPORTS_TRIE:
            trie, trie_size = struct.unpack_from("<II", data, offset + 8)
        else:
            trie_size = 0
        if trie_size:
            symbols |= {name.removeprefix("_") for name in export_trie(data, trie)}
        offset += size
    return cputype, filetype, oldest, symbols


def macho_slices(data: bytes) -> list[tuple[int, int, bytes]]:
    """The slices of a universal Mach-O (``<mach-o/fat.h>``: big-endian ``fat_header``, 20-byte ``fat_arch``
    entries) as (CPU type, alignment as a power of 2, bytes), each checked to start on its alignment; a thin
    Mach-O as its one slice."""
    magic, count = struct.unpack_from(">II", data, 0)
    if magic != FAT_MAGIC:
        return [(struct.unpack_from("<Ii", data, 0)[1], 0, data)]
    slices = []
    for k in range(count):
        cputype, _, offset, size, align = struct.unpack_from(">iIIII", data, 8 + 20 * k)
        assert offset % (1 << align) == 0 and offset + size <= len(data)
        slices.append((cputype, align, data[offset:offset + size]))
    return slices


@pytest.mark.parametrize("platform", ["darwin64", "aarch64-darwin"])
def test_the_macos_binaries_export_the_fmi2_functions(unzipped: dict[str, Path], platform: str) -> None:
    """Read, since they cannot run here: an x86_64 or arm64 dylib for macOS 11 or later, exporting the Linux
    binary's fmi2 functions (every Co-Simulation one of the FMI 2.0 headers) and nothing else; ``darwin64`` is
    universal (x86_64 and arm64 slices: fmpy on Apple silicon looks there only, FMPy issue 395)."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm (Debian: binutils)")
    functions = fmi2_functions()
    for name, folder in unzipped.items():
        listed = subprocess.run([nm, "-D", "--defined-only", str(binary(folder, "linux64"))], capture_output=True,
                                text=True, check=True).stdout
        expected = {line.split()[-1] for line in listed.splitlines() if line.strip()}
        assert "fmi2DoStep" in expected and expected <= functions, name
        slices = macho_slices(binary(folder, platform).read_bytes())
        cpus = [CPU["darwin64"], CPU["aarch64-darwin"]] if platform == "darwin64" else [CPU[platform]]
        assert [(cpu, align) for cpu, align, _ in slices] == (
            [(CPU["darwin64"], 12), (CPU["aarch64-darwin"], 14)] if platform == "darwin64" else [(CPU[platform], 0)])
        if platform == "darwin64":  # the arm64 slice is the aarch64-darwin binary, byte for byte
            assert slices[1][2] == binary(folder, "aarch64-darwin").read_bytes(), name
        for cpu, _, data in slices:
            cputype, filetype, oldest, exported = macho_exports(data)
            assert (cputype, filetype, oldest) == (cpu, MH_DYLIB, (11, 0)), name
            assert exported - LINKER_SYMBOLS == expected, f"{name}: {sorted(exported ^ expected)}"
        assert cpus == [cpu for cpu, _, _ in slices]


def test_a_universal_mach_o_is_refused_a_slice_that_is_not_one() -> None:
    from wcfmi.errors import NativeBuildError

    thin = struct.pack("<IiI", MH_MAGIC_64, CPU["darwin64"], 3) + bytes(100)
    fat = build.fat_macho([thin, struct.pack("<IiI", MH_MAGIC_64, CPU["aarch64-darwin"], 0) + bytes(50)])
    assert [(cpu, align, len(data)) for cpu, align, data in macho_slices(fat)] == [
        (CPU["darwin64"], 12, 112), (CPU["aarch64-darwin"], 14, 62)]
    assert fat[:8] == bytes.fromhex("cafebabe00000002") and len(fat) == 16384 + 62
    with pytest.raises(NativeBuildError, match=r"one 64-bit Mach-O per CPU .* \(magic 0x464c457f, CPU 0x10102\)"):
        build.fat_macho([b"\x7fELF\x02\x01\x01\x00" + bytes(8)])
    with pytest.raises(NativeBuildError, match="one 64-bit Mach-O per CPU"):
        build.fat_macho([thin, thin])
