"""matplotlib figures of a run (drawn off-screen, written to a file).

Every figure tells the sides apart the same way: left in blue, right in orange, each wheel's quantities in
its own panel (or, in the generic figure, left as a broad light line under right's thin dashed one, so
neither hides the other); what was simulated (virtual chair) solid, what the ergometer rendered dashed.
A :class:`RunMetadata` puts the run's system, coupling, step, stop time and parameters in the title.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wcfmi import __version__
from wcfmi.results import Result

if TYPE_CHECKING:
    from wcfmi.analysis import Analysis
    from wcfmi.models.biofeedback import BiofeedbackTables
    from wcfmi.ssp import System

LEFT, RIGHT, CHAIR = "tab:blue", "tab:orange", "black"
"""Colours of the left side, the right side and the whole chair."""

SIDES = (("L", "left", LEFT), ("R", "right", RIGHT))

ERGOMETER_NAMES = ("chair.omega_L", "plant.omega_L", "caster.phi_L", "biofeedback.M_BF_L", "user.M_L", "chair.x")
"""Variables that make a result the ergometer's (``ssp/SystemStructure.ssd``), drawn by :func:`ergometer_figure`."""

CHAIR_VARIABLES = ("x", "y", "v")
"""Variables a component needs to be taken for the chair by :func:`chair_components` (W1: pose and speed)."""


@dataclass(frozen=True)
class RunMetadata:
    """What the figure says about its run: the system, its variant, the coupling, step, stop time and parameters.

    Examples
    --------
    >>> RunMetadata("ssp/SystemStructure.ssd", step=0.001, algorithm="jacobi", stop_time=20).lines()[1]
    'jacobi, h = 0.001 s, stop time 20 s; wcfmi 0.1.0'
    """

    system: str
    variant: str = ""
    algorithm: str = ""
    step: float | None = None
    stop_time: float | None = None
    parameter_sets: tuple[str, ...] = ()
    """``component: file.ssv`` for each parameter set applied, then ``comp.var=value`` for each value given."""
    version: str = __version__

    @classmethod
    def of(cls, system: System, source: str | Path, *, algorithm: str, step: float, stop_time: float,
           extra_sets: Sequence[tuple[str | None, str]] = (), values: Sequence[tuple[str, str]] = ()) -> RunMetadata:
        """The metadata of a run of ``system`` (read from ``source``): its bindings, then the sets and values given."""
        sets = [f"{c.name}: {Path(b.source).name if b.source else 'inline'}"
                for c in system.elements for b in c.parameter_bindings]
        sets += [f"system: {Path(b.source).name if b.source else 'inline'}" for b in system.parameter_bindings]
        sets += [f"{comp or 'found by names'}: {Path(file).name} (given)" for comp, file in extra_sets]
        sets += [f"{name}={value} (given)" for name, value in values]
        shown = Path(source)
        if shown.suffix not in (".ssd", ".ssp"):  # a package folder: name the SSD too
            shown /= system.variant
        if shown.is_absolute() and shown.is_relative_to(Path.cwd()):
            shown = shown.relative_to(Path.cwd())
        return cls(str(shown), system.variant_name, algorithm, step, stop_time, tuple(sets))

    def lines(self) -> list[str]:
        """The title: system and variant; coupling, step, stop time and version; the parameters (wrapped)."""
        head = f"{self.variant} — {self.system}" if self.variant else self.system
        run = [self.algorithm] if self.algorithm else []
        run += [f"h = {self.step:g} s"] if self.step is not None else []
        run += [f"stop time {self.stop_time:g} s"] if self.stop_time is not None else []
        lines = [head, f"{', '.join(run)}; wcfmi {self.version}" if run else f"wcfmi {self.version}"]
        if self.parameter_sets:
            lines += textwrap.wrap("parameters: " + ", ".join(self.parameter_sets), 190)
        return lines


def _figure(size: tuple[float, float], metadata: RunMetadata | None) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    if metadata is not None:
        fig.suptitle("\n".join(metadata.lines()), fontsize="medium")
    return fig


