"""Build the wcfmi FMUs: one reproducible ``<Name>.fmu`` per thin script of ``fmus/``.

The archive has pythonfmu's layout (``resources/<module>.py``, ``resources/slavemodule.txt``,
``resources/pythonfmu/``, ``binaries/<platform>/<Name>.so|.dll``, ``modelDescription.xml``) and two additions:

- **the model code travels inside**: the runtime part of wcfmi (models, units, errors, results, the FMU base
  class) is copied into ``resources/`` under a package name unique to its version and content
  (``wcfmi_0_1_0_<hash>``), with its imports rewritten to that name. A target machine then needs only Python
  and the third-party packages listed in ``resources/requirements.txt`` (numpy; scipy for some models;
  python-can and canopen for the CAN drive; distribution names, see :data:`DISTRIBUTIONS`), not an
  installed wcfmi; and an FMU never picks up another wcfmi already imported by its host, nor lends it its own.
- **only what the FMU imports beyond that**: :data:`OPTIONAL_FILES` (the CAN drive client, the simulated drive
  and its EDS, the recording readers) go only into the FMUs whose script reaches them through its imports, under
  a name hashed over exactly the files that FMU embeds; the other FMUs keep the package, and the name, they had
  without them.
  Whatever else of wcfmi a script reaches (the master, the CLI, the builder) is a build error.
- **copies that exist**: before its first import of the package, the script calls
  :func:`wcfmi.fmi.slave.refresh_package_paths` (:func:`with_package_finder`), so that an FMU loaded after another
  of the same build, whose folder a host has deleted, imports the package's submodules from a copy that exists.
- **unique module names**: the script becomes ``resources/wcfmi_fmu_<script>_<tag>.py``. pythonfmu imports the
  script by module name, so two FMUs whose scripts share a module name would silently run the first one loaded.

Entries are sorted and time-stamped 1980-01-01, and the model description is deterministic (GUID from name and
version, fixed date), so two builds of the same sources give byte-identical files.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
import inspect
import logging
import re
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import tostring

import pythonfmu
from pythonfmu import Fmi2Slave

from wcfmi import __version__
from wcfmi.errors import BuildError
from wcfmi.fmi.embedding import PACKAGE_ROOT, rewrite_imports

logger = logging.getLogger(__name__)

FMU_SCRIPTS = Path(__file__).resolve().parents[3] / "fmus"
"""The thin FMU scripts of a source checkout (``fmus/`` beside ``src/``)."""

DEFAULT_OUT = Path("build") / "fmus"
"""Default output folder of ``wcfmi build`` (git-ignored)."""

RUNTIME_FILES = ("__init__.py", "errors.py", "units.py", "pacing.py", "results.py", "fmi/__init__.py",
                 "fmi/description.py", "fmi/slave.py")
"""Files of wcfmi copied into every FMU besides ``models/`` (the builder itself, the CLI, the master stay out)."""

OPTIONAL_FILES = ("drive/__init__.py", "drive/canlog.py", "drive/cia402.py", "drive/client.py", "drive/config.py",
                  "drive/feedback.py", "drive/sim.py", "drive/slave.py", "recordings/__init__.py",
                  "recordings/playback.py", "recordings/smartwheel.py")
"""Files of wcfmi copied only into the FMUs that import them (not ``drive/plant.py`` nor ``drive/component.py``:
they adapt the drive to the Python-wired ergometer and to the master, not to an FMU)."""

DATA_FILES = {"drive/sim.py": ("drive/wcfmi_drive.eds",),
              "recordings/playback.py": tuple(f"recordings/data/{name}" for name in (
                  "pushrimkinetics_propulsion.csv", "LICENSE.txt", "NOTICE.txt"))}
"""Data files that travel with a module (the EDS beside ``sim.py``, :func:`wcfmi.drive.sim.eds_path`; the
recording the ``User`` FMU plays by its ``recording`` parameter, with its licence,
:data:`wcfmi.recordings.playback.BUNDLED`):
inside the FMU, no tool takes them for a result table of the SSP."""

DISTRIBUTIONS = {"can": "python-can"}
"""pip distribution name by top-level import name, where they differ (an explicit table rather than
``importlib.metadata.packages_distributions()``, so that the build does not depend on what is installed)."""

EXTRAS = {"python-can": "can", "canopen": "can"}
"""The wcfmi extra that installs a distribution an FMU script needs."""

_EPOCH = (1980, 1, 1, 0, 0, 0)
_STDLIB = frozenset(sys.stdlib_module_names)


@dataclass(frozen=True)
class BuildStep:
    """Where :func:`build_all` is: about to build FMU ``index`` of ``total`` (``fmu`` None), or done with it.

    The library reports through a callback and logs; the command line prints (``wcfmi run``, ``wcfmi build``).
    """

    index: int
    total: int
    script: Path
    fmu: Path | None = None
    seconds: float = 0.0
    """Wall time of this FMU's build [s] (when ``fmu`` is set)."""


