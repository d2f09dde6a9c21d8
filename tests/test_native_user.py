"""The native User kernel (native/c/user.c) against the synthetic user, step by step (models.md §3 and §4).

The Python model is built as the User FMU builds it (``ModelSlave._start_model``: the parameter dataclass from
the parameter values, then the FMU's ``make_model``, which reads ``source``, ``hand_impedance`` and the hand's
m_h, b_h, k_h from its extra variables, and ``initial_state``); the kernel gets the same values through the
layout of the same FMU. Both run the same inputs from their own initial states and are compared at every step.
Physical checks run through the kernel alone, so that a kernel bug shows as physics, not only as a mismatch.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import needs

needs("pythonfmu")  # the FMU class, whose table the layout is generated from

from wcfmi.models.propulsion.playback import PlaybackState, RecordingPlayback  # noqa: E402
from wcfmi.models.propulsion.synthetic import SyntheticUser  # noqa: E402
from wcfmi.native.kernel import KernelLibrary  # noqa: E402
from wcfmi.native.layout import NativeBuildError, fmu_class, layout_of_fmu  # noqa: E402
from wcfmi.native.recording import TABLE_MAGIC, resource_files  # noqa: E402
from wcfmi.recordings.playback import BUNDLED, SOURCES, bundled_recording, read_track  # noqa: E402

FMU = fmu_class(Path(__file__).resolve().parents[1] / "fmus" / "user.py")
LAYOUT = layout_of_fmu(FMU)
SLAVE = FMU(instance_name="python twin")
TABLE = {v.name: (vr, v) for vr, v in enumerate(FMU.variable_table())}
DEFAULTS: dict[str, Any] = {v.name: v.start for v in FMU.variable_table() if v.causality == "parameter"}
STEPS = 1000
RTOL = ATOL = 1e-12
STATE = LAYOUT.state
OUTPUTS = tuple(v.name for v in LAYOUT.outputs)


def param_vector(values: Mapping[str, Any]) -> list[float]:
    """The params struct for parameter values by name (defaults for the rest; an item, named or by its value
    from 1, as its index from 0)."""
    merged = {**DEFAULTS, **values}
    return [float(LAYOUT.choices[v.name].index(merged[v.name]) if isinstance(merged[v.name], str)
                  else merged[v.name] - 1) if v.name in LAYOUT.choices
            else float(merged[v.name]) for v in LAYOUT.params]


def python_model(values: Mapping[str, Any]) -> SyntheticUser:
    """The synthetic user the Python FMU makes of these parameter values (defaults for the rest)."""
    model = slave_model(values)
    assert isinstance(model, SyntheticUser)
    return model


def slave_model(values: Mapping[str, Any]) -> SyntheticUser | RecordingPlayback:
    """The model the Python FMU makes of these parameter values (defaults for the rest), set as a host sets them."""
    for name, value in {**DEFAULTS, **values}.items():
        vr, var = TABLE[name]
        setter: Callable[[list[int], list[Any]], None] = {
            "Real": SLAVE.set_real, "Boolean": SLAVE.set_boolean, "String": SLAVE.set_string,
            "Enumeration": SLAVE.set_integer}[var.type]
        setter([vr], [var.items.index(value) + 1 if var.type == "Enumeration" and isinstance(value, str) else value])
    model = SLAVE.make_model(FMU.parameters(**SLAVE.parameter_values()))
    assert isinstance(model, SyntheticUser | RecordingPlayback)
    return model


@pytest.fixture(scope="module")
def kernel() -> Iterator[KernelLibrary]:
    """One compiled kernel for the module; each run sets its parameters."""
    lib = KernelLibrary(LAYOUT, param_vector({}))
    yield lib
    lib.close()


def assert_rows_close(what: str, native: np.ndarray, python: np.ndarray, names: Sequence[str]) -> None:
    """Every row within RTOL relative (ATOL absolute near zero); the first difference named otherwise."""
    bad = ~(np.abs(native - python) <= ATOL + RTOL * np.abs(python))
    if bad.any():
        k, j = (int(i) for i in np.argwhere(bad)[0])
        a, b = float(native[k, j]), float(python[k, j])
        raise AssertionError(f"step {k}: {what} {names[j]}: native {a!r} != Python {b!r} (diff {a - b:.3g})")


# --- the runs: open-loop wheel motions, or a wheel driven by the user -------------------------------------------

@dataclass(frozen=True)
class Steps:
    """STEPS communication steps in [1e-4, 2e-3] s: one size, blocks of one size each, or each its own (seed)."""

    sizes: tuple[float, ...]
    seed: int | None = None

    def values(self) -> list[float]:
        if self.seed is not None:
            return np.random.default_rng(self.seed).uniform(1e-4, 2e-3, STEPS).tolist()
        block = STEPS // len(self.sizes) + 1
        return [self.sizes[k // block] for k in range(STEPS)]


@dataclass(frozen=True)
class Smooth:
    """Open-loop wheels: ω = mean + swing sin(rate t + phase) per side, θ its integral from ``offset``."""

    mean: tuple[float, float]
    swing: tuple[float, float]
    rate: float
    phase: tuple[float, float]
    offset: tuple[float, float]

    def table(self, t: np.ndarray) -> np.ndarray:
        """(θ_L, θ_R, ω_L, ω_R) at the times ``t``, by row."""
        mean, swing, phase, offset = (np.array(v)[:, None] for v in (self.mean, self.swing, self.phase, self.offset))
        w = mean + swing * np.sin(self.rate * t + phase)
        th = offset + mean * t - swing / self.rate * np.cos(self.rate * t + phase)
        return np.vstack([th, w]).T


@dataclass(frozen=True)
class Piecewise:
    """Open-loop wheels: speeds held over blocks of steps, the angles off their integral (jumps between blocks)."""

    levels: tuple[tuple[float, float], ...]
    offset: tuple[float, float]

    def table(self, t: np.ndarray) -> np.ndarray:
        """(θ_L, θ_R, ω_L, ω_R) at the times ``t`` of steps 0, 1, ..., by row."""
        w = np.array(self.levels)[np.arange(len(t)) // (len(t) // len(self.levels) + 1)]
        return np.column_stack([np.array(self.offset) + w * t[:, None], w])


@dataclass
class Wheel:
    """A test double of both wheels: inertia I, a resistance c sign(ω) + b ω, driven by the user's last moments.

    Integrated exactly over a step (acceleration constant), read by the user at the step's start: one step of
    delay each way, as a co-simulation master gives it.
    """

    inertia: float
    coulomb: float
    viscous: float
    omega0: float

    def __post_init__(self) -> None:
        self.theta = [0.0, 0.0]
        self.omega = [self.omega0, self.omega0]

    def advance(self, moments: tuple[float, float], h: float) -> None:
        for side in (0, 1):
            w = self.omega[side]
            accel = (moments[side] - math.copysign(self.coulomb, w) - self.viscous * w) / self.inertia
            self.theta[side] += w * h + 0.5 * accel * h * h
            self.omega[side] = w + accel * h


@dataclass(frozen=True)
class Steer:
    """The steering input: mean + swing sin(rate k 1e-3) at step k, beyond ±1 at times (clipped by the user)."""

    mean: float
    swing: float
    rate: float

    def table(self, n: int) -> np.ndarray:
        """The input at steps 0 to n - 1."""
        return self.mean + self.swing * np.sin(self.rate * np.arange(n) * 1e-3)


@dataclass(frozen=True)
class Run:
    """One randomized run: every parameter value, the steps, the wheels and the steering."""

    values: dict[str, Any]
    steps: Steps
    wheels: Smooth | Piecewise | Wheel
    steer: Steer


H = st.floats(1e-4, 2e-3)
STEPS_KIND = st.sampled_from(["constant", "blocks", "each"])
ROUND_H = st.one_of(st.sampled_from([1e-4, 5e-4, 1e-3, 2e-3]), H)
H_BLOCKS = st.lists(H, min_size=2, max_size=6)
SEED = st.integers(0, 2**32 - 1)
KIND = st.integers(0, 3)
FRACTION = st.floats(1e-6, 1.0)

PARAMS: dict[str, st.SearchStrategy[Any]] = {
    "duty": st.one_of(st.floats(0.01, 0.99), st.just(0.35)),
    "M_peak_L": st.one_of(st.just(0.0), st.floats(0.0, 100.0)),
    "M_peak_R": st.one_of(st.just(0.0), st.floats(0.0, 100.0)),
    "r_h": st.floats(0.05, 0.5),
    "phi_on": st.floats(-math.pi, math.pi),
    "F_grip": st.floats(0.0, 100.0),
    "kappa_n": st.floats(0.0, 3.0),
    "beta": st.floats(-math.pi / 2, math.pi / 2),
    "I_plan": st.floats(0.1, 20.0),
    "v_target": KIND.flatmap(lambda k: st.just(0.0) if k == 0 else st.floats(0.0, 3.0)),  # 0 (off) in 1/4
    "r": st.floats(0.1, 0.5),
    "s_max": st.one_of(st.just(1.0), st.floats(1.0, 5.0)),
    "k_p": st.floats(0.0, 2.0, exclude_max=True),
    "k_i": st.floats(0.0, 1.0, exclude_max=True),
    "hand_impedance": st.booleans(),
    "m_h": st.floats(0.0, 5.0),
    "b_h": st.floats(0.0, 200.0),
    "k_h": st.floats(0.0, 2000.0),
    "F_contact": st.floats(0.0, 50.0),
    "t_offset": st.floats(-10.0, 10.0),
}
"""The parameters whose draw does not depend on the run, across their declared ranges (a parameter added to the
FMU needs a line here or in :func:`user_values`)."""

SPEED = st.one_of(st.floats(-0.5, 2.0), st.floats(0.7, 1.3), st.floats(0.7, 1.3))
"""A wheel speed in units of the target speed: reversing to beyond it, often about it (a push the regulator
neither clips nor skips)."""
SWING = st.floats(0.0, 1.5)
RATE = st.floats(0.1, 20.0)
PHASE = st.floats(0.0, 6.3)
OFFSET = st.floats(-20.0, 20.0)
LEVELS = st.lists(st.tuples(SPEED, SPEED), min_size=1, max_size=8)


@st.composite
def steps_of(draw: st.DrawFn) -> Steps:
    kind = draw(STEPS_KIND)
    if kind == "constant":
        return Steps((draw(ROUND_H),))
    if kind == "blocks":
        return Steps(tuple(draw(H_BLOCKS)))
    return Steps((), draw(SEED))


@st.composite
def user_values(draw: st.DrawFn, duration: float, h0: float) -> dict[str, Any]:
    """Every parameter across its declared range, timed so that pushes start within a run of ``duration`` s."""
    values = {name: draw(strategy) for name, strategy in PARAMS.items()}
    # cadence (0, 5]: up to 5 Hz, slow ones, a few pushes per run, or a cycle of a whole number of steps
    kind = draw(KIND)
    values["cadence"] = (0.05 + 4.95 * draw(FRACTION) if kind == 0 else 5.0 if kind == 1 else
                         min(5.0, 8.0 * draw(FRACTION) / duration) if kind == 2 else
                         min(5.0, 1.0 / (draw(st.integers(1, 20)) * 100 * h0)))
    # t_start > 0: within the run, early in it, on a step (the onset tolerance), or after the run (no push)
    kind = draw(st.integers(0, 4))
    values["t_start"] = (0.5 * duration * draw(FRACTION) if kind == 0 else 0.1 * duration * draw(FRACTION)
                         if kind == 1 else draw(st.integers(1, 300)) * h0 if kind == 2 else
                         draw(st.integers(1, 100)) * h0 if kind == 3 else duration * (1.0 + draw(FRACTION)))
    # the user's own turn: none, or a window within the run (its ends on a step's start, or not), clipped or not
    values["turn_steer"] = draw(st.one_of(st.just(0.0), st.floats(-2.0, 2.0)))
    ends = [draw(st.integers(0, 300)) * h0 if draw(st.booleans()) else duration * draw(FRACTION) for _ in "ab"]
    values["turn_start"], values["turn_stop"] = sorted(ends) if draw(KIND) else ends  # stop <= start: no turn
    return values


@st.composite
def wheel_motion(draw: st.DrawFn, omega_target: float) -> Smooth | Piecewise:
    """Open-loop wheels about the target speed (reversing too), smooth or piecewise constant."""
    scale = omega_target if omega_target > 0.0 else 5.0
    offset = (draw(OFFSET), draw(OFFSET))
    if draw(st.booleans()):
        return Smooth((draw(SPEED) * scale, draw(SPEED) * scale), (draw(SWING) * scale, draw(SWING) * scale),
                      draw(RATE), (draw(PHASE), draw(PHASE)), offset)
    return Piecewise(tuple((a * scale, b * scale) for a, b in draw(LEVELS)), offset)


@st.composite
def user_runs(draw: st.DrawFn) -> Run:
    steps = draw(steps_of())
    h = steps.values()
    values = draw(user_values(sum(h), h[0]))
    omega_target = values["v_target"] / values["r"]
    wheels: Smooth | Piecewise | Wheel
    if draw(st.booleans()):
        wheels = draw(wheel_motion(omega_target))
    else:  # a wheel the user drives: its regulator acts on the speed it makes (start-up, cruise, coast)
        wheels = Wheel(max(values["I_plan"] * draw(st.floats(0.3, 3.0)), 1.0), draw(st.floats(0.0, 5.0)),
                       draw(st.floats(0.0, 2.0)), draw(st.one_of(st.just(0.0), SPEED)) * omega_target)
    return Run(values, steps, wheels, Steer(draw(st.floats(-1.5, 1.5)), draw(st.floats(0.0, 1.0)),
                                            draw(st.floats(0.0, 10.0))))


def run_both(kernel: KernelLibrary, run: Run) -> tuple[np.ndarray, np.ndarray]:
    """Both twins over the run, compared at every step: the inputs and the Python states, by step."""
    model = python_model(run.values)
    kernel.set_params(param_vector(run.values))
    steps = run.steps.values()
    steer = run.steer.table(len(steps))
    driven = run.wheels if isinstance(run.wheels, Wheel) else None  # by the Python twin's moments, step by step
    table: list[tuple[float, ...]] = []  # else the inputs of each step, at its start time (tuples, as the FMU's)
    if not isinstance(run.wheels, Wheel):
        t = np.concatenate([[0.0], np.cumsum(steps)[:-1]])
        table = [tuple(row) for row in np.column_stack([run.wheels.table(t), steer]).tolist()]
    inputs: Sequence[float] = (0.0, 0.0, 0.0, 0.0, float(steer[0]))
    py_state = SLAVE.initial_state(model, model.Inputs._make(inputs))
    c_state = kernel.initial_state(inputs)
    assert_rows_close("initial state", np.array([c_state]), np.array([py_state]), STATE)
    steer_k = steer.tolist()
    rows_in: list[float] = []  # flat, one array each at the end (a list of tuples converts slowly)
    py_rows: list[float] = []
    c_rows: list[float] = []
    t = 0.0  # the time as a master that adds the steps gives it (both twins get the same)
    for k, h in enumerate(steps):
        if driven is not None:
            inputs = (*driven.theta, *driven.omega, steer_k[k])
            driven.advance((py_state[0], py_state[1]), h)
        else:
            inputs = table[k]
        py_state, py_out = model.step(py_state, inputs, h, t)
        c_state, c_out = kernel.step(c_state, inputs, h, t)
        t += h
        rows_in += inputs
        py_rows += py_state
        py_rows += py_out
        c_rows += c_state
        c_rows += c_out
    width = len(STATE) + len(OUTPUTS)
    python = np.array(py_rows).reshape(-1, width)
    assert_rows_close("state/output", np.array(c_rows).reshape(-1, width), python, (*STATE, *OUTPUTS))
    return np.array(rows_in).reshape(-1, len(inputs)), python[:, :len(STATE)]


def regimes(values: Mapping[str, Any], steps: Sequence[float], inputs: np.ndarray, states: np.ndarray) -> set[str]:
    """What a run went through: push onsets, the regulator's clips and learning, the hand impedance, reversals."""
    x = dict(zip(STATE, states.T, strict=True))
    onsets = int(np.sum(np.diff(x["contact_L"]) > 0.5))
    regulated = values["v_target"] > 0.0 and values["M_peak_L"] + values["M_peak_R"] > 0.0
    seen = set()
    if onsets:
        seen.add("hand impedance" if values["hand_impedance"] else "pure source")
    if regulated and onsets >= 2:
        seen.add("mean speed of a cycle")
    if regulated and np.any(x["scale"] == values["s_max"]):
        seen.add("scale clipped at s_max")
    if regulated and np.any(x["scale"] == 0.0):
        seen.add("scale clipped at 0")
    if np.any((x["scale"] > 0.0) & (x["scale"] < values["s_max"]) & (x["cycles"] > 0.5)):
        seen.add("scale within its range")
    if np.any(np.diff(x["s_int"]) != 0.0):
        seen.add("integral learns")
    if len(set(steps)) > 1:
        seen.add("step size changed")
    if np.any(np.diff(np.sign(inputs[:, 2])) != 0.0):
        seen.add("wheel reverses")
    if np.any(np.abs(inputs[:, 4]) > 1.0):
        seen.add("steer clipped")
    start = np.concatenate([[0.0], np.cumsum(steps)[:-1]])
    if values["turn_steer"] != 0.0 and np.any((values["turn_start"] <= start) & (start < values["turn_stop"])):
        seen.add("own turn")
    return seen


