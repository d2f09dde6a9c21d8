"""The conftest's loopback guard: a test whose sockets leave 127.0.0.0/8 and ::1 fails, even if it catches the error.

A multicast group, a wildcard bind (every interface), an address of the LAN or beyond and a multicast join are
refused; loopback addresses, host names resolving to them and Unix sockets pass.
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from conftest import OFF_LOOPBACK, OffLoopbackError

TESTS = Path(__file__).resolve().parent


def udp() -> socket.socket:
    return socket.socket(socket.AF_INET, socket.SOCK_DGRAM)


REFUSED: dict[str, Callable[[socket.socket], object]] = {
    "wildcard bind": lambda s: s.bind(("", 0)),
    "bind to 0.0.0.0": lambda s: s.bind(("0.0.0.0", 0)),
    "multicast send": lambda s: s.sendto(b"x", ("239.74.163.2", 43113)),
    "send with flags": lambda s: s.sendto(b"x", 0, ("192.0.2.1", 9)),
    "connect beyond": lambda s: s.connect(("192.0.2.1", 9)),
    "connect_ex beyond": lambda s: s.connect_ex(("192.0.2.1", 9)),
    "multicast join": lambda s: s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                                              socket.inet_aton("239.74.163.2") + socket.inet_aton("0.0.0.0")),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_refused(case: str) -> None:
    with udp() as sock, pytest.raises(OffLoopbackError, match="tests stay on loopback"):
        REFUSED[case](sock)
    assert OFF_LOOPBACK
    OFF_LOOPBACK.clear()  # this test expected it; any other test fails at its end


def test_loopback_passes() -> None:
    with udp() as a, udp() as b:
        a.bind(("127.0.0.1", 0))
        b.bind(("127.1.2.3", 0))
        b.connect(("localhost", a.getsockname()[1]))
        b.send(b"x")
        a.sendto(b"y", b.getsockname())
        assert a.recv(8) == b"x" and b.recv(8) == b"y"
    if socket.has_ipv6:
        try:
            with socket.socket(socket.AF_INET6, socket.SOCK_DGRAM) as six:
                six.bind(("::1", 0))
        except OSError as err:  # a container without IPv6 on lo
            assert not isinstance(err, OffLoopbackError)
    assert OFF_LOOPBACK == []


def test_a_test_that_catches_the_refusal_still_fails(tmp_path: Path) -> None:
    shutil.copyfile(TESTS / "conftest.py", tmp_path / "conftest.py")
    (tmp_path / "test_sneaky.py").write_text(
        "import socket\n\n\n"
        "def test_sneaky():\n"
        "    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:\n"
        "        try:\n"
        "            sock.sendto(b'x', ('239.74.163.2', 43113))\n"
        "        except OSError:\n"
        "            pass\n", encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
                          capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path)
    assert done.returncode == 1, done.stdout
    assert "the test left loopback: socket.sendto to ('239.74.163.2', 43113)" in done.stdout
