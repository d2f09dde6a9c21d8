"""The checks run with pinned tools: constraints.txt pins every package pyproject asks for, as the build pins it.

A fresh clone once failed `make test` because the test extra asked for ``mypy>=1.10`` and pip took a newer mypy than
the build's ``mypy==2.4.1`` (issue 22, item 1): these tests read the files as text and import nothing of wcfmi.
"""

from __future__ import annotations

import re
from pathlib import Path

import tomllib
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]


def pins() -> dict[str, str]:
    """Package name (canonical) → the version constraints.txt pins."""
    found: dict[str, str] = {}
    for number, line in enumerate((ROOT / "constraints.txt").read_text().splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        name, sep, version = line.partition("==")
        assert sep and version, f"constraints.txt:{number}: {line!r} is not an exact pin (name==version)"
        found[canonicalize_name(name)] = version
    return found


def requirements() -> list[tuple[str, Requirement]]:
    """Every requirement pyproject.toml states (build, runtime, each extra), with where it is stated."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    stated = [("build-system.requires", r) for r in project["build-system"]["requires"]]
    stated += [("project.dependencies", r) for r in project["project"]["dependencies"]]
    for extra, items in project["project"]["optional-dependencies"].items():
        stated += [(f"optional-dependencies.{extra}", r) for r in items]
    return [(where, Requirement(text)) for where, text in stated if not text.startswith("wcfmi[")]


def test_every_requirement_is_pinned_at_a_version_it_admits() -> None:
    pinned = pins()
    problems = []
    for where, requirement in requirements():
        version = pinned.get(canonicalize_name(requirement.name))
        if version is None:
            problems.append(f"{where}: {requirement} has no pin in constraints.txt")
        elif not requirement.specifier.contains(version, prereleases=True):
            problems.append(f"{where}: {requirement} does not admit the pinned {version}")
    assert not problems, "\n".join(problems)


def test_the_tools_the_checks_run_are_pinned_as_the_build_pins_them() -> None:
    pinned = pins()
    for tool in ("mypy", "ruff", "pytest", "hypothesis", "pip", "setuptools", "wheel"):
        assert tool in pinned, f"constraints.txt pins no {tool}"
    # The build compiles the models with mypyc: the mypy that checks them is the mypy that compiles them.
    for where, requirement in requirements():
        exact = [s.version for s in requirement.specifier if s.operator == "=="]
        if where == "build-system.requires" and exact:
            assert pinned[canonicalize_name(requirement.name)] == exact[0], f"{requirement}: constraints.txt differs"


def test_the_makefile_installs_with_the_constraints() -> None:
    makefile = (ROOT / "Makefile").read_text()
    installs = [line for line in makefile.splitlines() if re.search(r"pip install\b", line)]
    assert installs, "the Makefile installs nothing"
    for line in installs:
        assert "constraints.txt" in line or "$(PIP_PINNED)" in line, f"unpinned install in the Makefile: {line.strip()}"
    assert "--build-constraint constraints.txt" in makefile