BuildProgress = Callable[[BuildStep], None]


@dataclass(frozen=True)
class Vendored:
    """The runtime part of wcfmi as it goes into an FMU: package name and rewritten sources by path."""

    name: str
    files: tuple[tuple[str, str], ...]

    def write(self, folder: Path) -> Path:
        """Write the package into ``folder`` (importable from there by :attr:`name`); return its directory."""
        for path, text in self.files:
            target = folder / self.name / path
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(text.encode("utf-8"))  # the bytes as read: a data file keeps its line ends
        return folder / self.name


PACKAGE_FINDER = "from wcfmi.fmi.slave import refresh_package_paths; refresh_package_paths()  # by wcfmi build\n"
"""The line :func:`with_package_finder` puts before a script's first import of wcfmi."""


def with_package_finder(source: str) -> str:
    """``source`` of an FMU script with :data:`PACKAGE_FINDER` before its first import of wcfmi.

    pythonfmu imports the script, and executes it again at every instantiation, before any slave exists: a
    process that loaded the package from another FMU's folder must learn of this one before the script's
    imports run (the ``[ctor] findClass`` / ``No module named`` failure of a second FMU in one process).
    """
    first = min((node.lineno for node in ast.parse(source).body if isinstance(node, (ast.Import, ast.ImportFrom))
                 and any(name.split(".")[0] == "wcfmi" for name in _imported_modules(node))), default=None)
    if first is None:
        raise BuildError("an FMU script must import its slave class from wcfmi")
    lines = source.splitlines(keepends=True)
    return "".join([*lines[: first - 1], PACKAGE_FINDER, *lines[first - 1:]])


def script_text(script: Path, package: str) -> str:
    """The text of ``script`` as an FMU embeds it: with :data:`PACKAGE_FINDER`, importing ``package``."""
    return rewrite_imports(with_package_finder(script.read_text(encoding="utf-8")), package)


def _imported_modules(node: ast.Import | ast.ImportFrom) -> list[str]:
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    return [node.module] if node.module and node.level == 0 else []


def runtime_sources(root: Path = PACKAGE_ROOT, extras: Sequence[str] = ()) -> list[tuple[str, str]]:
    """(relative path, source) of the runtime part of wcfmi and of the ``extras`` paths, sorted by path."""
    paths = [root / name for name in (*RUNTIME_FILES, *extras) if (root / name).is_file()]
    paths += sorted(p for p in (root / "models").rglob("*.py") if "__pycache__" not in p.parts)
    return sorted({(p.relative_to(root).as_posix(), p.read_bytes().decode("utf-8")) for p in paths})


def vendored_package(root: Path = PACKAGE_ROOT, version: str = __version__, extras: Sequence[str] = ()) -> Vendored:
    """The runtime part of wcfmi (with ``extras``) renamed ``wcfmi_<version>_<hash of its files>``.

    Without ``extras`` the name and files are those of every FMU that needs nothing of :data:`OPTIONAL_FILES`.
    """
    sources = runtime_sources(root, extras)
    digest = hashlib.sha256()
    for path, text in sources:
        digest.update(path.encode() + b"\0" + text.encode() + b"\0")
    name = f"wcfmi_{re.sub(r'[^0-9A-Za-z]', '_', version)}_{digest.hexdigest()[:10]}"
    return Vendored(name, tuple((path, rewrite_imports(text, name) if path.endswith(".py") else text)
                                for path, text in sources))


