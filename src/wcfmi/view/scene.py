"""What the live view draws: the variables it shows (by role), the chair's geometry, and the course file.

Roles are found in a run's output names the way :mod:`wcfmi.plot` finds the chair, whatever the components are
called: the pose (``x``, ``y``, ``psi``) and virtual wheel speeds from the component that has them, the caster
angles from the one with ``phi_L``/``phi_R`` outputs (the estimator), the rendered wheel speeds from the plant
(the component with ``tau_m_L``), hand moments ``M_L``/``M_R``, biofeedback moments ``M_BF_L``/``M_BF_R``.

A course file (``--course FILE.json``; README "Live view") draws markers on the floor, in metres, floor frame::

    {"format": "wcfmi-course/1", "name": "slalom",
     "path": [[0, 0], [2, 0.5], ...],          # target path: a polyline of (x, y) points, optional
     "cones": [[2, 0], [4, 0], ...],           # cones at (x, y), optional
     "cone_radius": 0.1}                       # drawn radius [m], optional (default 0.1)
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from wcfmi.errors import InputError
from wcfmi.models.wheelchair import ChairParams

COURSE_FORMAT = "wcfmi-course/1"
"""The ``format`` of a course file this version reads."""

ROLES = ("x", "y", "psi", "phi_L", "phi_R", "omega_ref_L", "omega_ref_R", "omega_L", "omega_R", "M_L", "M_R",
         "M_BF_L", "M_BF_R")
"""What the page shows, in the order of the streamed columns: pose, casters, virtual (``omega_ref``) and rendered
wheel speeds, hand and biofeedback moments."""

GEOMETRY = ("b", "r", "x_s", "y_s", "d", "r_c")
"""The chair's dimensions the scene draws (:class:`wcfmi.models.wheelchair.ChairParams`) [m]."""


def _components(names: Sequence[str], variable: str) -> list[str]:
    return [n.rpartition(".")[0] for n in names if n.rpartition(".")[2] == variable]


def roles(names: Sequence[str]) -> dict[str, str]:
    """The output name (``component.variable``) of every role of :data:`ROLES` found in ``names``.

    A pose needs ``x``, ``y`` and ``psi`` of one component (``chair`` preferred); roles not found are left out.
    """
    have = set(names)

    def first(variable: str, candidates: Sequence[str]) -> str | None:
        found = [c for c in candidates if f"{c}.{variable}" in have]
        return f"{found[0]}.{variable}" if found else None

    chairs = sorted({c for c in _components(names, "x") if {f"{c}.y", f"{c}.psi"} <= have},
                    key=lambda c: c != "chair")
    chair = chairs[0] if chairs else None
    others = [c for c in dict.fromkeys(n.rpartition(".")[0] for n in names) if c != chair]
    plants = [c for c in others if f"{c}.tau_m_L" in have]
    picked: dict[str, str | None] = {}
    for side in ("L", "R"):
        picked[f"phi_{side}"] = first(f"phi_{side}", others)
        picked[f"omega_ref_{side}"] = first(f"omega_{side}", [chair] if chair else [])
        picked[f"omega_{side}"] = first(f"omega_{side}", plants)
        picked[f"M_{side}"] = first(f"M_{side}", others)
        picked[f"M_BF_{side}"] = first(f"M_BF_{side}", others)
    for axis in ("x", "y", "psi"):
        picked[axis] = f"{chair}.{axis}" if chair else None
    return {role: picked[role] for role in ROLES if picked.get(role) is not None}  # type: ignore[misc]


def geometry(values: Mapping[str, Any] | None = None) -> dict[str, float]:
    """The chair's :data:`GEOMETRY` from its parameter ``values`` where given, else :class:`ChairParams` defaults."""
    defaults = ChairParams()
    values = values or {}
    return {name: float(values.get(name, getattr(defaults, name))) for name in GEOMETRY}


def _points(path: Path, key: str, value: Any) -> list[list[float]]:
    if not isinstance(value, list) or not all(isinstance(p, list) and len(p) == 2 for p in value):
        raise InputError(f"{path}: {key!r} must be a list of [x, y] points in metres, got {value!r:.60}")
    points = []
    for i, point in enumerate(value):
        if not all(isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c) for c in point):
            raise InputError(f"{path}: {key}[{i}] = {point!r}: coordinates must be finite numbers [m]")
        points.append([float(point[0]), float(point[1])])
    return points


def read_course(path: str | Path) -> dict[str, Any]:
    """Read and check a course file (module docstring): ``{"name", "path", "cones", "cone_radius"}``.

    Raises
    ------
    InputError
        The file is missing, no JSON, of another format, or has a malformed entry (one line naming it).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise InputError(f"--course {path}: cannot read it ({err.strerror})") from err
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"--course {path}: not a JSON file ({err})") from err
    if not isinstance(data, dict) or data.get("format") != COURSE_FORMAT:
        got = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise InputError(f"{path}: 'format' = {got!r}: a course file has \"format\": \"{COURSE_FORMAT}\"")
    unknown = sorted(set(data) - {"format", "name", "path", "cones", "cone_radius"})
    if unknown:
        raise InputError(f"{path}: unknown keys {unknown}; a course has name, path, cones, cone_radius")
    radius = data.get("cone_radius", 0.1)
    if not (isinstance(radius, int | float) and not isinstance(radius, bool) and 0 < radius < math.inf):
        raise InputError(f"{path}: cone_radius = {radius!r}: must be a number > 0 [m]")
    return {"name": str(data.get("name", path.stem)), "path": _points(path, "path", data.get("path", [])),
            "cones": _points(path, "cones", data.get("cones", [])), "cone_radius": float(radius)}