REGIMES = ("pure source", "hand impedance", "mean speed of a cycle", "scale clipped at s_max", "scale clipped at 0",
           "scale within its range", "integral learns", "step size changed", "wheel reverses", "steer clipped",
           "own turn")


def test_equals_the_python_model_at_every_step(kernel):
    seen: Counter[str] = Counter()

    @settings(max_examples=200, deadline=None)
    @given(run=user_runs())
    def check(run: Run) -> None:
        seen.update(regimes(run.values, run.steps.values(), *run_both(kernel, run)))

    check()
    # The runs reach every branch of the step. Hypothesis draws afresh each time; the rarest regimes (the scale
    # clipped at 0, the integral learning) are in 15-40 of the 200 runs, so fewer than 3 means a strategy broke.
    for regime in REGIMES:
        assert seen[regime] >= 3, f"only {seen[regime]} of 200 runs reach '{regime}': {dict(seen)}"


def test_every_parameter_is_drawn():
    # A parameter added to the FMU must be drawn too: all but the source (synthetic: the kernel's one; playback has
    # tests of its own below) and the recordings (the paths have no field in the layout).
    assert {*PARAMS, "cadence", "t_start", "turn_steer", "turn_start", "turn_stop", "source", "recording",
            "recording_L", "recording_R"} == set(DEFAULTS)