def _path_panel(ax: Any, x: np.ndarray, y: np.ndarray, t: np.ndarray, title: str) -> None:
    """The chair's path with its start and end marked, axes equal (so a turn looks like one)."""
    ax.plot(x, y, color=CHAIR, label="path")
    marks = np.arange(5.0 * (np.floor(t[0] / 5.0) + 1), t[-1], 5.0)  # where the chair was every 5 s
    at = np.searchsorted(t, marks)
    if at.size:
        ax.plot(x[at], y[at], "|", color="dimgray", markersize=10, markeredgewidth=2, label="every 5 s")
        for k, time in zip(at, marks, strict=True):
            ax.annotate(f"{time:g} s", (x[k], y[k]), textcoords="offset points", xytext=(6, -10), fontsize="x-small")
    ax.plot(x[0], y[0], "o", color="tab:green", markersize=9, label=f"start (t = {t[0]:g} s)")
    ax.plot(x[-1], y[-1], "s", color="tab:red", markersize=9, label=f"end (t = {t[-1]:g} s)")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")


def ergometer_figure(result: Result, metadata: RunMetadata | None = None) -> Any:
    """The ergometer's figure (a matplotlib ``Figure``, off-screen): left wheel, right wheel, chair in columns.

    Rows of the two wheel columns (left blue, right orange, each row sharing its y axis): wheel speed of the
    virtual chair ω* (solid) and as the ergometer rendered it (plant, dashed); hand and biofeedback moments;
    the tracking error ω_wheel − ω*; the estimated caster angle. The chair column: its path (start and end
    marked, axes equal), speed and yaw rate (in the results' unit, as :func:`result_figure` draws it).
    ``result`` needs the ``user``, ``biofeedback``, ``chair``, ``caster`` and ``plant`` outputs of
    ``ssp/SystemStructure.ssd``; ``metadata`` goes in the title.
    """
    t = result["time"]
    fig = _figure((17, 13), metadata)
    grid = fig.add_gridspec(4, 3)
    time_label = "time [s]"
    first = fig.add_subplot(grid[0, 0])
    rows: list[list[Any]] = [[first, fig.add_subplot(grid[0, 1], sharex=first, sharey=first)]]
    for row in range(1, 4):
        left = fig.add_subplot(grid[row, 0], sharex=first)
        rows.append([left, fig.add_subplot(grid[row, 1], sharex=first, sharey=left)])
    for column, (side, name, colour) in enumerate(SIDES):
        ax = rows[0][column]
        ax.plot(t, result[f"chair.omega_{side}"], color=colour, linewidth=3, alpha=0.45, label=f"{name}: virtual ω*")
        ax.plot(t, result[f"plant.omega_{side}"], "--", color=colour, linewidth=1.2, label=f"{name}: rendered ω")
        ax.set(ylabel="wheel speed [rad/s]", title=f"{name.capitalize()} wheel: virtual chair vs ergometer")
        ax = rows[1][column]
        ax.plot(t, result[f"user.M_{side}"], color=colour, linewidth=2.5, alpha=0.5, label=f"{name}: hand M")
        ax.plot(t, result[f"biofeedback.M_BF_{side}"], color=CHAIR, linewidth=0.9,
                label=f"{name}: biofeedback M_BF")
        ax.set(ylabel="moment [N·m]", title=f"{name.capitalize()} hand and biofeedback moments")
        ax = rows[2][column]
        ax.plot(t, result[f"plant.omega_{side}"] - result[f"chair.omega_{side}"], color=colour,
                label=f"{name}: ω_wheel − ω*")
        ax.set(ylabel="ω_wheel − ω* [rad/s]", title=f"{name.capitalize()} wheel: tracking error")
        ax = rows[3][column]
        ax.plot(t, result[f"caster.phi_{side}"], color=colour, label=f"{name} caster φ")
        ax.set(xlabel=time_label, ylabel=f"caster angle [{result.units.get(f'caster.phi_{side}', '')}]",
               title=f"{name.capitalize()} caster: estimated angle")
    for ax in (a for row in rows for a in row):
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small", loc="upper left")
        if not ax.get_xlabel():
            ax.set_xlabel(time_label)
    _path_panel(fig.add_subplot(grid[0:2, 2]), result["chair.x"], result["chair.y"], t,
                "Virtual chair: path of the rear-axle midpoint")
    ax = fig.add_subplot(grid[2, 2], sharex=first)
    ax.plot(t, result["chair.v"], color=CHAIR, label="speed v")
    ax.set(xlabel=time_label, ylabel="speed [m/s]", title="Virtual chair: speed")
    ax = fig.add_subplot(grid[3, 2], sharex=first)
    ax.plot(t, result["chair.omega"], color=CHAIR, label="yaw rate ω (+ to the left)")
    ax.set(xlabel=time_label, ylabel=f"yaw rate [{result.units.get('chair.omega', '')}]",
           title="Virtual chair: yaw rate")  # in the results' unit, as result_figure draws it
    for ax in fig.axes[-2:]:
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small", loc="upper left")
    return fig


