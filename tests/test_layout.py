"""The package layout holds: who may import whom, one error tree, no asserts (a static scan, nothing imported)."""

from __future__ import annotations

import ast
import builtins
import re
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "wcfmi"

IO_MODULES = frozenset({
    "csv", "json", "zipfile", "tarfile", "gzip", "bz2", "lzma", "pathlib", "os", "shutil", "tempfile", "glob",
    "io", "socket", "sqlite3", "pickle", "shelve", "mmap", "subprocess", "urllib", "http", "ftplib", "fileinput",
    "can", "canopen", "fmpy", "pythonfmu", "lxml", "matplotlib", "h5py", "scipy.io",
})
"""Modules that read or write files, sockets or buses (third-party I/O included): not for the physics."""

BUILTIN_EXCEPTIONS = frozenset(
    name for name, obj in vars(builtins).items() if isinstance(obj, type) and issubclass(obj, BaseException)
) - {"NotImplementedError", "SystemExit", "KeyboardInterrupt"}  # abstract methods; exit; SIGTERM as Ctrl-C
"""Built-in exception classes that library code must not raise bare (a WcfmiError subclass inherits one)."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def sources(package: str = "wcfmi") -> list[Path]:
    folder = SRC.joinpath(*package.split("."))
    files = sorted(folder.rglob("*.py")) if folder.is_dir() else [folder.with_suffix(".py")]
    return [p for p in files if "__pycache__" not in p.parts]


@cache
def tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), str(path))


def imports(path: Path) -> Iterator[tuple[str, int]]:
    """(absolute dotted module, line) of every import in ``path``, lazy and TYPE_CHECKING ones included.

    ``from a import b`` yields ``a`` and ``a.b`` (``b`` may be a submodule).
    """
    here = module_name(path).split(".")
    is_package = path.name == "__init__.py"
    for node in ast.walk(tree(path)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here if is_package else here[:-1]
                base = base[: len(base) - (node.level - 1)]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            yield module, node.lineno
            for alias in node.names:
                yield f"{module}.{alias.name}", node.lineno


def is_under(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def wcfmi_file(module: str) -> Path | None:
    """The source file of a wcfmi module, or None (a class or function imported by ``from``, or not wcfmi)."""
    base = SRC.joinpath(*module.split("."))
    for candidate in (base / "__init__.py", base.with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def reached(package: str) -> dict[str, str]:
    """Every wcfmi module that ``package``'s files reach through their imports, by the import chain to it."""
    found: dict[str, str] = {}
    todo = [(path, module_name(path)) for path in sources(package)]
    while todo:
        path, chain = todo.pop()
        for module, line in imports(path):
            target = wcfmi_file(module) if is_under(module, "wcfmi") else None
            if target is None:
                continue
            name = module_name(target)
            if name not in found:
                found[name] = f"{chain} (line {line}) -> {name}"
                todo.append((target, found[name]))
    return found


def command_line_modules() -> set[str]:
    """The command line: the package wcfmi.cli, and any other module that parses arguments (imports argparse)."""
    return {module_name(path) for path in sources()
            if is_under(module_name(path), "wcfmi.cli") or any(m == "argparse" for m, _ in imports(path))}


def forbidden_reach(package: str, denied: tuple[str, ...], command_line: bool = False) -> list[str]:
    """The modules of ``package``, and those they reach, that are under ``denied`` (or are command line)."""
    chains = {module_name(path): module_name(path) for path in sources(package)} | reached(package)
    cli = command_line_modules() if command_line else set()
    return sorted(chain for name, chain in chains.items() if name in cli or any(is_under(name, d) for d in denied))


def test_models_import_no_io_module() -> None:
    found = [f"{path.relative_to(SRC)}:{line}: imports {module}" for path in sources("wcfmi.models")
             for module, line in imports(path)
             if any(is_under(module, io) for io in IO_MODULES)]
    assert found == []


def test_models_reach_no_fmi_ssp_master_drive_recordings_nor_cli() -> None:
    denied = ("wcfmi.fmi", "wcfmi.ssp", "wcfmi.master", "wcfmi.drive", "wcfmi.recordings")
    assert forbidden_reach("wcfmi.models", denied, command_line=True) == []


def test_drive_reaches_nothing_of_the_master_nor_the_cli() -> None:
    assert forbidden_reach("wcfmi.drive", ("wcfmi.master",), command_line=True) == []


def test_master_reaches_nothing_of_the_cli() -> None:
    assert forbidden_reach("wcfmi.master", (), command_line=True) == []


def test_the_command_line_is_one_package() -> None:
    """Arguments are parsed only in wcfmi.cli, and no module elsewhere is named like a command line."""
    outside = [path for path in sources() if not is_under(module_name(path), "wcfmi.cli")]
    found = sorted(command_line_modules() - {module_name(path) for path in sources("wcfmi.cli")})
    found += [str(path.relative_to(SRC)) for path in outside if path.stem == "cli" or path.stem.startswith("cli_")]
    assert found == []


