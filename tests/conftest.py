"""Shared helpers and fixtures: optional dependencies, the test data, and the FMUs built once per session.

Optional dependencies: a test module that needs an extra calls :func:`needs` before importing it (a single
test calls it in its body), ``from conftest import needs``. Without the extra the module (or the test) is
skipped, saying which extra to install; in CI (``CI`` set), which installs every extra, it fails instead: a
skip there would hide a broken install.

Sockets: every test runs under a guard that fails it when the test process binds, connects or sends a socket to
an address outside 127.0.0.0/8 and ::1 (a multicast group, a wildcard bind and a multicast join included):
tests stay on this machine's loopback. Processes a test starts are not watched: their defaults are loopback
(``test_drive_sim_defaults_to_loopback``).
"""

from __future__ import annotations

import importlib
import ipaddress
import itertools
import os
import shutil
import socket
import uuid
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from wcfmi.recordings import PushrimRecording, read_smartwheel_csv

if TYPE_CHECKING:
    from wcfmi.drive.client import BusConfig
    from wcfmi.drive.sim import SimulatedDrive

REPO = Path(__file__).resolve().parents[1]
SSP = REPO / "ssp"
SMARTWHEEL = Path(__file__).resolve().parent / "data" / "smartwheel"
"""SmartWheel recordings (Kinetics Toolkit's sample files, tests/data/smartwheel/README.md)."""
PROPULSION_CSV = SMARTWHEEL / "pushrimkinetics_propulsion.csv"

EXTRAS = {"fmpy": "fmi", "pythonfmu": "fmi", "lxml": "fmi", "can": "can", "canopen": "can", "matplotlib": "plot",
          "libcosimpy": "test", "pandas": "studies", "distributed": "studies", "aiohttp": "view",
          "playwright": "view"}
"""The extra of pyproject.toml that installs each optional dependency the tests import."""


def in_ci() -> bool:
    """Whether the tests run in CI (the ``CI`` environment variable, ``true`` there)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def needs(*modules: str) -> None:
    """Skip the calling test module or test unless every one of ``modules`` imports; fail instead in CI.

    Called at a module's top level it skips the whole module, in a test or fixture that test alone. Only an
    absent module counts: one that is installed but fails to import raises, as any broken import does.
    """
    __tracebackhide__ = True  # the skip or failure is reported at the caller's line
    missing = []
    for name in modules:
        if name not in EXTRAS:
            raise ValueError(f"needs({name!r}): not an optional dependency of wcfmi; known: {sorted(EXTRAS)}")
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name != name:
                raise
            missing.append(name)
    if not missing:
        return
    extras = sorted({EXTRAS[name] for name in missing})
    reason = (f"install the {' and '.join(extras)} extra{'s' if len(extras) > 1 else ''} "
              f"(pip install -e '.[{','.join(extras)}]'): {', '.join(missing)} not installed")
    if in_ci():
        pytest.fail(f"CI installs every extra, yet: {reason}", pytrace=False)
    pytest.skip(reason, allow_module_level=True)


# --- the loopback guard -----------------------------------------------------------------------------------------


class OffLoopbackError(OSError):
    """A socket of a test addressed something outside this machine's loopback."""


OFF_LOOPBACK: list[str] = []
"""What the guard refused since the last test's check (appended from any thread)."""


def is_loopback(address: Any) -> bool:
    """Whether a socket address stays on loopback: 127.0.0.0/8, ::1, a Unix socket; never a wildcard."""
    if not isinstance(address, tuple):
        return True  # AF_UNIX paths, abstract names
    host = address[0]
    if isinstance(host, bytes):
        host = host.decode()
    if host in ("", "<broadcast>"):  # every interface; the LAN
        return False
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.split("%")[0]).is_loopback
    except ValueError:  # a host name: where it resolves to
        try:
            return all(is_loopback(info[4]) for info in socket.getaddrinfo(host, None))
        except socket.gaierror:
            return True  # resolves nowhere: nothing can be sent there


def _refuse(what: str) -> None:
    OFF_LOOPBACK.append(what)
    raise OffLoopbackError(f"tests stay on loopback: {what} refused")


