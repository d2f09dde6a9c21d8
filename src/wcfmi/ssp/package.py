"""Read access to an SSP package (a ``.ssp`` zip archive or a folder) that never reaches outside it.

Archive entries with absolute paths, ``..`` components, backslashes or drive letters, symbolic links and
duplicates are refused when the archive is opened; references inside the package (component sources,
``.ssv`` sources) are refused when they would leave it. Nothing is ever written except by :meth:`extract`,
and only below the folder it is given.
"""

from __future__ import annotations

import shutil
import stat
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path, PurePosixPath
from typing import IO
from urllib.parse import unquote, urlsplit

from wcfmi.errors import FolderNotEmptyError, MissingFileError, Problem, UnsafePathError

MAX_UNPACKED_BYTES = 4 * 2**30
"""The largest total size an archive may unpack to (4 GiB), against zip bombs."""


def member_name(reference: str) -> str | None:
    """Return the package-relative path a relative URI ``reference`` names, or ``None`` if it may not be used.

    Absolute paths, URI schemes, fragments, backslashes and paths leaving the package are refused.

    Examples
    --------
    >>> member_name("resources/Gain.fmu"), member_name("./a%20b.ssv"), member_name("../x.fmu")
    ('resources/Gain.fmu', 'a b.ssv', None)
    """
    parts = urlsplit(reference)
    if parts.scheme or parts.netloc or parts.fragment or parts.query:
        return None
    return _safe_relative(unquote(parts.path))


def _safe_relative(name: str) -> str | None:
    if not name or "\\" in name or name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return None
    path = PurePosixPath(name)
    if any(part == ".." for part in path.parts):
        return None
    clean = str(PurePosixPath(*(part for part in path.parts if part != ".")))
    return None if clean in ("", ".") else clean


class Package:
    """An opened SSP package; use :func:`open_package`.

    Attributes
    ----------
    display
        How the package is named in problems (its path as given).
    problems
        The entries refused when the archive was opened (empty for a folder).
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.display = str(path)
        self.problems: list[Problem] = []
        self._zip: zipfile.ZipFile | None = None
        self._entries: dict[str, zipfile.ZipInfo] = {}
        if path.is_file():
            self._open_archive()

    @property
    def is_archive(self) -> bool:
        """Whether the package is a zip archive (else a folder)."""
        return self._zip is not None

    def file_name(self, name: str) -> str:
        """Return how the member ``name`` is named in problems."""
        return f"{self.display}/{name}"

    def variants(self) -> list[str]:
        """Return the SSD files at the package root, sorted."""
        if self._zip is not None:
            return sorted(n for n in self._entries if "/" not in n and n.endswith(".ssd"))
        return sorted(p.name for p in self.path.iterdir() if p.suffix == ".ssd" and p.is_file())

    def exists(self, name: str) -> bool:
        """Whether the member ``name`` (a package-relative path) is a regular file of the package."""
        if self._zip is not None:
            return name in self._entries
        target = self._folder_member(name)
        return target is not None and target.is_file()

    def read(self, name: str) -> bytes:
        """Return the contents of the member ``name`` (``MissingFileError``, a ``FileNotFoundError``, if not there)."""
        with self.open(name) as stream:
            return stream.read()

    @contextmanager
    def open(self, name: str) -> Iterator[IO[bytes]]:
        """Open the member ``name`` for binary reading (a seekable stream, also inside an archive)."""
        if self._zip is not None:
            if name not in self._entries:
                raise MissingFileError(self.file_name(name))
            with self._zip.open(self._entries[name]) as stream:
                yield stream
            return
        target = self._folder_member(name)
        if target is None:
            raise MissingFileError(self.file_name(name))
        with target.open("rb") as stream:
            yield stream

    def extract(self, workdir: Path) -> Path:
        """Unpack the archive into ``workdir`` (created; it must be empty) and return it.

        Only the entries accepted when the archive was opened are written, each checked again to land below
        ``workdir``. A folder package is not copied: its own path is returned.
        """
        if self._zip is None:
            return self.path
        workdir.mkdir(parents=True, exist_ok=True)
        if any(workdir.iterdir()):
            raise FolderNotEmptyError(f"{workdir} is not empty: an SSP archive is unpacked only into an empty folder")
        base = workdir.resolve()
        for name, info in sorted(self._entries.items()):
            target = (base / name).resolve()
            if not target.is_relative_to(base):
                raise UnsafePathError(f"{self.file_name(name)} would be written outside {base}")
            target.parent.mkdir(parents=True, exist_ok=True)
            with self._zip.open(info) as source, target.open("xb") as sink:
                shutil.copyfileobj(source, sink)
        return workdir

    def close(self) -> None:
        """Close the archive (idempotent)."""
        if self._zip is not None:
            self._zip.close()

    def _folder_member(self, name: str) -> Path | None:
        base = self.path.resolve()
        target = (base / name).resolve()
        return target if target.is_relative_to(base) else None

    def _open_archive(self) -> None:
        try:
            self._zip = zipfile.ZipFile(self.path)
        except (zipfile.BadZipFile, OSError) as err:
            self.problems.append(Problem(self.display, None, f"not a readable zip archive: {err}"))
            return
        total = 0
        for info in self._zip.infolist():
            refusal = self._refusal(info)
            if refusal:
                self.problems.append(Problem(self.display, None, f"zip entry {info.filename!r} {refusal}"))
            elif not info.is_dir():
                self._entries[str(_safe_relative(info.filename))] = info
                total += info.file_size
        if total > MAX_UNPACKED_BYTES:
            self.problems.append(
                Problem(self.display, None, f"archive unpacks to {total} bytes, more than {MAX_UNPACKED_BYTES}")
            )

    def _refusal(self, info: zipfile.ZipInfo) -> str | None:
        """Return why ``info`` is refused, or ``None``."""
        name = _safe_relative(info.filename.rstrip("/")) if info.is_dir() else _safe_relative(info.filename)
        if name is None:
            return "escapes the extraction folder (absolute path, '..', backslash or drive letter)"
        if stat.S_ISLNK(info.external_attr >> 16):
            return "is a symbolic link"
        if not info.is_dir() and name in self._entries:
            return "is a duplicate"
        return None


@contextmanager
def open_package(path: Path) -> Iterator[Package]:
    """Open the SSP archive or folder at ``path`` for reading, and close it afterwards."""
    package = Package(path)
    try:
        yield package
    finally:
        package.close()