def _imports(path: Path) -> list[tuple[list[str], list[str]]]:
    """(dotted module name split, imported members) of every absolute import a file needs, lazy ones too.

    An import in the body of a ``try`` that catches ImportError is optional (the module copes without it) and
    is left out.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    optional = {id(node) for block in ast.walk(tree) if isinstance(block, ast.Try) and _catches_import_error(block)
                for statement in block.body for node in ast.walk(statement)}
    found: list[tuple[list[str], list[str]]] = []
    for node in ast.walk(tree):
        if id(node) in optional:
            continue
        if isinstance(node, ast.Import):
            found += [(alias.name.split("."), []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.module.split("."), [alias.name for alias in node.names]))
    return found


def _catches_import_error(block: ast.Try) -> bool:
    return any(isinstance(name, ast.Name) and name.id in ("ImportError", "ModuleNotFoundError")
               for handler in block.handlers if handler.type is not None for name in ast.walk(handler.type))


def _candidates(root: Path, parts: list[str], members: list[str]) -> list[Path]:
    """Files that ``from <root's package>.<parts[1:]> import <members>`` may load: packages on the way included."""
    paths = []
    for i in range(1, len(parts) + 1):
        prefix = root.joinpath(*parts[1:i])
        paths += [prefix / "__init__.py", prefix.with_suffix(".py")] if i > 1 else [prefix / "__init__.py"]
    return paths + [root.joinpath(*parts[1:], f"{member}.py") for member in members]


def required_extras(script: str | Path, root: Path = PACKAGE_ROOT) -> tuple[str, ...]:
    """The :data:`OPTIONAL_FILES` (and their :data:`DATA_FILES`) that ``script`` reaches through its imports.

    Static, over the sources in ``root``; the files every FMU embeds are not followed. A reached wcfmi module
    that is neither embedded in every FMU nor optional (the master, the CLI, the builder) is a BuildError.
    """
    always = {path for path, _ in runtime_sources(root)}
    reached: set[str] = set()
    todo = [Path(script)]
    while todo:
        path = todo.pop()
        for parts, members in _imports(path):
            if parts[0] != "wcfmi":
                continue
            for candidate in _candidates(root, parts, members):
                rel = candidate.relative_to(root).as_posix()
                if rel in reached or rel in always or not candidate.is_file():
                    continue
                if rel not in OPTIONAL_FILES:
                    raise BuildError(f"{script}: imports wcfmi/{rel} (through {path.name}), which does not travel "
                                     "inside an FMU")
                reached.add(rel)
                todo.append(candidate)
    data = [name for rel in reached for name in DATA_FILES.get(rel, ())]
    return tuple(sorted({*reached, *data}))


def vendored_for(script: str | Path, root: Path = PACKAGE_ROOT, version: str = __version__) -> Vendored:
    """The package to embed in the FMU of ``script``: the runtime part plus what it imports of the rest."""
    return vendored_package(root, version, required_extras(script, root))


def fmu_scripts(folder: Path = FMU_SCRIPTS) -> list[Path]:
    """The FMU scripts of ``folder`` (every ``*.py`` not starting with ``_``), sorted."""
    return sorted(p for p in folder.glob("*.py") if not p.name.startswith("_"))


def _slave_class(module: object, module_name: str) -> type[Fmi2Slave]:
    """The FMU class of a script: the most derived Fmi2Slave subclass defined in it (as pythonfmu picks it)."""
    found = [obj for _, obj in inspect.getmembers(module, inspect.isclass)
             if issubclass(obj, Fmi2Slave) and obj.__module__ == module_name and not inspect.isabstract(obj)]
    if len(found) != 1:
        raise BuildError(f"{module_name}: expected exactly one FMU class (an Fmi2Slave subclass) defined in the "
                         f"script, found {[c.__name__ for c in found]}")
    return found[0]