def plot_ergometer(result: Result, path: str | Path, metadata: RunMetadata | None = None) -> Path:
    """Draw :func:`ergometer_figure` into ``path`` (PNG, PDF or SVG by the suffix; parent folders created)."""
    return _save(ergometer_figure(result, metadata), path)


def chair_components(result: Result) -> list[str]:
    """Components of ``result`` that are a wheelchair, whatever they are called: those with ``x``, ``y`` and ``v``.

    Examples
    --------
    >>> r = Result.from_rows([0.0], ["vc.x", "vc.y", "vc.v", "user.M_L"], [[0, 0, 0, 1]], ["m", "m", "m/s", "N.m"])
    >>> chair_components(r)
    ['vc']
    """
    names = set(result.names)
    components = dict.fromkeys(n.rpartition(".")[0] for n in result.names if "." in n)
    return [c for c in components if all(f"{c}.{v}" in names for v in CHAIR_VARIABLES)]


def _panels(names: Sequence[str]) -> list[tuple[str, ...]]:
    """Variables grouped into panels: ``a.b_L`` with ``a.b_R`` (left, right), every other one alone."""
    present = set(names)
    panels: list[tuple[str, ...]] = []
    for name in names:
        if name.endswith("_L") and name[:-2] + "_R" in present:
            panels.append((name, name[:-2] + "_R"))
        elif not (name.endswith("_R") and name[:-2] + "_L" in present):
            panels.append((name,))
    return panels


def _series_panel(ax: Any, result: Result, names: tuple[str, ...]) -> None:
    """One variable, or a left/right pair: left broad and light under right thin and dashed, so both show."""
    t = result["time"]
    unit = result.units.get(names[0], "")
    if len(names) == 2:
        ax.plot(t, result[names[0]], color=LEFT, linewidth=3, alpha=0.5, label=f"left ({names[0]})")
        ax.plot(t, result[names[1]], "--", color=RIGHT, linewidth=1.2, label=f"right ({names[1]})")
        ax.set(title=f"{names[0]}, {names[1]}", ylabel=f"{names[0].rpartition('.')[2][:-2]} [{unit}]")
    else:
        ax.plot(t, result[names[0]], color=CHAIR, label=names[0])
        ax.set(title=names[0], ylabel=f"{names[0].rpartition('.')[2]} [{unit}]")
    ax.set_xlabel("time [s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper left")