_ADDRESSED: dict[str, Callable[[tuple[Any, ...]], Any]] = {
    "bind": lambda args: args[0],
    "connect": lambda args: args[0],
    "connect_ex": lambda args: args[0],
    "sendto": lambda args: args[-1],  # sendto(data, address) or sendto(data, flags, address)
    "sendmsg": lambda args: args[3] if len(args) > 3 else None,  # sendmsg(buffers, ancdata, flags, address)
}
"""The socket methods the guard watches, and where their address is among the arguments."""
_JOINS = {(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP), (socket.IPPROTO_IPV6, socket.IPV6_JOIN_GROUP)}


def _guarded(name: str) -> Callable[..., Any]:
    original, address_of = getattr(socket.socket, name), _ADDRESSED[name]

    def call(self: socket.socket, *args: Any) -> Any:
        address = address_of(args)
        if self.family in (socket.AF_INET, socket.AF_INET6) and address is not None and not is_loopback(address):
            _refuse(f"socket.{name} to {address!r}")
        return original(self, *args)

    return call


def _guarded_setsockopt(self: socket.socket, level: int, option: int, *args: Any) -> Any:
    if (level, option) in _JOINS:
        _refuse("joining a multicast group")
    return _SETSOCKOPT(self, level, option, *args)


_SETSOCKOPT = socket.socket.setsockopt


def pytest_configure(config: pytest.Config) -> None:
    """Install the loopback guard on ``socket.socket`` before any test module is imported."""
    for name in _ADDRESSED:
        setattr(socket.socket, name, _guarded(name))
    socket.socket.setsockopt = _guarded_setsockopt  # type: ignore[method-assign]


@pytest.fixture(autouse=True)
def loopback_only() -> Iterator[None]:
    """Fail the test if its process addressed a socket outside loopback (even where the error was caught)."""
    OFF_LOOPBACK.clear()
    yield
    if OFF_LOOPBACK:
        refused = sorted(set(OFF_LOOPBACK))
        OFF_LOOPBACK.clear()
        pytest.fail(f"the test left loopback: {'; '.join(refused)}", pytrace=False)


# --- recordings -------------------------------------------------------------------------------------------------