RUNTIME = ("wcfmi.master", "wcfmi.simulation")
"""What runs a system: it loads, instantiates and steps FMUs that exist, and builds none."""
BUILDERS = ("wcfmi.fmi.builder", "wcfmi.native.build", "wcfmi.checkout", "pythonfmu.builder", "pythonfmu.deploy")
"""What builds FMUs (wcfmi's builders, pythonfmu's build tooling) and knows a checkout's folders."""


def test_the_runtime_reaches_nothing_of_the_builders() -> None:
    found = [chain for package in RUNTIME for chain in forbidden_reach(package, BUILDERS)]
    modules = {module_name(path) for package in RUNTIME for path in sources(package)}
    modules |= {name for package in RUNTIME for name in reached(package)}
    found += [f"{name}:{line}: imports {module}" for name in sorted(modules) for module, line in imports(
        wcfmi_file(name) or SRC / "missing.py") if any(is_under(module, b) for b in BUILDERS)]
    assert found == []


def test_the_runtime_holds_no_path_of_a_checkout() -> None:
    """No ``Path(__file__).parents[N]`` leaving the package (``REPO_SSP``: a git checkout's ``ssp/``)."""
    modules = {module_name(path) for package in RUNTIME for path in sources(package)}
    modules |= {name for package in RUNTIME for name in reached(package)}
    found = []
    for name in sorted(modules):
        path = wcfmi_file(name)
        depth = len(name.split(".")) - (0 if path is not None and path.name == "__init__.py" else 1)
        for node in ast.walk(tree(path)) if path is not None else ():
            if (isinstance(node, ast.Subscript) and isinstance(node.value, ast.Attribute)
                    and node.value.attr == "parents" and "__file__" in ast.unparse(node.value)
                    and not (isinstance(node.slice, ast.Constant) and node.slice.value < depth)):
                found.append(f"{name}:{node.lineno}: {ast.unparse(node)}")
    assert found == []


def package_of(module: str, path: Path | None = None) -> str:
    """The package a module belongs to (a package's ``__init__`` to itself)."""
    return module if path is not None and path.name == "__init__.py" else module.rpartition(".")[0]


def test_no_private_name_crosses_a_package() -> None:
    """``from wcfmi.a.b import _c`` only from within ``wcfmi.a`` (a private name is its package's own)."""
    found = []
    for path in sources():
        here = package_of(module_name(path), path)
        for node in ast.walk(tree(path)):
            if not isinstance(node, ast.ImportFrom) or node.level or not is_under(node.module or "", "wcfmi"):
                continue
            source = wcfmi_file(node.module or "")
            there = package_of(node.module or "", source)
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__") and there != here:
                    found.append(f"{path.relative_to(SRC)}:{node.lineno}: {node.module}.{alias.name}")
    assert found == []


def raised_names(path: Path) -> Iterator[tuple[str, int]]:
    for node in ast.walk(tree(path)):
        if isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(exc, ast.Name):
                yield exc.id, node.lineno


def error_classes() -> dict[str, ast.ClassDef]:
    """The exception classes of wcfmi.errors by name."""
    body = tree(PACKAGE / "errors.py").body
    return {node.name: node for node in body if isinstance(node, ast.ClassDef) and node.name != "Problem"}


def test_every_error_class_is_in_errors_py_in_its_tree() -> None:
    """No exception class outside errors.py; each under WcfmiError but Terminated (the normal end); all drawn."""
    elsewhere = [f"{path.relative_to(SRC)}:{node.lineno}: {node.name}" for path in sources()
                 if path != PACKAGE / "errors.py" for node in ast.walk(tree(path)) if isinstance(node, ast.ClassDef)
                 and any(ast.unparse(b).endswith(("Error", "Exception", "Terminated")) for b in node.bases)]
    assert elsewhere == []
    classes = error_classes()
    parents = {name: [ast.unparse(b) for b in node.bases] for name, node in classes.items()}

    def rooted(name: str) -> bool:
        return name == "WcfmiError" or any(rooted(p) for p in parents.get(name, []) if p in classes)

    assert sorted(name for name in classes if not rooted(name)) == ["Terminated"]
    drawing = ast.get_docstring(tree(PACKAGE / "errors.py")) or ""
    assert [name for name in classes if name != "Terminated" and f" {name} " not in drawing + " "
            and f" {name}\n" not in drawing + "\n"] == []