def result_figure(result: Result, variables: Sequence[str] | None = None,
                  metadata: RunMetadata | None = None) -> Any:
    """Any result as a figure: first the chair's path, speed, yaw rate and wheel speeds, then the other variables.

    The chair is every component with ``x``, ``y`` and ``v`` (:func:`chair_components`), whatever its name; its
    path has start and end marked and equal axes, and its ``v``, ``omega`` and ``omega_L``/``omega_R`` get a
    panel each where present. The other variables follow one panel each, a ``_L``/``_R`` pair sharing one
    (left blue, right orange): the first 16 panels, or those of ``variables``.
    """
    t = result["time"]
    chairs = chair_components(result)
    chair_panels: list[tuple[str, str]] = []  # (kind, component)
    for c in chairs:
        chair_panels.append(("path", c))
        chair_panels += [(kind, c) for kind, var in (("speed", "v"), ("yaw", "omega"), ("wheels", "omega_L"))
                         if f"{c}.{var}" in result.names]
    shown = {f"{c}.{v}" for c in chairs for v in ("x", "y", "v", "omega", "omega_L", "omega_R")}
    rest = _panels(list(variables) if variables else [n for n in result.names if n != "time" and n not in shown])
    rest = rest if variables else rest[:16]
    columns = 4 if len(chair_panels) + len(rest) > 4 else max(len(chair_panels) + len(rest), 1)
    chair_rows = -(-len(chair_panels) // columns)
    rows = max(chair_rows + -(-len(rest) // columns), 1)
    fig = _figure((4.2 * columns, 3.2 * rows + (1.0 if metadata else 0.0)), metadata)
    grid = fig.add_gridspec(rows, columns)
    for i, (kind, c) in enumerate(chair_panels):
        ax = fig.add_subplot(grid[i // columns, i % columns])
        if kind == "path":
            _path_panel(ax, result[f"{c}.x"], result[f"{c}.y"], t, f"{c}: path")
        elif kind == "speed":
            ax.plot(t, result[f"{c}.v"], color=CHAIR, label=f"{c}.v")
            ax.set(title=f"{c}: speed", xlabel="time [s]", ylabel=f"speed [{result.units.get(f'{c}.v', '')}]")
        elif kind == "yaw":
            ax.plot(t, result[f"{c}.omega"], color=CHAIR, label=f"{c}.omega (+ to the left)")
            ax.set(title=f"{c}: yaw rate", xlabel="time [s]",
                   ylabel=f"yaw rate [{result.units.get(f'{c}.omega', '')}]")
        else:
            _series_panel(ax, result, (f"{c}.omega_L", f"{c}.omega_R"))
            ax.set(title=f"{c}: wheel speeds", ylabel=f"wheel speed [{result.units.get(f'{c}.omega_L', '')}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small", loc="upper left")
    for i, names in enumerate(rest):
        _series_panel(fig.add_subplot(grid[chair_rows + i // columns, i % columns]), result, names)
    return fig


def plot_result(result: Result, path: str | Path, variables: Sequence[str] | None = None,
                metadata: RunMetadata | None = None) -> Path:
    """Draw :func:`result_figure` into ``path`` (PNG, PDF or SVG by the suffix; parent folders created)."""
    return _save(result_figure(result, variables, metadata), path)


def plot_run(result: Result, path: str | Path, metadata: RunMetadata | None = None) -> Path:
    """The ergometer's figure for an ergometer run (:data:`ERGOMETER_NAMES`), else the generic one."""
    if all(n in result.names for n in ERGOMETER_NAMES):
        return plot_ergometer(result, path, metadata)
    return plot_result(result, path, metadata=metadata)


PUSH, BRAKE = "tab:green", "tab:red"
"""Colours of the pushes and of the braking contacts (:func:`pushes_figure`)."""


def pushes_figure(analysis: Analysis, target: BiofeedbackTables | None = None) -> Any:
    """A recording's contacts (above) and each push's moment effectiveness (below).

    Above, F_tot and |Mz|/r_h over time, every push and braking contact shaded, the thresholds dashed; below,
    each push's MEF over its push angle θ_p, with the target MEF_T(θ_p) if given.
    """
    rec, p, pushes = analysis.recording, analysis.params, analysis.pushes
    fig = _figure((11.0, 7.5), None)
    top, bottom = fig.subplots(2, 1, height_ratios=(3, 2))
    if rec.forces is not None and rec.moments is not None:
        top.plot(rec.time, np.linalg.norm(rec.forces, axis=1), color=CHAIR, lw=0.8, label="F_tot")
        top.plot(rec.time, np.abs(rec.moments[:, 2]) / p.r_h, color=LEFT, lw=0.8, label="|Mz| / r_h")
    for level, name in ((p.F_on, "F_on"), (p.F_off, "F_off"), (p.min_peak, "min_peak")):
        top.axhline(level, color="grey", ls="--", lw=0.6)
        top.annotate(name, (rec.time[0], level), fontsize="x-small", color="grey", va="bottom")
    for table, colour, label in ((pushes.table, PUSH, "push"), (pushes.brakes, BRAKE, "braking contact")):
        for k, row in enumerate(table):
            top.axvspan(row["t_on"], row["t_off"], color=colour, alpha=0.2, label=label if k == 0 else None)
    top.set(xlabel="time [s]", ylabel="force [N]",
            title=f"{Path(rec.source).name}: {len(pushes)} pushes, {len(pushes.brakes)} braking contacts")
    top.legend(loc="upper right", fontsize="small")
    for row in pushes.table:
        theta_p, mef = analysis.push_signals(row)
        bottom.plot(theta_p, mef, color=PUSH, lw=0.7, alpha=0.6)
    if target is not None:
        x = np.linspace(0.0, max(target.theta_T[-1], 1e-3), 200)
        bottom.plot(x, np.interp(x, target.theta_T, target.MEF_T), color=BRAKE, lw=2.0, label="target MEF_T")
        bottom.legend(loc="lower right", fontsize="small")
    bottom.set(xlabel="push angle θ_p [rad]", ylabel="MEF [%]", title="each push's moment effectiveness")
    return fig


def plot_pushes(analysis: Analysis, path: str | Path, target: BiofeedbackTables | None = None) -> Path:
    """Draw :func:`pushes_figure` into ``path``."""
    return _save(pushes_figure(analysis, target), path)


def _save(fig: Any, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path