@pytest.fixture(scope="session", autouse=True)
def fmu_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """The extracted-FMU cache of :func:`wcfmi.master.cache.fmu_cache` in the session's temporary folder."""
    folder = tmp_path_factory.mktemp("cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("WCFMI_CACHE", str(folder))
        yield folder


@pytest.fixture(scope="session")
def propulsion() -> PushrimRecording:
    """The SmartWheel propulsion trial (CSV export, 240 Hz)."""
    return read_smartwheel_csv(PROPULSION_CSV)


@pytest.fixture(scope="session")
def offsets_trial() -> PushrimRecording:
    """A propulsion trial recorded for offset correction (raw channels)."""
    return read_smartwheel_csv(SMARTWHEEL / "pushrimkinetics_offsets_propulsion.csv")


@pytest.fixture(scope="session")
def baseline() -> PushrimRecording:
    """The wheel turned by hand, no push: the baseline of ``offsets_trial``."""
    return read_smartwheel_csv(SMARTWHEEL / "pushrimkinetics_offsets_baseline.csv")


# --- FMUs and SSP packages --------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every FMU of ``fmus/`` built once from this checkout, by model name (``Wheelchair``, ``CanDrive``, ...).

    Shared: tests copy what they change. Building ``CanDrive`` instantiates its class, which imports python-can.
    """
    needs("fmpy", "pythonfmu", "can", "canopen")
    from wcfmi.fmi.builder import build_all

    return {path.stem: path for path in build_all(tmp_path_factory.mktemp("fmus"))}


@pytest.fixture(scope="session")
def portable_native_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every native FMU as ``wcfmi build --native`` builds it, by model name: the binaries of every platform that a
    toolchain is here for (zig's first build for a target builds its libc into zig's cache, ``~/.cache/zig``:
    paid once per machine). Built once per session, shared by tests/test_native_fmu.py and test_native_portable.py.
    """
    needs("fmpy")
    from wcfmi.native.build import build_all_native

    return {fmu.stem: fmu for fmu in build_all_native(tmp_path_factory.mktemp("portable_native_fmus"))}


@pytest.fixture(scope="session")
def ssp_dir(tmp_path_factory: pytest.TempPathFactory, built_fmus: dict[str, Path]) -> Path:
    """A copy of ``ssp/`` (SSD, SSV and recording files as committed) with the FMUs built from this checkout.

    Tests never depend on, nor write into, ``ssp/resources/*.fmu`` of the working tree; nor into this folder
    (``ssp_copy`` is theirs to change).
    """
    folder = tmp_path_factory.mktemp("ssp") / "ssp"
    shutil.copytree(SSP, folder, ignore=shutil.ignore_patterns("*.fmu", "__pycache__", "*.part", "native"))
    for fmu in built_fmus.values():
        shutil.copyfile(fmu, folder / "resources" / fmu.name)
    return folder


@pytest.fixture
def ssp_copy(ssp_dir: Path, tmp_path: Path) -> Path:
    """A copy of ``ssp_dir``, FMUs included, for one test to change (a real folder: packages refuse links)."""
    folder = tmp_path / "ssp"
    shutil.copytree(ssp_dir, folder)
    return folder


@pytest.fixture(scope="session")
def drive_fmus(tmp_path_factory: pytest.TempPathFactory, built_fmus: dict[str, Path]) -> dict[str, Path]:
    """``CanDrive.fmu`` and ``MotorPlant.fmu`` built from this checkout, by name, with their extracted folders.

    Keys ``CanDrive`` and ``MotorPlant`` give the ``.fmu`` files; ``CanDrive/`` and ``MotorPlant/`` the folders.
    """
    from fmpy import extract

    out = tmp_path_factory.mktemp("drive_fmus")
    found: dict[str, Path] = {}
    for name in ("CanDrive", "MotorPlant"):
        found[name] = built_fmus[name]
        found[f"{name}/"] = Path(extract(str(built_fmus[name]), unzipdir=str(out / name)))
    return found


# --- CAN --------------------------------------------------------------------------------------------------------


def free_channel() -> int:
    """A first port for a ``loopback`` CAN bus no other test shares (a port the system gives as free; a bus
    skips the slots after it that are taken)."""
    from wcfmi.drive.loopback import HOST, SLOTS

    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind((HOST, 0))
            port = int(sock.getsockname()[1])
        if port <= 65536 - SLOTS:
            return port


@pytest.fixture
def bus() -> BusConfig:
    """A channel of python-can's ``virtual`` bus (in this process) that no other test uses."""
    needs("can", "canopen")
    from wcfmi.drive.client import BusConfig

    return BusConfig("virtual", f"test-{uuid.uuid4().hex}")


@pytest.fixture
def sim(bus: BusConfig) -> Iterator[SimulatedDrive]:
    """The simulated CiA 402 drive on ``bus``, closed after the test."""
    from wcfmi.drive.sim import SimulatedDrive

    with SimulatedDrive(bus.open()) as drive:
        yield drive


def assert_every_frame_both_ways(log: Path, samples: Any, node_ids: tuple[int, ...] = (1, 2)) -> None:
    """The BLF log holds each SYNC once (ours, Tx), before it each axis' command and hand RPDOs (ours, Tx), and
    after it each axis' two TPDOs (the drive's, Rx), every cycle: every frame of the run, both ways, no echo."""
    import can

    frames = [f for f in can.BLFReader(str(log)) if not f.is_error_frame]
    ours = {0x200 + n for n in node_ids} | {0x300 + n for n in node_ids}
    theirs = {0x180 + n for n in node_ids} | {0x280 + n for n in node_ids}
    cuts = [k for k, f in enumerate(frames) if f.arbitration_id == 0x080]
    assert len(cuts) == len(samples) > 100  # every SYNC we sent, once
    assert not any(frames[k].is_rx for k in cuts)
    missed = samples["missed"].astype(bool)
    for k, (start, end) in enumerate(itertools.pairwise(cuts)):
        between = frames[start + 1:end]
        sent = Counter(f.arbitration_id for f in between if not f.is_rx)
        got = Counter(f.arbitration_id for f in between if f.is_rx and f.arbitration_id in theirs)
        assert {i: sent[i] for i in ours} == dict.fromkeys(ours, 1), k  # SYNC k + 1's commands
        if not missed[k] and (k == 0 or not missed[k - 1]):  # else late TPDOs may fall in the next interval
            assert got == dict.fromkeys(theirs, 1), k
    assert {f.channel for f in frames} == {0}  # BLF channel 1 (python-can reads it back 0-based)