def test_every_error_class_is_raised_and_tested_by_name() -> None:
    """Each class of errors.py is made somewhere in the library (or is the base of one that is) and named in a test."""
    classes = error_classes()
    made = {node.func.id for path in sources() if path != PACKAGE / "errors.py" for node in ast.walk(tree(path))
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in classes}
    bases = {ast.unparse(b) for name in made for b in classes[name].bases}
    while bases - made:
        made |= bases
        bases = {ast.unparse(b) for name in bases if name in classes for b in classes[name].bases}
    assert sorted(set(classes) - made) == []
    tests = sorted(Path(__file__).parent.glob("test_*.py"))  # here the classes are strings, not names
    used = [node for path in tests for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))]
    named = {n.id for n in used if isinstance(n, ast.Name)} | {n.attr for n in used if isinstance(n, ast.Attribute)}
    assert sorted(set(classes) - named) == []


def test_library_raises_no_bare_builtin_exception() -> None:
    found = [f"{path.relative_to(SRC)}:{line}: raise {name}" for path in sources()
             for name, line in raised_names(path) if name in BUILTIN_EXCEPTIONS]
    assert found == []


def test_library_has_no_assert_statement() -> None:
    found = [f"{path.relative_to(SRC)}:{node.lineno}" for path in sources() for node in ast.walk(tree(path))
             if isinstance(node, ast.Assert)]
    assert found == []



def test_a_model_binary_older_than_its_source_is_refused(tmp_path: Path) -> None:
    """The stale-build check left wcfmi.models (it reads file times) for the package root: it still refuses."""
    import os
    from importlib.machinery import EXTENSION_SUFFIXES

    import wcfmi
    from wcfmi.errors import StaleBuildError

    binary = tmp_path / f"motor{EXTENSION_SUFFIXES[0]}"
    binary.write_bytes(b"")
    source = tmp_path / "motor.py"
    source.write_text("")
    os.utime(binary, (1_000_000, 1_000_000))
    with pytest.raises(StaleBuildError, match=r"motor\.py changed after it was compiled"):
        wcfmi._refuse_stale_binaries(tmp_path)
    os.utime(binary, None)
    os.utime(source, (1_000_000, 1_000_000))
    wcfmi._refuse_stale_binaries(tmp_path)  # a binary newer than its source is fine


def test_the_errors_that_replaced_built_ins_are_both(tmp_path: Path) -> None:
    """``except WcfmiError`` now catches them, and ``except KeyError`` / ``ValueError`` still does."""
    from wcfmi.errors import RecordingError, UnitError, WcfmiError
    from wcfmi.results import Result
    from wcfmi.units import check_unit

    with pytest.raises(UnitError, match=r"^unit 'furlong' is not in wcfmi.units.UNITS") as unit:
        check_unit("furlong")
    assert isinstance(unit.value, WcfmiError) and isinstance(unit.value, KeyError)
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s],x [m]\n0,1\n")
    with pytest.raises(RecordingError, match=r"bad\.csv: the first column must be 'time'") as result:
        Result.from_csv(bad)
    assert isinstance(result.value, ValueError)


ROOT = SRC.parent
DOC_REFERENCE = re.compile(r"(?P<file>[\w/.-]*\b[\w-]+\.md)\b"
                           r"(?:[,;]? ?(?:\"(?P<section>[^\"]+)\"|§ ?(?P<number>\d+)))?")
"""A document cited in the code: ``docs/models.md``, ``models.md §3``, ``(architecture.md, "The real drive ...")``."""


def cited_documents() -> Iterator[tuple[str, re.Match[str]]]:
    for path in [*sources(), *sorted((ROOT / "fmus").glob("*.py")), *sorted((ROOT / "bench").glob("*.py"))]:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for match in DOC_REFERENCE.finditer(line):
                yield f"{path.relative_to(ROOT)}:{number}", match


def document(name: str) -> Path | None:
    """The repository's file a citation names: as written from the root, else under docs/."""
    for candidate in (ROOT / name, ROOT / "docs" / Path(name).name):
        if candidate.is_file():
            return candidate
    return None


def test_every_document_the_code_cites_exists_with_its_section() -> None:
    """A docstring's reference resolves: the file is in the repository, a quoted section or § one of its headings."""
    unresolved = []
    for where, match in cited_documents():
        found = document(match["file"])
        if found is None:
            unresolved.append(f"{where}: {match['file']} is not in the repository")
            continue
        lines = found.read_text(encoding="utf-8").splitlines()
        headings = [line.lstrip("#").strip() for line in lines if line.startswith("#")]
        # a section is a heading or a paragraph that begins with its name (models.md's "Time across masters **[E]**")
        if match["section"] and not any(line.lstrip("# ").startswith(match["section"]) for line in lines):
            unresolved.append(f"{where}: {match['file']} has no section {match['section']!r}")
        if match["number"] and not any(h.startswith(f"{match['number']}.") for h in headings):
            unresolved.append(f"{where}: {match['file']} has no section §{match['number']}")
    assert unresolved == []