def _third_party_modules(start: Path, root: Path, package: str) -> set[str]:
    """Top-level names of the third-party modules that ``start`` imports, directly or through ``package``.

    Static: the imports (anywhere, lazy ones too, optional ones not: :func:`_imports`) of ``start`` and of
    every module of ``package`` (a folder of ``root``) that it reaches, read from the files; so the answer does
    not depend on what this process imported before.
    """
    tops: set[str] = set()
    seen: set[Path] = set()
    todo = [start]
    while todo:
        path = todo.pop()
        if path in seen or not path.is_file():
            continue
        seen.add(path)
        for parts, members in _imports(path):
            if parts[0] != package:
                tops.add(parts[0])
                continue
            for i in range(1, len(parts) + 1):  # the packages on the way and the module itself
                prefix = root.joinpath(*parts[:i])
                todo += [prefix / "__init__.py", prefix.with_suffix(".py")]
            todo += [root.joinpath(*parts, f"{member}.py") for member in members]
    return {t for t in tops if t not in _STDLIB and t not in {package, "pythonfmu", "wcfmi"} and not t.startswith("_")}


def _third_party(resources: Path, script: str, vendored: str) -> list[str]:
    """Third-party distributions that the FMU script ``script`` in ``resources`` imports (its requirements)."""
    return sorted(DISTRIBUTIONS.get(t, t) for t in _third_party_modules(resources / f"{script}.py", resources,
                                                                        vendored))


def missing_requirements(script: str | Path, root: Path = PACKAGE_ROOT) -> list[str]:
    """The distributions that ``script``'s code imports and this Python lacks (none: it can be built here)."""
    needed = _third_party_modules(Path(script), root.parent, root.name)
    return sorted(DISTRIBUTIONS.get(t, t) for t in needed if importlib.util.find_spec(t) is None)


def _describe(resources: Path, module_name: str, vendored: str) -> tuple[str, bytes, list[str]]:
    """Import the rewritten script from ``resources``, instantiate its class: (model name, XML, requirements).

    The modules imported for it are dropped afterwards, so that a later load of the FMU in this process
    imports them from the FMU's own resources; a package of the same name that an FMU loaded before left in
    ``sys.modules`` (its folder maybe removed since) is set aside meanwhile, then put back.
    """
    ours = [name for name in sys.modules if name in (module_name, vendored) or name.startswith(vendored + ".")]
    loaded = {name: sys.modules.pop(name) for name in ours}
    before = set(sys.modules)
    sys.path.insert(0, str(resources))
    try:
        spec = importlib.util.spec_from_file_location(module_name, resources / f"{module_name}.py")
        if spec is None or spec.loader is None:
            raise BuildError(f"cannot load {resources / module_name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        spec.loader.exec_module(module)
        cls = _slave_class(module, module_name)
        instance = cls(instance_name="build", resources=str(resources))
        xml = parseString(tostring(instance.to_xml(), "UTF-8")).toprettyxml(indent="  ", encoding="UTF-8")
        requirements = _third_party(resources, module_name, vendored)
        return str(instance.modelName), xml, requirements
    finally:
        sys.path.remove(str(resources))
        for name in set(sys.modules) - before:
            if name in (module_name, vendored) or name.startswith(vendored + "."):
                del sys.modules[name]
        sys.modules.update(loaded)


def write_archive(target: Path, files: dict[str, bytes]) -> Path:
    """Write an FMU archive reproducibly: entries sorted, dated 1980-01-01, mode 644; ``target`` replaced whole."""
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_suffix(".fmu.part")
    with zipfile.ZipFile(partial, "w") as zf:
        for arcname in sorted(files):
            info = zipfile.ZipInfo(arcname, date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, files[arcname])
    partial.replace(target)
    return target


def build_fmu(script: str | Path, out_dir: str | Path = DEFAULT_OUT, *, vendored: Vendored | None = None) -> Path:
    """Build one FMU from a thin script; return the path of ``<out_dir>/<Name>.fmu``.

    Parameters
    ----------
    script
        A thin FMU script (``fmus/*.py``): imports from ``wcfmi`` and defines one
        :class:`~wcfmi.fmi.slave.ModelSlave` subclass, whose name is the FMU's model name.
    out_dir
        Folder of the ``.fmu`` (created if needed; default ``build/fmus``).
    vendored
        The runtime package to embed (default: :func:`vendored_for` the script, from the installed wcfmi).

    Examples
    --------
    >>> build_fmu("fmus/wheelchair.py", "build/fmus")  # doctest: +SKIP
    PosixPath('build/fmus/Wheelchair.fmu')
    """
    script = Path(script)
    if not script.is_file():
        raise BuildError(f"no FMU script {script}")
    vendored = vendored or vendored_for(script)
    module_name = f"wcfmi_fmu_{re.sub(r'[^0-9A-Za-z_]', '_', script.stem)}_{vendored.name[len('wcfmi_'):]}"
    files: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="wcfmi_build_") as tmp:
        resources = Path(tmp)
        embedded = script_text(script, vendored.name)
        (resources / f"{module_name}.py").write_text(embedded, encoding="utf-8")
        vendored.write(resources)
        try:
            model_name, xml, requirements = _describe(resources, module_name, vendored.name)
        except BuildError:
            raise
        except Exception as err:
            raise BuildError(f"{script}: the FMU class could not be instantiated to describe it: "
                             f"{type(err).__name__}: {err}") from err
    files["modelDescription.xml"] = xml
    files[f"resources/{module_name}.py"] = embedded.encode("utf-8")
    files["resources/slavemodule.txt"] = module_name.encode("utf-8")
    files["resources/requirements.txt"] = "".join(f"{r}\n" for r in requirements).encode("utf-8")
    for path, text in vendored.files:
        files[f"resources/{vendored.name}/{path}"] = text.encode("utf-8")
    pythonfmu_root = Path(pythonfmu.__file__).parent
    for source in sorted(pythonfmu_root.glob("*.py")):
        files[f"resources/pythonfmu/{source.name}"] = source.read_bytes()
    for binary in sorted((pythonfmu_root / "resources" / "binaries").glob("*/*")):
        if binary.suffix in (".so", ".dll", ".dylib"):
            files[f"binaries/{binary.parent.name}/{model_name}{binary.suffix}"] = binary.read_bytes()
    target = write_archive(Path(out_dir) / f"{model_name}.fmu", files)
    logger.info("built %s from %s (module %s)", target, script, module_name)
    return target