# --- the interface and the refusals ----------------------------------------------------------------------------

def test_layout_has_the_source_choice_and_no_recording_fields():
    # The User FMU declares the items of its Enumeration source: any layout of it, a native build's too, has them.
    names = [v.name for v in LAYOUT.params]
    assert "source" in names and "hand_impedance" in names and "recording" in names
    assert "recording_L" not in names and "recording_R" not in names
    assert LAYOUT.choices["source"] == SOURCES
    assert layout_of_fmu(FMU, choices={"source": SOURCES}) == LAYOUT


def test_playback_of_files_is_refused_with_a_message(kernel):
    with pytest.raises(NativeBuildError, match="recording = files: the native User FMU plays only the recordings "
                                               "it carries \\(propulsion\\); use the Python FMU"):
        kernel.set_params(param_vector({"source": "playback", "recording": "files"}))
    kernel.set_params(param_vector({}))


# --- playback: the recordings the FMU carries -----------------------------------------------------------------

PLAYBACK = {"source": "playback", "recording": "propulsion"}


@pytest.fixture(scope="module")
def resources(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``resources/`` folder of a native User FMU, as the build writes it."""
    root = tmp_path_factory.mktemp("user_fmu")
    for name, data in resource_files(FMU).items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_bytes(data)
    return root / "resources"


@pytest.fixture(scope="module")
def player(resources: Path) -> Iterator[KernelLibrary]:
    """A kernel reading the recordings from ``resources`` (a file URI, as hosts pass fmuResourceLocation)."""
    lib = KernelLibrary(LAYOUT, param_vector(PLAYBACK), resources=resources.as_uri())
    yield lib
    lib.close()


def test_the_fmu_carries_each_bundled_recording_as_its_table(resources: Path):
    # The table holds the recording's samples as Python reads them, to the bit: time, Mz, Fx, Fy, Fz, |F|.
    for name, csv in BUNDLED.items():
        data = (resources / f"{name}.wctable").read_bytes()
        rows, columns = np.frombuffer(data[8:24], "<u8")
        table = np.frombuffer(data[24:], "<f8").reshape(int(rows), int(columns))
        track = read_track(bundled_recording(csv), 5.0)
        assert data[:8] == TABLE_MAGIC and columns == 6 and rows == len(track.time) > 1000
        assert np.array_equal(table[:, 0], track.time) and np.array_equal(table[:, 1:5], track.columns[:, :4])
        assert np.array_equal(table[:, 5] > 5.0, track.columns[:, 4] > 0.5)
    assert (resources / "LICENSE.txt").is_file() and (resources / "NOTICE.txt").is_file()


def play_both(player: KernelLibrary, values: Mapping[str, Any], steps: Sequence[float]) -> tuple[np.ndarray, ...]:
    """The Python playback and the kernel over ``steps`` (t summed as a master adds them): the rows of the
    playback's state (its outputs) from each, the initial one first."""
    model = slave_model({**PLAYBACK, **values})
    assert isinstance(model, RecordingPlayback)
    player.set_params(param_vector({**PLAYBACK, **values}))
    idle = (0.0,) * 5
    py_state: tuple[float, ...] = model.initial_state()
    c_state = player.initial_state(idle)
    fields = [STATE.index(name) for name in PlaybackState._fields]
    py_rows, c_rows = [py_state], [tuple(c_state[i] for i in fields)]
    t = 0.0
    for h in steps:
        py_state, _ = model.step(py_state, idle, h, t)
        c_state, c_out = player.step(c_state, idle, h, t)
        t += h
        py_rows.append(py_state)
        c_rows.append(tuple(c_state[i] for i in fields))
        assert c_out == py_state[:len(c_out)]  # the outputs are the state's first fields
    return np.array(py_rows), np.array(c_rows)


@pytest.mark.parametrize(("values", "h"), [
    ({}, 1e-3),
    ({"F_contact": 30.0, "t_offset": 1.25}, 1e-3),  # starts late: hands off until then
    ({"t_offset": -2.0}, 7e-4),  # starts inside the recording
    ({"F_contact": 0.0, "t_offset": 0.3}, None),  # steps of their own, past the recording's end
])
def test_playback_equals_the_python_playback_to_the_bit(player: KernelLibrary, values: dict[str, Any],
                                                          h: float | None):
    duration = 34.0  # the recording's 32.4 s and beyond (all zero after it)
    steps = ([h] * round(duration / h) if h is not None
             else np.random.default_rng(7).uniform(1e-4, 2e-3, round(duration / 1e-3)).tolist())
    python, native = play_both(player, values, steps)
    assert np.array_equal(native, python), np.argwhere(native != python)[:3]
    moment, contact = python[:, 0], python[:, 8]
    assert np.ptp(moment) > 10.0 and 0.0 < np.mean(contact) < 1.0  # it played pushes and recoveries
    assert np.all(python[-200:] == 0.0)  # and ended, hands off the rim
    assert np.array_equal(python[:, 0], python[:, 1]) and np.array_equal(python[:, 0], python[:, 10])


@pytest.mark.parametrize("form", ["uri", "localhost", "path", "path/"])
def test_the_resources_are_found_however_the_host_names_them(resources: Path, tmp_path: Path, form: str):
    # fmuResourceLocation: a file URI (%-encoded: a space, a '%', non-ASCII), with or without a host, or a
    # plain path as some hosts pass it.
    folder = tmp_path / "an FMU 100% ünzipped, %41 as is" / "resources"
    folder.mkdir(parents=True)
    (folder / "propulsion.wctable").write_bytes((resources / "propulsion.wctable").read_bytes())
    location = {"uri": folder.as_uri(), "localhost": folder.as_uri().replace("file://", "file://localhost"),
                "path": str(folder), "path/": f"{folder}/"}[form]
    assert "%20" in folder.as_uri() and "%25" in folder.as_uri()
    lib = KernelLibrary(LAYOUT, param_vector(PLAYBACK), resources=location)
    try:
        state = lib.initial_state((0.0,) * 5)
        for k in range(3000):
            state, out = lib.step(state, (0.0,) * 5, 1e-3, k * 1e-3)
        assert out[0] != 0.0  # a push of the recording
    finally:
        lib.close()


@pytest.mark.parametrize("location", ["http://example.org/resources/", "file://otherhost/resources/", None])
def test_resources_that_are_not_a_local_folder_are_an_error_naming_them(location: str | None):
    said = f"RecordingError: fmuResourceLocation = '{location or '(none)'}': not a file URI of this machine"
    with pytest.raises(NativeBuildError, match=re.escape(said)):
        KernelLibrary(LAYOUT, param_vector(PLAYBACK), resources=location)
    KernelLibrary(LAYOUT, param_vector({}), resources=location).close()  # the synthetic user reads none


def test_a_missing_table_is_an_error_naming_the_file(tmp_path: Path):
    lib = KernelLibrary(LAYOUT, param_vector({}), resources=tmp_path.as_uri())
    try:
        with pytest.raises(NativeBuildError, match=f"RecordingError: {tmp_path}/propulsion.wctable: cannot open "
                                                   "the recording the FMU carries"):
            lib.set_params(param_vector(PLAYBACK))
        (tmp_path / "propulsion.wctable").write_bytes(TABLE_MAGIC + bytes(16))
        with pytest.raises(NativeBuildError, match=r"propulsion\.wctable: not a recording table of 1 to"):
            lib.set_params(param_vector(PLAYBACK))
    finally:
        lib.close()


# --- physics through the kernel alone ---------------------------------------------------------------------------

def kernel_run(kernel: KernelLibrary, seconds: float, h: float,
               motion: Callable[[float], tuple[float, float]] = lambda t: (0.0, 0.0), **values: Any) -> np.ndarray:
    """The kernel over ``seconds`` at step h, both wheels at ``motion(t) = (θ, ω)`` at each step's end (the time
    at which the user evaluates its hands): its outputs by step."""
    kernel.set_params(param_vector(values))
    state = kernel.initial_state((0.0,) * 5)
    rows = []
    for k in range(round(seconds / h)):
        theta, omega = motion((k + 1) * h)
        state, out = kernel.step(state, (theta, theta, omega, omega, 0.0), h, k * h)
        rows.append(out)
    return np.array(rows)


@pytest.mark.parametrize(("cadence", "duty", "t_start"), [(1.0, 0.35, 0.25), (1.3, 0.4, 0.3), (2.5, 0.2, 0.01)])
def test_push_count_over_ten_seconds_is_cadence_times_time(kernel, cadence, duty, t_start):
    # Onsets at t_start + k/f: f × 10 s pushes in the 10 s from t_start (the next one at its end), each of duty/f
    # in contact.
    h = 1e-3
    out = kernel_run(kernel, t_start + 10.0 - h, h, cadence=cadence, duty=duty, t_start=t_start, v_target=0.0)
    contact = out[:, OUTPUTS.index("contact_L")]
    onsets = np.flatnonzero(np.diff(np.concatenate([[0.0], contact])) > 0.5)
    assert len(onsets) == round(cadence * 10.0)
    t_end = (onsets + 1) * h  # row k holds the outputs at (k + 1) h
    assert np.allclose(t_end, t_start + np.arange(len(onsets)) / cadence, atol=h)
    assert np.sum(contact) * h == pytest.approx(len(onsets) * duty / cadence, abs=len(onsets) * h)
    assert np.array_equal(contact, out[:, OUTPUTS.index("contact_R")])


def test_an_unregulated_push_peaks_at_m_peak_mid_push(kernel):
    # v_target = 0: every push is M_peak sin(π τ/T_p), whatever the wheel does: its peak M_peak at τ = T_p/2.
    h = 1e-4
    out = kernel_run(kernel, 1.0, h, lambda t: (3.0 * t, 3.0), v_target=0.0, M_peak_L=12.0, M_peak_R=7.0)
    for name, peak in (("M_L", 12.0), ("M_R", 7.0)):
        moment = out[:, OUTPUTS.index(name)]
        k = int(np.argmax(moment))
        assert moment[k] == pytest.approx(peak, rel=1e-6)
        assert (k + 1) * h == pytest.approx(0.25 + 0.35 / 2, abs=h)


def test_a_wheel_moving_as_planned_feels_the_intended_moment(kernel):
    # With the hand impedance, a wheel that moves as the user plans (that of inertia I_plan under M_ff from rest at
    # the onset) gets M = M_ff; one held at rest gets more (K θ_ref + B ω_ref + I_h α_ref, models.md §4). Up to
    # the backward difference ω̇ of the speed inputs: I_h a w_p h / 2 ≈ 1e-4 N·m here.
    h, t_start, M_peak, I_plan, T_p = 1e-4, 0.25, 10.0, 4.15, 0.35
    a, w_p = M_peak / I_plan, math.pi / T_p

    def planned(t: float) -> tuple[float, float]:
        tau = min(max(t - t_start, 0.0), T_p)
        return a / w_p * (tau - math.sin(w_p * tau) / w_p), a / w_p * (1.0 - math.cos(w_p * tau))

    p = {"v_target": 0.0, "M_peak_L": M_peak, "M_peak_R": M_peak, "I_plan": I_plan, "t_start": t_start,
         "hand_impedance": True}
    pushing = slice(round(t_start / h) + 1, round((t_start + T_p) / h) - 1)
    tau = np.arange(1, round(0.7 / h) + 1)[pushing] * h - t_start
    intended = M_peak * np.sin(w_p * tau)
    as_planned = kernel_run(kernel, 0.7, h, planned, **p)[pushing, OUTPUTS.index("M_L")]
    assert np.max(np.abs(as_planned - intended)) < 1e-3
    held = kernel_run(kernel, 0.7, h, **p)[pushing, OUTPUTS.index("M_L")]
    assert np.all(held[10:] > intended[10:] + 1e-3), "a wheel held at rest does not get more than M_ff"


@pytest.mark.parametrize("v_ratio", [0.0, 0.9, 1.0, 1.5])
def test_a_regulated_push_from_a_steady_speed_is_scaled_as_planned(kernel, v_ratio):
    # The first push from a wheel at the steady speed v: scale = clip(k_p (v_target − v)/g, 0, s_max) (s_int = 0),
    # g = r M_peak T_p (2/π)/I_plan (models.md §4): at rest the start-up push at s_max, at the target none.
    p = {"v_target": 1.2, "k_p": 0.8, "s_max": 3.0, "r": 0.3, "M_peak_L": 10.0, "M_peak_R": 10.0, "duty": 0.35,
         "cadence": 1.0, "I_plan": 4.15}
    gain = p["r"] * p["M_peak_L"] * p["duty"] / p["cadence"] * (2.0 / math.pi) / p["I_plan"]
    v = v_ratio * p["v_target"]
    scale = min(p["s_max"], max(0.0, p["k_p"] * (p["v_target"] - v) / gain))
    omega = v / p["r"]
    out = kernel_run(kernel, 1.0, 1e-3, lambda t: (omega * t, omega), **p)
    assert np.max(out[:, OUTPUTS.index("M_L")]) == pytest.approx(scale * p["M_peak_L"], rel=1e-4, abs=1e-9)