def build_all(out_dir: str | Path = DEFAULT_OUT, scripts: Sequence[str | Path] | None = None, *,
              progress: BuildProgress | None = None) -> list[Path]:
    """Build every FMU script (default: all of ``fmus/``) into ``out_dir``; return the ``.fmu`` paths.

    Of all of ``fmus/``, a script whose code needs a package this Python lacks (python-can for the CAN drive,
    when only the ``fmi`` extra is installed) is left out with a warning that says what to install; a script
    named in ``scripts`` is built or fails. ``progress`` is called before and after each FMU
    (:class:`BuildStep`), so that a caller can show it.
    """
    chosen = [Path(s) for s in scripts] if scripts is not None else fmu_scripts()
    if not chosen:
        raise BuildError(f"no FMU scripts found in {FMU_SCRIPTS}")
    buildable = []
    for script in chosen:
        missing = missing_requirements(script)
        if not missing:
            buildable.append(script)
            continue
        extra = ",".join(sorted({EXTRAS.get(name, name) for name in missing}))
        what = f"{script.name}: it needs {', '.join(missing)}, not installed here (pip install 'wcfmi[{extra}]')"
        if scripts is not None:
            raise BuildError(f"cannot build {what}")
        logger.warning("not building %s", what)
    packages: dict[tuple[str, ...], Vendored] = {}
    built = []
    for index, script in enumerate(buildable, 1):
        if progress is not None:
            progress(BuildStep(index, len(buildable), script))
        start = time.perf_counter()
        extras = required_extras(script)
        if extras not in packages:
            packages[extras] = vendored_package(extras=extras)
        built.append(build_fmu(script, out_dir, vendored=packages[extras]))
        seconds = time.perf_counter() - start
        logger.info("FMU %d/%d: %s in %.2f s", index, len(buildable), built[-1].name, seconds)
        if progress is not None:
            progress(BuildStep(index, len(buildable), script, built[-1], seconds))
    return built
